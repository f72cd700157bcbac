#include "spline/so3.hpp"

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <cmath>

namespace trail::so3 {

Eigen::Matrix3d hat(const Eigen::Vector3d& a) {
  Eigen::Matrix3d A;
  A << 0.0, -a.z(), a.y(),
       a.z(), 0.0, -a.x(),
       -a.y(), a.x(), 0.0;
  return A;
}

Eigen::Vector3d vee(const Eigen::Matrix3d& A) { return {A(2, 1), A(0, 2), A(1, 0)}; }

Eigen::Matrix3d Exp(const Eigen::Vector3d& phi) {
  const double theta2 = phi.squaredNorm();
  const Eigen::Matrix3d K = hat(phi);
  double a, b;  // R = I + a K + b K^2
  if (theta2 < 1e-8) {
    a = 1.0 - theta2 / 6.0 + theta2 * theta2 / 120.0;
    b = 0.5 - theta2 / 24.0 + theta2 * theta2 / 720.0;
  } else {
    const double theta = std::sqrt(theta2);
    a = std::sin(theta) / theta;
    b = (1.0 - std::cos(theta)) / theta2;
  }
  return Eigen::Matrix3d::Identity() + a * K + b * K * K;
}

Eigen::Vector3d Log(const Eigen::Matrix3d& R) {
  // The quaternion route is well conditioned everywhere, including near pi where the
  // trace formula loses the rotation axis.
  Eigen::Quaterniond q(R);
  q.normalize();
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();
  const Eigen::Vector3d v = q.vec();
  const double s = v.norm();
  if (s < 1e-10) {
    // theta = 2 atan(s/w) ~= (2 s/w)(1 - s^2/(3 w^2)), so Log ~= 2 v/w (1 - s^2/(3 w^2)).
    return 2.0 * v / q.w() * (1.0 - s * s / (3.0 * q.w() * q.w()));
  }
  const double theta = 2.0 * std::atan2(s, q.w());
  return theta / s * v;
}

Eigen::Matrix3d Jr(const Eigen::Vector3d& phi) {
  const double theta2 = phi.squaredNorm();
  const Eigen::Matrix3d K = hat(phi);
  double a, b;  // Jr = I - a K + b K^2
  if (theta2 < 1e-8) {
    a = 0.5 - theta2 / 24.0;
    b = 1.0 / 6.0 - theta2 / 120.0;
  } else {
    const double theta = std::sqrt(theta2);
    a = (1.0 - std::cos(theta)) / theta2;
    b = (theta - std::sin(theta)) / (theta2 * theta);
  }
  return Eigen::Matrix3d::Identity() - a * K + b * K * K;
}

Eigen::Matrix3d JrInv(const Eigen::Vector3d& phi) {
  const double theta2 = phi.squaredNorm();
  const Eigen::Matrix3d K = hat(phi);
  double b;  // JrInv = I + K/2 + b K^2
  if (theta2 < 1e-8) {
    b = 1.0 / 12.0 + theta2 / 720.0;
  } else {
    const double theta = std::sqrt(theta2);
    b = 1.0 / theta2 - (1.0 + std::cos(theta)) / (2.0 * theta * std::sin(theta));
  }
  return Eigen::Matrix3d::Identity() + 0.5 * K + b * K * K;
}

Eigen::Matrix3d Jl(const Eigen::Vector3d& phi) { return Jr(-phi); }
Eigen::Matrix3d JlInv(const Eigen::Vector3d& phi) { return JrInv(-phi); }

Eigen::Matrix3d boxplus(const Eigen::Matrix3d& R, const Eigen::Vector3d& delta) {
  return R * Exp(delta);
}

Eigen::Vector3d boxminus(const Eigen::Matrix3d& R, const Eigen::Matrix3d& R0) {
  return Log(R0.transpose() * R);
}

Eigen::Matrix3d orthonormalize(const Eigen::Matrix3d& R) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d out = svd.matrixU() * svd.matrixV().transpose();
  if (out.determinant() < 0.0) {
    Eigen::Matrix3d U = svd.matrixU();
    U.col(2) = -U.col(2);
    out = U * svd.matrixV().transpose();
  }
  return out;
}

}  // namespace trail::so3
