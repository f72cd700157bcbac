#include <catch2/catch.hpp>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <tuple>

#include "estimator/estimator.hpp"
#include "sensors/simulator.hpp"

using namespace trail;

TEST_CASE("estimator: invalid options are rejected at construction with the field name",
          "[estimator]") {
  estimator::Options o;
  o.tau = 1.5;
  try {
    estimator::Estimator e(o, sensors::Calibration{});
    FAIL("expected std::invalid_argument");
  } catch (const std::invalid_argument& ex) {
    CHECK(std::string(ex.what()).find("tau") != std::string::npos);
  }
  estimator::Options ok;
  std::string why;
  CHECK(ok.is_valid(&why));
  // The normals' candidate voxel must split the 1 m neighbour cell 1..4 times per axis.
  for (const double v : {0.2, 1.5}) {
    estimator::Options bad;
    bad.normal_voxel_m = v;
    CHECK_FALSE(bad.is_valid(&why));
    CHECK(why.find("normal_voxel_m") != std::string::npos);
  }
}

TEST_CASE("estimator: non-finite and out-of-order input is rejected with a message",
          "[estimator]") {
  estimator::Estimator est(estimator::Options{}, sensors::Calibration{});
  sensors::ImuSample s;
  s.t = 1.0;
  s.acc = Eigen::Vector3d(0, 0, 9.81);
  CHECK(est.add_imu(s).accepted);
  s.t = 1.005;
  s.gyro.x() = std::numeric_limits<double>::quiet_NaN();
  auto st = est.add_imu(s);
  CHECK_FALSE(st.accepted);
  CHECK(st.message.find("non-finite") != std::string::npos);
  s.gyro.setZero();
  s.t = 0.9;  // time going backwards
  st = est.add_imu(s);
  CHECK_FALSE(st.accepted);
  CHECK(st.message.find("not after") != std::string::npos);
  CHECK(est.counters().imu_rejected == 2);

  sensors::LidarScan scan;
  scan.t_start = 2.0;
  scan.t_end = 1.9;
  CHECK_FALSE(est.add_lidar(scan).accepted);
  sensors::RadarFrame f;
  f.t = std::numeric_limits<double>::infinity();
  CHECK_FALSE(est.add_radar(f).accepted);
  // Nothing processed, nothing crashed.
  CHECK(est.process().empty());
}

TEST_CASE("estimator: a scan ending on an IMU tick gets its pose at that tick", "[estimator]") {
  // The simulator's IMU ticks at k / 200 s and its scans end at j / 10 s: the same instants,
  // computed separately, so about a third of the tick times fall an ulp before the scan
  // end. Fed one measurement at a time, each scan's pose must come with the IMU sample at
  // its end, not one IMU period (5 ms) later.
  sensors::Scene scene;
  std::string err;
  REQUIRE(sensors::load_scene("tunnel", &scene, &err));
  sensors::SimOptions so;
  so.seed = 5;
  so.duration_s = 5.0;
  so.lidar_points_per_scan = 2000;
  sensors::Simulator sim(scene, so);
  estimator::Estimator est(estimator::Options{}, sim.calibration());
  int on_tick = 0, late = 0, ulp_before = 0;
  auto collect = [&](double t_fed) {
    for (const auto& r : est.process()) {
      if (!r.has_pose || r.diag.status == "startup") continue;
      if (std::abs(t_fed - r.t) < 1e-9) ++on_tick;
      else ++late;
    }
  };
  sensors::SimChunk ch;
  double prev_end = -1.0;
  while (sim.next(&ch)) {
    for (auto& f : ch.radar) REQUIRE(est.add_radar(std::move(f)).accepted);
    for (const auto& s : ch.imu) {
      REQUIRE(est.add_imu(s).accepted);
      if (s.t < prev_end && prev_end - s.t < 1e-9) ++ulp_before;  // the previous scan's end tick
      collect(s.t);
    }
    REQUIRE(est.add_lidar(std::move(ch.scan)).accepted);
    collect(ch.t_end);
    prev_end = ch.t_end;
  }
  CHECK(ulp_before > 3);  // the case arises in this stream
  CHECK(on_tick > 20);
  CHECK(late == 0);
}

