#pragma once
// The one central-difference helper every Jacobian test and `trail_odom jacobians` use (DESIGN.md section 4):
//   J_n[:, i] = (f(x + h e_i) - f(x - h e_i)) / (2 h)
// and the norm test ||J_a - J_n||_F <= tol * max(1, ||J_n||_F).
#include <Eigen/Core>
#include <algorithm>
#include <functional>

namespace trail::numdiff {

/// f maps a perturbation delta (size n, applied by the caller's own local update) to a
/// residual of size m. Returns the m x n central-difference Jacobian at delta = 0.
inline Eigen::MatrixXd numeric_jacobian(
    const std::function<Eigen::VectorXd(const Eigen::VectorXd&)>& f, int n, double h = 1e-6) {
  const Eigen::VectorXd f0 = f(Eigen::VectorXd::Zero(n));
  Eigen::MatrixXd J(f0.size(), n);
  for (int i = 0; i < n; ++i) {
    Eigen::VectorXd d = Eigen::VectorXd::Zero(n);
    d(i) = h;
    const Eigen::VectorXd fp = f(d);
    d(i) = -h;
    const Eigen::VectorXd fm = f(d);
    J.col(i) = (fp - fm) / (2.0 * h);
  }
  return J;
}

/// ||J_a - J_n||_F / max(1, ||J_n||_F).
inline double jacobian_rel_error(const Eigen::MatrixXd& J_a, const Eigen::MatrixXd& J_n) {
  return (J_a - J_n).norm() / std::max(1.0, J_n.norm());
}

}  // namespace trail::numdiff
