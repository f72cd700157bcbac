// Writes the seed corpus of every fuzz target: tiny, valid inputs made by our own writers
// and encoders, so that the fuzzer starts from the formats' real structure.
//   fuzz_make_corpus tests/fuzz/corpus
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "sensors/bag/bag_writer.hpp"
#include "sensors/bag/cloud.hpp"
#include "sensors/bag/messages.hpp"
#include "sensors/dataset.hpp"

namespace fs = std::filesystem;
using namespace trail::sensors;
using namespace trail::sensors::bag;

namespace {

fs::path root;

void put(const std::string& target, const std::string& name, const std::string& bytes) {
  const fs::path dir = root / target;
  fs::create_directories(dir);
  std::ofstream(dir / name, std::ios::binary) << bytes;
}
void put(const std::string& target, const std::string& name, std::uint8_t selector,
         const std::vector<std::uint8_t>& bytes) {
  put(target, name, std::string(1, char(selector)) + std::string(bytes.begin(), bytes.end()));
}
std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

HeaderMsg header(double t, std::uint32_t seq, const char* frame) {
  HeaderMsg h;
  h.seq = seq;
  h.sec = std::int64_t(t);
  h.nsec = std::uint32_t((t - double(h.sec)) * 1e9);
  h.frame_id = frame;
  return h;
}

PointCloud2Msg radar_cloud(int layout, const HeaderMsg& h) {
  const std::vector<double> x = {2, 5}, y = {0.5, -1}, z = {0.1, 0.3}, p = {12, 20},
                            v = {-0.4, 0.2}, r = {2.1, 5.1};
  if (layout == 0)  // ti_mmwave: x y z (pad) intensity velocity
    return make_cloud(h, {{"x", 0, kFloat32, 1}, {"y", 4, kFloat32, 1}, {"z", 8, kFloat32, 1},
                          {"intensity", 16, kFloat32, 1}, {"velocity", 20, kFloat32, 1}},
                      24, {x, y, z, p, v});
  if (layout == 1)  // rio
    return make_cloud(h, {{"x", 0, kFloat32, 1}, {"y", 4, kFloat32, 1}, {"z", 8, kFloat32, 1},
                          {"snr_db", 12, kFloat32, 1}, {"v_doppler_mps", 16, kFloat32, 1},
                          {"range", 20, kFloat32, 1}},
                      24, {x, y, z, p, v, r});
  return make_cloud(h, {{"x", 0, kFloat32, 1}, {"y", 4, kFloat32, 1}, {"z", 8, kFloat32, 1},
                        {"intensity", 12, kFloat32, 1}, {"doppler", 16, kFloat64, 1}},
                    24, {x, y, z, p, v});
}

PointCloud2Msg lidar_cloud(int layout, const HeaderMsg& h) {
  const std::vector<double> x = {3, 0, -4}, y = {0, 6, 1}, z = {0.2, -0.1, 1}, in = {10, 40, 3};
  if (layout == 0)  // ouster: t uint32 ns after the stamp
    return make_cloud(h, {{"x", 0, kFloat32, 1}, {"y", 4, kFloat32, 1}, {"z", 8, kFloat32, 1},
                          {"intensity", 12, kFloat32, 1}, {"t", 16, kUint32, 1}},
                      20, {x, y, z, in, {0, 5e7, 9e7}});
  const double t0 = h.stamp_s();
  const bool ns = layout == 2;  // livox absolute ns, else hesai absolute s
  const double k = ns ? 1e9 : 1.0;
  return make_cloud(h, {{"x", 0, kFloat32, 1}, {"y", 4, kFloat32, 1}, {"z", 8, kFloat32, 1},
                        {"intensity", 12, kUint8, 1}, {"timestamp", 13, kFloat64, 1}},
                    21, {x, y, z, in, {k * t0, k * (t0 + 0.05), k * (t0 + 0.09)}});
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: fuzz_make_corpus CORPUS_DIR\n");
    return 2;
  }
  root = argv[1];
  const fs::path tmp = fs::temp_directory_path() / ("trail_corpus_" + std::to_string(::getpid()));
  fs::create_directories(tmp);
  std::string err;

  // PLY scans: three points, and none.
  LidarScan scan;
  scan.id = 7;
  scan.t_start = 100.0;
  scan.t_end = 100.1;
  for (int i = 0; i < 3; ++i) {
    LidarPoint p;
    p.p_L = Eigen::Vector3f(1.0f + i, -2.0f, 0.5f * i);
    p.intensity = 10.0f * i;
    p.t = 100.0 + 0.03 * i;
    scan.points.push_back(p);
  }
  write_lidar_ply((tmp / "a.ply").string(), scan, &err);
  put("ply", "three_points.ply", slurp(tmp / "a.ply"));
  scan.points.clear();
  write_lidar_ply((tmp / "b.ply").string(), scan, &err);
  put("ply", "empty.ply", slurp(tmp / "b.ply"));