TEST_CASE("estimator: scans whose point times are relative to the scan start are named as such",
          "[estimator]") {
  // A driver's per-point offsets fed where absolute times are expected: every point lies
  // outside its window. The run goes on radar-inertial, each window says why, the notes say
  // it once; a correct scan afterwards is used again.
  sensors::Scene scene;
  std::string err;
  REQUIRE(sensors::load_scene("tunnel", &scene, &err));
  sensors::SimOptions so;
  so.seed = 6;
  so.duration_s = 5.0;
  so.lidar_points_per_scan = 2000;
  sensors::Simulator sim(scene, so);
  estimator::Estimator est(estimator::Options{}, sim.calibration());
  std::vector<estimator::ScanResult> out;
  sensors::SimChunk ch;
  while (sim.next(&ch)) {
    for (auto& f : ch.radar) REQUIRE(est.add_radar(std::move(f)).accepted);
    for (const auto& s : ch.imu) REQUIRE(est.add_imu(s).accepted);
    if (ch.t_end <= 4.0)  // relative point times until 4 s, absolute after
      for (auto& p : ch.scan.points) p.t -= ch.scan.t_start;
    REQUIRE(est.add_lidar(std::move(ch.scan)).accepted);
    for (auto& r : est.process()) out.push_back(std::move(r));
  }
  for (auto& r : est.finish()) out.push_back(std::move(r));
  int named = 0, named_late = 0, lidar_used_late = 0;
  for (const auto& r : out) {
    if (!r.has_pose) continue;
    CHECK(r.diag.status != "failed");
    const bool says = r.diag.message.find("LiDAR points have times outside the window") != std::string::npos;
    if (r.t <= 4.0 && r.diag.status != "startup" && says) ++named;
    if (r.t > 4.0 + 1e-9 && says) ++named_late;
    if (r.t > 4.2 && r.diag.plane_matches > 0) ++lidar_used_late;
  }
  CHECK(named >= 15);        // every post-start-up window until 4 s
  CHECK(named_late == 0);    // not once the times are right
  CHECK(lidar_used_late > 0);
  int notes = 0;
  for (const auto& n : est.notes())
    if (n.find("relative to the scan start") != std::string::npos) ++notes;
  CHECK(notes == 1);
}

TEST_CASE("estimator: an accelerometer in g is named at start-up; a correct one is not", "[estimator]") {
  sensors::Scene scene;
  std::string err;
  REQUIRE(sensors::load_scene("tunnel", &scene, &err));
  auto run = [&](double acc_scale) {
    sensors::SimOptions so;
    so.seed = 8;
    so.duration_s = 3.0;
    so.lidar_points_per_scan = 2000;
    sensors::Simulator sim(scene, so);
    estimator::Estimator est(estimator::Options{}, sim.calibration());
    sensors::SimChunk ch;
    int poses = 0;
    while (sim.next(&ch)) {
      for (auto& f : ch.radar) est.add_radar(std::move(f));
      for (auto s : ch.imu) {
        s.acc *= acc_scale;
        REQUIRE(est.add_imu(s).accepted);
      }
      est.add_lidar(std::move(ch.scan));
      for (const auto& r : est.process()) poses += r.has_pose && r.diag.status != "failed" ? 1 : 0;
    }
    int warned = 0;
    std::string text;
    for (const auto& n : est.notes())
      if (n.find("the still accelerometer reads") != std::string::npos) {
        ++warned;
        text = n;
      }
    return std::make_tuple(warned, text, poses);
  };
  const auto [warned_g, text_g, poses_g] = run(1.0 / 9.80665);
  CHECK(warned_g == 1);
  CHECK(text_g.find("in g") != std::string::npos);
  CHECK(poses_g > 10);  // the run goes on
  const auto [warned_ok, text_ok, poses_ok] = run(1.0);
  CHECK(warned_ok == 0);
  CHECK(poses_ok > 10);
  const auto [warned_scale, text_scale, poses_scale] = run(1.2);  // a 20 % scale error
  CHECK(warned_scale == 1);
  CHECK(text_scale.find("unit or scale") != std::string::npos);
}

