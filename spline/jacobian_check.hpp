#pragma once
// Analytic-vs-numeric Jacobian check of every spline quantity and residual, shared by
// tests/spline and `trail_odom jacobians` (DESIGN.md section 4). Numeric Jacobians come from
// trail::numdiff (numeric_diff.hpp); the pass criterion is the norm test
//   ||J_a - J_n||_F <= tol * max(1, ||J_n||_F)
// at every random state.
//
// Parameter layout of a residual's full Jacobian (columns):
//   [ delta_rot c_s .. c_{s+3} | delta_pos c_s .. c_{s+3} | bias ]  = 12 + 12 + 3
// with rotation control points updated as R_i <- R_i Exp(delta_i) (so3::boxplus).
#include <Eigen/Core>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "spline/residuals.hpp"
#include "spline/spline.hpp"

namespace trail::spline {

struct JacobianCheckOptions {
  int states = 1000;                ///< random states per quantity
  std::uint64_t seed = 1;           ///< RNG seed (same seed, same states)
  double tol = 1e-6;                ///< norm-test tolerance [-]
  double h = 1e-6;                  ///< central-difference step [rad or m]
  double dt = 0.02;                 ///< knot spacing of the random splines [s]
  int num_control_points = 10;      ///< control points per random spline
  double max_rel_angle = 1.0;       ///< max |d_j| between neighbouring rotation cps [rad]
  double pos_step_sigma = 0.05;     ///< sigma of the position cp random walk [m]
};

struct JacobianCheckResult {
  std::string name;
  int states = 0;
  double max_abs_err = 0.0;  ///< largest |(J_a - J_n)_ij| over all states
  double max_rel_err = 0.0;  ///< largest ||J_a - J_n||_F / max(1, ||J_n||_F) over all states
  bool pass = false;         ///< max_rel_err <= tol
};

/// A random trajectory + measurement set at which every residual is evaluated.
struct RandomState {
  SplitSpline traj;
  double t = 0.0;
  Eigen::Vector3d b_g, b_a, gyro, acc, g_W;
  Extrinsic T_I_R, T_I_L;
  Eigen::Vector3d l_R;  ///< unit line of sight, radar frame
  double doppler = 0.0;
  Eigen::Vector3d p_L, n_W, q_W;
  Eigen::Vector3d b_k, b_km1;
};

/// Uniformly random rotation-ish matrix: Exp of a vector with random direction, |phi| < pi.
Eigen::Matrix3d random_rotation(std::mt19937_64& rng);

/// Random split spline: relative rotations |d_j| uniform in [0, max_rel_angle].
SplitSpline random_split_spline(std::mt19937_64& rng, const JacobianCheckOptions& opt);

RandomState random_state(std::mt19937_64& rng, const JacobianCheckOptions& opt);

/// Applies the 24-vector [delta_rot(12) | delta_pos(12)] to control points s .. s+3.
/// Indices outside [0, size) are skipped (lets tests perturb c_{s-1} / c_{s+4} as well).
SplitSpline perturb_split_spline(const SplitSpline& traj, int s, const Eigen::VectorXd& delta);

/// Runs every check (spline_rotation, spline_angular_velocity, spline_position,
/// spline_velocity, spline_acceleration, gyro, accel, doppler, point_to_plane,
/// bias_random_walk) over opt.states random states.
std::vector<JacobianCheckResult> check_all_jacobians(const JacobianCheckOptions& opt);

}  // namespace trail::spline
