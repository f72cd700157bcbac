#include <catch2/catch.hpp>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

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
  // The IMU spike screen takes 0 (off) or a positive distance.
  estimator::Options spike;
  spike.accel_spike_mps2 = -1.0;
  CHECK_FALSE(spike.is_valid(&why));
  CHECK(why.find("accel_spike_mps2") != std::string::npos);
  spike = {};
  spike.gyro_spike_rads = std::numeric_limits<double>::quiet_NaN();
  CHECK_FALSE(spike.is_valid(&why));
  CHECK(why.find("gyro_spike_rads") != std::string::npos);
  spike = {};
  spike.accel_spike_mps2 = spike.gyro_spike_rads = 0.0;
  CHECK(spike.is_valid(&why));
  spike = {};
  spike.gyro_scale_spread_rads = -1.0;
  CHECK_FALSE(spike.is_valid(&why));
  CHECK(why.find("gyro_scale_spread_rads") != std::string::npos);
  // The accelerometer bridge's vertical velocity prior: 0 (off) or a positive sigma.
  estimator::Options bridge;
  bridge.imu_gap_velocity_sigma = -0.1;
  CHECK_FALSE(bridge.is_valid(&why));
  CHECK(why.find("imu_gap_velocity_sigma") != std::string::npos);
  bridge.imu_gap_velocity_sigma = 0.0;
  CHECK(bridge.is_valid(&why));
}

TEST_CASE("estimator: a calibration it cannot use is rejected at construction with the field name",
          "[estimator]") {
  // A zero noise density would be an infinite weight; a reflection is no rotation.
  std::string why;
  CHECK(sensors::Calibration{}.is_valid(&why));
  auto rejects = [](const sensors::Calibration& c, const std::string& field) {
    try {
      estimator::Estimator e(estimator::Options{}, c);
      FAIL("expected std::invalid_argument for " << field);
    } catch (const std::invalid_argument& ex) {
      INFO(ex.what());
      CHECK(std::string(ex.what()).find(field) != std::string::npos);
    }
  };
  sensors::Calibration c;
  c.imu_noise.gyro_bias_rw = 0.0;
  rejects(c, "gyro_bias_rw");
  c = {};
  c.lidar_range_sigma = std::numeric_limits<double>::quiet_NaN();
  rejects(c, "lidar_range_sigma");
  c = {};
  c.T_I_L.R = Eigen::Vector3d(1, 1, -1).asDiagonal();
  rejects(c, "T_I_L");
  c = {};
  c.lidar_time_offset_s = 12.0;
  rejects(c, "lidar_time_offset_s");
  c = {};
  c.radar_rate_hz = 0.0;
  rejects(c, "radar_hz");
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