TEST_CASE("estimator: radar stamps on another clock are named when the run ends", "[estimator]") {
  // Every frame far from every window: each window runs without radar (counted as unused),
  // and finish() says why. A radar dropout (no frames at all) or a correct clock says nothing.
  sensors::Scene scene;
  std::string err;
  REQUIRE(sensors::load_scene("tunnel", &scene, &err));
  auto run = [&](double radar_offset_s, bool radar_on) {
    sensors::SimOptions so;
    so.seed = 9;
    so.duration_s = 3.0;
    so.lidar_points_per_scan = 2000;
    sensors::Simulator sim(scene, so);
    estimator::Estimator est(estimator::Options{}, sim.calibration());
    sensors::SimChunk ch;
    while (sim.next(&ch)) {
      if (radar_on)
        for (auto& f : ch.radar) {
          f.t += radar_offset_s;
          est.add_radar(std::move(f));
        }
      for (const auto& s : ch.imu) est.add_imu(s);
      est.add_lidar(std::move(ch.scan));
      est.process();
    }
    est.finish();
    int warned = 0;
    for (const auto& n : est.notes()) warned += n.find("different clocks") != std::string::npos ? 1 : 0;
    return std::make_pair(warned, est.counters().radar_frames_used);
  };
  const auto [late, late_used] = run(500.0, true);
  CHECK(late == 1);
  CHECK(late_used == 0);
  const auto [early, early_used] = run(-500.0, true);
  CHECK(early == 1);
  CHECK(early_used == 0);
  const auto [ok, ok_used] = run(0.0, true);
  CHECK(ok == 0);
  CHECK(ok_used > 10);
  CHECK(run(0.0, false).first == 0);  // no radar at all
}

TEST_CASE("estimator: LiDAR stamps on another clock are named, while waiting and when the run ends",
          "[estimator]") {
  sensors::Scene scene;
  std::string err;
  REQUIRE(sensors::load_scene("tunnel", &scene, &err));
  auto run = [&](double lidar_offset_s) {
    sensors::SimOptions so;
    so.seed = 10;
    so.duration_s = 12.0;  // 120 scans: more than the 100 that may wait
    so.lidar_points_per_scan = 500;
    sensors::Simulator sim(scene, so);
    estimator::Estimator est(estimator::Options{}, sim.calibration());
    sensors::SimChunk ch;
    int poses = 0;
    while (sim.next(&ch)) {
      for (auto& f : ch.radar) est.add_radar(std::move(f));
      for (const auto& s : ch.imu) est.add_imu(s);
      ch.scan.t_start += lidar_offset_s;
      ch.scan.t_end += lidar_offset_s;
      for (auto& p : ch.scan.points) p.t += lidar_offset_s;
      est.add_lidar(std::move(ch.scan));
      for (const auto& r : est.process()) poses += r.has_pose ? 1 : 0;
    }
    for (const auto& r : est.finish()) poses += r.has_pose ? 1 : 0;
    int waiting = 0, none = 0;
    for (const auto& n : est.notes()) {
      waiting += n.find("LiDAR scans are waiting for IMU data") != std::string::npos ? 1 : 0;
      none += n.find("no LiDAR scan was processed") != std::string::npos &&
                      n.find("different clocks?") != std::string::npos
                  ? 1
                  : 0;
    }
    return std::make_tuple(waiting, none, poses);
  };
  const auto [waiting, none, poses] = run(1000.0);
  CHECK(waiting == 1);
  CHECK(none == 1);
  CHECK(poses == 0);
  const auto [waiting_ok, none_ok, poses_ok] = run(0.0);
  CHECK(waiting_ok == 0);
  CHECK(none_ok == 0);
  CHECK(poses_ok > 100);
}

TEST_CASE("estimator: a gyro in deg/s is named at start-up; a correct one is not", "[estimator]") {
  // In deg/s the still gyro's noise reads 57x its calibration: the start-up then calls the
  // platform moving and the run goes wrong, so the note must say why.
  sensors::Scene scene;
  std::string err;
  REQUIRE(sensors::load_scene("tunnel", &scene, &err));
  auto run = [&](double gyro_scale) {
    sensors::SimOptions so;
    so.seed = 11;
    so.duration_s = 2.0;
    so.lidar_points_per_scan = 500;
    sensors::Simulator sim(scene, so);
    estimator::Estimator est(estimator::Options{}, sim.calibration());
    sensors::SimChunk ch;
    while (sim.next(&ch)) {
      for (auto& f : ch.radar) est.add_radar(std::move(f));
      for (auto s : ch.imu) {
        s.gyro *= gyro_scale;
        est.add_imu(s);
      }
      est.add_lidar(std::move(ch.scan));
      est.process();
    }
    std::string text;
    int warned = 0;
    for (const auto& n : est.notes())
      if (n.find("its calibrated white noise") != std::string::npos) {
        ++warned;
        text = n;
      }
    return std::make_pair(warned, text);
  };
  const auto [warned_deg, text_deg] = run(180.0 / M_PI);
  CHECK(warned_deg == 1);
  CHECK(text_deg.find("deg/s") != std::string::npos);
  CHECK(run(1.0).first == 0);
}

