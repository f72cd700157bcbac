// Misconfigured input (README "Input checks"): a unit, clock or time-base error is named in
// the run's notes (and, for the LiDAR, in each affected window's message) while the run goes
// on; the same stream without the error says nothing. Each case streams a short simulated
// scene through one helper that lets it tamper with every chunk.
#include <catch2/catch.hpp>

#include <cmath>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "estimator/estimator.hpp"
#include "sensors/simulator.hpp"

using namespace trail;

namespace {

struct Streamed {
  std::vector<estimator::ScanResult> results;  ///< process() and finish(), in order
  std::vector<std::string> notes;
  estimator::RunCounters counters;

  /// Notes containing `text`.
  int notes_with(const std::string& text) const {
    int n = 0;
    for (const auto& s : notes) n += s.find(text) != std::string::npos ? 1 : 0;
    return n;
  }
  std::string note_with(const std::string& text) const {
    for (const auto& s : notes)
      if (s.find(text) != std::string::npos) return s;
    return {};
  }
};

/// Streams `scene` (seed, duration, points per scan) chunk by chunk into an Estimator with the
/// simulator's calibration (edited by calib_edit), each chunk first passed to tamper; then
/// finish().
Streamed stream(const std::string& scene_name, unsigned seed, double duration_s, int points,
                const std::function<void(sensors::SimChunk*)>& tamper,
                const std::function<void(sensors::Calibration*)>& calib_edit = {}) {
  sensors::Scene scene;
  std::string err;
  REQUIRE(sensors::load_scene(scene_name, &scene, &err));
  sensors::SimOptions so;
  so.seed = seed;
  so.duration_s = duration_s;
  so.lidar_points_per_scan = points;
  sensors::Simulator sim(scene, so);
  sensors::Calibration calib = sim.calibration();
  if (calib_edit) calib_edit(&calib);
  estimator::Estimator est(estimator::Options{}, calib);
  Streamed out;
  sensors::SimChunk ch;
  while (sim.next(&ch)) {
    if (tamper) tamper(&ch);
    for (auto& f : ch.radar) est.add_radar(std::move(f));
    for (const auto& s : ch.imu) est.add_imu(s);
    est.add_lidar(std::move(ch.scan));
    for (auto& r : est.process()) out.results.push_back(std::move(r));
  }
  for (auto& r : est.finish()) out.results.push_back(std::move(r));
  out.notes = est.notes();
  out.counters = est.counters();
  return out;
}

}  // namespace

TEST_CASE("input checks: point times relative to the scan start are named while they last", "[estimator]") {
  // Every point lies outside its window: radar-inertial windows that say why, one note; the
  // LiDAR is used again once the times are absolute (from 4 s).
  const Streamed r = stream("tunnel", 6, 5.0, 2000, [](sensors::SimChunk* ch) {
    if (ch->t_end <= 4.0)
      for (auto& p : ch->scan.points) p.t -= ch->scan.t_start;
  });
  int named = 0, named_late = 0, lidar_used_late = 0;
  for (const auto& w : r.results) {
    if (!w.has_pose) continue;
    CHECK(w.diag.status != "failed");
    const bool says = w.diag.message.find("LiDAR points have times outside the window") != std::string::npos;
    if (w.t <= 4.0 && w.diag.status != "startup" && says) ++named;
    if (w.t > 4.0 + 1e-9 && says) ++named_late;
    if (w.t > 4.2 && w.diag.plane_matches > 0) ++lidar_used_late;
  }
  CHECK(named >= 15);  // every post-start-up window until 4 s
  CHECK(named_late == 0);
  CHECK(lidar_used_late > 0);
  CHECK(r.notes_with("relative to the scan start") == 1);
}

TEST_CASE("input checks: an accelerometer in g or off scale is named at start-up", "[estimator]") {
  auto run = [](double acc_scale) {
    return stream("tunnel", 8, 3.0, 2000, [acc_scale](sensors::SimChunk* ch) {
      for (auto& s : ch->imu) s.acc *= acc_scale;
    });
  };
  const Streamed in_g = run(1.0 / 9.80665);
  CHECK(in_g.notes_with("the still accelerometer reads") == 1);
  CHECK(in_g.note_with("the still accelerometer reads").find("in g") != std::string::npos);
  CHECK(in_g.counters.scans_processed > 10);  // the run goes on
  CHECK(run(1.2).note_with("the still accelerometer reads").find("unit or scale") != std::string::npos);
  CHECK(run(1.0).notes_with("the still accelerometer reads") == 0);
}

