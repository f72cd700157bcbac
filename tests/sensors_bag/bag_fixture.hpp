#pragma once
// Small synthetic bags for the reader tests: IMU, radar clouds in each driver layout, LiDAR
// clouds in each per-point time layout and trigger headers, written through BagWriter with
// explicit record times. Header stamps and record times use different clocks on
// purpose (record = header clock + 1000 s), so a reader that mixed them up would fail.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <unistd.h>

#include "sensors/bag/bag_writer.hpp"
#include "sensors/bag/cloud.hpp"
#include "sensors/bag/messages.hpp"

namespace trail::sensors::bag::testing {

constexpr double kT0 = 1600000000.0;      ///< [s] first header stamp
constexpr double kRecordOffset = 1000.0;  ///< [s] record clock - header clock

inline HeaderMsg header_at(double t, std::uint32_t seq = 0, const std::string& frame = "f") {
  HeaderMsg h;
  const auto ns = static_cast<std::int64_t>(std::llround(t * 1e9));
  h.sec = ns / 1000000000;
  h.nsec = static_cast<std::uint32_t>(ns % 1000000000);
  h.seq = seq;
  h.frame_id = frame;
  return h;
}

struct Det {
  double x, y, z, doppler, power;
};

/// Fields of a radar layout (names as the drivers publish them) and a cloud in it.
inline PointCloud2Msg radar_cloud(const std::string& layout, const HeaderMsg& h,
                                  const std::vector<Det>& dets) {
  std::vector<std::vector<double>> cols(7);
  for (const Det& d : dets) {
    const double range = std::sqrt(d.x * d.x + d.y * d.y + d.z * d.z);
    const double row[7] = {d.x, d.y, d.z, d.power, d.doppler, -90.0, range};
    for (int k = 0; k < 7; ++k) cols[std::size_t(k)].push_back(row[k]);
  }
  if (layout == "ti_mmwave")  // ti_mmwave_rospkg: padding at 12, point_step 32
    return make_cloud(h, {{"x", 0, kFloat32, 1}, {"y", 4, kFloat32, 1}, {"z", 8, kFloat32, 1},
                          {"intensity", 16, kFloat32, 1}, {"velocity", 20, kFloat32, 1}},
                      32, {cols[0], cols[1], cols[2], cols[3], cols[4]});
  if (layout == "rio")
    return make_cloud(h, {{"x", 0, kFloat32, 1}, {"y", 4, kFloat32, 1}, {"z", 8, kFloat32, 1},
                          {"snr_db", 12, kFloat32, 1}, {"v_doppler_mps", 16, kFloat32, 1},
                          {"noise_db", 20, kFloat32, 1}, {"range", 24, kFloat32, 1}},
                      28, {cols[0], cols[1], cols[2], cols[3], cols[4], cols[5], cols[6]});
  // coloradar: x, y, z, intensity, range, doppler
  return make_cloud(h, {{"x", 0, kFloat32, 1}, {"y", 4, kFloat32, 1}, {"z", 8, kFloat32, 1},
                        {"intensity", 12, kFloat32, 1}, {"range", 16, kFloat32, 1},
                        {"doppler", 20, kFloat32, 1}},
                    24, {cols[0], cols[1], cols[2], cols[3], cols[6], cols[4]});
}

struct LidarPt {
  double x, y, z, intensity, time;  ///< time in the layout's own unit
};

inline PointCloud2Msg lidar_cloud(const std::string& layout, const HeaderMsg& h,
                                  const std::vector<LidarPt>& pts) {
  std::vector<std::vector<double>> cols(5);
  for (const LidarPt& p : pts) {
    const double row[5] = {p.x, p.y, p.z, p.intensity, p.time};
    for (int k = 0; k < 5; ++k) cols[std::size_t(k)].push_back(row[k]);
  }
  if (layout == "ouster")  // os_cloud_node: t uint32 [ns] after the header stamp, ring uint16
    return make_cloud(h, {{"x", 0, kFloat32, 1}, {"y", 4, kFloat32, 1}, {"z", 8, kFloat32, 1},
                          {"intensity", 16, kFloat32, 1}, {"t", 20, kUint32, 1}},
                      48, cols);
  if (layout == "velodyne")  // velodyne_pointcloud: time float32 [s] from the stamp, ring uint16
    return make_cloud(h, {{"x", 0, kFloat32, 1}, {"y", 4, kFloat32, 1}, {"z", 8, kFloat32, 1},
                          {"intensity", 12, kFloat32, 1}, {"time", 18, kFloat32, 1}},
                      22, cols);
  // hesai / livox: timestamp float64 (absolute s / absolute ns)
  return make_cloud(h, {{"x", 0, kFloat32, 1}, {"y", 4, kFloat32, 1}, {"z", 8, kFloat32, 1},
                        {"intensity", 12, kFloat32, 1}, {"timestamp", 16, kFloat64, 1}},
                    26, cols);
}

/// A container and message encoding a fixture is written in.
struct BagKind {
  const char* name;
  Encoding enc;
  bool mcap = false;
  McapCompression compression = McapCompression::kNone;
};
/// Every kind the reader takes: ROS 1 .bag, ROS 2 .db3, and MCAP in both encodings and
/// every chunk compression.
inline std::vector<BagKind> all_bag_kinds() {
  return {{"ros1 bag", Encoding::kRos1},
          {"ros2 db3", Encoding::kCdr},
          {"mcap cdr zstd", Encoding::kCdr, true, McapCompression::kZstd},
          {"mcap cdr lz4", Encoding::kCdr, true, McapCompression::kLz4},
          {"mcap cdr uncompressed", Encoding::kCdr, true, McapCompression::kNone},
          {"mcap ros1 zstd", Encoding::kRos1, true, McapCompression::kZstd}};
}

/// Writes messages; bag order is record-time order (ties in call order).
class FixtureBag {
 public:
  FixtureBag(const std::string& path, Encoding enc) : path_(path), enc_(enc) {
    std::filesystem::remove_all(path);
    std::string err;
    w_ = BagWriter::create(path, enc, &err);
    if (!w_) FAIL(err);
  }
  /// An MCAP file (chunk_bytes small: several chunks even in a short fixture).
  FixtureBag(const std::string& path, Encoding enc, McapCompression compression, std::size_t chunk_bytes = 4096)
      : path_(path), enc_(enc) {
    std::filesystem::remove_all(path);
    std::string err;
    w_ = BagWriter::create_mcap(path, enc, compression, &err, chunk_bytes);
    if (!w_) FAIL(err);
  }
  FixtureBag(const std::string& path, const BagKind& kind)
      : FixtureBag(kind.mcap ? FixtureBag(path, kind.enc, kind.compression) : FixtureBag(path, kind.enc)) {}
  FixtureBag(FixtureBag&&) = default;
  Encoding encoding() const { return enc_; }
  const std::string& path() const { return path_; }

