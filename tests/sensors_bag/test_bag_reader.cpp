// BagReader over synthetic ROS 1 and ROS 2 bags: radar layouts, LiDAR time layouts, trigger
// matching and the Doppler sign. Input handling (skips, order, refusals, errors, ROS 2
// directories, bag -> dataset, config) is in test_bag_input.cpp.
#include <catch2/catch.hpp>

#include <Eigen/Geometry>

#include "sensors/bag/bag_reader.hpp"
#include "sensors_bag/bag_fixture.hpp"
#include "sensors_bag/bag_reader_helpers.hpp"

using namespace trail::sensors;
using namespace trail::sensors::bag;
using namespace trail::sensors::bag::testing;
namespace fs = std::filesystem;

TEST_CASE("radar layouts round trip through ROS 1, ROS 2 and MCAP bags", "[bag][radar]") {
  for (const BagKind& kind : all_bag_kinds()) {
    for (const std::string layout : {"ti_mmwave", "rio", "coloradar"}) {
      INFO(layout << " " << kind.name);
      const std::string path = bag_path("bag_radar_" + layout, kind);
      {
        FixtureBag b(path, kind);
        write_imu(&b, kT0, kT0 + 1.0);
        for (int k = 0; k < 5; ++k) {
          const double t = kT0 + 0.05 + 0.1 * k;
          b.cloud("/radar", radar_cloud(layout, header_at(t, std::uint32_t(k)), kDets), t + 0.03);
        }
        b.close();
      }
      BagConfig c = base_config();
      REQUIRE(parse_radar_layout(layout, &c.radar.layout));
      c.radar.fields = default_radar_fields(c.radar.layout);
      BagReader r;
      const auto [imu, radar, scans] = read_in_order(&r, path, c);
      CHECK(imu.size() == 200);
      CHECK(imu.front().t == Approx(kT0).margin(1e-6).epsilon(0));
      CHECK(imu.front().gyro.z() == 0.03);
      REQUIRE(radar.size() == 5);
      for (int k = 0; k < 5; ++k) {
        CHECK(radar[std::size_t(k)].id == k);
        // header stamp + radar_frame_ms / 2
        CHECK(radar[std::size_t(k)].t == Approx(kT0 + 0.05 + 0.1 * k + 0.00925).margin(1e-6).epsilon(0));
        REQUIRE(radar[std::size_t(k)].detections.size() == kDets.size());
        for (std::size_t j = 0; j < kDets.size(); ++j) {
          const RadarDetection& d = radar[std::size_t(k)].detections[j];
          CHECK(d.p_R == Eigen::Vector3d(kDets[j].x, kDets[j].y, kDets[j].z));
          CHECK(d.doppler == kDets[j].doppler);
          CHECK(d.power == kDets[j].power);
        }
      }
      CHECK(r.stats().skipped.empty());
      CHECK(r.stats().radar_detections == 15);
      // Stamps declared 30 ms late: every frame 30 ms earlier, the IMU as stamped.
      BagConfig late = c;
      late.calibration.radar_time_offset_s = 0.03;
      BagReader r_late;
      std::string err;
      std::vector<ImuSample> imu_late;
      std::vector<RadarFrame> radar_late;
      REQUIRE_OK(r_late.open(path, late, &err));
      REQUIRE_OK(r_late.read_all(&imu_late, &radar_late, nullptr, &err));
      REQUIRE(radar_late.size() == radar.size());
      for (std::size_t k = 0; k < radar.size(); ++k) CHECK(radar_late[k].t == Approx(radar[k].t - 0.03).margin(1e-9).epsilon(0));
      CHECK(imu_late.front().t == imu.front().t);
      // The wrong layout's field names are a clear error, not zeros.
      BagConfig wrong = c;
      wrong.radar.layout = layout == "rio" ? RadarLayout::kColoRadar : RadarLayout::kRio;
      wrong.radar.fields = default_radar_fields(wrong.radar.layout);
      BagReader r2;
      REQUIRE_OK(r2.open(path, wrong, &err));
      std::vector<ImuSample> imu2;
      std::vector<RadarFrame> radar2;
      std::vector<LidarScan> scans2;
      CHECK_FALSE(r2.read_all(&imu2, &radar2, &scans2, &err));
      CHECK(contains(err, "no field"));
      CHECK(contains(err, "/radar message 0"));
    }
  }
}

