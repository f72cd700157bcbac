// Degraded input on simulated sequences (issue: odometry, robustness): each run completes,
// the diagnostics say what happened, and the estimate stays bounded. The dropouts, radar
// outliers, duplicated and reordered messages are in the fault matrix
// (test_fault_matrix.cpp), which shares one clean run between them.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "sim_run.hpp"

using namespace trail;
using estimator::Mode;
using testing::run_modes;
using testing::SimSpec;

namespace {
/// The run's notes that begin with `head`.
std::vector<std::string> notes_starting(const estimator::RunRecord& run, const std::string& head) {
  std::vector<std::string> out;
  for (const auto& n : run.notes)
    if (n.rfind(head, 0) == 0) out.push_back(n);
  return out;
}

/// An accelerometer fault: the chunk's samples in [t0, t1) read k times the truth.
void scale_accel(estimator::InputChunk& in, double t0, double t1, double k) {
  for (auto& s : in.imu)
    if (s.t >= t0 && s.t < t1) s.acc *= k;
}

void scale_gyro(estimator::InputChunk& in, double t0, double t1, double k) {
  for (auto& s : in.imu)
    if (s.t >= t0 && s.t < t1) s.gyro *= k;
}

/// The IMU spike screen off (Options::accel_spike_mps2, gyro_spike_rads): it holds the x10
/// faults below, so the tests of what comes after a fault it misses (the divergence watch,
/// the velocity reset) run without it.
estimator::Options unscreened() {
  estimator::Options o;
  o.accel_spike_mps2 = 0.0;
  o.gyro_spike_rads = 0.0;
  return o;
}

/// The errors-in-variables Doppler correction (Options::doppler_los_sigma_*) at an elevation
/// sigma of el_deg and the simulator's 1 deg in azimuth.
estimator::Options with_los_noise(double el_deg) {
  estimator::Options o;
  o.doppler_los_sigma_el_rad = el_deg * M_PI / 180.0;
  o.doppler_los_sigma_az_rad = 1.0 * M_PI / 180.0;
  return o;
}
}  // namespace

TEST_CASE("faults: an IMU sample going back in time is rejected and the run goes on",
          "[odometry][faults]") {
  SimSpec spec;
  spec.duration_s = 6.0;
  spec.tamper = [](estimator::InputChunk& in, std::int64_t index) {
    if (index == 40 && in.imu.size() > 4) {
      auto s = in.imu[2];
      s.t -= 0.5;
      in.imu.insert(in.imu.begin() + 3, s);
    }
  };
  const auto res = run_modes(spec, {Mode::kFull});
  const auto& run = res.get(Mode::kFull).run;
  testing::check_complete(run);
  CHECK(run.counters.imu_rejected == 1);
  REQUIRE(run.rejections.size() == 1);
  CHECK(run.rejections.front().find("not after") != std::string::npos);
  CHECK(run.results.size() == 60);
}

TEST_CASE("odometry: in a bare tube LIO drifts along the axis and the radar modes do not",
          "[odometry][accuracy]") {
  SimSpec spec;
  spec.scene = std::string(TRAIL_SOURCE_DIR) + "/tests/estimator/data/bare_tube.yaml";
  spec.duration_s = 20.0;
  spec.seed = 2;
  const auto res = run_modes(spec, {Mode::kLio, Mode::kFixed, Mode::kFull});
  for (const auto& m : res.runs) {
    testing::check_complete(m.run);
    REQUIRE(m.metrics.ok);
  }
  const double lio = res.get(Mode::kLio).metrics.ate_rmse_m;
  const double fixed = res.get(Mode::kFixed).metrics.ate_rmse_m;
  const double full = res.get(Mode::kFull).metrics.ate_rmse_m;
  INFO("ATE lio " << lio << " fixed " << fixed << " full " << full);
  CHECK(lio > 0.3);
  CHECK(fixed < 0.1);
  CHECK(full < 0.1);
  CHECK(full < 0.2 * lio);
  // Weak directions were diagnosed (d = 1 along the axis) and gamma raised the radar weight.
  int weak = 0;
  for (const auto& r : res.get(Mode::kFull).run.results)
    weak += r.diag.d == 1 && r.diag.gamma_applied > 1.0;
  CHECK(weak > 100);
}

