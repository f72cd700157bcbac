#include <catch2/catch.hpp>
#include <cmath>

#include "estimator/metrics.hpp"
#include "spline/so3.hpp"

using trail::estimator::evaluate_trajectory;
using trail::sensors::StampedPose;

namespace {
StampedPose pose(double t, double x, double y = 0.0, double yaw = 0.0) {
  StampedPose p;
  p.t = t;
  p.T_W_I.t = Eigen::Vector3d(x, y, 0.0);
  p.T_W_I.R = trail::so3::Exp(Eigen::Vector3d(0, 0, yaw));
  return p;
}
}  // namespace

TEST_CASE("metrics: identical trajectories have zero error", "[metrics]") {
  std::vector<StampedPose> ref;
  for (int i = 0; i <= 20; ++i) ref.push_back(pose(i * 0.5, i * 0.5, std::sin(i * 0.3)));
  const auto m = evaluate_trajectory(ref, ref);
  REQUIRE(m.ok);
  CHECK(m.matched == ref.size());
  CHECK(m.ate_rmse_m == Approx(0.0).margin(1e-12));
  CHECK(m.rte_rmse_m_per_m == Approx(0.0).margin(1e-12));
}

TEST_CASE("metrics: a rigidly moved estimate has zero ATE after alignment", "[metrics]") {
  std::vector<StampedPose> ref, est;
  const Eigen::Matrix3d R = trail::so3::Exp(Eigen::Vector3d(0.1, -0.2, 0.7));
  const Eigen::Vector3d t(3, -2, 1);
  for (int i = 0; i <= 30; ++i) {
    ref.push_back(pose(i * 0.1, i * 0.3, std::cos(i * 0.2), 0.05 * i));
    StampedPose e = ref.back();
    e.T_W_I.R = R * e.T_W_I.R;
    e.T_W_I.t = R * e.T_W_I.t + t;
    est.push_back(e);
  }
  const auto m = evaluate_trajectory(ref, est);
  CHECK(m.ate_rmse_m == Approx(0.0).margin(1e-9));
  CHECK(m.rte_rmse_m_per_m == Approx(0.0).margin(1e-9));
}

TEST_CASE("metrics: hand-computed scale error on a straight line", "[metrics]") {
  // ref x = i, est x = 1.1 i (i = 0..10). Every estimate step is 1.1 m >= 1 m, so each
  // consecutive pair is an RTE segment with error 0.1 m -> RTE 0.1 m/m. Without scale, the
  // alignment only removes the mean: errors 0.1 (i - 5) -> ATE = 0.1 sqrt(10).
  std::vector<StampedPose> ref, est;
  for (int i = 0; i <= 10; ++i) {
    ref.push_back(pose(i, i));
    est.push_back(pose(i, 1.1 * i));
  }
  const auto m = evaluate_trajectory(ref, est);
  CHECK(m.rte_segments == 10);
  CHECK(m.rte_rmse_m_per_m == Approx(0.1).epsilon(1e-9));
  CHECK(m.ate_rmse_m == Approx(0.1 * std::sqrt(10.0)).epsilon(1e-9));
  CHECK(m.path_length_m == Approx(10.0));
}

TEST_CASE("metrics: timestamps are matched within 10 ms only", "[metrics]") {
  std::vector<StampedPose> ref, est;
  for (int i = 0; i < 10; ++i) ref.push_back(pose(i, i));
  for (int i = 0; i < 10; ++i) est.push_back(pose(i + (i % 2 ? 0.005 : 0.02), i));
  const auto m = evaluate_trajectory(ref, est);
  CHECK(m.matched == 5);
  const auto none = evaluate_trajectory(ref, std::vector<StampedPose>{pose(100, 0)});
  CHECK_FALSE(none.ok);
  CHECK_FALSE(none.message.empty());
}
