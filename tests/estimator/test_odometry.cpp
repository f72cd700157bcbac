// End-to-end odometry on short simulated sequences: the pipeline runs, start-up is detected,
// standstill reads as zero velocity, bad samples are rejected and the run goes on.
#include <catch2/catch.hpp>
#include <cmath>
#include <limits>

#include "estimator/pipeline.hpp"
#include "sensors/simulator.hpp"

using namespace trail;

namespace {

struct SimRun {
  estimator::RunRecord run;
  std::vector<sensors::StampedPose> gt;
};

SimRun run_sim(const std::string& scene_name, double duration_s, estimator::Mode mode,
               bool inject_nan_imu) {
  sensors::Scene scene;
  std::string err;
  REQUIRE(sensors::load_scene(scene_name, &scene, &err));
  sensors::SimOptions so;
  so.seed = 3;
  so.duration_s = duration_s;
  so.lidar_points_per_scan = 4000;
  sensors::Simulator sim(scene, so);
  estimator::Options o;
  o.mode = mode;
  estimator::Estimator est(o, sim.calibration());
  SimRun out;
  std::vector<std::vector<estimator::ScanResult>> res;
  sensors::SimChunk ch;
  while (sim.next(&ch)) {
    estimator::InputChunk in;
    in.imu = ch.imu;
    if (inject_nan_imu && ch.index == 25 && !in.imu.empty())
      in.imu[3].acc.x() = std::numeric_limits<double>::quiet_NaN();
    in.radar = ch.radar;
    in.has_scan = true;
    in.scan = ch.scan;
    estimator::feed_chunk(in, {&est}, &res, &out.run.rejections);
  }
  for (auto& r : est.finish()) res[0].push_back(r);
  out.run.results = res[0];
  out.run.counters = est.counters();
  out.gt = sim.ground_truth(200.0);
  return out;
}

}  // namespace

TEST_CASE("odometry: a short tunnel run yields a pose or a reason for every scan",
          "[odometry]") {
  const SimRun s = run_sim("tunnel", 3.5, estimator::Mode::kFull, false);
  REQUIRE(s.run.results.size() == 35);
  int poses = 0;
  for (const auto& r : s.run.results) {
    CHECK_FALSE(r.diag.status.empty());
    if (r.has_pose) {
      ++poses;
      CHECK(r.T_W_I.t.allFinite());
    } else {
      CHECK(r.diag.status == "startup");  // only start-up scans may lack a pose
    }
  }
  CHECK(poses >= 20);
  CHECK(s.run.counters.scans_failed == 0);
  // The robot stands still for 2 s: the estimate must read as still too.
  for (const auto& r : s.run.results)
    if (r.has_pose && r.t < 1.9) CHECK(r.v_W.norm() < 0.1);
  // Radar detections are used once running.
  int with_radar = 0;
  for (const auto& r : s.run.results) with_radar += r.diag.radar_inliers > 0;
  CHECK(with_radar >= 20);
  const auto m = estimator::evaluate_trajectory(s.gt, estimator::result_poses(s.run.results));
  REQUIRE(m.ok);
  CHECK(m.ate_rmse_m < 0.10);
}

TEST_CASE("odometry: a NaN IMU sample is rejected with a message and the run completes",
          "[odometry]") {
  const SimRun s = run_sim("tunnel", 3.0, estimator::Mode::kFull, true);
  CHECK(s.run.counters.imu_rejected == 1);
  REQUIRE_FALSE(s.run.rejections.empty());
  CHECK(s.run.rejections.front().find("non-finite") != std::string::npos);
  CHECK(s.run.results.size() == 30);
  CHECK(s.run.counters.scans_failed == 0);
}