TEST_CASE("input checks: a gyro in deg/s is named at start-up", "[estimator]") {
  // In deg/s the still gyro's noise reads 57x its calibration: the start-up then calls the
  // platform moving and the run goes wrong, so the note must say why.
  auto run = [](double gyro_scale) {
    return stream("tunnel", 11, 2.0, 500, [gyro_scale](sensors::SimChunk* ch) {
      for (auto& s : ch->imu) s.gyro *= gyro_scale;
    });
  };
  const Streamed deg = run(180.0 / M_PI);
  CHECK(deg.notes_with("its calibrated white noise") == 1);
  CHECK(deg.note_with("its calibrated white noise").find("deg/s") != std::string::npos);
  CHECK(run(1.0).notes_with("its calibrated white noise") == 0);
}

TEST_CASE("input checks: an IMU rate other than the calibration's is named at start-up", "[estimator]") {
  auto run = [](double calib_rate_hz) {  // the simulator's IMU runs at 200 Hz
    return stream("tunnel", 14, 2.0, 500, {}, [calib_rate_hz](sensors::Calibration* c) {
      if (calib_rate_hz > 0) c->imu_rate_hz = calib_rate_hz;
    });
  };
  CHECK(run(100.0).notes_with("samples/s, the calibration says") == 1);
  CHECK(run(400.0).notes_with("samples/s, the calibration says") == 1);
  CHECK(run(0.0).notes_with("samples/s, the calibration says") == 0);
}

TEST_CASE("input checks: radar stamps on another clock are named when the run ends", "[estimator]") {
  // Every frame far from every window: each window runs without radar, and finish() says
  // why. No radar at all, or a correct clock, says nothing.
  auto run = [](double offset_s, bool radar_on) {
    return stream("tunnel", 9, 3.0, 2000, [=](sensors::SimChunk* ch) {
      if (!radar_on) ch->radar.clear();
      for (auto& f : ch->radar) f.t += offset_s;
    });
  };
  const Streamed late = run(500.0, true), early = run(-500.0, true), ok = run(0.0, true);
  CHECK(late.notes_with("different clocks") == 1);
  CHECK(late.counters.radar_frames_used == 0);
  CHECK(early.notes_with("different clocks") == 1);
  CHECK(early.counters.radar_frames_used == 0);
  CHECK(ok.notes_with("different clocks") == 0);
  CHECK(ok.counters.radar_frames_used > 10);
  CHECK(run(0.0, false).notes_with("different clocks") == 0);
}

TEST_CASE("input checks: LiDAR stamps on another clock are named, while waiting and when the run ends",
          "[estimator]") {
  auto run = [](double offset_s) {  // 12 s: 120 scans, more than the 100 that may wait
    return stream("tunnel", 10, 12.0, 500, [offset_s](sensors::SimChunk* ch) {
      ch->scan.t_start += offset_s;
      ch->scan.t_end += offset_s;
      for (auto& p : ch->scan.points) p.t += offset_s;
    });
  };
  auto poses = [](const Streamed& s) {
    int n = 0;
    for (const auto& r : s.results) n += r.has_pose ? 1 : 0;
    return n;
  };
  const Streamed off = run(1000.0), ok = run(0.0);
  CHECK(off.notes_with("LiDAR scans are waiting for IMU data") == 1);
  CHECK(off.notes_with("no LiDAR scan was processed") == 1);
  CHECK(off.note_with("no LiDAR scan was processed").find("different clocks?") != std::string::npos);
  CHECK(poses(off) == 0);
  CHECK(ok.notes_with("LiDAR scans are waiting for IMU data") == 0);
  CHECK(ok.notes_with("no LiDAR scan was processed") == 0);
  CHECK(poses(ok) > 100);
}

TEST_CASE("input checks: LiDAR points in millimetres are named; the run goes on radar-inertial", "[estimator]") {
  const Streamed r = stream("tunnel", 12, 3.0, 1000, [](sensors::SimChunk* ch) {
    for (auto& p : ch->scan.points) p.p_L *= 1000.0f;
  });
  int named = 0, failed = 0, windows = 0;
  for (const auto& w : r.results) {
    if (!w.has_pose || w.diag.status == "startup") continue;
    ++windows;
    failed += w.diag.status == "failed" ? 1 : 0;
    named += w.diag.message.find("outside the range crop") != std::string::npos ? 1 : 0;
  }
  CHECK(windows > 10);
  CHECK(failed == 0);
  CHECK(named == windows);
  CHECK(r.notes_with("millimetres") == 1);
}

TEST_CASE("input checks: radar Doppler in km/h is named once the sign check has run", "[estimator]") {
  // A scaled Doppler passes the sign check (its direction is right), then fails the velocity
  // gate; its scale against the estimated velocity names it.
  auto run = [](double doppler_scale) {
    return stream("building", 13, 9.0, 2000, [doppler_scale](sensors::SimChunk* ch) {
      for (auto& f : ch->radar)
        for (auto& d : f.detections) d.doppler *= doppler_scale;
    });
  };
  CHECK(run(3.6).note_with("radar Doppler magnitudes are").find("Doppler unit or scale") != std::string::npos);
  CHECK(run(1.0).notes_with("radar Doppler magnitudes are") == 0);
}
