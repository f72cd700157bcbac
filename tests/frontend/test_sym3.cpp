#include <catch2/catch.hpp>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "frontend/sym3_impl.hpp"

namespace det = trail::frontend::detail;

namespace {
/// R diag(l) R^T for a random rotation R.
Eigen::Matrix3d withEigenvalues(const Eigen::Vector3d& l, std::mt19937_64& rng) {
  std::normal_distribution<double> g;
  const Eigen::Quaterniond q = Eigen::Quaterniond(g(rng), g(rng), g(rng), g(rng)).normalized();
  const Eigen::Matrix3d R = q.toRotationMatrix();
  return R * l.asDiagonal() * R.transpose();
}

/// Compares with Eigen's iterative solver. `sep`: the gap between the two smallest eigenvalues
/// over the largest. Eigenvalues to 1e-9 of the largest when sep > 1e-3; a repeated smallest
/// one to 1e-7 (a closed form's accuracy there, Eigen's computeDirect's included: ~sqrt(eps)).
/// When sep > 1e-6 the eigenvector to ~1e-10 / sep^2.
void checkAgainstEigen(const Eigen::Matrix3d& C, double sep) {
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(C);
  const Eigen::Vector3d ref = es.eigenvalues().cwiseMax(0.0);
  const det::SmallestEigen got = det::smallestEigenSym3(C);
  const double scale = std::max(ref(2), 1e-300);
  INFO("reference " << ref.transpose() << " got " << got.lambda.transpose());
  const double tol = (sep > 1e-3 ? 1e-9 : 1e-7) * scale;
  for (int i = 0; i < 3; ++i) CHECK(std::abs(got.lambda(i) - ref(i)) <= tol);
  CHECK(got.n.norm() == Approx(1.0).margin(1e-12));
  // Whatever the spectrum, n is an eigenvector of the smallest eigenvalue to rounding
  // (for a repeated one: any vector of its eigenspace).
  CHECK((C * got.n - ref(0) * got.n).norm() <= 1e-8 * scale);
  if (sep > 1e-6) CHECK(std::abs(got.n.dot(es.eigenvectors().col(0))) >= 1.0 - 1e-10 / (sep * sep));
}
}  // namespace

TEST_CASE("3 x 3 symmetric eigenvalues and smallest eigenvector match Eigen's solver", "[frontend][normals]") {
  std::mt19937_64 rng(21);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  SECTION("planar patches: one small eigenvalue") {
    for (int i = 0; i < 2000; ++i) {
      const double s = std::pow(10.0, -4.0 + 4.0 * u(rng));  // m^2, 1 cm to 1 m patches
      const Eigen::Vector3d l(s * 1e-4 * u(rng), s * (0.05 + u(rng)), s * (1.0 + u(rng)));
      checkAgainstEigen(withEigenvalues(l, rng), (l(1) - l(0)) / l(2));
    }
  }
  SECTION("random spectra, lines, an exact plane and a rank-1 matrix") {
    for (int i = 0; i < 2000; ++i) {
      const Eigen::Vector3d l(u(rng), u(rng), u(rng));
      Eigen::Vector3d sorted = l;
      std::sort(sorted.data(), sorted.data() + 3);
      checkAgainstEigen(withEigenvalues(l, rng), (sorted(1) - sorted(0)) / sorted(2));
    }
    checkAgainstEigen(withEigenvalues(Eigen::Vector3d(0.0, 0.3, 0.5), rng), 0.6);
    checkAgainstEigen(withEigenvalues(Eigen::Vector3d(0.0, 0.0, 0.5), rng), 0.0);
    checkAgainstEigen(withEigenvalues(Eigen::Vector3d(1e-3, 1e-3, 1.0), rng), 0.0);
  }
  SECTION("repeated and isotropic spectra fall back to a valid eigenvector") {
    checkAgainstEigen(Eigen::Matrix3d::Identity() * 0.2, 0.0);
    checkAgainstEigen(withEigenvalues(Eigen::Vector3d(0.1, 0.1, 0.4), rng), 0.0);
    checkAgainstEigen(Eigen::Vector3d(0.1, 0.1, 0.4).asDiagonal(), 0.0);
    checkAgainstEigen(Eigen::Vector3d(0.4, 0.1, 0.1).asDiagonal(), 0.0);
  }
  SECTION("the zero matrix and a diagonal one") {
    const det::SmallestEigen z = det::smallestEigenSym3(Eigen::Matrix3d::Zero());
    CHECK(z.lambda == Eigen::Vector3d::Zero());
    CHECK(z.n.norm() == Approx(1.0));
    const det::SmallestEigen d = det::smallestEigenSym3(Eigen::Vector3d(0.5, 0.01, 0.2).asDiagonal());
    CHECK(d.lambda(0) == Approx(0.01));
    CHECK(d.lambda(1) == Approx(0.2));
    CHECK(d.lambda(2) == Approx(0.5));
    CHECK(std::abs(d.n.y()) == Approx(1.0));
  }
  SECTION("only the upper triangle is read") {
    Eigen::Matrix3d C = withEigenvalues(Eigen::Vector3d(0.001, 0.2, 0.7), rng);
    const det::SmallestEigen full = det::smallestEigenSym3(C);
    C.triangularView<Eigen::StrictlyLower>().setConstant(99.0);
    const det::SmallestEigen upper = det::smallestEigenSym3(C);
    CHECK((full.lambda - upper.lambda).norm() == 0.0);
    CHECK((full.n - upper.n).norm() == 0.0);
  }
}
