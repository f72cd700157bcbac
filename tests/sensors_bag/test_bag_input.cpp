// BagReader input handling over synthetic bags: bad IMU samples skipped by reason, time order
// and late messages, refusals and errors (unknown, missing, truncated), ROS 2 bag directories,
// bag -> dataset directory, and the bag config YAML.
#include <catch2/catch.hpp>

#include <Eigen/Geometry>
#include <fstream>

#include "sensors/bag/bag_reader.hpp"
#include "sensors/bag/convert.hpp"
#include "sensors/dataset.hpp"
#include "sensors_bag/bag_fixture.hpp"
#include "sensors_bag/bag_reader_helpers.hpp"

using namespace trail::sensors;
using namespace trail::sensors::bag;
using namespace trail::sensors::bag::testing;
namespace fs = std::filesystem;

TEST_CASE("bad IMU samples are skipped by reason; the rest is delivered", "[bag][imu]") {
  for (Encoding enc : {Encoding::kRos1, Encoding::kCdr}) {
    const std::string path = bag_path("bag_bad_imu", enc);
    {
      FixtureBag b(path, enc);
      const Eigen::Vector3d g(0, 0, 0), a(0, 0, 9.81);
      b.imu(kT0 + 0.000, g, a, kT0);
      b.imu(kT0 + 0.005, Eigen::Vector3d(std::nan(""), 0, 0), a, kT0 + 0.005);
      b.imu(kT0 + 0.010, g, a, kT0 + 0.010);
      b.imu(kT0 + 0.010, g, a, kT0 + 0.011);  // repeated stamp
      b.imu(kT0 + 0.008, g, a, kT0 + 0.012);  // backwards
      b.imu(0.0, g, a, kT0 + 0.013);          // zero stamp
      b.imu(kT0 + 0.015, g, Eigen::Vector3d(0, INFINITY, 0), kT0 + 0.015);
      b.imu(kT0 + 0.020, g, a, kT0 + 0.020);
      b.cloud("/radar", radar_cloud("ti_mmwave", header_at(kT0 + 0.01), kDets), kT0 + 0.02);
      b.close();
    }
    BagReader r;
    std::string err;
    REQUIRE_OK(r.open(path, base_config(), &err));
    std::vector<ImuSample> imu;
    REQUIRE_OK(r.read_all(&imu, nullptr, nullptr, &err));
    REQUIRE(imu.size() == 3);
    CHECK(imu[2].t == Approx(kT0 + 0.02).margin(1e-6).epsilon(0));
    const auto& sk = r.stats().skipped;
    CHECK(sk.at("imu: non-finite value") == 2);
    CHECK(sk.at("imu: time not increasing") == 2);
    CHECK(sk.at("imu: zero header stamp") == 1);
    bool listed = false;
    for (const auto& line : r.stats().summary()) listed = listed || contains(line, "imu: time not increasing: 2");
    CHECK(listed);
  }
}

TEST_CASE("measurements come in time order; late ones beyond the window are counted", "[bag][order]") {
  const std::string path = bag_path("bag_order", Encoding::kRos1);
  {
    FixtureBag b(path, Encoding::kRos1);
    // The IMU is recorded 0.3 s ahead of the radar (a slow radar driver).
    for (int i = 0; i < 200; ++i) {
      const double t = kT0 + 0.005 * i;
      b.imu(t, Eigen::Vector3d::Zero(), Eigen::Vector3d(0, 0, 9.81), t);
      if (i % 20 == 0 && i >= 60) {
        const double tr = t - 0.3;
        b.cloud("/radar", radar_cloud("rio", header_at(tr), kDets), t);
      }
    }
    b.close();
  }
  BagConfig c = base_config();
  c.radar.layout = RadarLayout::kRio;
  c.radar.fields = default_radar_fields(RadarLayout::kRio);
  for (double window : {1.0, 0.1}) {
    c.reorder_window_s = window;
    BagReader r;
    const auto [imu, radar, scans] = read_in_order(&r, path, c);
    CHECK(imu.size() == 200);
    if (window == 1.0) {
      CHECK(radar.size() == 7);
      CHECK(r.stats().skipped.empty());
    } else {
      CHECK(radar.empty());
      CHECK(r.stats().skipped_total() == 7);
      CHECK(contains(r.stats().skipped.begin()->first, "reorder_window_s"));
    }
  }
}

