// MCAP storage: a file assembled byte by byte from the specification's record tables (not
// by our writer), message order across chunks, split bags, and corrupt or cut-short files.
// The writer's round trips through BagReader are in test_bag_reader.cpp (all_bag_kinds()).
#include <catch2/catch.hpp>

#include <zstd.h>

#include <filesystem>
#include <fstream>
#include <iterator>

#include "sensors/bag/bag_reader.hpp"
#include "sensors/bag/storage.hpp"
#include "sensors_bag/bag_fixture.hpp"

using namespace trail::sensors;
using namespace trail::sensors::bag;
using namespace trail::sensors::bag::testing;
namespace fs = std::filesystem;

namespace {

bool contains(const std::string& s, const std::string& what) { return s.find(what) != std::string::npos; }

// Little-endian serialisation as the specification's "Serialization" section states it.
struct Bytes {
  std::vector<std::uint8_t> b;
  Bytes& u8(std::uint8_t v) {
    b.push_back(v);
    return *this;
  }
  Bytes& u16(std::uint16_t v) { return le(v, 2); }
  Bytes& u32(std::uint32_t v) { return le(v, 4); }
  Bytes& u64(std::uint64_t v) { return le(v, 8); }
  Bytes& str(const std::string& s) {
    u32(std::uint32_t(s.size()));
    b.insert(b.end(), s.begin(), s.end());
    return *this;
  }
  Bytes& raw(const std::vector<std::uint8_t>& v) {
    b.insert(b.end(), v.begin(), v.end());
    return *this;
  }
  /// <opcode><uint64 content length><content>
  Bytes& record(std::uint8_t op, const Bytes& content) {
    u8(op).u64(content.b.size());
    return raw(content.b);
  }
  Bytes& magic() { return raw({0x89, 'M', 'C', 'A', 'P', '0', '\r', '\n'}); }
  Bytes& le(std::uint64_t v, int n) {
    for (int i = 0; i < n; ++i) b.push_back(std::uint8_t(v >> (8 * i)));
    return *this;
  }
};

Bytes imu_message(std::uint16_t channel, std::uint32_t seq, double stamp, double record_t) {
  ImuMsg m;
  m.header = header_at(stamp, seq, "imu");
  m.angular_velocity = Eigen::Vector3d(0.01 * seq, 0, 0);
  m.linear_acceleration = Eigen::Vector3d(0, 0, 9.81);
  const auto t = std::uint64_t(std::llround(record_t * 1e9));
  Bytes c;
  c.u16(channel).u32(seq).u64(t).u64(t).raw(encode(m, Encoding::kCdr));
  return c;
}

void write_file(const std::string& path, const Bytes& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(bytes.b.data()), std::streamsize(bytes.b.size()));
}

std::string temp_path(const std::string& stem) { return bag_path(stem, Encoding::kCdr, true); }

// IMU and a radar topic (the reader needs a LiDAR or radar topic); the tests count the IMU.
BagConfig imu_config() {
  BagConfig c;
  c.imu_topic = "/imu";
  c.radar_topic = "/radar";
  c.calibration.radar_frame_ms = 18.5;
  return c;
}

PointCloud2Msg one_radar_cloud(double stamp) {
  return radar_cloud("ti_mmwave", header_at(stamp), {{1.0, 0.5, -0.25, -0.75, 12.5}});
}

Bytes radar_message(std::uint16_t channel, double stamp, double record_t) {
  const auto t = std::uint64_t(std::llround(record_t * 1e9));
  Bytes c;
  c.u16(channel).u32(0).u64(t).u64(t).raw(encode(one_radar_cloud(stamp), Encoding::kCdr));
  return c;
}

}  // namespace

