#pragma once
// The residuals of the method (DESIGN.md section 4) as plain functions of spline state and
// measurement, each with an optional analytic Jacobian. Unweighted: the solver applies
// weights. Rotation Jacobians are w.r.t. R_i <- R_i Exp(delta_i) (so3.hpp).
#include <Eigen/Core>
#include <array>

#include "spline/spline.hpp"

namespace trail::spline {

/// Jacobian of an M-dimensional residual w.r.t. the 4 active rotation control points,
/// the 4 active position control points (both starting at start_index) and one bias.
template <int M>
struct ResidualJacobian {
  int start_index = -1;
  std::array<Eigen::Matrix<double, M, 3>, 4> d_rot;
  std::array<Eigen::Matrix<double, M, 3>, 4> d_pos;
  Eigen::Matrix<double, M, 3> d_bias;  ///< w.r.t. b_g (gyro) or b_a (accel); zero otherwise
};

/// Extrinsic T_I_X: x_I = R * x_X + t.
struct Extrinsic {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
};

/// r_w = omega(t) + b_g - gyro.  d_pos is zero.
Eigen::Vector3d gyro_residual(const SplitSpline& traj, double t, const Eigen::Vector3d& b_g,
                              const Eigen::Vector3d& gyro, ResidualJacobian<3>* J = nullptr);

/// r_a = R(t)^T (p''(t) - g_W) + b_a - acc.
Eigen::Vector3d accel_residual(const SplitSpline& traj, double t, const Eigen::Vector3d& b_a,
                               const Eigen::Vector3d& acc, const Eigen::Vector3d& g_W,
                               ResidualJacobian<3>* J = nullptr);

/// v_R = R_I_R^T (R(t)^T p'(t) + omega(t) x t_I_R), the radar's velocity in its own frame.
Eigen::Vector3d radar_velocity(const SplitSpline& traj, double t, const Extrinsic& T_I_R);

/// r_R = -l_R^T v_R - doppler, l_R the unit line of sight in the radar frame.
double doppler_residual(const SplitSpline& traj, double t, const Extrinsic& T_I_R,
                        const Eigen::Vector3d& l_R, double doppler,
                        ResidualJacobian<1>* J = nullptr);

/// r_L = n_W^T (R(t) (R_I_L p_L + t_I_L) + p(t) - q_W).
double point_to_plane_residual(const SplitSpline& traj, double t, const Extrinsic& T_I_L,
                               const Eigen::Vector3d& p_L, const Eigen::Vector3d& n_W,
                               const Eigen::Vector3d& q_W, ResidualJacobian<1>* J = nullptr);

/// r_b = b_k - b_{k-1}; Jacobians are +I and -I (stated here for completeness).
inline Eigen::Vector3d bias_random_walk_residual(const Eigen::Vector3d& b_k,
                                                 const Eigen::Vector3d& b_km1) {
  return b_k - b_km1;
}
/// d r_b / d b_k = +I, d r_b / d b_{k-1} = -I (either pointer may be null).
inline void bias_random_walk_jacobian(Eigen::Matrix3d* J_bk, Eigen::Matrix3d* J_bkm1) {
  if (J_bk) J_bk->setIdentity();
  if (J_bkm1) *J_bkm1 = -Eigen::Matrix3d::Identity();
}

}  // namespace trail::spline
