#pragma once
// LOS coverage check and adaptive Doppler weights (DESIGN.md section 5 steps 5-6; paper
// eqs. (zj_def), (M_def), (alignment-score), (exp-weights), (gamma-schedule), (wR_eff)).
// Cheap: O(q) with q radar inliers, a few microseconds per window.
#include <Eigen/Core>
#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "frontend/normals.hpp"

namespace trail::frontend {

/// Doppler weighting modes. lio: no radar; fixed: w_R; alpha: w_R alpha_j;
/// gamma: w_R gamma; full: w_R gamma alpha_j (the last three under the same gate).
enum class Mode { lio, fixed, alpha, gamma, full };

const char* toString(Mode mode);
std::optional<Mode> parseMode(const std::string& name);  ///< "lio", "fixed", ... or none

struct WeightOptions {
  double eta = 2.0;           ///< sharpness of Eq. (exp-weights) [-]
  double max_cond_M = 30.0;   ///< d = 2 coverage passes iff cond(M) < this
  double rel_eig_eps = 1e-12; ///< cond(M) = inf when l_min(M) <= eps l_max(M)
  /// Upper bound on gamma_applied; 0 = none (the paper: gamma = 1/max(S, 1e-3) reaches 1000).
  /// An option beyond the paper: on a scan whose normals are nearly all ground, S -> 0 while
  /// the map residuals still fix the plane; a cap bounds how far a biased Doppler term can
  /// pull (open_field: see the notes of issue 5).
  double gamma_max = 0.0;

  bool isValid(std::string* why = nullptr) const;
};

struct RadarWeights {
  // Copied from the diagnosis, for the per-scan diagnostics.
  bool lidar_valid = false;
  int d = 0;
  Eigen::Vector3d lambda = Eigen::Vector3d::Zero();
  Eigen::Matrix<double, 3, Eigen::Dynamic, Eigen::ColMajor, 3, 3> U_d;  ///< inline storage, as Degeneracy::U_d
  double sphericity = 0.0;
  double gamma_raw = 1.0;

  bool coverage_ok = false;  ///< d = 1: true (q >= 1); d = 2: cond(M) < max_cond_M; else false
  double cond_M = 0.0;       ///< 1 for d = 1, lmax/lmin (or inf) for d = 2; NaN when d = 0
  bool gate_on = false;      ///< lidar_valid && d > 0 && coverage_ok
  double gamma_applied = 1.0;  ///< gamma_raw if gate_on, else 1
  std::vector<double> alpha;   ///< per LOS, unit mean if gate_on, all 1 otherwise
  double alpha_min = 1.0, alpha_mean = 1.0, alpha_max = 1.0;

  /// Multiplier of the nominal Doppler weight w_R for LOS j in `mode` (0 for lio).
  double scale(Mode mode, std::size_t j) const;
};

/// los_R: unit LOS vectors l_j (radar frame) of all radar inliers of the window.
/// R_L_R: radar -> LiDAR rotation (R_I_L^T R_I_R). z_j = U_d^T R_L_R l_j, Eq. (zj_def).
RadarWeights computeRadarWeights(const Degeneracy& degeneracy, const Eigen::Matrix3d& R_L_R,
                                 const std::vector<Eigen::Vector3d>& los_R,
                                 const WeightOptions& options = {});
/// The same into *out (every field overwritten; its vectors keep their memory across calls).
void computeRadarWeights(const Degeneracy& degeneracy, const Eigen::Matrix3d& R_L_R,
                         const std::vector<Eigen::Vector3d>& los_R, const WeightOptions& options,
                         RadarWeights* out);

}  // namespace trail::frontend
