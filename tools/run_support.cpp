#include "tools/run_support.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <filesystem>
#include <functional>
#include <map>

#include "sensors/dataset.hpp"
#if TRAIL_HAVE_BAG
#include "sensors/bag/bag_reader.hpp"
#endif

namespace trail::tools {

namespace {
bool load_options_node(const std::string& path, const YAML::Node& root, estimator::Options* o,
                       std::string* error);
}  // namespace

// Every yaml-cpp exception (a bare scalar file, a non-scalar key, a wrong type) becomes an
// error naming the file, never an escaping throw.
bool load_options_yaml(const std::string& path, estimator::Options* o, std::string* error) {
  try {
    const YAML::Node root = YAML::LoadFile(path);
    if (!root.IsMap()) {
      *error = path + ": expected a map of estimator options (or `estimator:` / `bag:` sections)";
      return false;
    }
    return load_options_node(path, root, o, error);
  } catch (const std::exception& e) {
    *error = path + ": " + e.what();
    return false;
  }
}

namespace {
bool load_options_node(const std::string& path, const YAML::Node& root, estimator::Options* o,
                       std::string* error) {
  // Options live under `estimator:`, or at the top level of an options-only file; a preset
  // with only a `bag:` section (sensors/bag/bag_config.hpp) sets none.
  if (!root["estimator"] && root.IsMap() && root["bag"]) return true;
  const YAML::Node node = root["estimator"] ? root["estimator"] : root;
  std::map<std::string, std::function<void(const YAML::Node&)>> setters;
#define TRAIL_D(f) setters[#f] = [o](const YAML::Node& n) { o->f = n.as<double>(); };
#define TRAIL_I(f) setters[#f] = [o](const YAML::Node& n) { o->f = n.as<int>(); };
#define TRAIL_B(f) setters[#f] = [o](const YAML::Node& n) { o->f = n.as<bool>(); };
  TRAIL_D(knot_dt_s) TRAIL_D(rio_window_s) TRAIL_D(gap_warn_s) TRAIL_D(imu_gap_s) TRAIL_D(imu_gap_accel_sigma)
  TRAIL_D(imu_gap_gyro_sigma) TRAIL_D(imu_gap_velocity_sigma) TRAIL_D(gyro_model_sigma) TRAIL_D(accel_model_sigma)
  TRAIL_D(doppler_sigma) TRAIL_D(doppler_frame_sigma_mps) TRAIL_D(lidar_sigma) TRAIL_D(radar_weight_scale)
  TRAIL_D(doppler_cauchy_scale) TRAIL_D(doppler_los_sigma_el_rad) TRAIL_D(doppler_los_sigma_az_rad) TRAIL_D(lidar_huber_scale) TRAIL_D(accel_spike_mps2) TRAIL_D(gyro_spike_rads) TRAIL_D(gyro_scale_spread_rads) TRAIL_D(gyro_bias_prior_sigma)
  TRAIL_D(gyro_bias_still_sigma_min)
  TRAIL_D(accel_bias_prior_sigma) TRAIL_D(anchor_sigma) TRAIL_D(new_cp_sigma_pos_m)
  TRAIL_D(new_cp_sigma_rot_rad) TRAIL_B(marginalize_doppler_nominal)
  TRAIL_D(delta_v_mps) TRAIL_I(min_radar_inliers) TRAIL_D(ransac_threshold_mps) TRAIL_D(velocity_reset_mps) TRAIL_D(tau)
  TRAIL_D(cond_max) TRAIL_D(eta) TRAIL_D(sphericity_floor) TRAIL_D(gamma_max) TRAIL_I(min_normals) TRAIL_D(min_range_m) TRAIL_D(max_range_m)
  TRAIL_D(normal_voxel_m) TRAIL_I(max_normal_samples) TRAIL_I(max_normal_support)
  TRAIL_D(residual_voxel_m) TRAIL_I(max_plane_residuals)
  TRAIL_I(min_plane_matches) TRAIL_D(map_voxel_m) TRAIL_D(map_radius_m) TRAIL_B(map_visibility_check) TRAIL_I(map_max_points_per_cell) TRAIL_D(map_max_plane_curvature) TRAIL_I(ri_max_iterations)
  TRAIL_I(association_rounds) TRAIL_D(reassociation_move_m) TRAIL_I(lm_iterations_per_round) TRAIL_D(relative_cost_tolerance)
  TRAIL_D(step_tolerance) TRAIL_I(num_threads) TRAIL_D(still_duration_s)
  TRAIL_D(still_max_gyro_rads) TRAIL_D(still_max_acc_std_mps2)
#undef TRAIL_D
#undef TRAIL_I
#undef TRAIL_B
  if (!node.IsMap()) {
    *error = path + ": expected a map of estimator options";
    return false;
  }
  for (const auto& kv : node) {
    const std::string key = kv.first.as<std::string>();
    if (key == "mode") {
      if (!estimator::parse_mode(kv.second.as<std::string>(), &o->mode)) {
        *error = path + ": unknown mode '" + kv.second.as<std::string>() + "'";
        return false;
      }
      continue;
    }
    auto it = setters.find(key);
    if (it == setters.end()) {
      *error = path + ": line " + std::to_string(kv.first.Mark().line + 1) +
               ": unknown estimator option '" + key + "'";
      return false;
    }
    try {
      it->second(kv.second);
    } catch (const std::exception& e) {
      *error = path + ": line " + std::to_string(kv.second.Mark().line + 1) + ": option '" + key +
               "': " + e.what();
      return false;
    }
  }
  std::string why;
  if (!o->is_valid(&why)) {
    *error = path + ": " + why;
    return false;
  }
  return true;
}
}  // namespace

EstimatorFeed::EstimatorFeed(const estimator::Options& o, const sensors::Calibration& calibration,
                             bool profile)
    : est_(std::make_unique<estimator::Estimator>(o, calibration)) {
  est_->enable_profile(profile);
}

void EstimatorFeed::add_imu(const sensors::ImuSample& s) {
  chunk_.imu.push_back(s);
  if (chunk_.imu.size() >= kFlushImu) flush(false);
}

void EstimatorFeed::add_radar(sensors::RadarFrame f) { chunk_.radar.push_back(std::move(f)); }

void EstimatorFeed::add_scan(sensors::LidarScan scan) {
  chunk_.has_scan = true;
  chunk_.scan = std::move(scan);
  flush(true);
}

void EstimatorFeed::flush(bool with_scan) {
  chunk_.has_scan = with_scan;
  estimator::feed_chunk(chunk_, {est_.get()}, &results_, &rejections_);
  chunk_ = estimator::InputChunk();
}

void EstimatorFeed::finish(estimator::RunRecord* run) {
  flush(false);
  if (results_.empty()) results_.resize(1);
  for (auto& r : est_->finish()) results_[0].push_back(std::move(r));
  run->results = std::move(results_[0]);
  run->counters = est_->counters();
  run->iterations = est_->iteration_log();
  run->notes = est_->notes();
  run->rejections.insert(run->rejections.end(), rejections_.begin(), rejections_.end());
  results_.clear();
  rejections_.clear();
}

bool run_dataset(const std::string& dir, const estimator::Options& o, bool profile, bool progress,
                 estimator::RunRecord* run, std::string* error) {
  sensors::DatasetReader reader;
  if (!reader.open(dir, error)) return false;
  EstimatorFeed feed(o, reader.meta().calibration, profile);
  run->mode = o.mode;
  run->radar_weight_scale = o.radar_weight_scale;
  const auto& imu = reader.imu();
  const auto& radar = reader.radar();
  std::size_t i_imu = 0, i_rad = 0;
  // IMU and radar in time order (IMU first on equal times) up to t_end: IMU <= t_end,
  // radar < t_end — the order a bag stream has, so EstimatorFeed may flush anywhere.
  auto feed_until = [&](double t_end) {
    for (;;) {
      const bool imu_left = i_imu < imu.size() && imu[i_imu].t <= t_end;
      const bool rad_left = i_rad < radar.size() && radar[i_rad].t < t_end;
      if (!imu_left && !rad_left) return;
      if (rad_left && (!imu_left || radar[i_rad].t < imu[i_imu].t)) feed.add_radar(radar[i_rad++]);
      else feed.add_imu(imu[i_imu++]);
    }
  };
  estimator::Progress bar("run", long(reader.num_scans()), progress);
  for (std::int64_t k = 0; k < reader.num_scans(); ++k) {
    sensors::LidarScan scan;
    if (!reader.read_scan(k, &scan, error)) return false;
    feed_until(scan.t_end);
    feed.add_scan(std::move(scan));
    bar.update(long(k + 1));
  }
  feed_until(INFINITY);
  feed.finish(run);
  bar.finish();
  if (reader.has_ground_truth()) {
    run->has_metrics = true;
    run->metrics = estimator::evaluate_trajectory(reader.ground_truth(),
                                                  estimator::result_poses(run->results));
  }
  return true;
}

#if TRAIL_HAVE_BAG

bool bag_support() { return true; }

bool is_bag_input(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec) &&
      std::filesystem::exists(std::filesystem::path(path) / "meta.yaml", ec))
    return false;  // a dataset directory
  return sensors::bag::looks_like_bag(path);
}

