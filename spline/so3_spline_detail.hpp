#pragma once
// Internal to trail_spline (included by spline.cpp and residuals.cpp only): the SO(3) spline
// evaluation split into (1) the per-evaluation intermediates and (2) Jacobians contracted
// with a caller-chosen left factor G, so a residual r = G eps + G_w d_omega gets its
// M x 3 blocks without forming the 3 x 3 spline Jacobians first (M = 1 for Doppler and
// point-to-plane: row-vector chains, a third of the work).
//
// Cumulative SO(3) spline and its derivatives (Sommer et al. 2020, Sec. IV; DESIGN.md 3):
//   R = R_s A_1 A_2 A_3,  A_j = Exp(lambda_j d_j),  d_j = Log(R_{s+j-1}^T R_{s+j}),
//   w_j = A_j^T w_{j-1} + lambda'_j d_j,  omega = w_3.
// With P_j = A_{j+1} .. A_3 (P_3 = I) and M_j = lambda_j Jr(lambda_j d_j):
//   dR/dd_j     = P_j^T M_j                                       (right perturbation of R)
//   domega/dd_j = P_j^T (hat(A_j^T w_{j-1}) M_j + lambda'_j I)
// since d(A^T v)/dd = hat(A^T v) lambda Jr(lambda d). Control point c_{s+k} enters d_k
// through its right factor (dd_k/ddelta = JrInv(d_k)) and d_{k+1} through its left factor
// (dd_{k+1}/ddelta = -JlInv(d_{k+1})); R_s also enters R directly (P_0^T).
#include <Eigen/Core>
#include <array>

#include "spline/spline.hpp"

namespace trail::spline::detail {

struct So3Eval {
  int s = 0;
  Eigen::Vector4d lambda, dlambda;
  Eigen::Vector3d d[4];        ///< d_1..d_3
  Eigen::Matrix3d A[4];        ///< Exp(lambda_j d_j)
  Eigen::Matrix3d M[4];        ///< lambda_j Jr(lambda_j d_j)          (with Jacobian only)
  Eigen::Matrix3d JrInv[4];    ///< JrInv(d_j)                          (with Jacobian only)
  Eigen::Matrix3d JlInv[4];    ///< JlInv(d_j)                          (with Jacobian only)
  Eigen::Vector3d w[4];        ///< w_0..w_3                            (with rate only)
  Eigen::Matrix3d R;           ///< R(t)
};

inline Eigen::Matrix3d hat3(const Eigen::Vector3d& a) {
  Eigen::Matrix3d A;
  A << 0.0, -a.z(), a.y(), a.z(), 0.0, -a.x(), -a.y(), a.x(), 0.0;
  return A;
}

/// Fills e for the 4 control points c[0..3] at normalised time u. rel (may be null): cache
/// entries rel[1..3] for the pairs (c[j-1], c[j]), used only where they still match.
void so3_eval(const Eigen::Matrix3d* c, const So3RelLog* rel, int s, double u, double dt,
              bool need_rate, bool need_jac, So3Eval* e);

/// d = Log(Q), th = |d| and the JrInv coefficient beta (see spline.cpp).
Eigen::Vector3d log_rel(const Eigen::Matrix3d& Q, double* th, double* beta);

/// JrInv(d) = B + hat(d)/2 and JlInv(d) = B - hat(d)/2, B = (1 - beta th^2) I + beta d d^T.
void jr_jl_inv(const Eigen::Vector3d& d, double th, double beta, Eigen::Matrix3d* JrInv, Eigen::Matrix3d* JlInv);

/// out[k] = G_R J_R[k] + G_w J_omega[k] for k = 0..3 (either G may be null).
template <int M>
void so3_contract(const So3Eval& e, const Eigen::Matrix<double, M, 3>* G_R,
                  const Eigen::Matrix<double, M, 3>* G_w,
                  std::array<Eigen::Matrix<double, M, 3>, 4>* out) {
  using Mat = Eigen::Matrix<double, M, 3>;
  Mat H[4];  // H_j = G_R P_j^T M_j + G_w P_j^T (hat(A_j^T w_{j-1}) M_j + lambda'_j I)
  Mat GP0;
  for (int j = 1; j <= 3; ++j) H[j].setZero();
  if (G_R) {
    Mat GP = *G_R;  // G P_3^T
    for (int j = 3; j >= 1; --j) {
      H[j] += GP * e.M[j];
      GP = GP * e.A[j].transpose();  // G P_{j-1}^T
    }
    GP0 = GP;
  } else {
    GP0.setZero();
  }
  if (G_w) {
    Mat GP = *G_w;
    for (int j = 3; j >= 1; --j) {
      if (j > 1) H[j] += (GP * hat3(e.A[j].transpose() * e.w[j - 1])) * e.M[j];
      H[j] += e.dlambda[j] * GP;
      if (j > 1) GP = GP * e.A[j].transpose();
    }
  }
  (*out)[0] = GP0 - H[1] * e.JlInv[1];
  (*out)[1] = H[1] * e.JrInv[1] - H[2] * e.JlInv[2];
  (*out)[2] = H[2] * e.JrInv[2] - H[3] * e.JlInv[3];
  (*out)[3] = H[3] * e.JrInv[3];
}

}  // namespace trail::spline::detail
