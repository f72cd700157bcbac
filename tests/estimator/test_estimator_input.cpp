#include <catch2/catch.hpp>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "estimator/estimator.hpp"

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