TEST_CASE("odometry: in the building radar does not hurt", "[odometry][accuracy]") {
  SimSpec spec;
  spec.scene = "building";
  spec.duration_s = 15.0;
  const auto res = run_modes(spec, {Mode::kLio, Mode::kFull});
  for (const auto& m : res.runs) {
    testing::check_complete(m.run);
    REQUIRE(m.metrics.ok);
  }
  const double lio = res.get(Mode::kLio).metrics.ate_rmse_m;
  const double full = res.get(Mode::kFull).metrics.ate_rmse_m;
  INFO("ATE lio " << lio << " full " << full);
  CHECK(full <= 1.1 * lio + 0.005);
}

TEST_CASE("faults: after an accelerometer spike the radar gate re-acquires by RANSAC",
          "[odometry][faults]") {
  // 0.1 s of +15 m/s^2 on the accelerometer's x axis throws the predicted velocity far
  // outside the gate (delta_v 0.3 m/s); in the tunnel LiDAR cannot pull it back along the
  // axis, so without re-acquisition the gate would reject every later detection.
  SimSpec spec;
  spec.duration_s = 12.0;
  spec.points = 2000;
  spec.tamper = [](estimator::InputChunk& in, std::int64_t) {
    for (auto& m : in.imu)
      if (m.t >= 6.0 && m.t < 6.1) m.acc.x() += 15.0;
  };
  const auto res = run_modes(spec, {Mode::kFull});
  const auto& run = res.get(Mode::kFull);
  CHECK(run.run.counters.scans_failed == 0);
  int reacquired = 0, full_late = 0, late = 0;
  for (const auto& r : run.run.results) {
    if (r.diag.message.find("re-acquired by RANSAC") != std::string::npos) ++reacquired;
    if (r.diag.t > 9.0) {
      ++late;
      if (r.diag.window_mode == "full") ++full_late;
    }
  }
  CHECK(reacquired >= 1);
  CHECK(late > 20);
  CHECK(full_late >= late * 9 / 10);  // radar back in use
  INFO("ATE " << run.metrics.ate_rmse_m);
  CHECK(run.metrics.ate_rmse_m < 0.5);
}

TEST_CASE("odometry: on the tunnel the adaptive weighting beats fixed weights",
          "[odometry][accuracy]") {
  // The whole 62 s tunnel preset (its degenerate stretches come after the first 20 s; on a
  // 20 s cut fixed and full are within noise of each other), 4000 points per scan. Measured
  // at the time of writing: fixed 0.080 m, full 0.061 m (seed 1); the suite's 3-seed means
  // with 20k points are 0.076 / 0.047 m.
  SimSpec spec;
  spec.duration_s = 62.0;
  spec.seed = 1;
  spec.points = 4000;
  const auto res = run_modes(spec, {Mode::kFixed, Mode::kFull});
  for (const auto& m : res.runs) {
    testing::check_complete(m.run);
    REQUIRE(m.metrics.ok);
  }
  const double fixed = res.get(Mode::kFixed).metrics.ate_rmse_m;
  const double full = res.get(Mode::kFull).metrics.ate_rmse_m;
  INFO("ATE fixed " << fixed << " full " << full);
  CHECK(full < 0.85 * fixed);  // the stated margin: at least 15 % lower ATE
  CHECK(full < 0.12);          // 0.2 % of the 62 m path
}

// Options::doppler_los_sigma_*: an elevation sigma that rivals the radar's +-15 deg field
// made the full errors-in-variables correction indefinite, and the estimate ran off by
// hundreds of metres with no scan failed. Capped per frame, the run stays accurate and a
// warning says the correction was limited; the simulator's own sigmas (4 / 1 deg) need no cap.
TEST_CASE("faults: an oversized LOS-noise correction is capped, not followed off the map",
          "[odometry][faults]") {
  SimSpec spec;
  spec.scene = "building";
  spec.duration_s = 8.0;

  auto capped_note = [](const estimator::RunRecord& run) {
    return notes_starting(run, "warning: doppler_los_sigma: the errors-in-variables correction was capped").size();
  };
  const auto big = run_modes(spec, {Mode::kFull}, with_los_noise(12.0));
  const auto& run = big.get(Mode::kFull);
  testing::check_complete(run.run);
  REQUIRE(run.metrics.ok);
  INFO("ATE with sigma_el 12 deg " << run.metrics.ate_rmse_m);
  CHECK(run.metrics.ate_rmse_m < 0.02);
  CHECK(capped_note(run.run) == 1);
  const auto right = run_modes(spec, {Mode::kFull}, with_los_noise(4.0));
  CHECK(capped_note(right.get(Mode::kFull).run) == 0);
}