TEST_CASE("doppler_sign flips the stored Doppler", "[bag][radar]") {
  const std::string path = bag_path("bag_doppler_sign", Encoding::kRos1);
  {
    FixtureBag b(path, Encoding::kRos1);
    write_imu(&b, kT0, kT0 + 0.2);
    b.cloud("/radar", radar_cloud("ti_mmwave", header_at(kT0 + 0.1), kDets), kT0 + 0.12);
    b.close();
  }
  for (double sign : {1.0, -1.0}) {
    BagConfig c = base_config();
    c.radar.doppler_sign = sign;
    BagReader r;
    std::string err;
    REQUIRE_OK(r.open(path, c, &err));
    std::vector<RadarFrame> radar;
    REQUIRE_OK(r.read_all(nullptr, &radar, nullptr, &err));
    REQUIRE(radar.size() == 1);
    CHECK(radar[0].detections[0].doppler == sign * -0.75);
    CHECK(radar[0].detections[1].doppler == sign * 0.5);
  }
  BagConfig c;
  std::string err;
  CHECK_FALSE(load_bag_config_text("bag: {radar_topic: /r, radar: {doppler_sign: 2}}", "t.yaml", &c, &err));
  CHECK(contains(err, "doppler_sign"));
}

TEST_CASE("LiDAR per-point time layouts: Ouster offsets, Velodyne seconds either side, Hesai seconds, Livox nanoseconds",
          "[bag][lidar]") {
  for (Encoding enc : {Encoding::kRos1, Encoding::kCdr}) {
    for (const std::string layout : {"ouster", "relative_s", "absolute_s", "absolute_ns"}) {
      INFO(layout << (enc == Encoding::kRos1 ? " ros1" : " ros2"));
      const std::string path = bag_path("bag_lidar_" + layout, enc);
      const double stamp = kT0 + 0.2;
      // Two rings x 3 columns, ring-major as drivers publish: times not sorted in memory.
      // Plus a zero "no return" point and a NaN point, both dropped.
      const double offs[6] = {0.0, 0.03, 0.06, 0.0, 0.03, 0.06};
      std::vector<LidarPt> pts;
      for (int i = 0; i < 6; ++i) {
        const double toff = offs[i] + (i >= 3 ? 0.001 : 0.0);
        // Velodyne (ROS 1) stamps the scan at its end: offsets up to 0.1 s before it.
        const double tv = layout == "ouster" ? toff * 1e9
                          : layout == "relative_s" ? toff - 0.1
                          : layout == "absolute_s" ? stamp + 0.5 + toff
                                                   : (stamp + 0.5 + toff) * 1e9;
        pts.push_back({1.0 + i, -2.0, 0.5 * i, 10.0 * i, tv});
      }
      pts.push_back({0, 0, 0, 0, pts[0].time});
      pts.push_back({std::nan(""), 1, 1, 0, pts[0].time});
      {
        FixtureBag b(path, enc);
        write_imu(&b, kT0, kT0 + 1.0);
        b.cloud("/lidar", lidar_cloud(layout == "ouster" ? "ouster" : layout == "relative_s" ? "velodyne" : "hesai",
                                      header_at(stamp), pts),
                stamp + 0.11);
        b.close();
      }
      BagConfig c = base_config();
      c.radar_topic.clear();
      c.lidar_topic = "/lidar";
      REQUIRE(parse_lidar_time_layout(layout, &c.lidar.time_layout));
      c.lidar.fields.time = default_lidar_time_field(c.lidar.time_layout);
      BagReader r;
      const std::vector<LidarScan> scans = read_scans(&r, path, c);
      REQUIRE(scans.size() == 1);
      const LidarScan& s = scans[0];
      CHECK(s.id == 0);
      REQUIRE(s.points.size() == 6);
      const double base = layout == "ouster" ? stamp : layout == "relative_s" ? stamp - 0.1 : stamp + 0.5;
      const double want_t[6] = {0.0, 0.001, 0.03, 0.031, 0.06, 0.061};
      const float want_x[6] = {1, 4, 2, 5, 3, 6};  // ring 0 column 0, ring 1 column 0, ...
      for (int i = 0; i < 6; ++i) {
        CHECK(s.points[std::size_t(i)].t == Approx(base + want_t[i]).margin(1e-6).epsilon(0));
        CHECK(s.points[std::size_t(i)].p_L.x() == want_x[i]);
        CHECK(s.points[std::size_t(i)].intensity == 10.0f * (want_x[i] - 1));
      }
      CHECK(s.t_start == Approx(base).margin(1e-6).epsilon(0));
      CHECK(s.t_end == Approx(base + 0.1).margin(1e-6).epsilon(0));  // 1 / lidar_rate_hz (10 Hz)
      CHECK(r.stats().lidar_drops.too_close == 1);
      CHECK(r.stats().lidar_drops.non_finite == 1);
      // Stamps declared 25 ms late: the span and every point 25 ms earlier.
      BagConfig late = c;
      late.calibration.lidar_time_offset_s = 0.025;
      BagReader r_late;
      const std::vector<LidarScan> late_scans = read_scans(&r_late, path, late);
      REQUIRE(late_scans.size() == 1);
      REQUIRE(late_scans[0].points.size() == s.points.size());
      for (std::size_t i = 0; i < s.points.size(); ++i)
        CHECK(late_scans[0].points[i].t == Approx(s.points[i].t - 0.025).margin(1e-9).epsilon(0));
      CHECK(late_scans[0].t_start == Approx(s.t_start - 0.025).margin(1e-9).epsilon(0));
      CHECK(late_scans[0].t_end == Approx(s.t_end - 0.025).margin(1e-9).epsilon(0));
    }
  }
}