TEST_CASE("an MCAP file assembled from the specification's records is read", "[bag][mcap]") {
  // Header; Schema 1 and Channel 3 at top level; two unchunked messages; an uncompressed
  // chunk holding a second channel's definition and two messages; a Message Index and an
  // Attachment (skipped); Data End; Footer without a summary (counts by a reading pass).
  Bytes schema, channel, header, chunk_records;
  header.str("ros2").str("a hand-written test file");
  schema.u16(1).str("sensor_msgs/msg/Imu").str("ros2msg").str("");
  channel.u16(3).u16(1).str("/imu").str("cdr").u32(0);
  Bytes other_channel;
  other_channel.u16(4).u16(1).str("/other").str("cdr").u32(0);
  Bytes cloud_schema, radar_channel;
  cloud_schema.u16(2).str("sensor_msgs/msg/PointCloud2").str("ros2msg").str("");
  radar_channel.u16(5).u16(2).str("/radar").str("cdr").u32(0);
  chunk_records.record(0x04, other_channel)
      .record(0x05, imu_message(3, 2, kT0 + 0.010, 5.010))
      .record(0x05, imu_message(4, 9, kT0 + 0.012, 5.012))
      .record(0x05, imu_message(3, 3, kT0 + 0.015, 5.015));
  Bytes chunk;
  chunk.u64(5'010'000'000).u64(5'015'000'000).u64(chunk_records.b.size()).u32(0).str("")
      .u64(chunk_records.b.size()).raw(chunk_records.b);
  Bytes attachment;
  attachment.u64(1).u64(0).str("calib.yaml").str("text/plain").u64(3).raw({'a', 'b', 'c'}).u32(0);
  Bytes message_index;
  message_index.u16(3).u32(0);
  Bytes data_end, footer;
  data_end.u32(0);
  footer.u64(0).u64(0).u32(0);
  Bytes file;
  file.magic()
      .record(0x01, header)
      .record(0x03, schema)
      .record(0x04, channel)
      .record(0x05, imu_message(3, 0, kT0, 5.000))
      .record(0x05, imu_message(3, 1, kT0 + 0.005, 5.005))
      .record(0x03, cloud_schema)
      .record(0x04, radar_channel)
      .record(0x05, radar_message(5, kT0 + 0.008, 5.009))
      .record(0x06, chunk)
      .record(0x07, message_index)
      .record(0x09, attachment)
      .record(0x0F, data_end)
      .record(0x02, footer)
      .magic();
  const std::string path = temp_path("mcap_spec");
  write_file(path, file);

  std::vector<std::string> files;
  std::string detail;
  CHECK(detect_bag_format(path, &files, &detail) == BagFormat::kMcap);
  CHECK(files == std::vector<std::string>{path});
  BagReader r;
  std::string err;
  if (!r.open(path, imu_config(), &err)) FAIL(err);
  REQUIRE(r.topics().size() == 3);
  CHECK(r.topics()[0].name == "/imu");
  CHECK(r.topics()[0].type == "sensor_msgs/msg/Imu");
  CHECK(r.topics()[0].count == 4);
  CHECK(r.topics()[1].name == "/other");
  CHECK(r.topics()[1].count == 1);
  CHECK(r.topics()[2].type == "sensor_msgs/msg/PointCloud2");
  CHECK(r.message_count() == 5);
  std::vector<ImuSample> imu;
  std::vector<RadarFrame> radar;
  if (!r.read_all(&imu, &radar, nullptr, &err)) FAIL(err);
  REQUIRE(radar.size() == 1);
  CHECK(radar[0].t == Approx(kT0 + 0.008 + 0.00925).margin(1e-6).epsilon(0));
  REQUIRE(radar[0].detections.size() == 1);
  CHECK(radar[0].detections[0].doppler == -0.75);
  REQUIRE(imu.size() == 4);
  const double want_t[4] = {0.0, 0.005, 0.010, 0.015};
  for (std::size_t i = 0; i < 4; ++i) {
    CHECK(imu[i].t == Approx(kT0 + want_t[i]).margin(1e-6).epsilon(0));
    CHECK(imu[i].gyro.x() == Approx(0.01 * double(i)));
  }
}

TEST_CASE("MCAP messages come out by log_time across chunks, whatever the file order", "[bag][mcap][order]") {
  // Our writer with one message per chunk; the messages written out of log-time order, so
  // the chunks overlap and come in the wrong order in the file.
  const std::string path = temp_path("mcap_order");
  const std::vector<double> record_t = {0.30, 0.10, 0.20, 0.10, 0.50, 0.40, 0.00};
  {
    FixtureBag b(path, Encoding::kCdr, McapCompression::kZstd, 1);
    for (std::size_t i = 0; i < record_t.size(); ++i)
      b.imu(kT0 + 0.01 * double(i), Eigen::Vector3d(double(i), 0, 0), Eigen::Vector3d(0, 0, 9.81), record_t[i]);
    b.close();
  }
  std::string err;
  auto storage = open_mcap_storage({path}, &err);
  if (!storage) FAIL(err);
  std::vector<std::pair<std::int64_t, double>> seen;  // (log time, which message)
  REQUIRE(storage->for_each({"/imu"},
                            [&](const RawMessage& m) {
                              ImuMsg msg;
                              std::string e;
                              REQUIRE(decode(m.data, m.size, Encoding::kCdr, &msg, &e));
                              seen.emplace_back(m.bag_time_ns, msg.angular_velocity.x());
                              return true;
                            },
                            &err));
  // By log time; the two at 0.10 in the order they were written (message 1, then 3).
  const std::vector<double> want = {6, 1, 3, 2, 0, 5, 4};
  REQUIRE(seen.size() == want.size());
  for (std::size_t i = 0; i < want.size(); ++i) {
    INFO("position " << i);
    CHECK(seen[i].second == want[i]);
    if (i > 0) CHECK(seen[i].first >= seen[i - 1].first);
  }
  // A visitor that stops ends the walk.
  int visits = 0;
  CHECK_FALSE(storage->for_each({"/imu"}, [&](const RawMessage&) { return ++visits < 3; }, &err));
  CHECK(visits == 3);
}