// An accelerometer that reads ten times the truth from 4 s on: the IMU-propagated
// prediction leaves the radar's gate and the map's reach, the windows keep (nearly) none of
// the data they have, and the run says the estimate has diverged instead of going on
// quietly. The clean run has no unfit window.
TEST_CASE("faults: a diverging estimate is reported as no longer fitting the measurements",
          "[odometry][faults]") {
  SimSpec spec;
  spec.scene = "building";
  spec.duration_s = 9.0;
  auto diverged_note = [](const estimator::RunRecord& run) {
    return notes_starting(run, "warning: the estimate no longer fits the measurements").size();
  };
  const auto clean = run_modes(spec, {Mode::kFull}, unscreened());
  CHECK(clean.get(Mode::kFull).run.counters.scans_unfit == 0);
  CHECK(diverged_note(clean.get(Mode::kFull).run) == 0);
  spec.tamper = [](estimator::InputChunk& in, std::int64_t) {
    scale_accel(in, 4.0, std::numeric_limits<double>::infinity(), 10.0);
  };
  const auto bad = run_modes(spec, {Mode::kFull}, unscreened());
  const auto& run = bad.get(Mode::kFull).run;
  INFO("unfit windows " << run.counters.scans_unfit << " of " << run.results.size());
  CHECK(run.counters.scans_unfit >= 10);
  CHECK(diverged_note(run) == 1);
  // The fault begins 2 s into the walk, before the Doppler sign check has agreed with the
  // IMU (it concludes only at the end, on the diverged estimate): a radar not yet checked is no
  // velocity to reset to (Options::velocity_reset_mps), so none is reset.
  CHECK(run.counters.velocity_resets == 0);
  CHECK(notes_starting(run, "ok: the estimate fits the measurements again").empty());
  for (const auto& r : run.results)  // the run still yields a pose per scan after start-up
    if (r.diag.status != "startup") CHECK(r.has_pose);
}

namespace {
/// The position error (estimate - truth, no alignment) of the last result before t.
Eigen::Vector3d position_error_before(const testing::SimResult& sim, const estimator::RunRecord& run, double t) {
  const estimator::ScanResult* last = nullptr;
  for (const auto& r : run.results)
    if (r.has_pose && r.t < t) last = &r;
  REQUIRE(last != nullptr);
  const sensors::StampedPose* g = &sim.gt.front();
  for (const auto& p : sim.gt)
    if (std::abs(p.t - last->t) < std::abs(g->t - last->t)) g = &p;
  return last->T_W_I.t - g->T_W_I.t;
}

/// The change of mode m's position error from before t0 to the end of the run.
Eigen::Vector3d error_change_after(const testing::SimResult& sim, Mode m, double t0) {
  const auto& run = sim.get(m).run;
  return position_error_before(sim, run, std::numeric_limits<double>::infinity()) -
         position_error_before(sim, run, t0);
}

/// The drift a fault left in mode m's run: the length of that change.
double drift_after(const testing::SimResult& sim, Mode m, double t0) { return error_change_after(sim, m, t0).norm(); }
}  // namespace