TEST_CASE("Livox CustomMsg scans: absolute times from timebase + offset_time, in every bag kind", "[bag][lidar][livox]") {
  for (const BagKind& kind : all_bag_kinds()) {
    INFO(kind.name);
    const std::string path = bag_path("bag_livox", kind);
    const double stamp = kT0 + 0.2;
    LivoxCustomMsg m;
    m.header = header_at(stamp, 0, "livox_frame");
    m.timebase = std::uint64_t(std::llround(stamp * 1e9));
    // Written out of time order (as the Mid-360's interleaved lines come), plus a NaN and a
    // zero-range point, both dropped.
    const std::uint32_t offs[4] = {50000000, 0, 99000000, 1000};
    for (int i = 0; i < 4; ++i)
      m.points.push_back({offs[i], 2.0f + float(i), -1.0f, 0.5f, std::uint8_t(10 * i), 0, std::uint8_t(i % 4)});
    m.points.push_back({2000, std::nanf(""), 0, 0, 0, 0, 0});
    m.points.push_back({3000, 0, 0, 0, 0, 0, 0});
    m.point_num = std::uint32_t(m.points.size());
    {
      FixtureBag b(path, kind);
      write_imu(&b, kT0, kT0 + 1.0);
      const std::string type = kind.enc == Encoding::kRos1 ? "livox_ros_driver/CustomMsg" : "livox_ros_driver2/msg/CustomMsg";
      b.raw("/livox/lidar", type, encode(m, kind.enc), stamp + 0.11);
      b.close();
    }
    BagConfig c = base_config();
    c.radar_topic.clear();
    c.lidar_topic = "/livox/lidar";
    c.lidar.scan_period_s = 0.1;
    BagReader r;
    const std::vector<LidarScan> scans = read_scans(&r, path, c);
    REQUIRE(scans.size() == 1);
    const LidarScan& s = scans[0];
    REQUIRE(s.points.size() == 4);
    const double want_t[4] = {0.0, 1e-6, 0.05, 0.099};
    const float want_x[4] = {3.0f, 5.0f, 2.0f, 4.0f};  // offsets 0, 1000, 5e7, 9.9e7 ns
    for (int i = 0; i < 4; ++i) {
      CHECK(s.points[std::size_t(i)].t == Approx(stamp + want_t[i]).margin(1e-6).epsilon(0));
      CHECK(s.points[std::size_t(i)].p_L.x() == want_x[i]);
      CHECK(s.points[std::size_t(i)].intensity == 10.0f * (want_x[i] - 2.0f));
    }
    CHECK(s.points[1].t > s.points[0].t);  // 1 us apart: whole seconds kept apart from the rest
    CHECK(s.t_start == s.points[0].t);
    CHECK(s.t_end == Approx(stamp + 0.1).margin(1e-6).epsilon(0));
    CHECK(r.stats().lidar_drops.non_finite == 1);
    CHECK(r.stats().lidar_drops.too_close == 1);
  }
  // Another type on the LiDAR topic names both accepted types.
  const std::string path = bag_path("bag_livox_wrong", Encoding::kCdr);
  {
    FixtureBag b(path, Encoding::kCdr);
    write_imu(&b, kT0, kT0 + 0.1);
    b.raw("/livox/lidar", "livox_ros_driver2/msg/CustomPoint", encode(HeaderMsg{}, Encoding::kCdr), kT0 + 0.05);
    b.close();
  }
  BagConfig c = base_config();
  c.radar_topic.clear();
  c.lidar_topic = "/livox/lidar";
  BagReader r;
  std::string err;
  CHECK_FALSE(r.open(path, c, &err));
  CHECK(contains(err, "expected sensor_msgs/msg/PointCloud2 or livox_ros_driver2/msg/CustomMsg"));
}