TEST_CASE("estimator: LiDAR points in millimetres are named; the run goes on radar-inertial", "[estimator]") {
  sensors::Scene scene;
  std::string err;
  REQUIRE(sensors::load_scene("tunnel", &scene, &err));
  sensors::SimOptions so;
  so.seed = 12;
  so.duration_s = 3.0;
  so.lidar_points_per_scan = 1000;
  sensors::Simulator sim(scene, so);
  estimator::Estimator est(estimator::Options{}, sim.calibration());
  sensors::SimChunk ch;
  int named = 0, failed = 0, windows = 0;
  while (sim.next(&ch)) {
    for (auto& f : ch.radar) est.add_radar(std::move(f));
    for (const auto& s : ch.imu) est.add_imu(s);
    for (auto& p : ch.scan.points) p.p_L *= 1000.0f;
    est.add_lidar(std::move(ch.scan));
    for (const auto& r : est.process()) {
      if (!r.has_pose || r.diag.status == "startup") continue;
      ++windows;
      failed += r.diag.status == "failed" ? 1 : 0;
      named += r.diag.message.find("outside the range crop") != std::string::npos ? 1 : 0;
    }
  }
  CHECK(windows > 10);
  CHECK(failed == 0);
  CHECK(named == windows);
  int notes = 0;
  for (const auto& n : est.notes()) notes += n.find("millimetres") != std::string::npos ? 1 : 0;
  CHECK(notes == 1);
}

TEST_CASE("estimator: radar Doppler in km/h is named once the sign check has run", "[estimator]") {
  // A scaled Doppler passes the sign check (its direction is right), then fails the velocity
  // gate; the scale against the estimated velocity names it. The right unit says nothing.
  sensors::Scene scene;
  std::string err;
  REQUIRE(sensors::load_scene("building", &scene, &err));
  auto run = [&](double doppler_scale) {
    sensors::SimOptions so;
    so.seed = 13;
    so.duration_s = 9.0;
    so.lidar_points_per_scan = 2000;
    sensors::Simulator sim(scene, so);
    estimator::Estimator est(estimator::Options{}, sim.calibration());
    sensors::SimChunk ch;
    while (sim.next(&ch)) {
      for (auto& f : ch.radar) {
        for (auto& d : f.detections) d.doppler *= doppler_scale;
        est.add_radar(std::move(f));
      }
      for (const auto& s : ch.imu) est.add_imu(s);
      est.add_lidar(std::move(ch.scan));
      est.process();
    }
    est.finish();
    std::string text;
    for (const auto& n : est.notes())
      if (n.find("radar Doppler magnitudes are") != std::string::npos) text = n;
    return text;
  };
  const std::string kmh = run(3.6);
  CHECK(kmh.find("Doppler unit or scale") != std::string::npos);
  CHECK(run(1.0).empty());
}

TEST_CASE("estimator: an IMU rate other than the calibration's is named at start-up", "[estimator]") {
  sensors::Scene scene;
  std::string err;
  REQUIRE(sensors::load_scene("tunnel", &scene, &err));
  auto run = [&](double calib_rate_hz) {
    sensors::SimOptions so;
    so.seed = 14;
    so.duration_s = 2.0;
    so.lidar_points_per_scan = 500;
    sensors::Simulator sim(scene, so);
    sensors::Calibration calib = sim.calibration();
    if (calib_rate_hz > 0) calib.imu_rate_hz = calib_rate_hz;
    estimator::Estimator est(estimator::Options{}, calib);
    sensors::SimChunk ch;
    while (sim.next(&ch)) {
      for (auto& f : ch.radar) est.add_radar(std::move(f));
      for (const auto& s : ch.imu) est.add_imu(s);
      est.add_lidar(std::move(ch.scan));
      est.process();
    }
    int warned = 0;
    for (const auto& n : est.notes()) warned += n.find("samples/s, the calibration says") != std::string::npos ? 1 : 0;
    return warned;
  };
  CHECK(run(100.0) == 1);  // the simulator's IMU runs at 200 Hz
  CHECK(run(400.0) == 1);
  CHECK(run(0.0) == 0);    // the true rate
}