// An accelerometer that reads ten times the truth for one second (a shock, a saturated
// sensor), with the spike screen off (it holds such readings: the test after this one): the
// estimate's velocity runs tens of m/s off within the second, the radar's gate
// locks out, and the robust Doppler loss gives the re-acquired radar no pull that far off.
// Options::velocity_reset_mps resets the velocity to the radar's, from the last fully fused
// window's position, and the run tracks again; with it off the estimate never returns.
TEST_CASE("faults: a velocity lost to a 1 s accelerometer fault is reset to the radar's", "[odometry][faults]") {
  SimSpec spec;
  spec.scene = "building";
  spec.duration_s = 12.0;
  spec.tamper = [](estimator::InputChunk& in, std::int64_t) { scale_accel(in, 5.0, 6.0, 10.0); };
  auto reset_note = [](const estimator::RunRecord& run) {
    return notes_starting(run, "warning: the estimate's velocity was lost and reset to the radar's").size();
  };
  const auto with = run_modes(spec, {Mode::kFull, Mode::kRio}, unscreened());
  estimator::Options off = unscreened();
  off.velocity_reset_mps = 0.0;
  const auto without = run_modes(spec, {Mode::kFull}, off);
  // The drift the fault left: the change of the position error across it, to the end.
  auto drift = [](const testing::SimResult& sim, Mode m) { return drift_after(sim, m, 5.0); };
  const double drift_off = drift(without, Mode::kFull);
  CHECK(without.get(Mode::kFull).run.counters.velocity_resets == 0);
  CHECK(drift_off > 100.0);
  for (Mode m : {Mode::kFull, Mode::kRio}) {
    const auto& r = with.get(m);
    INFO(estimator::to_string(m) << ": drift " << drift(with, m) << " m with the reset, " << drift_off
                                 << " m without (full); resets " << r.run.counters.velocity_resets << "; ATE "
                                 << r.metrics.ate_rmse_m << " m (the fault's second included)");
    REQUIRE(r.metrics.ok);
    CHECK(r.run.counters.velocity_resets >= 1);
    CHECK(reset_note(r.run) == 1);
    CHECK(drift(with, m) < 0.5);
    // Tracking again: every window of the last 3 s fused its sensors.
    int late = 0, late_ok = 0;
    for (const auto& res : r.run.results)
      if (res.t > spec.duration_s - 3.0) {
        ++late;
        late_ok += res.diag.status == "ok" ? 1 : 0;
      }
    CHECK(late > 20);
    CHECK(late_ok == late);
    // The reset keeps the prior's gyro bias (reduce_prior_to_rotation): dropping the whole
    // prior moved b_g by 0.1 rad/s, and `rio`'s heading with it.
    const estimator::ScanResult* before = nullptr;
    for (const auto& res : r.run.results)
      if (res.has_pose && res.t < 5.0) before = &res;
    REQUIRE(before != nullptr);
    CHECK((r.run.results.back().b_g - before->b_g).lpNorm<Eigen::Infinity>() < 1e-3);
    for (const auto& res : r.run.results) CHECK_FALSE(res.diag.status == "failed");
  }
}

// After a start in motion there is no Doppler sign check (it needs a still start): the radar
// earns the reset by passing the gate in motion (50 frames with 3 in 4 detections), and the
// same one-second accelerometer fault is then recovered from.
TEST_CASE("faults: after a start in motion the reset waits for the radar to pass the gate, then recovers",
          "[odometry][faults]") {
  SimSpec spec;
  spec.scene = "building";
  spec.duration_s = 15.0;
  const double t_on = 3.0;  // the walk begins at 2 s: the estimator's first data are in motion
  auto moving_start = [t_on](estimator::InputChunk& in) {
    auto early_imu = [t_on](const sensors::ImuSample& s) { return s.t < t_on; };
    auto early_radar = [t_on](const sensors::RadarFrame& f) { return f.t < t_on; };
    in.imu.erase(std::remove_if(in.imu.begin(), in.imu.end(), early_imu), in.imu.end());
    in.radar.erase(std::remove_if(in.radar.begin(), in.radar.end(), early_radar), in.radar.end());
    if (in.has_scan && in.scan.t_start < t_on) in.has_scan = false;
  };
  spec.tamper = [&](estimator::InputChunk& in, std::int64_t) {
    moving_start(in);
    scale_accel(in, 10.0, 11.0, 10.0);
  };
  const auto with = run_modes(spec, {Mode::kFull}, unscreened());
  const auto& run = with.get(Mode::kFull).run;
  REQUIRE(!notes_starting(run, "radar Doppler sign not checked").empty());
  const Eigen::Vector3d e0 = position_error_before(with, run, 10.0);
  const Eigen::Vector3d e1 = position_error_before(with, run, spec.duration_s + 1.0);
  INFO("resets " << run.counters.velocity_resets << ", drift " << (e1 - e0).norm() << " m");
  CHECK(run.counters.velocity_resets >= 1);
  CHECK((e1 - e0).norm() < 0.5);
}

