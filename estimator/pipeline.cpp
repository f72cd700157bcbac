#include "estimator/pipeline.hpp"

#include <unistd.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <sstream>

namespace trail::estimator {

namespace {

struct Event {
  double t;
  int kind;  // 0 imu, 1 radar, 2 scan (same time: IMU first, so a scan at t_end sees it)
  std::size_t index;
};

std::string num(double v) {
  if (!std::isfinite(v)) return "null";
  std::ostringstream os;
  os << std::setprecision(9) << v;
  return os.str();
}


double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const double pos = q * double(v.size() - 1);
  const std::size_t i = std::size_t(std::floor(pos));
  const std::size_t j = std::min(v.size() - 1, i + 1);
  return v[i] + (pos - double(i)) * (v[j] - v[i]);
}

}  // namespace

std::string json_string(const std::string& s) {
  std::string out = "\"";
  for (const char ch : s) {
    const auto c = static_cast<unsigned char>(ch);
    if (c == '"' || c == '\\') {
      out += '\\';
      out += ch;
    } else if (c < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04x", static_cast<unsigned>(c));
      out += buf;
    } else {
      out += ch;
    }
  }
  return out + "\"";
}

void feed_chunk(InputChunk& chunk, const std::vector<Estimator*>& estimators,
                std::vector<std::vector<ScanResult>>* results, std::vector<std::string>* rejections) {
  std::vector<Event> ev;
  ev.reserve(chunk.imu.size() + chunk.radar.size() + 1);
  for (std::size_t i = 0; i < chunk.imu.size(); ++i) ev.push_back({chunk.imu[i].t, 0, i});
  for (std::size_t i = 0; i < chunk.radar.size(); ++i) ev.push_back({chunk.radar[i].t, 1, i});
  if (chunk.has_scan) ev.push_back({chunk.scan.t_end, 2, 0});
  std::stable_sort(ev.begin(), ev.end(), [](const Event& a, const Event& b) {
    return a.t < b.t || (a.t == b.t && a.kind < b.kind);
  });
  results->resize(estimators.size());
  for (std::size_t e = 0; e < estimators.size(); ++e) {
    Estimator& est = *estimators[e];
    for (const auto& x : ev) {
      InputStatus st;
      if (x.kind == 0) st = est.add_imu(chunk.imu[x.index]);
      else if (x.kind == 1) st = est.add_radar(chunk.radar[x.index]);
      else st = est.add_lidar(chunk.scan);
      if (!st.accepted && rejections && e == 0 && rejections->size() < 1000)
        rejections->push_back(st.message);
    }
    auto r = est.process();
    for (auto& s : r) (*results)[e].push_back(std::move(s));
  }
}

std::vector<sensors::StampedPose> result_poses(const std::vector<ScanResult>& results) {
  std::vector<sensors::StampedPose> out;
  for (const auto& r : results) {
    if (!r.has_pose) continue;
    sensors::StampedPose p;
    p.t = r.t;
    p.T_W_I = r.T_W_I;
    out.push_back(p);
  }
  return out;
}

static StageTimes stage_quantile(const std::vector<ScanResult>& results, double q) {
  std::vector<double> a, b, c, d, e;
  for (const auto& r : results) {
    if (!r.has_pose || r.diag.window_mode == "startup") continue;
    a.push_back(r.diag.ms_ri_init);
    b.push_back(r.diag.ms_reweight);
    c.push_back(r.diag.ms_optimisation);
    d.push_back(r.diag.ms_mapping);
    e.push_back(r.diag.ms_total);
  }
  return {percentile(a, q), percentile(b, q), percentile(c, q), percentile(d, q), percentile(e, q)};
}
StageTimes median_stage_times(const std::vector<ScanResult>& results) {
  return stage_quantile(results, 0.5);
}
StageTimes percentile_stage_times(const std::vector<ScanResult>& results, double q) {
  return stage_quantile(results, q);
}