  // A two-scan dataset directory: CSVs (selector byte 0 imu, 1 radar, 2 tum) and meta.yaml.
  DatasetWriter w;
  w.open((tmp / "ds").string(), &err);
  std::vector<ImuSample> imu(3);
  for (int i = 0; i < 3; ++i) {
    imu[i].t = 100.0 + 0.005 * i;
    imu[i].gyro = Eigen::Vector3d(0.01, -0.02, 0.003 * i);
    imu[i].acc = Eigen::Vector3d(0.1, 0.2, 9.81);
  }
  w.add_imu(imu, &err);
  std::vector<RadarFrame> frames(2);
  for (int f = 0; f < 2; ++f) {
    frames[f].id = f;
    frames[f].t = 100.0 + 0.1 * f;
    for (int k = 0; k < 2; ++k) {
      RadarDetection d;
      d.p_R = Eigen::Vector3d(3 + k, 0.5 * k, 0.2);
      d.doppler = -0.3 + 0.1 * k;
      d.power = 15;
      frames[f].detections.push_back(d);
    }
  }
  w.add_radar(frames, &err);
  std::vector<StampedPose> gt(2);
  gt[0].t = 100.0;
  gt[1].t = 100.005;
  gt[1].T_W_I.t = Eigen::Vector3d(0.005, 0, 0);
  w.write_ground_truth(gt, &err);
  DatasetMeta meta;
  meta.sequence = "seed";
  meta.gt_rate_hz = 200;
  meta.num_scans = 0;
  meta.simulation_yaml = "{scene: tunnel, seed: 1}";
  meta.calibration.T_I_R.t = Eigen::Vector3d(0.1, 0, -0.05);
  w.close(meta, &err);
  put("csv", "imu.csv", "\x00" + slurp(tmp / "ds" / "imu.csv"));
  put("csv", "radar.csv", "\x01" + slurp(tmp / "ds" / "radar.csv"));
  put("csv", "groundtruth.tum", "\x02" + slurp(tmp / "ds" / "groundtruth.tum"));
  put("meta_yaml", "meta.yaml", slurp(tmp / "ds" / "meta.yaml"));

  // Scene YAML: every primitive type, motion, repeat and a sensors override.
  put("scene_yaml", "all_primitives.yaml",
      "name: seed\nduration_s: 5\n"
      "path: {speed_mps: 1, harmonics: 4, waypoints: [[0, 0, 1], [4, 0, 1], [4, 3, 1]]}\n"
      "primitives:\n"
      "  - {type: plane, normal: [0, 0, 1], offset: 0, lidar_reflectivity: 0.2, radar_rcs: 0.3}\n"
      "  - {type: box, center: [2, 5, 1], size: [1, 2, 2], yaw_deg: 30, mirror: false}\n"
      "  - {type: cylinder, base: [6, 0, 0], radius: 0.2, height: 3, axis: [0, 0, 1],\n"
      "     repeat: {count: 3, step: [0, 4, 0]}}\n"
      "  - {type: sphere, center: [-3, 0, 2], radius: 1,\n"
      "     motion: {axis: [1, 0, 0], amplitude: 2, period_s: 4, phase_deg: 90}}\n"
      "  - {type: tube, points: [[-10, 0, 1], [0, 0, 1], [5, 5, 1]], radius: 3}\n"
      "  - {type: tube_arc, center: [0, 0, 1], arc_radius: 10, start_deg: 0, sweep_deg: 90,\n"
      "     radius: 2, segments: 4}\n"
      "sensors: {lidar: {rate_hz: 10}}\n");

  // bag: section of a preset.
  put("bag_config", "preset.yaml",
      "estimator: {mode: rio}\n"
      "bag:\n"
      "  sequence: seed\n  imu_topic: /imu\n  lidar_topic: /lidar\n  radar_topic: /radar\n"
      "  radar_trigger_topic: /radar/trigger\n  reorder_window_s: 0.5\n"
      "  radar: {layout: rio, time_source: auto, trigger_match: bag_order,\n"
      "          trigger_min_latency_s: 0.01, trigger_max_latency_s: 0.2, doppler_sign: -1,\n"
      "          fields: {x: x, y: y, z: z, doppler: v_doppler_mps, power: snr_db}}\n"
      "  lidar: {time_layout: absolute_ns, scan_period_s: 0.1, min_range_m: 0.1,\n"
      "          fields: {x: x, y: y, z: z, intensity: intensity, time: timestamp}}\n"
      "  calibration:\n"
      "    gravity: 9.81\n    rates: {imu_hz: 200, lidar_hz: 10, radar_hz: 10}\n"
      "    radar_frame_ms: 18.5\n"
      "    extrinsics:\n"
      "      T_I_L: {q_xyzw: [0, 0, 0, 1], t: [0.01, 0.02, 0.03]}\n"
      "      T_I_R: {q_xyzw: [0, 0, 0.7071067811865476, 0.7071067811865476], t: [0.1, 0, 0]}\n"
      "    noise: {gyro_noise: 1e-4, accel_noise: 1e-3, gyro_bias_rw: 1e-5,\n"
      "            accel_bias_rw: 1e-4, doppler_sigma: 0.05, lidar_range_sigma: 0.02}\n");