TEST_CASE("unknown files, missing files and missing topics are refused clearly", "[bag][errors]") {
  BagConfig c = base_config();
  BagReader r;
  std::string err;
  CHECK_FALSE(r.open("no_such.bag", c, &err));
  CHECK(contains(err, "no_such.bag"));
  CHECK(contains(err, "no such file"));
  { std::ofstream("junk.bag") << "hello"; }
  CHECK_FALSE(r.open("junk.bag", c, &err));
  CHECK(contains(err, "not a ROS bag"));

  const std::string path = bag_path("bag_topics", Encoding::kRos1);
  {
    FixtureBag b(path, Encoding::kRos1);
    write_imu(&b, kT0, kT0 + 0.1);
    b.raw("/radar", "sensor_msgs/Imu", encode(ImuMsg{}, Encoding::kRos1), kT0 + 0.2);
    b.close();
  }
  BagConfig missing = c;
  missing.radar_topic = "/radar_typo";
  CHECK_FALSE(r.open(path, missing, &err));
  CHECK(contains(err, "'/radar_typo' is not in the bag"));
  CHECK(contains(err, "/imu [sensor_msgs/Imu]"));
  CHECK_FALSE(r.open(path, c, &err));
  CHECK(contains(err, "has type sensor_msgs/Imu, expected sensor_msgs/PointCloud2"));
}

TEST_CASE("a truncated cloud or truncated bag file is an error naming the message", "[bag][errors]") {
  for (Encoding enc : {Encoding::kRos1, Encoding::kCdr}) {
    const std::string path = bag_path("bag_truncated_cloud", enc);
    {
      FixtureBag b(path, enc);
      write_imu(&b, kT0, kT0 + 0.3);
      b.cloud("/radar", radar_cloud("ti_mmwave", header_at(kT0 + 0.1), kDets), kT0 + 0.12);
      PointCloud2Msg bad = radar_cloud("ti_mmwave", header_at(kT0 + 0.2), kDets);
      bad.data.resize(bad.data.size() - 5);  // consistent message, short point data
      b.cloud("/radar", bad, kT0 + 0.22);
      b.close();
    }
    BagReader r;
    std::string err;
    REQUIRE_OK(r.open(path, base_config(), &err));
    std::vector<RadarFrame> radar;
    CHECK_FALSE(r.read_all(nullptr, &radar, nullptr, &err));
    CHECK(contains(err, "truncated cloud"));
    CHECK(contains(err, "/radar message 1"));
    CHECK(contains(err, path));
  }
  // A ROS 1 bag file cut in half.
  const std::string path = bag_path("bag_cut", Encoding::kRos1);
  {
    FixtureBag b(path, Encoding::kRos1);
    write_imu(&b, kT0, kT0 + 1.0);
    for (int k = 0; k < 10; ++k)
      b.cloud("/radar", radar_cloud("ti_mmwave", header_at(kT0 + 0.1 * k), kDets), kT0 + 0.1 * k);
    b.close();
  }
  fs::resize_file(path, fs::file_size(path) / 2);
  BagReader r;
  std::string err;
  std::vector<ImuSample> imu;
  std::vector<RadarFrame> radar;
  const bool ok = r.open(path, base_config(), &err) && r.read_all(&imu, &radar, nullptr, &err);
  CHECK_FALSE(ok);
  CHECK(contains(err, path));
}

TEST_CASE("a ROS 2 bag directory is read through its metadata.yaml", "[bag][ros2]") {
  fs::remove_all("ros2_dir");
  fs::create_directories("ros2_dir");
  {
    FixtureBag b("ros2_dir/ros2_dir_0.db3", Encoding::kCdr);
    write_imu(&b, kT0, kT0 + 0.5);
    b.cloud("/radar", radar_cloud("ti_mmwave", header_at(kT0 + 0.1), kDets), kT0 + 0.12);
    b.close();
  }
  std::ofstream("ros2_dir/metadata.yaml")
      << "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: sqlite3\n"
         "  relative_file_paths: [ros2_dir_0.db3]\n";
  std::vector<std::string> files;
  std::string detail;
  CHECK(detect_bag_format("ros2_dir", &files, &detail) == BagFormat::kRos2Sqlite);
  CHECK(looks_like_bag("ros2_dir"));
  BagReader r;
  std::string err;
  REQUIRE_OK(r.open("ros2_dir", base_config(), &err));
  CHECK(r.sequence() == "ros2_dir");
  std::vector<ImuSample> imu;
  std::vector<RadarFrame> radar;
  REQUIRE_OK(r.read_all(&imu, &radar, nullptr, &err));
  CHECK(imu.size() == 100);
  CHECK(radar.size() == 1);
}

