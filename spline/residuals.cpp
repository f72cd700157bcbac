#include "spline/residuals.hpp"

#include <Eigen/Geometry>

#include "spline/so3.hpp"

namespace trail::spline {

// Notation: a right perturbation R(t) Exp(eps) of the spline rotation changes
//   R^T v  by  +hat(R^T v) eps     and   R y  by  -R hat(y) eps,
// and eps = sum_k J_R.d_val[k] delta_k (spline.hpp). Position Jacobians are w_k I.

Eigen::Vector3d gyro_residual(const SplitSpline& traj, double t, const Eigen::Vector3d& b_g,
                              const Eigen::Vector3d& gyro, ResidualJacobian<3>* J) {
  Eigen::Vector3d omega_I;
  if (!J) {
    traj.rot.rotation_and_rate(t, nullptr, &omega_I, nullptr, nullptr);
    return omega_I + b_g - gyro;
  }
  So3Jacobian J_w;
  traj.rot.rotation_and_rate(t, nullptr, &omega_I, nullptr, &J_w);
  J->start_index = J_w.start_index;
  for (int k = 0; k < 4; ++k) {
    J->d_rot[k] = J_w.d_val[k];
    J->d_pos[k].setZero();
  }
  J->d_bias.setIdentity();
  return omega_I + b_g - gyro;
}

Eigen::Vector3d accel_residual(const SplitSpline& traj, double t, const Eigen::Vector3d& b_a,
                               const Eigen::Vector3d& acc, const Eigen::Vector3d& g_W,
                               ResidualJacobian<3>* J) {
  Eigen::Matrix3d R_W_I;
  if (!J) {
    traj.rot.rotation_and_rate(t, &R_W_I, nullptr, nullptr, nullptr);
    return R_W_I.transpose() * (traj.pos.acceleration(t) - g_W) + b_a - acc;
  }
  So3Jacobian J_R;
  RdJacobian J_a;
  traj.rot.rotation_and_rate(t, &R_W_I, nullptr, &J_R, nullptr);
  const Eigen::Vector3d f_I = R_W_I.transpose() * (traj.pos.acceleration(t, &J_a) - g_W);
  const Eigen::Matrix3d dr_deps = so3::hat(f_I);
  J->start_index = J_R.start_index;
  for (int k = 0; k < 4; ++k) {
    J->d_rot[k] = dr_deps * J_R.d_val[k];
    J->d_pos[k] = J_a.w[k] * R_W_I.transpose();
  }
  J->d_bias.setIdentity();
  return f_I + b_a - acc;
}

Eigen::Vector3d radar_velocity(const SplitSpline& traj, double t, const Extrinsic& T_I_R) {
  Eigen::Matrix3d R_W_I;
  Eigen::Vector3d omega_I;
  traj.rot.rotation_and_rate(t, &R_W_I, &omega_I, nullptr, nullptr);
  const Eigen::Vector3d v_I = R_W_I.transpose() * traj.pos.velocity(t);
  return T_I_R.R.transpose() * (v_I + omega_I.cross(T_I_R.t));
}

double doppler_residual(const SplitSpline& traj, double t, const Extrinsic& T_I_R,
                        const Eigen::Vector3d& l_R, double doppler, ResidualJacobian<1>* J) {
  // r = -a^T (R^T p' + omega x t_I_R) - doppler with a = R_I_R l_R (line of sight in I);
  // the same arithmetic with and without Jacobian, so both give identical residuals.
  Eigen::Matrix3d R_W_I;
  Eigen::Vector3d omega_I;
  So3Jacobian J_R, J_w;
  RdJacobian J_v;
  traj.rot.rotation_and_rate(t, &R_W_I, &omega_I, J ? &J_R : nullptr, J ? &J_w : nullptr);
  const Eigen::Vector3d v_I = R_W_I.transpose() * traj.pos.velocity(t, J ? &J_v : nullptr);
  const Eigen::Vector3d a_I = T_I_R.R * l_R;
  const double r = -a_I.dot(v_I + omega_I.cross(T_I_R.t)) - doppler;
  if (!J) return r;

  // d r / d eps = -a^T hat(v_I);  d r / d omega = a^T hat(t_I_R) = (a x t_I_R)^T.
  const Eigen::RowVector3d dr_deps = -(a_I.transpose() * so3::hat(v_I));
  const Eigen::RowVector3d dr_dw = a_I.cross(T_I_R.t).transpose();
  const Eigen::RowVector3d dr_dp = -(R_W_I * a_I).transpose();  // d r / d p'
  J->start_index = J_R.start_index;
  for (int k = 0; k < 4; ++k) {
    J->d_rot[k] = dr_deps * J_R.d_val[k] + dr_dw * J_w.d_val[k];
    J->d_pos[k] = J_v.w[k] * dr_dp;
  }
  J->d_bias.setZero();
  return r;
}

double point_to_plane_residual(const SplitSpline& traj, double t, const Extrinsic& T_I_L,
                               const Eigen::Vector3d& p_L, const Eigen::Vector3d& n_W,
                               const Eigen::Vector3d& q_W, ResidualJacobian<1>* J) {
  const Eigen::Vector3d y_I = T_I_L.R * p_L + T_I_L.t;
  if (!J) {
    const Eigen::Matrix3d R_W_I = traj.rot.rotation(t);
    return n_W.dot(R_W_I * y_I + traj.pos.position(t) - q_W);
  }
  So3Jacobian J_R;
  RdJacobian J_p;
  const Eigen::Matrix3d R_W_I = traj.rot.rotation(t, &J_R);
  const double r = n_W.dot(R_W_I * y_I + traj.pos.position(t, &J_p) - q_W);
  // d r / d eps = -n^T R hat(y):  -(R^T n) . (y x e) = -((R^T n) x y) . e.
  const Eigen::Vector3d n_I = R_W_I.transpose() * n_W;
  const Eigen::RowVector3d dr_deps = -(n_I.cross(y_I)).transpose();
  J->start_index = J_R.start_index;
  for (int k = 0; k < 4; ++k) {
    J->d_rot[k] = dr_deps * J_R.d_val[k];
    J->d_pos[k] = J_p.w[k] * n_W.transpose();
  }
  J->d_bias.setZero();
  return r;
}

}  // namespace trail::spline