// A four-second accelerometer fault outlasts the divergence watch's count (10 of 20 windows
// unfit) even with the velocity resets; once a whole span of windows fits again the run says
// so, with the time it began.
TEST_CASE("faults: the divergence watch says when the estimate fits the measurements again", "[odometry][faults]") {
  SimSpec spec;
  spec.scene = "building";
  spec.duration_s = 16.0;
  spec.tamper = [](estimator::InputChunk& in, std::int64_t) { scale_accel(in, 5.0, 9.0, 10.0); };
  const auto sim = run_modes(spec, {Mode::kFull}, unscreened());
  const auto& run = sim.get(Mode::kFull).run;
  const auto diverged = notes_starting(run, "warning: the estimate no longer fits the measurements");
  const auto again = notes_starting(run, "ok: the estimate fits the measurements again");
  INFO("resets " << run.counters.velocity_resets << ", unfit " << run.counters.scans_unfit);
  CHECK(run.counters.velocity_resets >= 1);
  REQUIRE(diverged.size() == 1);
  REQUIRE(again.size() == 1);
  // "... the 20 windows from t = T s kept their data": T after the fault ended.
  const std::size_t at = again.front().find("from t = ");
  REQUIRE(at != std::string::npos);
  const double t_again = std::stod(again.front().substr(at + 9));
  CHECK(t_again > 9.0);
  CHECK(t_again < spec.duration_s - 2.0);
}


// IMU glitches: single readings far off (a corrupted sample, a bus error) used to end `lio`
// kilometres away and cost `full` and `rio` a velocity reset. The spike screen
// (Options::accel_spike_mps2, gyro_spike_rads) holds such a window's readings at the solved
// motion and bridges it like an IMU gap: the drift stays at the clean run's level.
TEST_CASE("faults: IMU spikes are held at the solved motion and bridged like a gap", "[odometry][faults]") {
  SimSpec spec;
  spec.scene = "building";
  spec.duration_s = 12.0;
  // The IMU runs at 200 Hz: one accelerometer reading at 5 s, five gyro readings from 7 s.
  spec.tamper = [](estimator::InputChunk& in, std::int64_t) {
    for (auto& s : in.imu) {
      if (s.t >= 5.0 && s.t < 5.004) s.acc = Eigen::Vector3d::Constant(3000.0);  // ~300 g per axis
      if (s.t >= 7.0 && s.t < 7.024) s.gyro = Eigen::Vector3d::Constant(30.0);   // 25 ms: a 75 deg turn
    }
  };
  const std::vector<Mode> modes{Mode::kLio, Mode::kFull, Mode::kRio};
  SimSpec clean_spec = spec;
  clean_spec.tamper = nullptr;
  const auto clean = run_modes(clean_spec, modes);
  const auto screened = run_modes(spec, modes);
  const auto without = run_modes(spec, {Mode::kLio}, unscreened());
  auto drift = [](const testing::SimResult& sim, Mode m) { return drift_after(sim, m, 4.9); };
  const double lio_without = drift(without, Mode::kLio);
  CHECK(lio_without > 1.0);
  for (Mode m : modes) {
    const auto& run = screened.get(m).run;
    INFO(estimator::to_string(m) << ": drift " << drift(screened, m) << " m screened, " << drift(clean, m)
                                 << " m clean; lio unscreened " << lio_without << " m");
    // A spike holds its own readings only.
    CHECK(run.counters.accel_held == 1);
    CHECK(run.counters.gyro_held == 5);
    CHECK(run.counters.velocity_resets == 0);
    const auto held_notes = notes_starting(run, "warning: IMU readings far from the others around them");
    REQUIRE(held_notes.size() == 1);
    CHECK(held_notes.front().find("accelerometer 1 (from t = 5.00 s") != std::string::npos);
    CHECK(held_notes.front().find("gyro 5 (from t = 7.00 s") != std::string::npos);
    int held_windows = 0;
    for (const auto& r : run.results) {
      if (r.diag.message.find("accelerometer held (1 of") != std::string::npos) {
        ++held_windows;
        CHECK(r.diag.accel_held == 1);
        CHECK(r.diag.accel_dev_max > 1000.0);
        CHECK(std::abs(r.t - 5.05) < 0.1);
      }
      if (r.diag.message.find("gyro held (") != std::string::npos) {
        ++held_windows;
        CHECK(r.diag.gyro_dev_max > 30.0);
        CHECK(std::abs(r.t - 7.05) < 0.1);
      }
      CHECK_FALSE(r.diag.status == "failed");
    }
    CHECK(held_windows >= 2);
    CHECK(drift(screened, m) < drift(clean, m) + (m == Mode::kRio ? 0.15 : 0.01));
  }
  // The clean run: nothing held (check_complete), readings well inside the thresholds.
  for (Mode m : modes) {
    testing::check_complete(clean.get(m).run);
    for (const auto& r : clean.get(m).run.results) {
      CHECK(r.diag.accel_dev_max < 0.8 * estimator::Options{}.accel_spike_mps2);
      CHECK(r.diag.gyro_dev_max < 0.3 * estimator::Options{}.gyro_spike_rads);
      CHECK(r.diag.gyro_spread < 0.6 * estimator::Options{}.gyro_scale_spread_rads);
    }
  }
}

