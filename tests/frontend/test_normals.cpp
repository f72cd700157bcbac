#include <catch2/catch.hpp>

#include <cmath>
#include <random>

#include "frontend/normals.hpp"
#include "synthetic.hpp"

using namespace trail::frontend;
namespace syn = trail::frontend::testing;

namespace {
std::vector<Eigen::Vector3d> repeat(const Eigen::Vector3d& n, int count) {
  return std::vector<Eigen::Vector3d>(static_cast<std::size_t>(count), n.normalized());
}
void append(std::vector<Eigen::Vector3d>* a, const std::vector<Eigen::Vector3d>& b) {
  a->insert(a->end(), b.begin(), b.end());
}
}  // namespace

TEST_CASE("scan normals of a box corner are unit, axis-aligned, and give d = 0", "[frontend][normals]") {
  std::mt19937_64 rng(11);
  const auto pts = syn::boxCorner(6000, rng);
  const ScanNormals sn = estimateScanNormals(pts);
  REQUIRE(sn.normals.size() >= 100);
  CHECK(sn.normals.size() <= sn.candidates);
  std::size_t aligned = 0;
  for (const auto& n : sn.normals) {
    CHECK(n.norm() == Approx(1.0).margin(1e-9));
    aligned += n.cwiseAbs().maxCoeff() > 0.99;  // one of the three walls
  }
  CHECK(aligned >= sn.normals.size() * 95 / 100);  // a few fits straddle an edge
  const Degeneracy dg = diagnoseDegeneracy(sn.normals);
  REQUIRE(dg.valid);
  CHECK(dg.d == 0);
  CHECK(dg.U_d.cols() == 0);
  CHECK(dg.sphericity > 0.9);
  CHECK(dg.gamma_raw == Approx(1.0 / dg.sphericity));
}

TEST_CASE("a tube gives d = 1 with U_d along its axis", "[frontend][normals]") {
  std::mt19937_64 rng(12);
  const auto pts = syn::tube(15000, 2.0, 12.0, rng);
  const ScanNormals sn = estimateScanNormals(pts);
  REQUIRE(sn.normals.size() >= 100);
  const Degeneracy dg = diagnoseDegeneracy(sn.normals);
  REQUIRE(dg.valid);
  CHECK(dg.d == 1);
  REQUIRE(dg.U_d.cols() == 1);
  CHECK(std::abs(dg.U_d.col(0).dot(Eigen::Vector3d::UnitX())) > 0.99);
  CHECK(dg.gamma_raw > 3.0);  // strongly anisotropic
}

TEST_CASE("a single ground plane gives d = 2 with U_d spanning the plane", "[frontend][normals]") {
  std::mt19937_64 rng(13);
  const auto pts = syn::groundPlane(8000, 8.0, rng);
  const ScanNormals sn = estimateScanNormals(pts);
  REQUIRE(sn.normals.size() >= 100);
  for (const auto& n : sn.normals) CHECK(n.z() > 0.99);  // oriented towards the origin above
  const Degeneracy dg = diagnoseDegeneracy(sn.normals);
  REQUIRE(dg.valid);
  CHECK(dg.d == 2);
  REQUIRE(dg.U_d.cols() == 2);
  for (int i = 0; i < 2; ++i) CHECK(std::abs(dg.U_d.col(i).z()) < 0.05);
  CHECK(dg.gamma_raw > 50.0);  // S ~ 0: only normal noise keeps l2, l3 above zero
}

TEST_CASE("planarity check rejects volumetric scatter", "[frontend][normals]") {
  std::mt19937_64 rng(14);
  std::uniform_real_distribution<double> U(-2.0, 2.0);
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < 4000; ++i) pts.emplace_back(U(rng), U(rng), U(rng));
  const ScanNormals sn = estimateScanNormals(pts);
  CHECK(sn.candidates > 100);
  CHECK(sn.normals.size() < sn.candidates / 10);
}