namespace {
// Triggers every 0.1 s, each cloud recorded 0.124 s after its trigger (so after the next
// trigger too), cloud header stamps zero — the ti_mmwave_rospkg timing. Trigger 3 has no
// cloud (a dropped frame) and cloud 7 has no trigger (a dropped trigger).
std::string write_trigger_bag(Encoding enc) {
  const std::string path = bag_path("bag_trigger", enc);
  FixtureBag b(path, enc);
  const double trigger_stamp_offset = 0.0123;  // trigger stamps differ from record times
  struct Msg {
    double record_t;
    int kind;  // 0 trigger, 1 cloud
    int k;
  };
  std::vector<Msg> msgs;
  for (int k = 0; k < 10; ++k) {
    if (k != 7) msgs.push_back({kT0 + 0.1 * k, 0, k});
    if (k != 3) msgs.push_back({kT0 + 0.1 * k + 0.124, 1, k});
  }
  std::sort(msgs.begin(), msgs.end(), [](const Msg& a, const Msg& c) { return a.record_t < c.record_t; });
  write_imu(&b, kT0 - 0.5, kT0 + 1.5);
  for (const Msg& m : msgs) {
    if (m.kind == 0) {
      b.trigger(header_at(kT0 + 0.1 * m.k + trigger_stamp_offset, std::uint32_t(100 + m.k), "trig"), m.record_t);
    } else {
      HeaderMsg h;  // zero stamp, seq as the driver copies it from the trigger
      h.seq = std::uint32_t(100 + m.k);
      b.cloud("/radar", radar_cloud("ti_mmwave", h, {{1.0 + m.k, 0, 0, -0.5, 10}}), m.record_t);
    }
  }
  b.close();
  return path;
}
}  // namespace

