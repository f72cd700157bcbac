#pragma once
// Radar outlier rejection and ego-velocity (DESIGN.md section 5 step 2; paper eq.
// (velocity_filtering)). Model: -doppler_j = l_j^T v_R with l_j = p_R / |p_R|.
#include <Eigen/Core>
#include <cstddef>
#include <random>
#include <string>
#include <vector>

#include "sensors/types.hpp"

namespace trail::frontend {

struct RadarFilterOptions {
  double delta_v_mps = 0.3;   ///< [m/s] keep j iff |-doppler_j - l_j^T v_pred| <= delta_v
  double min_range_m = 1e-3;  ///< [m] detections closer than this have no usable LOS

  bool isValid(std::string* why = nullptr) const;
};

struct RadarFilterResult {
  std::vector<std::size_t> inliers;     ///< indices into the detections, ascending
  std::vector<Eigen::Vector3d> los_R;   ///< unit LOS of each inlier (same order)
  std::size_t num_invalid = 0;  ///< |p_R| < min_range_m or non-finite position/Doppler
  std::size_t num_outliers = 0; ///< valid but outside delta_v
};

/// Unit LOS of a detection; false when |p_R| < min_range_m or anything is non-finite.
bool lineOfSight(const sensors::RadarDetection& detection, double min_range_m,
                 Eigen::Vector3d* los_R);

/// Eq. (velocity_filtering) with the predicted radar ego-velocity v_pred_R (radar frame).
RadarFilterResult filterByVelocity(const std::vector<sensors::RadarDetection>& detections,
                                   const Eigen::Vector3d& v_pred_R,
                                   const RadarFilterOptions& options = {});
/// The same into *out (cleared first; its vectors keep their memory across calls).
void filterByVelocity(const std::vector<sensors::RadarDetection>& detections, const Eigen::Vector3d& v_pred_R,
                      const RadarFilterOptions& options, RadarFilterResult* out);

struct EgoVelocityOptions {
  std::size_t iterations = 100;     ///< RANSAC minimal-set draws
  double inlier_threshold_mps = 0.3;  ///< [m/s] |-doppler - l^T v| for an inlier
  std::size_t min_inliers = 5;      ///< fewer: failure
  double max_cond = 1e4;            ///< failure if cond(L^T L) over inliers exceeds this
  double min_range_m = 1e-3;        ///< [m] as in RadarFilterOptions

  bool isValid(std::string* why = nullptr) const;
};

struct EgoVelocity {
  bool ok = false;
  Eigen::Vector3d v_R = Eigen::Vector3d::Zero();  ///< radar ego-velocity, radar frame [m/s]
  std::vector<std::size_t> inliers;               ///< indices into the detections
  double cond = 0.0;        ///< cond(L^T L) of the final fit
  double rms_mps = 0.0;     ///< residual RMS over inliers [m/s]
  std::string message;      ///< why it failed (empty when ok)
};

/// Least squares v_R over detections[indices] (all valid detections if indices is null).
EgoVelocity fitEgoVelocity(const std::vector<sensors::RadarDetection>& detections,
                           const std::vector<std::size_t>* indices,
                           const EgoVelocityOptions& options = {});

/// RANSAC (3-point minimal sets) + least-squares refinement on the inliers. Used when no
/// prediction exists (start-up, after a failure). Deterministic for a given rng state.
EgoVelocity ransacEgoVelocity(const std::vector<sensors::RadarDetection>& detections,
                              std::mt19937_64& rng, const EgoVelocityOptions& options = {});

}  // namespace trail::frontend