// A lasting accelerometer fault (x10 for one second) in `lio`, which has no radar to reset
// the velocity to: the screen holds every window of it and the LiDAR carries the motion.
TEST_CASE("faults: a 1 s accelerometer fault in lio is held and the LiDAR carries the motion", "[odometry][faults]") {
  SimSpec spec;
  spec.scene = "building";
  spec.duration_s = 12.0;
  spec.tamper = [](estimator::InputChunk& in, std::int64_t) { scale_accel(in, 5.0, 6.0, 10.0); };
  const auto screened = run_modes(spec, {Mode::kLio});
  const auto without = run_modes(spec, {Mode::kLio}, unscreened());
  auto drift = [](const testing::SimResult& sim) { return drift_after(sim, Mode::kLio, 5.0); };
  const auto& run = screened.get(Mode::kLio).run;
  INFO("drift " << drift(screened) << " m screened, " << drift(without) << " m without; held "
                << run.counters.accel_held);
  CHECK(drift(without) > 100.0);
  CHECK(drift(screened) < 0.05);
  CHECK(run.counters.accel_held >= 150);  // the second's 200 readings, less its first window's
  CHECK(run.counters.gyro_held == 0);
  for (const auto& r : run.results) CHECK_FALSE(r.diag.status == "failed");
}

// A gyro scale fault at walking rates (x10 of ~0.2 rad/s for one second) stays within
// gyro_spike_rads of the window's median; its spread gives it away, and the LiDAR carries the
// rotation while the gyro is held (in the tunnel: unheld, the LiDAR cannot take back the
// turn the fault put in along its weak axis).
TEST_CASE("faults: a 1 s gyro scale fault in lio is held by its spread", "[odometry][faults]") {
  SimSpec spec;
  spec.scene = "tunnel";
  spec.seed = 1;
  spec.duration_s = 20.0;
  SimSpec clean_spec = spec;
  spec.tamper = [](estimator::InputChunk& in, std::int64_t) { scale_gyro(in, 8.0, 9.0, 10.0); };
  estimator::Options no_spread;
  no_spread.gyro_scale_spread_rads = 0.0;
  const auto clean = run_modes(clean_spec, {Mode::kLio});
  const auto screened = run_modes(spec, {Mode::kLio});
  const auto without = run_modes(spec, {Mode::kLio}, no_spread);
  auto drift = [](const testing::SimResult& sim) { return drift_after(sim, Mode::kLio, 7.9); };
  const auto& run = screened.get(Mode::kLio).run;
  // Unheld, what the fault costs depends on the gait it scales (this run: 0.06 m; the same
  // fault on `simulate --scene tunnel --seed 1` data: 8.1 m by the end, README).
  INFO("drift " << drift(screened) << " m screened, " << drift(without) << " m without the spread check, "
                << drift(clean) << " m clean; held " << run.counters.gyro_held << " ("
                << without.get(Mode::kLio).run.counters.gyro_held << ")");
  CHECK(drift(screened) < drift(clean) + 0.05);
  CHECK(run.counters.gyro_held >= 190);  // the second's 200 readings
  CHECK(run.counters.accel_held == 0);
  CHECK(without.get(Mode::kLio).run.counters.gyro_held == 0);
  int scale_windows = 0;
  for (const auto& r : run.results) {
    if (r.diag.message.find("a scale fault?") != std::string::npos) {
      ++scale_windows;
      CHECK(r.t > 8.0);
      CHECK(r.t < 9.2);
    }
    CHECK_FALSE(r.diag.status == "failed");
  }
  CHECK(scale_windows >= 9);
}