  /// `record_t` is the record time on the header clock (record clock = it + kRecordOffset).
  void imu(double t, const Eigen::Vector3d& gyro, const Eigen::Vector3d& acc, double record_t) {
    ImuMsg m;
    m.header = header_at(t, seq_++, "imu");
    m.angular_velocity = gyro;
    m.linear_acceleration = acc;
    raw("/imu", type_name("sensor_msgs", "Imu", enc_), encode(m, enc_), record_t);
  }
  void trigger(const HeaderMsg& h, double record_t) {
    raw("/radar/trigger", type_name("std_msgs", "Header", enc_), encode(h, enc_), record_t);
  }
  void cloud(const std::string& topic, const PointCloud2Msg& c, double record_t) {
    raw(topic, type_name("sensor_msgs", "PointCloud2", enc_), encode(c, enc_), record_t);
  }
  void raw(const std::string& topic, const std::string& type, const std::vector<std::uint8_t>& b,
           double record_t) {
    std::string err;
    const auto ns = static_cast<std::int64_t>(std::llround((record_t + kRecordOffset) * 1e9));
    if (!w_->write(topic, type, ns, b, &err)) FAIL(err);
  }
  void close() {
    std::string err;
    if (!w_->close(&err)) FAIL(err);
  }

 private:
  std::string path_;
  Encoding enc_;
  std::unique_ptr<BagWriter> w_;
  std::uint32_t seq_ = 0;
};

/// Fixture files of this process, removed when it exits.
struct FixtureFiles {
  std::vector<std::string> paths;
  ~FixtureFiles() {
    std::error_code ec;
    for (const auto& p : paths) std::filesystem::remove_all(p, ec);
  }
};
inline FixtureFiles& fixture_files() {
  static FixtureFiles files;
  return files;
}

/// A fixture file name unique to this process: ctest runs the test cases of one executable
/// as parallel processes in the same directory, and several cases write the same fixture.
inline std::string bag_path(const std::string& stem, Encoding enc, bool mcap = false) {
  std::string path = stem + "." + std::to_string(::getpid()) +
                     (mcap ? ".mcap" : enc == Encoding::kRos1 ? ".bag" : ".db3");
  fixture_files().paths.push_back(path);
  return path;
}
inline std::string bag_path(const std::string& stem, const BagKind& kind) {
  std::string tag = kind.name;
  std::replace(tag.begin(), tag.end(), ' ', '_');
  return bag_path(stem + "_" + tag, kind.enc, kind.mcap);
}

}  // namespace trail::sensors::bag::testing