bool run_bag(const std::string& path, const std::string& config_path,
             const estimator::Options& o, bool profile, bool progress,
             estimator::RunRecord* run, std::vector<std::string>* summary, std::string* error) {
  if (config_path.empty()) {
    *error = path + ": a bag input needs --config FILE with a `bag:` section (topics, "
             "layouts, calibration; see config/ti_mmwave_demo.yaml)";
    return false;
  }
  sensors::bag::BagConfig config;
  if (!sensors::bag::load_bag_config_yaml(config_path, &config, error)) return false;
  sensors::bag::BagReader reader;
  if (!reader.open(path, config, error)) return false;
  EstimatorFeed feed(o, config.calibration, profile);
  run->mode = o.mode;
  run->radar_weight_scale = o.radar_weight_scale;
  sensors::bag::BagSink sink;
  sink.on_imu = [&](const sensors::ImuSample& s, std::string*) {
    feed.add_imu(s);
    return true;
  };
  sink.on_radar = [&](sensors::RadarFrame&& f, std::string*) {
    feed.add_radar(std::move(f));
    return true;
  };
  sink.on_scan = [&](sensors::LidarScan&& s, std::string*) {
    feed.add_scan(std::move(s));
    return true;
  };
  estimator::Progress bar("run (messages)", long(reader.message_count()), progress);
  const bool ok = reader.read(sink, error, [&](std::int64_t n) { bar.update(long(n)); });
  bar.finish();
  if (!ok) return false;
  feed.finish(run);
  *summary = reader.stats().summary();
  return true;
}

#else

bool bag_support() { return false; }

bool is_bag_input(const std::string& path) {
  const std::string ext = std::filesystem::path(path).extension().string();
  return ext == ".bag" || ext == ".db3" || ext == ".mcap";
}

bool run_bag(const std::string& path, const std::string&, const estimator::Options&, bool, bool,
             estimator::RunRecord*, std::vector<std::string>*, std::string* error) {
  *error = path + ": this build reads no ROS bags (trail_sensors_bag was not built: install "
           "librosbag-storage-dev libfastcdr-dev libsqlite3-dev libzstd-dev liblz4-dev, scripts/install-deps.sh, and "
           "re-run cmake)";
  return false;
}

#endif

}  // namespace trail::tools