// A flaky bus: one corrupted accelerometer reading in every 0.1 s chunk for 5 s. Each is held
// alone (a quarter of a window's readings would hold them all), so the IMU stays in use.
TEST_CASE("faults: a glitch in every chunk is held reading by reading", "[odometry][faults]") {
  SimSpec spec;
  spec.scene = "building";
  spec.duration_s = 12.0;
  spec.tamper = [](estimator::InputChunk& in, std::int64_t) {
    for (auto& s : in.imu)
      if (s.t >= 5.0 && s.t < 10.0) {
        s.acc = Eigen::Vector3d(-400.0, 250.0, 1000.0);
        break;  // the chunk's first reading in the span
      }
  };
  const auto screened = run_modes(spec, {Mode::kLio});
  const auto without = run_modes(spec, {Mode::kLio}, unscreened());
  auto drift_of = [](const testing::SimResult& sim) { return drift_after(sim, Mode::kLio, 4.9); };
  const auto& run = screened.get(Mode::kLio).run;
  const double drift = drift_of(screened);
  INFO("drift " << drift << " m (" << drift_of(without) << " m unscreened), held " << run.counters.accel_held);
  CHECK(drift_of(without) > 1.0);
  CHECK(run.counters.accel_held >= 40);
  CHECK(run.counters.accel_held <= 60);  // one per chunk, not whole windows
  CHECK(drift < 0.02);
}

// A glitch in the still period, before any motion is solved: held at the start-up span's
// median, so the start is still detected (the gravity and the gyro bias from it); unscreened,
// the one reading reads as motion (a start "not still", roll and pitch from a mean it skews).
TEST_CASE("faults: a glitch in the still period does not spoil the start-up", "[odometry][faults]") {
  SimSpec spec;
  spec.scene = "building";
  spec.duration_s = 8.0;
  spec.tamper = [](estimator::InputChunk& in, std::int64_t) {
    for (auto& s : in.imu)
      if (s.t >= 0.5 && s.t < 0.504) s.acc = Eigen::Vector3d::Constant(3000.0);
  };
  const auto screened = run_modes(spec, {Mode::kLio});
  const auto without = run_modes(spec, {Mode::kLio}, unscreened());
  const auto& run = screened.get(Mode::kLio);
  INFO("ATE " << run.metrics.ate_rmse_m << " m screened, " << without.get(Mode::kLio).metrics.ate_rmse_m
              << " m without");
  CHECK(notes_starting(run.run, "start-up: platform not still").empty());
  CHECK_FALSE(notes_starting(without.get(Mode::kLio).run, "start-up: platform not still").empty());
  CHECK(run.run.counters.accel_held == 1);
  CHECK(run.metrics.ate_rmse_m < 0.02);
  CHECK(without.get(Mode::kLio).metrics.ate_rmse_m > 4.0 * run.metrics.ate_rmse_m);
}

// Thresholds below the platform's own motion (20 m/s^2 against the gait's footfalls of up to
// 44): readings are held in many windows, which costs little, and the note says to raise them.
TEST_CASE("faults: a spike threshold below the platform's motion is named in the notes", "[odometry][faults]") {
  SimSpec spec;
  spec.scene = "building";
  spec.duration_s = 8.0;
  estimator::Options low;
  low.accel_spike_mps2 = 10.0;
  const auto clean = run_modes(spec, {Mode::kFull});
  const auto held = run_modes(spec, {Mode::kFull}, low);
  const auto& run = held.get(Mode::kFull);
  INFO("ATE " << run.metrics.ate_rmse_m << " m held, " << clean.get(Mode::kFull).metrics.ate_rmse_m << " m default");
  CHECK(clean.get(Mode::kFull).run.counters.accel_held == 0);
  CHECK(run.run.counters.accel_held > 50);
  const auto notes = notes_starting(run.run, "warning: IMU readings far from the others around them");
  REQUIRE(notes.size() == 1);
  CHECK(notes.front().find("Held in over 1 window in 20") != std::string::npos);
  CHECK(run.metrics.ate_rmse_m < 3.0 * clean.get(Mode::kFull).metrics.ate_rmse_m);
  for (const auto& r : run.run.results) CHECK_FALSE(r.diag.status == "failed");
}