std::string summary_json(const RunRecord& run, int indent) {
  const std::string pad(std::size_t(indent), ' ');
  std::ostringstream os;
  std::size_t scans = 0;
  for (const auto& r : run.results)
    if (r.has_pose) ++scans;
  const StageTimes med = median_stage_times(run.results);
  const StageTimes p99 = percentile_stage_times(run.results, 0.99);
  os << pad << "{\n";
  os << pad << "  \"mode\": \"" << to_string(run.mode) << "\",\n";
  os << pad << "  \"radar_weight_scale\": " << num(run.radar_weight_scale) << ",\n";
  os << pad << "  \"scans\": " << scans << ",\n";
  os << pad << "  \"scans_failed\": " << run.counters.scans_failed << ",\n";
  const auto poses = result_poses(run.results);
  os << pad << "  \"path_length_m\": "
     << num(run.has_metrics ? run.metrics.path_length_m : path_length(poses)) << ",\n";
  if (run.has_metrics && run.metrics.ok) {
    os << pad << "  \"ate_rmse_m\": " << num(run.metrics.ate_rmse_m) << ",\n";
    os << pad << "  \"ate_max_m\": " << num(run.metrics.ate_max_m) << ",\n";
    os << pad << "  \"rte_rmse_m_per_m\": " << num(run.metrics.rte_rmse_m_per_m) << ",\n";
    os << pad << "  \"rte_max_m_per_m\": " << num(run.metrics.rte_max_m_per_m) << ",\n";
    os << pad << "  \"return_drift_m\": " << num(run.metrics.return_drift_m) << ",\n";
  }
  std::size_t degraded = 0;
  for (const auto& r : run.results)
    if (r.diag.status != "ok" && r.diag.status != "startup") ++degraded;
  os << pad << "  \"scans_degraded\": " << degraded << ",\n";
  os << pad << "  \"scans_unfit\": " << run.counters.scans_unfit << ",\n";
  os << pad << "  \"velocity_resets\": " << run.counters.velocity_resets << ",\n";
  os << pad << "  \"accel_held\": " << run.counters.accel_held << ",\n";
  os << pad << "  \"gyro_held\": " << run.counters.gyro_held << ",\n";
  os << pad << "  \"imu_rejected\": " << run.counters.imu_rejected << ",\n";
  os << pad << "  \"radar_rejected\": " << run.counters.radar_rejected << ",\n";
  os << pad << "  \"radar_frames_dropped_late\": " << run.counters.radar_frames_dropped_late << ",\n";
  os << pad << "  \"radar_frames_used\": " << run.counters.radar_frames_used << ",\n";
  os << pad << "  \"radar_frames_unused\": " << run.counters.radar_frames_unused << ",\n";
  os << pad << "  \"doppler_sign_agree\": " << run.counters.doppler_sign_agree << ",\n";
  os << pad << "  \"doppler_sign_flipped\": " << run.counters.doppler_sign_flipped << ",\n";
  os << pad << "  \"lidar_rejected\": " << run.counters.lidar_rejected << ",\n";
  // The estimator's notes and warnings (start-up, Doppler sign, gamma at its ceiling, ...).
  os << pad << "  \"notes\": [";
  for (std::size_t i = 0; i < run.notes.size(); ++i) os << (i ? ", " : "") << json_string(run.notes[i]);
  os << "],\n";
  auto times = [&](const char* name, const StageTimes& s, bool comma) {
    os << pad << "  \"" << name << "\": {\"ri_init\": " << num(s.ri_init)
       << ", \"reweight\": " << num(s.reweight) << ", \"optimisation\": " << num(s.optimisation)
       << ", \"mapping\": " << num(s.mapping) << ", \"total\": " << num(s.total) << "}"
       << (comma ? ",\n" : "\n");
  };
  times("runtime_ms", med, true);
  times("runtime_ms_p99", p99, false);
  os << pad << "}";
  return os.str();
}

