#pragma once
// Test residuals shared by the solver tests.
#include <Eigen/Core>
#include <utility>

#include "solver/problem.hpp"
#include "spline/so3.hpp"

namespace trail::solver::testing {

/// r = R_a (v_b - v_c) - y, blocks (R_a, v_b, v_c).
struct RelResidual final : ResidualBlock {
  const Eigen::Matrix3d* R;
  const Eigen::Vector3d *vb, *vc;
  Eigen::Vector3d y;
  RelResidual(const Eigen::Matrix3d* R_, const Eigen::Vector3d* b, const Eigen::Vector3d* c, Eigen::Vector3d y_)
      : R(R_), vb(b), vc(c), y(std::move(y_)) {}
  int dim() const override { return 3; }
  bool evaluate(double* r, double* J) const override {
    const Eigen::Vector3d w = *vb - *vc;
    Eigen::Map<Eigen::Vector3d>{r} = *R * w - y;
    if (J) {
      Eigen::Map<Eigen::Matrix<double, 3, 9, Eigen::RowMajor>> Jm(J);
      Jm.leftCols<3>() = -(*R) * trail::so3::hat(w);
      Jm.middleCols<3>(3) = *R;
      Jm.rightCols<3>() = -(*R);
    }
    return true;
  }
};

}  // namespace trail::solver::testing
