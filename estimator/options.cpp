#include "estimator/options.hpp"

#include <cmath>

namespace trail::estimator {

const char* to_string(Mode m) {
  switch (m) {
    case Mode::kLio: return "lio";
    case Mode::kFixed: return "fixed";
    case Mode::kAlpha: return "alpha";
    case Mode::kGamma: return "gamma";
    case Mode::kFull: return "full";
    case Mode::kRio: return "rio";
  }
  return "unknown";
}

bool parse_mode(const std::string& s, Mode* m) {
  for (Mode c : {Mode::kLio, Mode::kFixed, Mode::kAlpha, Mode::kGamma, Mode::kFull, Mode::kRio}) {
    if (s == to_string(c)) {
      *m = c;
      return true;
    }
  }
  return false;
}

namespace {
bool positive(double v) { return std::isfinite(v) && v > 0.0; }
bool fail(std::string* why, const char* field, const char* rule) {
  if (why) *why = std::string("Options.") + field + " " + rule;
  return false;
}
}  // namespace

bool Options::is_valid(std::string* why) const {
#define TRAIL_REQUIRE_POSITIVE(f) \
  if (!positive(f)) return fail(why, #f, "must be a positive finite number");
  TRAIL_REQUIRE_POSITIVE(knot_dt_s)
  TRAIL_REQUIRE_POSITIVE(rio_window_s)
  TRAIL_REQUIRE_POSITIVE(gyro_model_sigma)
  TRAIL_REQUIRE_POSITIVE(accel_model_sigma)
  TRAIL_REQUIRE_POSITIVE(doppler_sigma)
  TRAIL_REQUIRE_POSITIVE(lidar_sigma)
  TRAIL_REQUIRE_POSITIVE(radar_weight_scale)
  TRAIL_REQUIRE_POSITIVE(doppler_cauchy_scale)
  if (!(doppler_los_sigma_el_rad >= 0.0 && doppler_los_sigma_el_rad < 0.5))
    return fail(why, "doppler_los_sigma_el_rad", "must be in [0, 0.5) rad");
  if (!(doppler_los_sigma_az_rad >= 0.0 && doppler_los_sigma_az_rad < 0.5))
    return fail(why, "doppler_los_sigma_az_rad", "must be in [0, 0.5) rad");
  TRAIL_REQUIRE_POSITIVE(lidar_huber_scale)
  if (!(imu_gap_velocity_sigma >= 0.0)) return fail(why, "imu_gap_velocity_sigma", "must be >= 0 m/s (0: off)");
  if (!(accel_spike_mps2 >= 0.0)) return fail(why, "accel_spike_mps2", "must be >= 0 m/s^2 (0: never)");
  if (!(gyro_spike_rads >= 0.0)) return fail(why, "gyro_spike_rads", "must be >= 0 rad/s (0: never)");
  if (!(gyro_scale_spread_rads >= 0.0))
    return fail(why, "gyro_scale_spread_rads", "must be >= 0 rad/s (0: never)");
  TRAIL_REQUIRE_POSITIVE(gyro_bias_prior_sigma)
  TRAIL_REQUIRE_POSITIVE(gyro_bias_still_sigma_min)
  TRAIL_REQUIRE_POSITIVE(accel_bias_prior_sigma)
  TRAIL_REQUIRE_POSITIVE(anchor_sigma)
  TRAIL_REQUIRE_POSITIVE(new_cp_sigma_pos_m)
  TRAIL_REQUIRE_POSITIVE(gap_warn_s)
  TRAIL_REQUIRE_POSITIVE(imu_gap_s)
  TRAIL_REQUIRE_POSITIVE(imu_gap_accel_sigma)
  TRAIL_REQUIRE_POSITIVE(imu_gap_gyro_sigma)
  TRAIL_REQUIRE_POSITIVE(new_cp_sigma_rot_rad)
  TRAIL_REQUIRE_POSITIVE(delta_v_mps)
  TRAIL_REQUIRE_POSITIVE(ransac_threshold_mps)
  TRAIL_REQUIRE_POSITIVE(cond_max)
  TRAIL_REQUIRE_POSITIVE(min_range_m)
  TRAIL_REQUIRE_POSITIVE(max_range_m)
  TRAIL_REQUIRE_POSITIVE(normal_voxel_m)
  TRAIL_REQUIRE_POSITIVE(residual_voxel_m)
  TRAIL_REQUIRE_POSITIVE(map_voxel_m)
  TRAIL_REQUIRE_POSITIVE(map_radius_m)
  TRAIL_REQUIRE_POSITIVE(relative_cost_tolerance)
  TRAIL_REQUIRE_POSITIVE(step_tolerance)
  TRAIL_REQUIRE_POSITIVE(still_duration_s)
  TRAIL_REQUIRE_POSITIVE(still_max_gyro_rads)
  TRAIL_REQUIRE_POSITIVE(still_max_acc_std_mps2)
#undef TRAIL_REQUIRE_POSITIVE
  // The candidate voxels are the normals' 1 m neighbour cells split 1..4 per axis.
  if (!(normal_voxel_m >= 0.25 && normal_voxel_m <= 1.0))
    return fail(why, "normal_voxel_m", "must be in [0.25, 1] (the 1 m neighbour cell split 1..4 per axis)");
  if (!(tau > 0.0 && tau < 1.0)) return fail(why, "tau", "must be in (0, 1)");
  if (!(eta >= 0.0 && std::isfinite(eta))) return fail(why, "eta", "must be >= 0");
  if (!(sphericity_floor > 0.0 && sphericity_floor <= 1.0))
    return fail(why, "sphericity_floor", "must be in (0, 1]");
  if (!(gamma_max == 0.0 || (gamma_max >= 1.0 && std::isfinite(gamma_max))))
    return fail(why, "gamma_max", "must be 0 (none) or a finite number >= 1");
  if (max_range_m <= min_range_m) return fail(why, "max_range_m", "must exceed min_range_m");
  if (min_radar_inliers < 1) return fail(why, "min_radar_inliers", "must be >= 1");
  if (min_plane_matches < 1) return fail(why, "min_plane_matches", "must be >= 1");
  if (max_plane_residuals < min_plane_matches)
    return fail(why, "max_plane_residuals", "must be >= min_plane_matches");
  if (!(map_max_plane_curvature >= 0.0 && map_max_plane_curvature <= 1.0 / 3.0))
    return fail(why, "map_max_plane_curvature", "must be in [0, 1/3] (0 = no limit)");
  if (!(velocity_reset_mps >= 0.0 && std::isfinite(velocity_reset_mps)))
    return fail(why, "velocity_reset_mps", "must be a finite number >= 0 (0 = never)");
  if (!(doppler_frame_sigma_mps >= 0.0 && std::isfinite(doppler_frame_sigma_mps)))
    return fail(why, "doppler_frame_sigma_mps", "must be a finite number >= 0 (0 = none)");
  if (map_max_points_per_cell < 5 || map_max_points_per_cell > 1000)
    return fail(why, "map_max_points_per_cell", "must be in [5, 1000]");
  if (min_normals < 3) return fail(why, "min_normals", "must be >= 3");
  if (max_normal_samples < min_normals)
    return fail(why, "max_normal_samples", "must be >= min_normals");
  if (max_normal_support < max_normal_samples)
    return fail(why, "max_normal_support", "must be >= max_normal_samples");
  if (ri_max_iterations < 0) return fail(why, "ri_max_iterations", "must be >= 0");
  if (association_rounds < 1) return fail(why, "association_rounds", "must be >= 1");
  if (!(reassociation_move_m >= 0.0 && std::isfinite(reassociation_move_m)))
    return fail(why, "reassociation_move_m", "must be a finite number >= 0");
  if (lm_iterations_per_round < 1) return fail(why, "lm_iterations_per_round", "must be >= 1");
  if (num_threads < 1) return fail(why, "num_threads", "must be >= 1");
  if (rio_window_s < knot_dt_s) return fail(why, "rio_window_s", "must be >= knot_dt_s");
  return true;
}

}  // namespace trail::estimator
