// gamma near its ceiling: on flat ground alone the scan's normals are parallel, S ~ 1e-3 and
// gamma ~ 1000; the run says so once (README, airfield), and summary.json lists the notes.
// Nothing changes in the estimate.
#include <catch2/catch.hpp>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <string>

#include "sim_run.hpp"

using trail::estimator::Mode;

namespace {

int count_notes(const std::vector<std::string>& notes, const std::string& part) {
  return static_cast<int>(
      std::count_if(notes.begin(), notes.end(), [&](const std::string& n) { return n.find(part) != std::string::npos; }));
}

int ceiling_windows(const trail::estimator::RunRecord& run) {
  int n = 0;
  for (const auto& r : run.results) n += r.diag.gamma_applied >= 500.0 ? 1 : 0;  // half the ceiling 1 / 1e-3
  return n;
}

}  // namespace

TEST_CASE("gamma ceiling: flat ground alone is noted once, only where gamma is applied near 1000",
          "[estimator][weighting]") {
  trail::testing::SimSpec spec;
  spec.duration_s = 7.0;
  spec.seed = 2;
  spec.points = 20000;  // the Mid-360's: with a few thousand, flat ground gives < 50 normals (RIO)
  const std::string kNote = "gamma applied near its ceiling";

  SECTION("airfield: full notes it once, fixed (gamma not applied) never") {
    spec.scene = "airfield";
    const auto res = trail::testing::run_modes(spec, {Mode::kFull, Mode::kFixed});
    const auto& full = res.get(Mode::kFull).run;
    CHECK(ceiling_windows(full) >= 30);
    CHECK(count_notes(full.notes, kNote) == 1);
    CHECK(count_notes(res.get(Mode::kFixed).run.notes, kNote) == 0);
    CHECK(full.counters.scans_failed == 0);
    // summary.json carries it
    CHECK(trail::estimator::summary_json(full).find(kNote) != std::string::npos);
  }
  SECTION("airfield with gamma_max 10: capped, no note") {
    spec.scene = "airfield";
    trail::estimator::Options o;
    o.gamma_max = 10.0;
    const auto res = trail::testing::run_modes(spec, {Mode::kFull}, o);
    const auto& full = res.get(Mode::kFull).run;
    CHECK(ceiling_windows(full) == 0);
    CHECK(count_notes(full.notes, kNote) == 0);
  }
  SECTION("tunnel (d = 1, gamma ~6): no note") {
    spec.scene = "tunnel";
    const auto res = trail::testing::run_modes(spec, {Mode::kFull});
    CHECK(count_notes(res.get(Mode::kFull).run.notes, kNote) == 0);
  }
}

namespace {

// The rotation error accumulated from the first pose to the last [deg]: the estimate's
// rotation increment against the ground truth's over the same interval.
double rotation_drift_deg(const trail::testing::SimResult& res, const trail::estimator::RunRecord& run) {
  const auto poses = trail::estimator::result_poses(run.results);
  REQUIRE(poses.size() >= 2);
  auto gt_at = [&](double t) {
    const auto it = std::min_element(res.gt.begin(), res.gt.end(), [&](const auto& a, const auto& b) {
      return std::abs(a.t - t) < std::abs(b.t - t);
    });
    return it->T_W_I.R;
  };
  const Eigen::Matrix3d d_est = poses.front().T_W_I.R.transpose() * poses.back().T_W_I.R;
  const Eigen::Matrix3d d_gt = gt_at(poses.front().t).transpose() * gt_at(poses.back().t);
  return Eigen::AngleAxisd(d_est.transpose() * d_gt).angle() * 180.0 / M_PI;
}

}  // namespace

TEST_CASE("gamma near its ceiling: a still start's gyro bias keeps the yaw rate", "[estimator][startup]") {
  // On ground alone nothing in a window sees yaw but the gyro; with gamma ~1000 the Doppler's
  // fit pulled b_g by ~0.02 rad/s at the start of motion when b_g's prior was the loose
  // not-still one (0.01 rad/s): ~1 deg/s of yaw drift. The still period measures b_g to ~2e-4.
  trail::testing::SimSpec spec;
  spec.scene = "airfield";
  spec.duration_s = 8.0;
  spec.seed = 3;
  spec.points = 20000;
  SECTION("prior from the still period (default): the yaw holds") {
    const auto res = trail::testing::run_modes(spec, {Mode::kFull});
    const auto& full = res.get(Mode::kFull).run;
    trail::testing::check_complete(full);
    CHECK(rotation_drift_deg(res, full) < 1.0);
  }
  SECTION("the loose prior (floor raised to 0.01 rad/s): the yaw drifts") {
    trail::estimator::Options o;
    o.gyro_bias_still_sigma_min = 0.01;
    const auto res = trail::testing::run_modes(spec, {Mode::kFull}, o);
    CHECK(rotation_drift_deg(res, res.get(Mode::kFull).run) > 3.0);
  }
}

TEST_CASE("summary.json lists the run's notes as escaped JSON strings", "[estimator][pipeline]") {
  trail::estimator::RunRecord run;
  CHECK(trail::estimator::summary_json(run).find("\"notes\": [],") != std::string::npos);
  run.notes = {"plain", "a \"quoted\" back\\slash\nnew line"};
  const std::string js = trail::estimator::summary_json(run);
  CHECK(js.find("\"notes\": [\"plain\", \"a \\\"quoted\\\" back\\\\slash\\u000anew line\"],") !=
        std::string::npos);
}
