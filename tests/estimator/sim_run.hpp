#pragma once
// Test support: simulate a scene once, optionally inject faults, and run several estimator
// modes on the same stream.
#include <catch2/catch.hpp>

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "estimator/pipeline.hpp"
#include "sensors/faults.hpp"
#include "sensors/simulator.hpp"

namespace trail::testing {

struct SimSpec {
  std::string scene = "tunnel";  ///< preset name or YAML path
  double duration_s = 10.0;
  std::uint64_t seed = 3;
  int points = 4000;
  bool clean = false;  ///< no noise, biases, outliers, ghosts or moving objects
  bool gait = true;    ///< false: the path without the legged gait (TrajectoryOptions::without_gait)
  sensors::FaultPlan faults;
  /// Mutates each chunk after fault injection (e.g. a time going backwards).
  std::function<void(estimator::InputChunk&, std::int64_t index)> tamper;
  /// Edits the calibration the estimators get (the simulator keeps its own).
  std::function<void(sensors::Calibration&)> calibration_edit;
};

struct ModeRun {
  estimator::Mode mode;
  estimator::RunRecord run;
  estimator::TrajectoryMetrics metrics;
};

struct SimResult {
  std::vector<ModeRun> runs;
  sensors::FaultCounts faults;
  std::vector<sensors::StampedPose> gt;
  const ModeRun& get(estimator::Mode m) const {
    for (const auto& r : runs)
      if (r.mode == m) return r;
    FAIL("mode not run");
    return runs.front();
  }
};

inline SimResult run_modes(const SimSpec& spec, const std::vector<estimator::Mode>& modes,
                           estimator::Options base = {}) {
  sensors::Scene scene;
  std::string err;
  REQUIRE(sensors::load_scene(spec.scene, &scene, &err));
  sensors::SimOptions so;
  so.seed = spec.seed;
  so.duration_s = spec.duration_s;
  so.lidar_points_per_scan = spec.points;
  so.clean = spec.clean;
  if (!spec.gait) so.trajectory = so.trajectory.without_gait();
  sensors::Simulator sim(scene, so);
  sensors::Calibration calib = sim.calibration();
  if (spec.calibration_edit) spec.calibration_edit(calib);
  std::vector<std::unique_ptr<estimator::Estimator>> ests;
  std::vector<estimator::Estimator*> ptrs;
  SimResult out;
  for (auto m : modes) {
    estimator::Options o = base;
    o.mode = m;
    ests.push_back(std::make_unique<estimator::Estimator>(o, calib));
    ptrs.push_back(ests.back().get());
    out.runs.push_back({m, {}, {}});
  }
  sensors::FaultInjector inject(spec.faults);
  std::vector<std::vector<estimator::ScanResult>> res(modes.size());
  std::vector<std::string> rejections;
  sensors::SimChunk ch;
  while (sim.next(&ch)) {
    const bool keep_scan = inject.apply(&ch);
    estimator::InputChunk in;
    in.imu = ch.imu;
    in.radar = ch.radar;
    in.has_scan = keep_scan;
    if (keep_scan) in.scan = ch.scan;
    if (spec.tamper) spec.tamper(in, ch.index);
    estimator::feed_chunk(in, ptrs, &res, &rejections);
  }
  out.gt = sim.ground_truth(200.0);
  for (std::size_t k = 0; k < modes.size(); ++k) {
    for (auto& r : ests[k]->finish()) res[k].push_back(r);
    auto& run = out.runs[k].run;
    run.mode = modes[k];
    run.results = res[k];
    run.counters = ests[k]->counters();
    run.notes = ests[k]->notes();
    run.rejections = rejections;
    out.runs[k].metrics = estimator::evaluate_trajectory(out.gt, estimator::result_poses(run.results));
  }
  out.faults = inject.counts();
  return out;
}

/// Every scan has a pose or is a start-up scan, and none failed.
inline void check_complete(const estimator::RunRecord& run) {
  for (const auto& r : run.results) {
    INFO("scan " << r.diag.scan_id << " t " << r.t << " status " << r.diag.status << ": "
                 << r.diag.message);
    CHECK_FALSE(r.diag.status == "failed");
    if (!r.has_pose) CHECK(r.diag.status == "startup");
    if (r.has_pose) CHECK(r.T_W_I.t.allFinite());
  }
  CHECK(run.counters.scans_failed == 0);
  // A completed run has not diverged: no divergence warning (Estimator::Impl::track_fit),
  // no velocity had to be reset to the radar's (Options::velocity_reset_mps), and no IMU
  // reading was held as a spike (Options::accel_spike_mps2, gyro_spike_rads).
  for (const auto& n : run.notes) CHECK(n.rfind("warning: the estimate no longer fits", 0) != 0);
  CHECK(run.counters.velocity_resets == 0);
  CHECK(run.counters.accel_held == 0);
  CHECK(run.counters.gyro_held == 0);
}

}  // namespace trail::testing
