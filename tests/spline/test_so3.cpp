// SO(3) helpers (spline/so3.hpp): Exp/Log round trips and Jacobians from 1e-12 rad to
// pi - 1e-4, each Jacobian against trail::numdiff.
#include <catch2/catch.hpp>

#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <vector>

#include "spline/numeric_diff.hpp"
#include "spline/so3.hpp"

using trail::numdiff::jacobian_rel_error;
using trail::numdiff::numeric_jacobian;
namespace so3 = trail::so3;

namespace {
constexpr double kPi = 3.14159265358979323846;

std::vector<double> test_angles() {
  return {0.0,  1e-12, 1e-9, 1e-7, 9.99e-5, 1.0001e-4, 1e-3, 1e-2, 0.1, 0.5,
          1.0,  2.0,   2.5,  3.0,  kPi - 1e-2, kPi - 1e-3, kPi - 1e-4};
}

std::vector<Eigen::Vector3d> test_axes(std::mt19937_64& rng) {
  std::vector<Eigen::Vector3d> axes = {Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(),
                                       Eigen::Vector3d::UnitZ(), Eigen::Vector3d(1, 1, 1).normalized()};
  std::normal_distribution<double> n01;
  for (int i = 0; i < 6; ++i) axes.push_back(Eigen::Vector3d(n01(rng), n01(rng), n01(rng)).normalized());
  return axes;
}

Eigen::VectorXd V(const Eigen::Vector3d& v) { return v; }
}  // namespace

TEST_CASE("so3: hat and vee", "[so3]") {
  const Eigen::Vector3d a(0.3, -1.2, 2.5), b(-0.7, 0.4, 1.1);
  CHECK((so3::hat(a) * b - a.cross(b)).norm() < 1e-15);
  CHECK((so3::vee(so3::hat(a)) - a).norm() == 0.0);
  CHECK((so3::hat(a) + so3::hat(a).transpose()).norm() == 0.0);
}

TEST_CASE("so3: Exp matches AngleAxis and Log inverts Exp from 1e-12 to pi - 1e-4", "[so3]") {
  std::mt19937_64 rng(7);
  for (const auto& axis : test_axes(rng)) {
    for (double th : test_angles()) {
      const Eigen::Vector3d phi = th * axis;
      const Eigen::Matrix3d R = so3::Exp(phi);
      INFO("theta = " << th << " axis = " << axis.transpose());
      const Eigen::Matrix3d R_ref = Eigen::AngleAxisd(th, axis).toRotationMatrix();
      CHECK((R - R_ref).norm() < 1e-15 * 10);
      CHECK((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() < 1e-14);
      CHECK(R.determinant() == Approx(1.0).epsilon(1e-14));
      const Eigen::Vector3d phi_back = so3::Log(R);
      // Near pi the axis is recovered from the symmetric part; 1e-12 absolute is ample.
      CHECK((phi_back - phi).norm() <= 1e-12 * std::max(1.0, th));
      if (th > 0.0 && th < 1e-6) {
        // Tiny angles: relative accuracy, not just absolute.
        CHECK((phi_back - phi).norm() <= 1e-12 * th);
      }
    }
  }
}

TEST_CASE("so3: Log of exactly pi and of the identity", "[so3]") {
  const Eigen::Matrix3d R_pi = Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Vector3d phi = so3::Log(R_pi);
  CHECK(phi.norm() == Approx(kPi).epsilon(1e-12));
  CHECK((so3::Exp(phi) - R_pi).norm() < 1e-12);
  CHECK(so3::Log(Eigen::Matrix3d::Identity()).norm() == 0.0);
}

TEST_CASE("so3: Jr, Jl and inverses against central differences", "[so3]") {
  std::mt19937_64 rng(11);
  for (const auto& axis : test_axes(rng)) {
    for (double th : test_angles()) {
      const Eigen::Vector3d phi = th * axis;
      INFO("theta = " << th << " axis = " << axis.transpose());
      const Eigen::Matrix3d R = so3::Exp(phi);
      // Exp(phi + d) = Exp(phi) Exp(Jr(phi) d).
      const Eigen::MatrixXd Jr_n = numeric_jacobian(
          [&](const Eigen::VectorXd& d) { return V(so3::Log(R.transpose() * so3::Exp(phi + d))); }, 3);
      CHECK(jacobian_rel_error(so3::Jr(phi), Jr_n) <= 1e-6);
      // Exp(phi + d) = Exp(Jl(phi) d) Exp(phi).
      const Eigen::MatrixXd Jl_n = numeric_jacobian(
          [&](const Eigen::VectorXd& d) { return V(so3::Log(so3::Exp(phi + d) * R.transpose())); }, 3);
      CHECK(jacobian_rel_error(so3::Jl(phi), Jl_n) <= 1e-6);
      // Log(Exp(phi) Exp(d)) = phi + JrInv(phi) d; Log(Exp(d) Exp(phi)) = phi + JlInv(phi) d.
      const Eigen::MatrixXd JrInv_n = numeric_jacobian(
          [&](const Eigen::VectorXd& d) { return V(so3::Log(R * so3::Exp(d))); }, 3);
      CHECK(jacobian_rel_error(so3::JrInv(phi), JrInv_n) <= 1e-6);
      const Eigen::MatrixXd JlInv_n = numeric_jacobian(
          [&](const Eigen::VectorXd& d) { return V(so3::Log(so3::Exp(d) * R)); }, 3);
      CHECK(jacobian_rel_error(so3::JlInv(phi), JlInv_n) <= 1e-6);
      CHECK((so3::Jr(phi) * so3::JrInv(phi) - Eigen::Matrix3d::Identity()).norm() < 1e-10);
      CHECK((so3::Jl(phi) * so3::JlInv(phi) - Eigen::Matrix3d::Identity()).norm() < 1e-10);
      // Jl = Exp(phi) Jr.
      CHECK((so3::Jl(phi) - R * so3::Jr(phi)).norm() < 1e-12);
    }
  }
}

TEST_CASE("so3: boxplus / boxminus are the documented right update and inverses", "[so3]") {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n01;
  for (int i = 0; i < 100; ++i) {
    const Eigen::Matrix3d R0 = so3::Exp(Eigen::Vector3d(n01(rng), n01(rng), n01(rng)));
    const Eigen::Vector3d delta = 0.5 * Eigen::Vector3d(n01(rng), n01(rng), n01(rng));
    const Eigen::Matrix3d R = so3::boxplus(R0, delta);
    CHECK((R - R0 * so3::Exp(delta)).norm() == 0.0);
    CHECK((so3::boxminus(R, R0) - delta).norm() < 1e-12);
  }
}

TEST_CASE("so3: orthonormalize projects onto SO(3)", "[so3]") {
  const Eigen::Matrix3d R = so3::Exp(Eigen::Vector3d(0.3, -0.2, 1.0));
  Eigen::Matrix3d noisy = R;
  noisy(0, 1) += 1e-4;
  noisy(2, 2) -= 2e-4;
  const Eigen::Matrix3d P = so3::orthonormalize(noisy);
  CHECK((P.transpose() * P - Eigen::Matrix3d::Identity()).norm() < 1e-14);
  CHECK(P.determinant() == Approx(1.0));
  CHECK((P - R).norm() < 1e-3);
}
