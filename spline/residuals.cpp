#include "spline/residuals.hpp"

#include <Eigen/Geometry>

#include "spline/so3.hpp"
#include "spline/so3_spline_detail.hpp"

namespace trail::spline {

// Notation: a right perturbation R(t) Exp(eps) of the spline rotation changes
//   R^T v  by  +hat(R^T v) eps     and   R y  by  -R hat(y) eps,
// and eps = sum_k J_R.d_val[k] delta_k (spline.hpp). Position Jacobians are w_k I.

namespace {
// One SO(3) evaluation at t: the residuals contract its Jacobian with their own left factor
// (so3_spline_detail.hpp) instead of forming the 3 x 3 spline Jacobians.
inline int eval_rot(const SplitSpline& traj, double t, bool need_rate, bool need_jac,
                    detail::So3Eval* e) {
  const SegmentIndex seg = traj.rot.segment(t);
  detail::so3_eval(&traj.rot.cp(static_cast<std::size_t>(seg.s)), traj.rot.rel_cache(seg.s),
                   seg.s, seg.u, traj.dt(), need_rate, need_jac, e);
  return seg.s;
}
}  // namespace

Eigen::Vector3d gyro_residual(const SplitSpline& traj, double t, const Eigen::Vector3d& b_g,
                              const Eigen::Vector3d& gyro, ResidualJacobian<3>* J) {
  detail::So3Eval e;
  const int s = eval_rot(traj, t, true, J != nullptr, &e);
  if (J) {
    const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
    J->start_index = s;
    detail::so3_contract<3>(e, nullptr, &I, &J->d_rot);
    for (int k = 0; k < 4; ++k) J->d_pos[k].setZero();
    J->d_bias.setIdentity();
  }
  return e.w[3] + b_g - gyro;
}

Eigen::Vector3d accel_residual(const SplitSpline& traj, double t, const Eigen::Vector3d& b_a,
                               const Eigen::Vector3d& acc, const Eigen::Vector3d& g_W,
                               ResidualJacobian<3>* J) {
  detail::So3Eval e;
  RdJacobian J_a;
  const int s = eval_rot(traj, t, false, J != nullptr, &e);
  const Eigen::Matrix3d& R_W_I = e.R;
  const Eigen::Vector3d f_I =
      R_W_I.transpose() * (traj.pos.acceleration(t, J ? &J_a : nullptr) - g_W);
  if (J) {
    const Eigen::Matrix3d dr_deps = detail::hat3(f_I);
    J->start_index = s;
    detail::so3_contract<3>(e, &dr_deps, nullptr, &J->d_rot);
    for (int k = 0; k < 4; ++k) J->d_pos[k] = J_a.w[k] * R_W_I.transpose();
    J->d_bias.setIdentity();
  }
  return f_I + b_a - acc;
}

Eigen::Vector3d radar_velocity(const SplitSpline& traj, double t, const Extrinsic& T_I_R) {
  detail::So3Eval e;
  eval_rot(traj, t, true, false, &e);
  const Eigen::Vector3d v_I = e.R.transpose() * traj.pos.velocity(t);
  return T_I_R.R.transpose() * (v_I + e.w[3].cross(T_I_R.t));
}

double doppler_residual(const SplitSpline& traj, double t, const Extrinsic& T_I_R,
                        const Eigen::Vector3d& l_R, double doppler, ResidualJacobian<1>* J) {
  // r = -a^T (R^T p' + omega x t_I_R) - doppler with a = R_I_R l_R (line of sight in I);
  // the same arithmetic with and without Jacobian, so both give identical residuals.
  detail::So3Eval e;
  RdJacobian J_v;
  const int s = eval_rot(traj, t, true, J != nullptr, &e);
  const Eigen::Matrix3d& R_W_I = e.R;
  const Eigen::Vector3d& omega_I = e.w[3];
  const Eigen::Vector3d v_I = R_W_I.transpose() * traj.pos.velocity(t, J ? &J_v : nullptr);
  const Eigen::Vector3d a_I = T_I_R.R * l_R;
  const double r = -a_I.dot(v_I + omega_I.cross(T_I_R.t)) - doppler;
  if (!J) return r;

  // d r / d eps = -a^T hat(v_I) = (v_I x a)^T;  d r / d omega = a^T hat(t_I_R) = (a x t_I_R)^T.
  const Eigen::RowVector3d dr_deps = v_I.cross(a_I).transpose();
  const Eigen::RowVector3d dr_dw = a_I.cross(T_I_R.t).transpose();
  const Eigen::RowVector3d dr_dp = -(R_W_I * a_I).transpose();  // d r / d p'
  J->start_index = s;
  detail::so3_contract<1>(e, &dr_deps, &dr_dw, &J->d_rot);
  for (int k = 0; k < 4; ++k) J->d_pos[k] = J_v.w[k] * dr_dp;
  J->d_bias.setZero();
  return r;
}

double point_to_plane_residual(const SplitSpline& traj, double t, const Extrinsic& T_I_L,
                               const Eigen::Vector3d& p_L, const Eigen::Vector3d& n_W,
                               const Eigen::Vector3d& q_W, ResidualJacobian<1>* J) {
  const Eigen::Vector3d y_I = T_I_L.R * p_L + T_I_L.t;
  detail::So3Eval e;
  RdJacobian J_p;
  const int s = eval_rot(traj, t, false, J != nullptr, &e);
  const Eigen::Matrix3d& R_W_I = e.R;
  const double r = n_W.dot(R_W_I * y_I + traj.pos.position(t, J ? &J_p : nullptr) - q_W);
  if (!J) return r;
  // d r / d eps = -n^T R hat(y):  -(R^T n) . (y x e) = -((R^T n) x y) . e.
  const Eigen::Vector3d n_I = R_W_I.transpose() * n_W;
  const Eigen::RowVector3d dr_deps = y_I.cross(n_I).transpose();
  J->start_index = s;
  detail::so3_contract<1>(e, &dr_deps, nullptr, &J->d_rot);
  for (int k = 0; k < 4; ++k) J->d_pos[k] = J_p.w[k] * n_W.transpose();
  J->d_bias.setZero();
  return r;
}

}  // namespace trail::spline