// `rio` holds its vertical velocity with the Doppler alone, and the radar's elevation noise
// biases the Doppler's fit of it (errors in variables): without the gait, which hides it
// otherwise, the estimate sinks steadily. The correction at the simulator's own sigmas (4 / 1
// deg) takes the drift out. Default off (one option set in every mode): this pins what it is for.
TEST_CASE("rio: the errors-in-variables correction takes out the vertical drift of the radar's angle noise",
          "[odometry]") {
  SimSpec spec;
  spec.scene = "building";
  spec.duration_s = 25.0;
  spec.gait = false;
  const auto plain = run_modes(spec, {Mode::kRio});
  const auto corrected = run_modes(spec, {Mode::kRio}, with_los_noise(4.0));
  const double z_plain = error_change_after(plain, Mode::kRio, 5.0).z();
  const double z_eiv = error_change_after(corrected, Mode::kRio, 5.0).z();
  const double ate_plain = plain.get(Mode::kRio).metrics.ate_rmse_m;
  const double ate_eiv = corrected.get(Mode::kRio).metrics.ate_rmse_m;
  INFO("vertical drift from 5 s to the end " << z_plain << " m, corrected " << z_eiv << " m; ATE " << ate_plain
                                             << " -> " << ate_eiv << " m");
  CHECK(z_plain < -0.3);
  CHECK(std::abs(z_eiv) < 0.35 * std::abs(z_plain));  // -1.12 -> +0.26 m
  CHECK(ate_eiv < 0.6 * ate_plain);  // 0.105 -> 0.046 m
}

// An IMU that stops for 3 s in `rio`, where nothing but the IMU levels the estimate: the gap is
// bridged with the mean reading of the half second before it, which the IMU buffer keeps for
// as long as the gap lasts. (When the buffer let those readings go, the last one was held:
// mid-swing of the gait, it tilted the estimate 30 deg by the gap's end, 8 velocity resets
// followed and the tilt took 40 s to come back.) With the vertical prior
// (imu_gap_velocity_sigma, off by default) the bridge stays level too.
TEST_CASE("faults: a 3 s IMU gap in rio is bridged level", "[odometry][faults]") {
  SimSpec spec;
  spec.scene = "building";
  spec.duration_s = 12.0;
  spec.tamper = [](estimator::InputChunk& in, std::int64_t) {
    auto in_gap = [](const sensors::ImuSample& s) { return s.t >= 5.0 && s.t < 8.0; };
    in.imu.erase(std::remove_if(in.imu.begin(), in.imu.end(), in_gap), in.imu.end());
  };
  const auto sim = run_modes(spec, {Mode::kRio});
  const auto& run = sim.get(Mode::kRio).run;
  // The angle between the estimate's and the truth's body z axes: roll and pitch error.
  double tilt_max = 0.0;
  for (const auto& r : run.results) {
    if (!r.has_pose) continue;
    const sensors::StampedPose* g = &sim.gt.front();
    for (const auto& p : sim.gt)
      if (std::abs(p.t - r.t) < std::abs(g->t - r.t)) g = &p;
    const double c = (r.T_W_I.R.col(2)).dot(g->T_W_I.R.col(2));
    tilt_max = std::max(tilt_max, std::acos(std::clamp(c, -1.0, 1.0)));
  }
  estimator::Options velocity_prior;
  velocity_prior.imu_gap_velocity_sigma = 0.2;
  const auto sim_vp = run_modes(spec, {Mode::kRio}, velocity_prior);
  const double drift = drift_after(sim, Mode::kRio, 4.9), drift_vp = drift_after(sim_vp, Mode::kRio, 4.9);
  INFO("tilt up to " << tilt_max * 180.0 / 3.14159265 << " deg; drift " << drift << " m (" << drift_vp
                     << " with the vertical prior); resets " << run.counters.velocity_resets);
  CHECK(tilt_max < 6.0 * 3.14159265 / 180.0);  // 43 deg when the mean was lost
  CHECK(run.counters.velocity_resets == 0);
  CHECK(drift < 1.0);
  CHECK(drift_vp < 1.0);
  CHECK(sim_vp.get(Mode::kRio).run.counters.velocity_resets == 0);
  int bridged = 0;
  for (const auto& r : run.results) {
    if (r.diag.message.find("IMU gap of") != std::string::npos) ++bridged;
    CHECK_FALSE(r.diag.status == "failed");
  }
  CHECK(bridged >= 25);
}