  // Messages: selector bit 0 = CDR, (selector >> 1) % 3 = Header, Imu, PointCloud2.
  ImuMsg im;
  im.header = header(1600000000.25, 3, "imu_link");
  im.angular_velocity = Eigen::Vector3d(0.1, -0.2, 0.3);
  im.linear_acceleration = Eigen::Vector3d(0.0, 0.5, 9.8);
  for (int e = 0; e < 2; ++e) {
    const Encoding enc = e ? Encoding::kCdr : Encoding::kRos1;
    const std::string sfx = e ? "_cdr" : "_ros1";
    put("messages", "header" + sfx, std::uint8_t(e | 0 << 1), encode(header(1600000000.5, 9, "radar"), enc));
    put("messages", "imu" + sfx, std::uint8_t(e | 1 << 1), encode(im, enc));
    put("messages", "cloud" + sfx, std::uint8_t(e | 2 << 1), encode(radar_cloud(0, im.header), enc));
    LivoxCustomMsg lv;
    lv.header = header(1600000000.25, 3, "livox");
    lv.timebase = 1600000000250000000ull;
    lv.points = {{0, 3.0f, 0.5f, 0.2f, 40, 0, 0}, {40000, -4.0f, 1.0f, 1.0f, 90, 0, 2}};
    lv.point_num = 2;
    put("messages", "livox" + sfx, std::uint8_t(e | 3 << 1), encode(lv, enc));
    // PointCloud2 conversion: bits 1-2 radar layout, bits 3-4 LiDAR time layout.
    for (int layout = 0; layout < 3; ++layout) {
      put("pointcloud2", "radar" + std::to_string(layout) + sfx, std::uint8_t(e | layout << 1),
          encode(radar_cloud(layout, im.header), enc));
      put("pointcloud2", "lidar" + std::to_string(layout) + sfx, std::uint8_t(e | layout << 3),
          encode(lidar_cloud(layout, im.header), enc));
    }
  }

  // A ROS 1 bag with the four topics fuzz_ros1_bag configures: IMU at 200 Hz, triggers,
  // zero-stamped radar clouds timed by them, one Ouster-layout LiDAR scan. The same in MCAP
  // files for fuzz_mcap_bag: CDR zstd, CDR uncompressed with small chunks, ROS 1 lz4.
  struct Seed {
    const char* target;
    const char* name;
    Encoding enc;
    bool mcap;
    McapCompression comp;
    std::size_t chunk_bytes;
  };
  for (const Seed& sd : {Seed{"ros1_bag", "seed.bag", Encoding::kRos1, false, McapCompression::kNone, 0},
                         Seed{"mcap_bag", "cdr_zstd.mcap", Encoding::kCdr, true, McapCompression::kZstd, 1 << 20},
                         Seed{"mcap_bag", "cdr_chunks.mcap", Encoding::kCdr, true, McapCompression::kNone, 200},
                         Seed{"mcap_bag", "ros1_lz4.mcap", Encoding::kRos1, true, McapCompression::kLz4, 1 << 20}}) {
    const Encoding enc = sd.enc;
    const std::string bag = (tmp / sd.name).string();
    auto bw = sd.mcap ? BagWriter::create_mcap(bag, enc, sd.comp, &err, sd.chunk_bytes)
                      : BagWriter::create(bag, enc, &err);
    if (!bw) {
      std::fprintf(stderr, "%s\n", err.c_str());
      return 1;
    }
    const double t0 = 1600000000.0, rec = 1000.0;
    auto ns = [&](double t) { return std::int64_t((t + rec) * 1e9); };
    for (int i = 0; i < 4; ++i) {
      ImuMsg m = im;
      m.header = header(t0 + 0.005 * i, std::uint32_t(i), "imu");
      bw->write("/imu", type_name("sensor_msgs", "Imu", enc), ns(t0 + 0.005 * i), encode(m, enc), &err);
    }
    const HeaderMsg trig = header(t0 + 0.001, 0, "radar");
    bw->write("/radar/trigger", type_name("std_msgs", "Header", enc), ns(t0 + 0.001), encode(trig, enc), &err);
    bw->write("/radar", type_name("sensor_msgs", "PointCloud2", enc), ns(t0 + 0.012),
              encode(radar_cloud(0, header(0, 0, "radar")), enc), &err);
    bw->write("/lidar", type_name("sensor_msgs", "PointCloud2", enc), ns(t0 + 0.016),
              encode(lidar_cloud(0, header(t0, 0, "lidar")), enc), &err);
    if (!bw->close(&err)) {
      std::fprintf(stderr, "%s\n", err.c_str());
      return 1;
    }
    put(sd.target, sd.name, slurp(bag));
  }
  fs::remove_all(tmp);
  std::printf("corpus written to %s\n", root.string().c_str());
  return 0;
}
