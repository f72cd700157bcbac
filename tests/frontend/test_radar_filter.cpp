#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <random>

#include "frontend/radar_filter.hpp"

using namespace trail::frontend;
using trail::sensors::RadarDetection;

namespace {
RadarDetection det(const Eigen::Vector3d& p, double doppler) {
  RadarDetection d;
  d.p_R = p;
  d.doppler = doppler;
  return d;
}
// Detections in a +-60 deg az, +-15 deg el field of view seeing static targets, with a
// fraction of outliers (moving objects / ghosts).
std::vector<RadarDetection> simulate(const Eigen::Vector3d& v_R, int n, double outlier_frac, std::mt19937_64& rng,
                                     std::vector<bool>* is_outlier) {
  std::uniform_real_distribution<double> az(-M_PI / 3, M_PI / 3), el(-M_PI / 12, M_PI / 12), rg(3.0, 30.0),
      U(0.0, 1.0), bad(-4.0, 4.0);
  std::normal_distribution<double> noise(0.0, 0.03);
  std::vector<RadarDetection> out;
  for (int i = 0; i < n; ++i) {
    const double a = az(rng), e = el(rng);
    const Eigen::Vector3d l(std::cos(e) * std::cos(a), std::cos(e) * std::sin(a), std::sin(e));
    const double clean = -l.dot(v_R);
    double doppler = clean + noise(rng);
    const bool outlier = U(rng) < outlier_frac;
    if (outlier) {
      do doppler = bad(rng);
      while (std::abs(doppler - clean) < 1.0);
    }
    is_outlier->push_back(outlier);
    out.push_back(det(rg(rng) * l, doppler));
  }
  return out;
}
}  // namespace

TEST_CASE("velocity filter keeps and drops hand cases (sign convention of DESIGN.md 3)", "[frontend][radar]") {
  const Eigen::Vector3d v_pred(1.0, 0.0, 0.0);  // driving at 1 m/s straight ahead
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::vector<RadarDetection> d = {
      det({10, 0, 0}, -1.0),   // wall dead ahead approaches: Doppler -1 -> keep
      det({10, 0, 0}, -0.5),   // residual 0.5 > 0.3 -> drop
      det({10, 0, 0}, -0.75),  // residual 0.25 -> keep
      det({10, 0, 0}, +1.0),   // wrong sign -> drop
      det({0, 10, 0}, 0.1),    // sideways: expected 0, residual 0.1 -> keep
      det({0, 0, 0}, -1.0),    // no LOS -> invalid
      det({nan, 0, 0}, -1.0),  // non-finite -> invalid
      det({5, 0, 0}, nan),     // non-finite Doppler -> invalid
  };
  const RadarFilterResult r = filterByVelocity(d, v_pred);
  REQUIRE(r.inliers == std::vector<std::size_t>{0, 2, 4});
  CHECK(r.num_outliers == 2);
  CHECK(r.num_invalid == 3);
  REQUIRE(r.los_R.size() == 3);
  CHECK(r.los_R[2].isApprox(Eigen::Vector3d::UnitY()));

  // Into a reused result: after a larger frame, the same answer (nothing stale kept).
  std::mt19937_64 rng(5);
  std::vector<bool> outl;
  const std::vector<RadarDetection> big = simulate(v_pred, 60, 0.3, rng, &outl);
  RadarFilterResult reused;
  filterByVelocity(big, v_pred, {}, &reused);
  CHECK(reused.inliers == filterByVelocity(big, v_pred).inliers);
  filterByVelocity(d, v_pred, {}, &reused);
  CHECK(reused.inliers == r.inliers);
  CHECK(reused.num_outliers == r.num_outliers);
  CHECK(reused.num_invalid == r.num_invalid);
  REQUIRE(reused.los_R.size() == r.los_R.size());
  for (std::size_t k = 0; k < r.los_R.size(); ++k) CHECK(reused.los_R[k] == r.los_R[k]);
}

TEST_CASE("least-squares ego-velocity recovers an exact velocity and reports failures", "[frontend][radar]") {
  const Eigen::Vector3d v(0.8, -0.2, 0.05);
  std::vector<RadarDetection> d;
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(10, 0, 0), Eigen::Vector3d(8, 5, 1), Eigen::Vector3d(7, -6, -2),
                                   Eigen::Vector3d(9, 1, 3), Eigen::Vector3d(6, -2, -3)})
    d.push_back(det(p, -p.normalized().dot(v)));
  const EgoVelocity e = fitEgoVelocity(d, nullptr);
  REQUIRE(e.ok);
  CHECK((e.v_R - v).norm() < 1e-9);
  CHECK(e.rms_mps < 1e-9);

  const std::vector<RadarDetection> two(d.begin(), d.begin() + 2);
  const EgoVelocity few = fitEgoVelocity(two, nullptr);
  CHECK_FALSE(few.ok);
  CHECK_FALSE(few.message.empty());

  std::vector<RadarDetection> same(6, det({10, 0, 0}, -1.0));  // one LOS only: ill-conditioned
  const EgoVelocity ill = fitEgoVelocity(same, nullptr);
  CHECK_FALSE(ill.ok);
  CHECK(ill.message.find("ill-conditioned") != std::string::npos);
}

TEST_CASE("RANSAC recovers the ego-velocity with 30% outliers (seeded)", "[frontend][radar]") {
  const Eigen::Vector3d v_true(1.2, -0.3, 0.1);
  std::mt19937_64 sim_rng(2024);
  std::vector<bool> outlier;
  const auto d = simulate(v_true, 100, 0.3, sim_rng, &outlier);
  std::size_t n_out = 0;
  for (bool o : outlier) n_out += o;
  REQUIRE(n_out > 20);

  std::mt19937_64 rng(1);
  const EgoVelocity e = ransacEgoVelocity(d, rng);
  REQUIRE(e.ok);
  CHECK((e.v_R - v_true).norm() < 0.05);
  // The inliers are (almost exactly) the clean detections.
  std::size_t wrong = 0;
  for (std::size_t j : e.inliers) wrong += outlier[j];
  CHECK(wrong <= 2);
  CHECK(e.inliers.size() >= 100 - n_out - 3);

  // Same seed, same answer.
  std::mt19937_64 rng2(1);
  CHECK(ransacEgoVelocity(d, rng2).v_R == e.v_R);

  // Then the prediction-based filter with the RANSAC result keeps the same set.
  const RadarFilterResult f = filterByVelocity(d, e.v_R);
  CHECK(f.inliers.size() >= e.inliers.size() - 2);
}

TEST_CASE("RANSAC reports failure on too few or ill-conditioned detections", "[frontend][radar]") {
  std::mt19937_64 rng(5);
  const std::vector<RadarDetection> few = {det({10, 0, 0}, -1.0), det({0, 10, 0}, 0.0)};
  CHECK_FALSE(ransacEgoVelocity(few, rng).ok);
  std::vector<RadarDetection> line(20, det({10, 0, 0}, -1.0));
  const EgoVelocity e = ransacEgoVelocity(line, rng);
  CHECK_FALSE(e.ok);
  CHECK_FALSE(e.message.empty());
}