TEST_CASE("zero radar stamps take the trigger's stamp, matched in bag order", "[bag][trigger]") {
  for (Encoding enc : {Encoding::kRos1, Encoding::kCdr}) {
    INFO((enc == Encoding::kRos1 ? "ros1" : "ros2"));
    const std::string path = write_trigger_bag(enc);
    BagConfig c = base_config();
    c.radar_trigger_topic = "/radar/trigger";
    c.radar.trigger_min_latency_s = 0.06;
    c.radar.trigger_max_latency_s = 0.2;
    BagReader r;
    std::string err;
    REQUIRE_OK(r.open(path, c, &err));
    std::vector<RadarFrame> radar;
    REQUIRE_OK(r.read_all(nullptr, &radar, nullptr, &err));
    // Clouds 0-2, 4-6, 8, 9 get their own trigger; cloud 7 (no trigger) is skipped and
    // counted; trigger 3 (no cloud) is unmatched.
    const std::vector<int> want = {0, 1, 2, 4, 5, 6, 8, 9};
    REQUIRE(radar.size() == want.size());
    for (std::size_t i = 0; i < want.size(); ++i) {
      INFO("frame " << i);
      CHECK(radar[i].detections[0].p_R.x() == 1.0 + want[i]);
      CHECK(radar[i].t == Approx(kT0 + 0.1 * want[i] + 0.0123 + 0.00925).margin(1e-6).epsilon(0));
      CHECK(radar[i].id == std::int64_t(i));
    }
    const BagStats& st = r.stats();
    CHECK(st.triggers == 9);
    CHECK(st.radar_frames_triggered == 8);
    CHECK(st.triggers_unmatched == 1);
    REQUIRE(st.skipped.size() == 1);
    CHECK(contains(st.skipped.begin()->first, "no unmatched trigger"));
    CHECK(st.skipped.begin()->second == 1);
    CHECK(st.messages_per_topic.at("/radar") == 9);  // every cloud accounted for
    CHECK(st.radar_frames + st.skipped_total() == 9);

    // Without the minimum latency cloud 7 takes trigger 8 and every later cloud is one
    // frame late: the gate is what keeps the matching right.
    c.radar.trigger_min_latency_s = 0.0;
    REQUIRE_OK(r.open(path, c, &err));
    REQUIRE_OK(r.read_all(nullptr, &radar, nullptr, &err));
    bool all_right = true;
    for (const RadarFrame& f : radar) {
      const double k = f.detections[0].p_R.x() - 1.0;
      if (std::abs(f.t - (kT0 + 0.1 * k + 0.0123 + 0.00925)) > 1e-6) all_right = false;
    }
    CHECK_FALSE(all_right);

    // Without a trigger topic, zero stamps are skipped with a reason.
    BagConfig no_trigger = base_config();
    REQUIRE_OK(r.open(path, no_trigger, &err));
    REQUIRE_OK(r.read_all(nullptr, &radar, nullptr, &err));
    CHECK(radar.empty());
    CHECK(r.stats().skipped_total() == 9);
  }
}

TEST_CASE("trigger_match seq pairs ROS 1 headers by seq", "[bag][trigger]") {
  const std::string path = write_trigger_bag(Encoding::kRos1);
  BagConfig c = base_config();
  c.radar_trigger_topic = "/radar/trigger";
  c.radar.trigger_match = TriggerMatch::kSeq;
  BagReader r;
  std::string err;
  REQUIRE_OK(r.open(path, c, &err));
  std::vector<RadarFrame> radar;
  REQUIRE_OK(r.read_all(nullptr, &radar, nullptr, &err));
  REQUIRE(radar.size() == 8);
  for (const RadarFrame& f : radar) {
    const double k = f.detections[0].p_R.x() - 1.0;
    CHECK(f.t == Approx(kT0 + 0.1 * k + 0.0123 + 0.00925).margin(1e-6).epsilon(0));
  }
  CHECK(r.stats().triggers_unmatched == 1);
  CHECK(r.stats().skipped_total() == 1);
  // ROS 2 headers have no seq.
  const std::string path2 = write_trigger_bag(Encoding::kCdr);
  CHECK_FALSE(r.open(path2, c, &err));
  CHECK(contains(err, "seq"));
}
