#pragma once
// Trajectory metrics with evo's definitions (DESIGN.md section 9):
//  * ATE: translation RMSE after an SE(3) Umeyama alignment without scale (evo_ape -a).
//  * RTE: RMSE of the translation part of the relative pose error over consecutive,
//    non-overlapping segments of `delta_m` path length (evo_rpe --delta 1 --delta_unit m),
//    segments chosen on the estimate's path length, divided by delta_m.
// Poses are matched by timestamp (nearest reference pose within max_dt_s).
#include <string>
#include <vector>

#include "sensors/types.hpp"

namespace trail::estimator {

struct MatchedTrajectories {
  std::vector<sensors::StampedPose> ref;  ///< ref[i] matched to est[i]
  std::vector<sensors::StampedPose> est;
};

/// For each estimate pose, the nearest reference pose within max_dt_s (both sorted by time).
MatchedTrajectories match_by_time(const std::vector<sensors::StampedPose>& ref,
                                  const std::vector<sensors::StampedPose>& est,
                                  double max_dt_s = 0.01);

/// Umeyama alignment without scale: T such that ref ~= T * est (least squares on positions).
sensors::Transform umeyama_se3(const std::vector<sensors::StampedPose>& ref,
                               const std::vector<sensors::StampedPose>& est);

/// Sum of distances between consecutive positions.
double path_length(const std::vector<sensors::StampedPose>& traj);

struct TrajectoryMetrics {
  std::size_t matched = 0;       ///< matched pose pairs
  double ate_rmse_m = 0.0;       ///< after SE(3) alignment
  double ate_max_m = 0.0;
  double rte_rmse_m_per_m = 0.0; ///< RMSE of segment translation error / delta_m
  double rte_max_m_per_m = 0.0;
  std::size_t rte_segments = 0;
  double path_length_m = 0.0;    ///< of the matched reference
  double return_drift_m = 0.0;   ///< |p_est(end) - p_est(start)|, unaligned (return-to-start paths)
  bool ok = false;               ///< false when fewer than 3 poses matched
  std::string message;
};

/// ATE and RTE of `est` against `ref` (evo definitions above).
TrajectoryMetrics evaluate_trajectory(const std::vector<sensors::StampedPose>& ref,
                                      const std::vector<sensors::StampedPose>& est,
                                      double delta_m = 1.0, double max_dt_s = 0.01);

/// Per-segment relative translation errors (for RTE-over-time plots): (t_start, err / delta).
std::vector<std::pair<double, double>> rte_segments(const MatchedTrajectories& m, double delta_m);

}  // namespace trail::estimator