TEST_CASE("bag -> dataset directory reads back through DatasetReader", "[bag][convert]") {
  const std::string path = bag_path("bag_convert", Encoding::kRos1);
  {
    FixtureBag b(path, Encoding::kRos1);
    for (int i = 0; i < 200; ++i) {
      const double t = kT0 + 0.005 * i;
      b.imu(t, Eigen::Vector3d(0, 0, 0.1), Eigen::Vector3d(0, 0, 9.81), t);
      if (i % 20 == 10)
        b.cloud("/radar", radar_cloud("ti_mmwave", header_at(t), i == 50 ? std::vector<Det>{} : kDets), t + 0.01);
      if (i % 20 == 0 && i > 0) {
        std::vector<LidarPt> pts;
        for (int j = 0; j < 50; ++j) pts.push_back({5.0, 0.1 * j, 1.0, 3.0, 2e6 * j});
        b.cloud("/lidar", lidar_cloud("ouster", header_at(t - 0.1), pts), t + 0.005);
      }
    }
    b.close();
  }
  BagConfig c = base_config();
  c.lidar_topic = "/lidar";
  c.sequence = "synthetic";
  c.calibration.T_I_R.t = Eigen::Vector3d(0.03, 0.03, -0.06);
  BagReader r;
  std::string err;
  REQUIRE_OK(r.open(path, c, &err));
  fs::remove_all("bag_convert_ds");
  REQUIRE_OK(convert_to_dataset(r, "bag_convert_ds", &err));
  DatasetReader ds;
  REQUIRE_OK(ds.open("bag_convert_ds", &err));
  CHECK(ds.meta().sequence == "synthetic");
  CHECK(ds.meta().calibration.T_I_R.t == Eigen::Vector3d(0.03, 0.03, -0.06));
  CHECK(ds.imu().size() == 200);
  CHECK(r.stats().radar_frames == 10);
  CHECK(r.stats().radar_frames_empty == 1);
  CHECK(ds.radar().size() == 9);  // a frame without detections has no row
  REQUIRE(ds.num_scans() == 9);
  LidarScan s;
  REQUIRE_OK(ds.read_scan(8, &s, &err));
  CHECK(s.points.size() == 50);
  CHECK(s.t_start == Approx(kT0 + 0.8).margin(1e-6).epsilon(0));  // the header stamp
  CHECK(s.t_end == Approx(kT0 + 0.9).margin(1e-6).epsilon(0));
  CHECK(s.points.back().t == Approx(kT0 + 0.8 + 49 * 2e-3).margin(1e-6).epsilon(0));
  // With the sensors' stamps declared late, the dataset carries the corrected times and
  // offsets of 0 (reading it back must not subtract them twice).
  BagConfig late = c;
  late.calibration.lidar_time_offset_s = 0.02;
  late.calibration.radar_time_offset_s = 0.03;
  BagReader r_late;
  REQUIRE_OK(r_late.open(path, late, &err));
  fs::remove_all("bag_convert_late_ds");
  REQUIRE_OK(convert_to_dataset(r_late, "bag_convert_late_ds", &err));
  DatasetReader ds_late;
  REQUIRE_OK(ds_late.open("bag_convert_late_ds", &err));
  CHECK(ds_late.meta().calibration.lidar_time_offset_s == 0.0);
  CHECK(ds_late.meta().calibration.radar_time_offset_s == 0.0);
  LidarScan s_late;
  REQUIRE_OK(ds_late.read_scan(8, &s_late, &err));
  CHECK(s_late.t_start == Approx(s.t_start - 0.02).margin(1e-6).epsilon(0));
  CHECK(s_late.points.back().t == Approx(s.points.back().t - 0.02).margin(1e-6).epsilon(0));
  REQUIRE(ds_late.radar().size() == ds.radar().size());
  CHECK(ds_late.radar().front().t == Approx(ds.radar().front().t - 0.03).margin(1e-6).epsilon(0));
  fs::remove_all("bag_convert_late_ds");
  fs::remove_all("bag_convert_ds");
}

TEST_CASE("bag config YAML: layouts set field names, explicit names win, typos are errors", "[bag][config]") {
  BagConfig c;
  std::string err;
  REQUIRE(load_bag_config_text("bag:\n  radar_topic: /r\n  radar:\n    fields: {power: snr}\n"
                               "    layout: rio\n", "t.yaml", &c, &err));
  CHECK(c.radar.fields.doppler == "v_doppler_mps");
  CHECK(c.radar.fields.power == "snr");
  BagConfig d;
  CHECK_FALSE(load_bag_config_text("bag:\n  radar_topic: /r\n  radar:\n    doppler_sing: -1\n",
                                   "t.yaml", &d, &err));
  CHECK(contains(err, "t.yaml"));
  CHECK(contains(err, "line 4"));
  CHECK(contains(err, "doppler_sing"));
  CHECK_FALSE(load_bag_config_text("estimator: {}\n", "t.yaml", &d, &err));
  CHECK(contains(err, "no 'bag:' section"));
  CHECK_FALSE(load_bag_config_text("bag: {radar_topic: /r, calibration: {extrinsics: "
                                   "{T_I_R: {q_xyzw: [0, 0, 0, 2], t: [0, 0, 0]}}}}",
                                   "t.yaml", &d, &err));
  CHECK(contains(err, "unit length"));

  BagConfig p;
  REQUIRE_OK(load_bag_config_yaml(std::string(TRAIL_SOURCE_DIR) + "/config/ti_mmwave_demo.yaml", &p, &err));
  CHECK(p.radar_trigger_topic == "/sensor_platform/radar_right/trigger");
  CHECK(p.calibration.radar_frame_ms == 18.5);
  const Eigen::Quaterniond q(p.calibration.T_I_R.R);
  CHECK(std::abs(q.x()) == Approx(0.923218461092).epsilon(1e-9));
  CHECK(p.calibration.T_I_R.t == Eigen::Vector3d(0.03, -0.03, 0.06));
}