TEST_CASE("a ROS 2 bag directory of MCAP files is read in the listed order", "[bag][mcap][ros2]") {
  const std::string dir = "mcap_dir." + std::to_string(::getpid());
  fixture_files().paths.push_back(dir);
  fs::remove_all(dir);
  fs::create_directories(dir);
  for (int part = 0; part < 2; ++part) {
    FixtureBag b(dir + "/part_" + std::to_string(part) + ".mcap", Encoding::kCdr, McapCompression::kLz4);
    for (int i = 0; i < 50; ++i) {
      const double t = kT0 + 0.25 * part + 0.005 * i;
      b.imu(t, Eigen::Vector3d::Zero(), Eigen::Vector3d(0, 0, 9.81), t);
    }
    b.cloud("/radar", one_radar_cloud(kT0 + 0.25 * part + 0.1), kT0 + 0.25 * part + 0.12);
    b.close();
  }
  std::ofstream(dir + "/metadata.yaml")
      << "rosbag2_bagfile_information:\n  version: 8\n  storage_identifier: mcap\n"
         "  relative_file_paths: [part_0.mcap, part_1.mcap]\n";
  std::vector<std::string> files;
  std::string detail;
  CHECK(detect_bag_format(dir, &files, &detail) == BagFormat::kMcap);
  CHECK(files.size() == 2);
  CHECK(looks_like_bag(dir));
  BagReader r;
  std::string err;
  if (!r.open(dir, imu_config(), &err)) FAIL(err);
  CHECK(r.message_count() == 102);
  std::vector<ImuSample> imu;
  std::vector<RadarFrame> radar;
  if (!r.read_all(&imu, &radar, nullptr, &err)) FAIL(err);
  REQUIRE(imu.size() == 100);
  CHECK(radar.size() == 2);
  CHECK(imu.back().t == Approx(kT0 + 0.25 + 0.245).margin(1e-6).epsilon(0));
  // A listed file that is not there, or a .db3 in an MCAP bag, is named.
  std::ofstream(dir + "/metadata.yaml")
      << "rosbag2_bagfile_information:\n  storage_identifier: mcap\n  relative_file_paths: [part_0.mcap, gone.mcap]\n";
  CHECK_FALSE(r.open(dir, imu_config(), &err));
  CHECK(contains(err, "gone.mcap, which does not exist"));
  // rosbag2's whole-file compression (compression_mode: file): decompressed to a temporary
  // copy, read the same, the copy gone with the reader.
  for (int part = 0; part < 2; ++part) {
    const std::string plain = dir + "/part_" + std::to_string(part) + ".mcap";
    std::ifstream in(plain, std::ios::binary);
    const std::vector<char> raw((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::vector<char> packed(ZSTD_compressBound(raw.size()));
    packed.resize(ZSTD_compress(packed.data(), packed.size(), raw.data(), raw.size(), 3));
    std::ofstream(plain + ".zstd", std::ios::binary).write(packed.data(), std::streamsize(packed.size()));
    fs::remove(plain);
  }
  std::ofstream(dir + "/metadata.yaml")
      << "rosbag2_bagfile_information:\n  storage_identifier: mcap\n  compression_format: zstd\n"
         "  compression_mode: FILE\n  relative_file_paths: [part_0.mcap.zstd, part_1.mcap.zstd]\n";
  std::string temp;
  {
    BagReader z;
    if (!z.open(dir, imu_config(), &err)) FAIL(err);
    std::vector<ImuSample> imu_z;
    if (!z.read_all(&imu_z, nullptr, nullptr, &err)) FAIL(err);
    REQUIRE(imu_z.size() == imu.size());
    for (std::size_t i = 0; i < imu.size(); ++i) REQUIRE(imu_z[i].t == imu[i].t);
    // One compressed file given directly reads too.
    BagReader one;
    if (!one.open(dir + "/part_1.mcap.zstd", imu_config(), &err)) FAIL(err);
    CHECK(one.sequence() == "part_1");
    CHECK(one.message_count() == 51);
    for (const auto& e : fs::directory_iterator(fs::temp_directory_path()))
      if (e.path().filename().string().rfind("trail_bag_" + std::to_string(::getpid()) + "_", 0) == 0) temp = e.path();
    CHECK(!temp.empty());
  }
  CHECK_FALSE(fs::exists(temp));
  // A cut compressed file is an error naming it.
  fs::resize_file(dir + "/part_0.mcap.zstd", fs::file_size(dir + "/part_0.mcap.zstd") / 2);
  CHECK_FALSE(r.open(dir, imu_config(), &err));
  CHECK(contains(err, "part_0.mcap.zstd"));
}

TEST_CASE("corrupt and cut-short MCAP files are errors naming the file and the place", "[bag][mcap][errors]") {
  const std::string path = temp_path("mcap_corrupt");
  auto write_good = [&](McapCompression comp) {
    FixtureBag b(path, Encoding::kCdr, comp, 2048);
    for (int i = 0; i < 200; ++i) {
      const double t = kT0 + 0.005 * i;
      b.imu(t, Eigen::Vector3d(0.1, 0, 0), Eigen::Vector3d(0, 0, 9.81), t);
      if (i % 20 == 10) b.cloud("/radar", one_radar_cloud(t), t + 0.01);
    }
    b.close();
  };
  auto read = [&](std::string* err) {
    BagReader r;
    std::vector<ImuSample> imu;
    return r.open(path, imu_config(), err) && r.read_all(&imu, nullptr, nullptr, err);
  };
  auto bytes = [&] {
    std::ifstream in(path, std::ios::binary);
    return std::vector<char>((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  };
  auto put = [&](const std::vector<char>& b) {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(b.data(), std::streamsize(b.size()));
  };
  std::string err;
  for (McapCompression comp : {McapCompression::kNone, McapCompression::kZstd, McapCompression::kLz4}) {
    INFO("compression " << int(comp));
    write_good(comp);
    REQUIRE(read(&err));
    // Cut anywhere: an error naming the file (never a crash or a partial read called good).
    const std::vector<char> good = bytes();
    for (std::size_t cut : {good.size() / 2, std::size_t(40), std::size_t(12)}) {
      INFO("cut at " << cut);
      put(std::vector<char>(good.begin(), good.begin() + std::ptrdiff_t(cut)));
      CHECK_FALSE(read(&err));
      CHECK(contains(err, path));
      if (cut != 12) CHECK(contains(err, "cut short"));
    }
    // Cut inside the trailing magic: the data section is whole (it ends with Data End), so
    // everything is read, without the summary.
    put(std::vector<char>(good.begin(), good.end() - 3));
    CHECK(read(&err));
    // A flipped byte inside the first chunk's stored records: CRC or decompressor error.
    std::vector<char> flipped = good;
    flipped[200] = char(flipped[200] ^ 0x5A);
    put(flipped);
    CHECK_FALSE(read(&err));
    CHECK(contains(err, "Chunk record at byte"));
  }
  // Another major version, another compression, a message before its channel.
  Bytes v1;
  v1.raw({0x89, 'M', 'C', 'A', 'P', '1', '\r', '\n'});
  write_file(path, v1);
  CHECK_FALSE(read(&err));
  CHECK(contains(err, "major version '1'"));

  Bytes header, schema, channel, chunk_records, chunk, data_end, footer;
  header.str("ros2").str("");
  schema.u16(1).str("sensor_msgs/msg/Imu").str("ros2msg").str("");
  channel.u16(1).u16(1).str("/imu").str("cdr").u32(0);
  chunk_records.record(0x03, schema).record(0x04, channel).record(0x05, imu_message(1, 0, kT0, 1.0));
  chunk.u64(1).u64(1).u64(chunk_records.b.size()).u32(0).str("brotli").u64(chunk_records.b.size()).raw(chunk_records.b);
  data_end.u32(0);
  footer.u64(0).u64(0).u32(0);
  Bytes odd;
  odd.magic().record(0x01, header).record(0x06, chunk).record(0x0F, data_end).record(0x02, footer).magic();
  write_file(path, odd);
  CHECK_FALSE(read(&err));
  CHECK(contains(err, "unknown compression 'brotli'"));

  Bytes orphan;
  orphan.magic().record(0x01, header).record(0x05, imu_message(7, 0, kT0, 1.0)).record(0x0F, data_end)
      .record(0x02, footer).magic();
  write_file(path, orphan);
  CHECK_FALSE(read(&err));
  CHECK(contains(err, "on channel 7, which no Channel record defines"));

  // A JSON channel named where a ROS type was expected.
  Bytes json_channel;
  json_channel.u16(1).u16(1).str("/imu").str("json").u32(0);
  Bytes json;
  json.magic().record(0x01, header).record(0x03, schema).record(0x04, json_channel).record(0x0F, data_end)
      .record(0x02, footer).magic();
  write_file(path, json);
  CHECK_FALSE(read(&err));
  CHECK(contains(err, "no MCAP channel in a ROS message encoding"));
  CHECK(contains(err, "/imu [sensor_msgs/msg/Imu [json encoding]]"));
}
