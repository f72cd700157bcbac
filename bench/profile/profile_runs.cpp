#include "profile_runs.hpp"

#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iomanip>
#include <memory>
#include <sstream>
#include <stdexcept>

#include "alloc_counter.hpp"
#include "estimator/pipeline.hpp"
#include "frontend/local_map.hpp"
#include "sensors/simulator.hpp"
#include "support/alloc_hooks.hpp"

namespace trail::bench {
namespace {

using Clock = std::chrono::steady_clock;

double rss_mb() {
  std::ifstream f("/proc/self/status");
  std::string k;
  while (f >> k) {
    if (k == "VmRSS:") {
      double kb = 0;
      f >> kb;
      return kb / 1024.0;
    }
    f.ignore(1 << 20, '\n');
  }
  return std::nan("");
}

std::unique_ptr<sensors::Simulator> make_sim(const std::string& scene_name, std::uint64_t seed,
                                             double duration, int points, double lidar_hz) {
  sensors::Scene scene;
  std::string err;
  if (!sensors::load_scene(scene_name, &scene, &err)) throw std::runtime_error(err);
  sensors::SimOptions so;
  so.seed = seed;
  so.duration_s = duration;
  so.lidar_points_per_scan = points;
  if (lidar_hz <= 0) return std::make_unique<sensors::Simulator>(scene, so);
  sensors::SensorConfig cfg;
  {
    sensors::Simulator probe(scene, so);  // the scene's own sensor section, then the rate
    cfg = probe.sensors();
  }
  cfg.lidar_rate_hz = lidar_hz;
  return std::make_unique<sensors::Simulator>(scene, so, cfg);
}

estimator::InputChunk to_input(sensors::SimChunk& ch) {
  estimator::InputChunk in;
  in.imu = std::move(ch.imu);
  in.radar = std::move(ch.radar);
  in.has_scan = true;
  in.scan = std::move(ch.scan);
  return in;
}

}  // namespace

double peak_rss_mb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return double(u.ru_maxrss) / 1024.0;
}

// ---------------------------------------------------------------- scaling

ScalingRow run_scaling(const ProfileArgs& a, int points, double knot_dt, double lidar_hz) {
  auto sim = make_sim(a.scene, a.seed, a.scaling_duration, points, lidar_hz);
  estimator::Options o;
  o.knot_dt_s = knot_dt;
  o.num_threads = a.threads;
  estimator::Estimator est(o, sim->calibration());
  std::vector<std::vector<estimator::ScanResult>> res;
  sensors::SimChunk ch;
  while (sim->next(&ch)) {
    auto in = to_input(ch);
    estimator::feed_chunk(in, {&est}, &res);
  }
  for (auto& r : est.finish()) res[0].push_back(std::move(r));
  ScalingRow row;
  row.points = points > 0 ? points : 20000;
  row.knot_dt = knot_dt;
  row.window = 1.0 / (lidar_hz > 0 ? lidar_hz : 10.0);
  std::vector<double> tot, opt, map, ri, rw, pl, lp;
  for (const auto& r : res[0]) {
    if (!r.has_pose || r.diag.status == "startup") continue;
    tot.push_back(r.diag.ms_total);
    opt.push_back(r.diag.ms_optimisation);
    map.push_back(r.diag.ms_mapping);
    ri.push_back(r.diag.ms_ri_init);
    rw.push_back(r.diag.ms_reweight);
    pl.push_back(r.diag.plane_matches);
    lp.push_back(r.diag.lidar_points);
  }
  row.scans = long(tot.size());
  row.med_total = pctl(tot, 0.5);
  row.p99_total = pctl(tot, 0.99);
  row.med_opt = pctl(opt, 0.5);
  row.med_map = pctl(map, 0.5);
  row.med_ri = pctl(ri, 0.5);
  row.med_rw = pctl(rw, 0.5);
  row.med_plane = pctl(pl, 0.5);
  row.med_lidar_pts = pctl(lp, 0.5);
  const auto m = estimator::evaluate_trajectory(sim->ground_truth(200.0), estimator::result_poses(res[0]));
  row.ate = m.ok ? m.ate_rmse_m : std::nan("");
  return row;
}

// ---------------------------------------------------------------- memory

// ---------------------------------------------------------------- memory