bool write_diagnostics_csv(const std::string& path, const std::vector<ScanResult>& results,
                           std::string* error) {
  std::ofstream f(path);
  if (!f) {
    if (error) *error = "cannot write " + path;
    return false;
  }
  f << "scan_id,t,mode,status,d,lambda1,lambda2,lambda3,normals,sphericity,gamma_raw,"
       "gamma_applied,coverage_ok,cond_M,radar_frames,radar_points,radar_inliers,"
       "radar_dropped_late,radar_ransac,lidar_points,lidar_dropped_overlap,alpha_min,"
       "alpha_mean,alpha_max,prior_pos_info_trace,plane_matches,association_rounds,iterations,final_cost,"
       "ri_init_ms,reweight_ms,optimisation_ms,mapping_ms,total_ms,preprocess_ms,association_ms,"
       "joint_solve_ms,marginalisation_ms,accel_dev_max,accel_held,gyro_dev_max,gyro_held,gyro_spread,"
       "px,py,pz,vx,vy,vz,bgx,bgy,bgz,bax,bay,baz,message\n";
  f << std::setprecision(9);
  for (const auto& r : results) {
    const auto& d = r.diag;
    std::string msg = d.message;
    std::replace(msg.begin(), msg.end(), ',', ';');
    std::replace(msg.begin(), msg.end(), '"', '\'');
    f << d.scan_id << ',' << std::fixed << std::setprecision(6) << d.t
      << std::defaultfloat << std::setprecision(9) << ',' << (d.window_mode.empty() ? "none" : d.window_mode) << ','
      << d.status << ',' << d.d << ',' << d.lambda[0] << ',' << d.lambda[1] << ',' << d.lambda[2]
      << ',' << d.normals << ',' << d.sphericity << ',' << d.gamma_raw << ',' << d.gamma_applied
      << ',' << int(d.coverage_ok) << ',' << (std::isfinite(d.cond_M) ? d.cond_M : -1.0) << ','
      << d.radar_frames << ',' << d.radar_points << ',' << d.radar_inliers << ','
      << d.radar_dropped_late << ',' << int(d.radar_ransac) << ',' << d.lidar_points << ','
      << d.lidar_dropped_overlap << ',' << d.alpha_min << ',' << d.alpha_mean << ','
      << d.alpha_max << ',' << d.prior_pos_info_trace << ',' << d.plane_matches << ','
      << d.association_rounds << ',' << d.iterations << ',' << d.final_cost << ',' << d.ms_ri_init << ',' << d.ms_reweight
      << ',' << d.ms_optimisation << ',' << d.ms_mapping << ',' << d.ms_total << ',' << d.ms_preprocess << ','
      << d.ms_association << ',' << d.ms_joint_solve << ',' << d.ms_marginalisation << ','
      << d.accel_dev_max << ',' << d.accel_held << ',' << d.gyro_dev_max << ',' << d.gyro_held << ',' << d.gyro_spread
      << ','
      << r.T_W_I.t.x() << ',' << r.T_W_I.t.y() << ',' << r.T_W_I.t.z() << ',' << r.v_W.x() << ','
      << r.v_W.y() << ',' << r.v_W.z() << ',' << r.b_g.x() << ',' << r.b_g.y() << ','
      << r.b_g.z() << ',' << r.b_a.x() << ',' << r.b_a.y() << ',' << r.b_a.z() << ",\"" << msg
      << "\"\n";
  }
  return bool(f);
}

bool write_run_outputs(const std::string& dir, const RunRecord& run, std::string* error) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) {
    if (error) *error = "cannot create " + dir + ": " + ec.message();
    return false;
  }
  {
    std::ofstream f(dir + "/trajectory.tum");
    if (!f) {
      if (error) *error = "cannot write " + dir + "/trajectory.tum";
      return false;
    }
    f << std::setprecision(12);
    for (const auto& r : run.results) {
      if (!r.has_pose) continue;
      const Eigen::Quaterniond q(r.T_W_I.R);
      f << r.t << ' ' << r.T_W_I.t.x() << ' ' << r.T_W_I.t.y() << ' ' << r.T_W_I.t.z() << ' '
        << q.x() << ' ' << q.y() << ' ' << q.z() << ' ' << q.w() << '\n';
    }
  }
  if (!write_diagnostics_csv(dir + "/diagnostics.csv", run.results, error)) return false;
  {
    std::ofstream f(dir + "/summary.json");
    f << summary_json(run) << "\n";
    if (!f) {
      if (error) *error = "cannot write " + dir + "/summary.json";
      return false;
    }
  }
  if (!run.iterations.empty()) {
    std::ofstream f(dir + "/solver_iterations.csv");
    f << "scan_id,stage,iteration,cost,step_norm,damping,residuals,evaluate_ms,assemble_ms,"
         "factorise_ms,solve_ms,update_ms\n";
    f << std::setprecision(9);
    for (const auto& it : run.iterations) {
      f << it.scan_id << ',' << it.stage << ',' << it.iteration << ',' << it.cost << ','
        << it.step_norm << ',' << it.damping << ',' << it.residuals << ',' << it.ms_evaluate << ','
        << it.ms_assemble << ',' << it.ms_factorise << ',' << it.ms_solve << ',' << it.ms_update
        << '\n';
    }
  }
  return true;
}

Progress::Progress(std::string label, long total, bool enabled)
    : label_(std::move(label)), total_(std::max(1L, total)), enabled_(enabled && isatty(2)) {}

void Progress::update(long done) {
  if (!enabled_) return;
  const int pct = int(100 * std::min(done, total_) / total_);
  if (pct == last_percent_) return;
  last_percent_ = pct;
  const int filled = pct / 4;
  std::cerr << '\r' << label_ << " [" << std::string(std::size_t(filled), '#')
            << std::string(std::size_t(25 - filled), '.') << "] " << std::setw(3) << pct << "% "
            << done << '/' << total_ << std::flush;
}

void Progress::finish() {
  if (enabled_) std::cerr << '\n';
}

}  // namespace trail::estimator