TEST_CASE("diagnosis on hand-made normals: eigenvalues, d, sphericity and gamma", "[frontend][normals]") {
  SECTION("diag(20, 10, 30) -> lambda (30, 20, 10), d = 0, S = cbrt(6000)/20") {
    auto n = repeat(Eigen::Vector3d::UnitZ(), 30);
    append(&n, repeat(Eigen::Vector3d::UnitX(), 20));
    append(&n, repeat(Eigen::Vector3d::UnitY(), 10));
    const Degeneracy dg = diagnoseDegeneracy(n);
    REQUIRE(dg.valid);
    CHECK(dg.lambda(0) == Approx(30.0));
    CHECK(dg.lambda(1) == Approx(20.0));
    CHECK(dg.lambda(2) == Approx(10.0));
    CHECK(std::abs(dg.V.col(0).z()) == Approx(1.0));
    CHECK(dg.d == 0);
    CHECK(dg.sphericity == Approx(std::cbrt(6000.0) / 20.0));
    CHECK(dg.gamma_raw == Approx(20.0 / std::cbrt(6000.0)));
  }
  SECTION("tau: lambda_k <= tau lambda_1 is weak") {
    auto n = repeat(Eigen::Vector3d::UnitY(), 50);
    append(&n, repeat(Eigen::Vector3d::UnitZ(), 50));
    auto weak = n, strong = n;
    append(&weak, repeat(Eigen::Vector3d::UnitX(), 9));     // 9 <= 0.2 * 50
    append(&strong, repeat(Eigen::Vector3d::UnitX(), 11));  // 11 > 0.2 * 50
    const Degeneracy dg = diagnoseDegeneracy(weak);
    REQUIRE(dg.valid);
    REQUIRE(dg.d == 1);
    CHECK(std::abs(dg.U_d.col(0).x()) == Approx(1.0));
    CHECK(dg.sphericity == Approx(std::cbrt(50.0 * 50.0 * 9.0) / (109.0 / 3.0)));
    CHECK(diagnoseDegeneracy(strong).d == 0);
  }
  SECTION("one plane: d = 2 (never 3), S = 0, gamma_raw = 1000") {
    const Degeneracy dg = diagnoseDegeneracy(repeat(Eigen::Vector3d(0, 0, 1), 60));
    REQUIRE(dg.valid);
    CHECK(dg.d == 2);
    CHECK(dg.sphericity == 0.0);
    CHECK(dg.gamma_raw == Approx(1000.0));
  }
  SECTION("fewer than 50 normals or no normals: no LiDAR geometry") {
    const Degeneracy few = diagnoseDegeneracy(repeat(Eigen::Vector3d::UnitZ(), 49));
    CHECK_FALSE(few.valid);
    CHECK(few.d == 0);
    CHECK(few.gamma_raw == 1.0);
    const Degeneracy zero = diagnoseDegeneracy(std::vector<Eigen::Vector3d>(60, Eigen::Vector3d::Zero()));
    CHECK_FALSE(zero.valid);
  }
  CHECK(sphericity(Eigen::Vector3d(1, 1, 1)) == Approx(1.0));
  CHECK(sphericity(Eigen::Vector3d(3, 2, 1)) == Approx(std::cbrt(6.0) / 2.0));
  CHECK(sphericity(Eigen::Vector3d::Zero()) == 0.0);
}

TEST_CASE("ScanNormalEstimator: reused buffers and 1 or 2 threads give the free function's normals",
          "[frontend][normals]") {
  std::mt19937_64 rng(12);
  ScanNormalEstimator est;
  NormalOptions o;
  o.max_samples = 400;
  for (int round = 0; round < 3; ++round) {
    // Different sizes per round: the reused buffers must not leak state between calls.
    const auto pts = syn::boxCorner(round == 1 ? 2000 : 6000, rng);
    std::vector<Eigen::Vector3f> f;
    for (const auto& p : pts) f.push_back(p.cast<float>());
    const ScanNormals ref = estimateScanNormals(f, o);
    REQUIRE(ref.normals.size() >= 50);
    for (int threads : {1, 2}) {
      const ScanNormals& sn = est.run(f, o, threads);
      REQUIRE(sn.candidates == ref.candidates);
      REQUIRE(sn.normals.size() == ref.normals.size());
      for (std::size_t i = 0; i < sn.normals.size(); ++i) {
        CHECK(sn.normals[i] == ref.normals[i]);
        CHECK(sn.points[i] == ref.points[i]);
      }
    }
  }
}