MemResult run_memory(const ProfileArgs& a) {
  MemResult m;
  m.rss_before = rss_mb();
  auto sim = make_sim(a.memory_scene, a.seed, a.memory_duration, 0, 0);
  m.duration = sim->duration();
  estimator::Options o;
  o.num_threads = a.threads;
  estimator::Estimator est(o, sim->calibration());
  // A shadow of the estimator's local map with its options, fed the ground-truth-posed scans,
  // so that the map's own size is visible (the estimator does not expose its map).
  frontend::LocalMapOptions mo;
  mo.radius_m = o.map_radius_m;
  mo.min_point_spacing_m = o.map_voxel_m;
  frontend::LocalMap shadow(mo);
  const auto& T_I_L = sim->calibration().T_I_L;
  std::vector<sensors::StampedPose> poses;
  std::vector<std::vector<estimator::ScanResult>> res;
  sensors::SimChunk ch;
  const Eigen::Vector3d p0 = sim->ground_truth_pose(0.0).T_W_I.t;
  Eigen::Vector3d p_prev = p0;
  double path = 0, next_sample = 0;
  std::vector<Eigen::Vector3d> pts_W;
  estimator::Progress bar("memory", long(sim->num_chunks()), true);
  long k = 0;
  while (sim->next(&ch)) {
    const double tm = 0.5 * (ch.t_begin + ch.t_end);
    const auto T = sim->ground_truth_pose(tm).T_W_I;
    pts_W.clear();
    for (const auto& p : ch.scan.points) {
      const double r = double(p.p_L.norm());
      if (r < o.min_range_m || r > o.max_range_m) continue;
      pts_W.push_back(T.R * (T_I_L.R * p.p_L.cast<double>() + T_I_L.t) + T.t);
    }
    shadow.insert(pts_W, T.t);
    path += (T.t - p_prev).norm();
    p_prev = T.t;
    auto in = to_input(ch);
    res.clear();
    estimator::feed_chunk(in, {&est}, &res);
    for (const auto& p : estimator::result_poses(res[0])) poses.push_back(p);
    m.max_map_points = std::max(m.max_map_points, shadow.size());
    m.max_map_cells = std::max(m.max_map_cells, shadow.numCells());
    m.max_dist = std::max(m.max_dist, (T.t - p0).norm());
    if (tm >= next_sample) {
      m.samples.push_back({tm, rss_mb(), path, (T.t - p0).norm(), shadow.size(), shadow.numCells()});
      next_sample += 10.0;
    }
    bar.update(++k);
  }
  bar.finish();
  for (const auto& p : estimator::result_poses(est.finish())) poses.push_back(p);
  m.scans = k;
  m.path = path;
  m.peak_rss = peak_rss_mb();
  m.samples.push_back({m.duration, rss_mb(), path, (p_prev - p0).norm(), shadow.size(), shadow.numCells()});
  const auto met = estimator::evaluate_trajectory(sim->ground_truth(200.0), poses);
  if (met.ok) m.ate = met.ate_rmse_m;
  return m;
}

// ---------------------------------------------------------------- event-by-event stream

StreamResult run_stream(const ProfileArgs& a, bool count) {
  StreamResult s;
  auto sim = make_sim(a.scene, a.seed, a.stream_duration, 0, 0);
  estimator::Options o;
  o.num_threads = a.threads;
  estimator::Estimator est(o, sim->calibration());
  s.imu_period_ms = 1000.0 / sim->calibration().imu_rate_hz;
  AllocGroup* groups = alloc_groups();
  const std::size_t n_groups = num_alloc_groups();
  if (count) {
    resolve_alloc_groups();
    s.solve_found = groups[kSolveGroup].n > 0;
    s.group_per_window.resize(n_groups);
  }
  struct Ev {
    double t;
    int kind;
    std::size_t i;
  };
  sensors::SimChunk ch;
  long windows_seen = 0;
  std::uint64_t period_start = alloc_hooks::totals().all();
  std::vector<std::uint64_t> c0(n_groups);  // group counts before each call (allocated here, not in it)
  const long skip = 30;  // windows after the first pose before "steady state"
  std::vector<estimator::ScanResult> out;
  out.reserve(4);
  while (sim->next(&ch)) {
    std::vector<Ev> ev;
    for (std::size_t i = 0; i < ch.imu.size(); ++i) ev.push_back({ch.imu[i].t, 0, i});
    for (std::size_t i = 0; i < ch.radar.size(); ++i) ev.push_back({ch.radar[i].t, 1, i});
    ev.push_back({ch.scan.t_end, 2, 0});
    std::stable_sort(ev.begin(), ev.end(), [](const Ev& x, const Ev& y) {
      return x.t < y.t || (x.t == y.t && x.kind < y.kind);
    });
    for (const auto& e : ev) {
      // Results into a vector kept across calls (Estimator::process(std::vector*)), as an
      // embedder that wants no allocation per window does.
      for (std::size_t g = 0; g < n_groups; ++g) c0[g] = groups[g].count;
      const alloc_hooks::Totals before = alloc_hooks::totals();
      if (count && windows_seen >= skip) set_alloc_tracing(true);
      const auto t0 = Clock::now();
      if (e.kind == 0) est.add_imu(ch.imu[e.i]);
      else if (e.kind == 1) est.add_radar(std::move(ch.radar[e.i]));
      else est.add_lidar(std::move(ch.scan));
      est.process(&out);
      const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
      set_alloc_tracing(false);
      const alloc_hooks::Totals after = alloc_hooks::totals();
      for (const auto& r : out) {
        if (!r.has_pose || r.diag.status == "startup") continue;
        ++windows_seen;
        if (windows_seen <= skip) continue;
        ++s.windows;
        if (count) {
          s.new_per_window.push_back(double(after.news - before.news));
          s.malloc_per_window.push_back(double(after.mallocs - before.mallocs));
          s.bytes_per_window.push_back(double(after.bytes - before.bytes));
          for (std::size_t g = 0; g < n_groups; ++g)
            s.group_per_window[g].push_back(double(groups[g].count - c0[g]));
          const std::uint64_t now = alloc_hooks::totals().all();
          s.period_total.push_back(double(now - period_start));
          period_start = now;
        } else {
          s.compute_ms.push_back(ms);
          s.e2e_ms.push_back(ms + 1000.0 * std::max(0.0, e.t - r.t));
        }
      }
      if (count && out.empty() && windows_seen < skip) period_start = alloc_hooks::totals().all();
    }
  }
  return s;
}

}  // namespace trail::bench
