// Hand decoding of ROS 1 / CDR messages and PointCloud2 field access, checked against bytes
// written out by hand (and, for the ROS 1 header, bytes copied from a real recording).
#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>

#include "sensors/bag/cloud.hpp"
#include "sensors/bag/messages.hpp"

using namespace trail::sensors;
using namespace trail::sensors::bag;

namespace {
template <typename T>
void put(std::vector<std::uint8_t>* b, T v) {
  const auto* p = reinterpret_cast<const std::uint8_t*>(&v);
  b->insert(b->end(), p, p + sizeof(T));
}
bool contains(const std::string& s, const std::string& what) { return s.find(what) != std::string::npos; }
}  // namespace

TEST_CASE("ROS 1 header bytes match a real recording's trigger message", "[bag][messages]") {
  // /sensor_platform/radar_right/trigger, first message of ti_mmwave_rospkg_demo.bag.
  const std::vector<std::uint8_t> real = {0x6d, 0x00, 0x00, 0x00, 0x39, 0xbf, 0x44, 0x61, 0xa8, 0xac,
                                          0xe2, 0x36, 0x03, 0x00, 0x00, 0x00, 0x50, 0x42, 0x34};
  HeaderMsg h;
  std::string err;
  REQUIRE(decode(real.data(), real.size(), Encoding::kRos1, &h, &err));
  CHECK(h.seq == 109);
  CHECK(h.sec == 1631895353);
  CHECK(h.nsec == 920825000u);
  CHECK(h.frame_id == "PB4");
  CHECK(encode(h, Encoding::kRos1) == real);
}

TEST_CASE("CDR header and Imu decode from hand-written bytes with CDR alignment", "[bag][messages]") {
  // Encapsulation (CDR little-endian), stamp {sec 5, nanosec 7}, frame_id "abcd" (5 bytes
  // with NUL), then 7 bytes of padding: the first double sits at offset 24 of the payload.
  std::vector<std::uint8_t> b = {0x00, 0x01, 0x00, 0x00};
  put<std::int32_t>(&b, 5);
  put<std::uint32_t>(&b, 7);
  put<std::uint32_t>(&b, 5);
  for (char ch : std::string("abcd")) b.push_back(std::uint8_t(ch));
  b.push_back(0);
  HeaderMsg h;
  std::string err;
  REQUIRE(decode(b.data(), b.size(), Encoding::kCdr, &h, &err));
  CHECK(h.sec == 5);
  CHECK(h.nsec == 7u);
  CHECK(h.frame_id == "abcd");
  CHECK(encode(h, Encoding::kCdr) == b);

  b.insert(b.end(), 7, 0);  // payload offset 17 -> 24 (offsets count after the encapsulation)
  REQUIRE(b.size() == 4 + 24);
  const double q[4] = {0.1, 0.2, 0.3, 0.9};
  for (double v : q) put<double>(&b, v);
  for (int i = 0; i < 9; ++i) put<double>(&b, 0.0);
  for (double v : {1.5, -2.5, 3.5}) put<double>(&b, v);
  for (int i = 0; i < 9; ++i) put<double>(&b, 0.0);
  for (double v : {0.25, 0.5, 9.75}) put<double>(&b, v);
  for (int i = 0; i < 9; ++i) put<double>(&b, 0.0);
  ImuMsg m;
  REQUIRE(decode(b.data(), b.size(), Encoding::kCdr, &m, &err));
  CHECK(m.orientation_xyzw[3] == 0.9);
  CHECK(m.angular_velocity == Eigen::Vector3d(1.5, -2.5, 3.5));
  CHECK(m.linear_acceleration == Eigen::Vector3d(0.25, 0.5, 9.75));
  m.orientation_xyzw = Eigen::Vector4d(q[0], q[1], q[2], q[3]);
  CHECK(encode(m, Encoding::kCdr) == b);
}

TEST_CASE("messages round trip in both encodings for every frame_id length", "[bag][messages]") {
  for (Encoding enc : {Encoding::kRos1, Encoding::kCdr}) {
    for (int len = 0; len < 9; ++len) {
      ImuMsg m;
      m.header.seq = enc == Encoding::kRos1 ? 42 : 0;
      m.header.sec = 1700000000;
      m.header.nsec = 123456789;
      m.header.frame_id = std::string(std::size_t(len), 'f');
      m.angular_velocity = Eigen::Vector3d(0.1, -0.2, 0.3);
      m.linear_acceleration = Eigen::Vector3d(-1, 2, 9.81);
      const auto bytes = encode(m, enc);
      ImuMsg back;
      std::string err;
      REQUIRE(decode(bytes.data(), bytes.size(), enc, &back, &err));
      CHECK(back.header.seq == m.header.seq);
      CHECK(back.header.sec == m.header.sec);
      CHECK(back.header.nsec == m.header.nsec);
      CHECK(back.header.frame_id == m.header.frame_id);
      CHECK(back.angular_velocity == m.angular_velocity);
      CHECK(back.linear_acceleration == m.linear_acceleration);

      HeaderMsg hh = m.header;
      PointCloud2Msg c = make_cloud(hh, {{"x", 0, kFloat32, 1}, {"v", 4, kFloat64, 1}}, 12,
                                    {{1.0, 2.0, 3.0}, {-0.5, 0.25, 8.0}});
      const auto cb = encode(c, enc);
      PointCloud2Msg cback;
      REQUIRE(decode(cb.data(), cb.size(), enc, &cback, &err));
      CHECK(cback.width == 3);
      CHECK(cback.point_step == 12);
      CHECK(cback.row_step == 36);
      REQUIRE(cback.fields.size() == 2);
      CHECK(cback.fields[1].name == "v");
      CHECK(cback.fields[1].offset == 4);
      CHECK(cback.fields[1].datatype == kFloat64);
      CHECK(cback.data == c.data);
    }
  }
}

TEST_CASE("every truncation of a message is an error, never a crash", "[bag][messages]") {
  for (Encoding enc : {Encoding::kRos1, Encoding::kCdr}) {
    ImuMsg m;
    m.header.frame_id = "imu_link";
    const auto imu = encode(m, enc);
    PointCloud2Msg c = make_cloud(m.header, {{"x", 0, kFloat32, 1}, {"y", 4, kFloat32, 1}}, 8,
                                  {{1, 2}, {3, 4}});
    const auto cloud = encode(c, enc);
    std::string err;
    for (std::size_t n = 0; n < imu.size(); ++n) {
      ImuMsg out;
      CHECK_FALSE(decode(imu.data(), n, enc, &out, &err));
    }
    // A CDR bool may be followed by nothing: every prefix shorter than the full message
    // misses at least is_dense.
    for (std::size_t n = 0; n < cloud.size(); ++n) {
      PointCloud2Msg out;
      CHECK_FALSE(decode(cloud.data(), n, enc, &out, &err));
    }
    CHECK(contains(err, "truncated"));
  }
}

TEST_CASE("an absurd length field is an error before anything is allocated", "[bag][messages]") {
  for (Encoding enc : {Encoding::kRos1, Encoding::kCdr}) {
    PointCloud2Msg c;
    c.header.frame_id = "r";
    auto bytes = encode(c, enc);
    // The data length is the last uint32 before the trailing is_dense byte (no data).
    const std::size_t pos = bytes.size() - 1 - 4;
    const std::uint32_t huge = 0xfffffff0u;
    std::memcpy(&bytes[pos], &huge, 4);
    PointCloud2Msg out;
    std::string err;
    CHECK_FALSE(decode(bytes.data(), bytes.size(), enc, &out, &err));
    CHECK(contains(err, "truncated"));
  }
}

TEST_CASE("PointField datatypes, offsets and endianness are honoured", "[bag][cloud]") {
  const std::vector<PointFieldMsg> fields = {
      {"i8", 0, kInt8, 1},    {"u8", 1, kUint8, 1},    {"i16", 2, kInt16, 1},
      {"u16", 4, kUint16, 1}, {"i32", 8, kInt32, 1},   {"u32", 12, kUint32, 1},
      {"f32", 16, kFloat32, 1}, {"f64", 24, kFloat64, 1}};
  const std::vector<std::vector<double>> cols = {{-5}, {200}, {-30000}, {60000}, {-2000000000},
                                                 {4000000000.0}, {1.5f}, {-1e300}};
  for (bool big : {false, true}) {
    PointCloud2Msg c = make_cloud(HeaderMsg{}, fields, 32, cols, big);
    if (big) {  // the f32 field's bytes are really stored big-endian
      const float v = 1.5f;
      std::uint8_t le[4];
      std::memcpy(le, &v, 4);
      CHECK(c.data[16] == le[3]);
    }
    for (std::size_t k = 0; k < fields.size(); ++k) {
      FieldReader r;
      std::string err;
      REQUIRE(r.init(c, fields[k].name, &err));
      CHECK(r.read(c.data.data()) == cols[k][0]);
    }
  }
  PointCloud2Msg c = make_cloud(HeaderMsg{}, fields, 32, cols);
  FieldReader r;
  std::string err;
  CHECK_FALSE(r.init(c, "missing", &err));
  CHECK(contains(err, "no field 'missing'"));
  CHECK(contains(err, "f64"));
  c.point_step = 28;  // f64 at offset 24 no longer fits
  CHECK_FALSE(r.init(c, "f64", &err));
  CHECK(contains(err, "does not fit"));
  c.fields[0].datatype = 9;
  CHECK_FALSE(r.init(c, "i8", &err));
  CHECK(contains(err, "unknown datatype"));
}

TEST_CASE("a cloud whose data is shorter than its geometry is a truncation error", "[bag][cloud]") {
  PointCloud2Msg c = make_cloud(HeaderMsg{}, {{"x", 0, kFloat32, 1}, {"y", 4, kFloat32, 1},
                                              {"z", 8, kFloat32, 1}, {"velocity", 12, kFloat32, 1}},
                                16, {{1, 2}, {1, 2}, {1, 2}, {0, 0}});
  std::string err;
  REQUIRE(check_cloud_geometry(c, &err));
  c.data.pop_back();
  CHECK_FALSE(check_cloud_geometry(c, &err));
  CHECK(contains(err, "truncated cloud"));
  std::vector<RadarDetection> det;
  PointDrops drops;
  RadarReadOptions opt;
  opt.fields.power = "";
  CHECK_FALSE(radar_detections(c, opt, &det, &drops, &err));
  c.data.push_back(0);
  c.row_step = 31;  // < width * point_step
  CHECK_FALSE(check_cloud_geometry(c, &err));
  CHECK(contains(err, "row_step"));
}

TEST_CASE("Livox CustomMsg decodes from hand-written bytes in both encodings", "[bag][messages][livox]") {
  // Header {sec 3, nsec 4, "f"}, timebase 1.7e18 + 5 ns, point_num 2, lidar_id 7, rsvd, and
  // two points. ROS 1: packed, 19 bytes a point. CDR: timebase aligned to 8 (payload offset
  // 16), each point's offset_time to 4 (points 20 apart, one byte of padding between).
  const std::uint64_t timebase = 1700000000000000005ull;
  struct P {
    std::uint32_t off;
    float x, y, z;
    std::uint8_t refl, tag, line;
  };
  const P pts[2] = {{0, 1.5f, -2.0f, 0.25f, 10, 0x10, 1}, {1000, 3.0f, 4.0f, -1.0f, 200, 0, 3}};
  auto put_point = [](std::vector<std::uint8_t>* v, const P& p) {  // the 19 packed bytes
    put<std::uint32_t>(v, p.off);
    put<float>(v, p.x);
    put<float>(v, p.y);
    put<float>(v, p.z);
    v->push_back(p.refl);
    v->push_back(p.tag);
    v->push_back(p.line);
  };
  std::vector<std::uint8_t> r1;
  put<std::uint32_t>(&r1, 9);  // seq
  put<std::uint32_t>(&r1, 3);
  put<std::uint32_t>(&r1, 4);
  put<std::uint32_t>(&r1, 1);
  r1.push_back('f');
  put<std::uint64_t>(&r1, timebase);
  put<std::uint32_t>(&r1, 2);
  r1.push_back(7);
  r1.insert(r1.end(), 3, 0);
  put<std::uint32_t>(&r1, 2);
  for (const P& p : pts) put_point(&r1, p);
  std::vector<std::uint8_t> cdr = {0x00, 0x01, 0x00, 0x00};
  put<std::int32_t>(&cdr, 3);
  put<std::uint32_t>(&cdr, 4);
  put<std::uint32_t>(&cdr, 2);
  cdr.push_back('f');
  cdr.push_back(0);
  cdr.insert(cdr.end(), 2, 0);  // payload 14 -> 16
  put<std::uint64_t>(&cdr, timebase);
  put<std::uint32_t>(&cdr, 2);
  cdr.push_back(7);
  cdr.insert(cdr.end(), 3, 0);
  put<std::uint32_t>(&cdr, 2);  // payload 32
  for (int i = 0; i < 2; ++i) {
    put_point(&cdr, pts[i]);
    if (i == 0) cdr.push_back(0);  // the next offset_time aligns to 4
  }
  for (Encoding enc : {Encoding::kRos1, Encoding::kCdr}) {
    const std::vector<std::uint8_t>& b = enc == Encoding::kRos1 ? r1 : cdr;
    INFO((enc == Encoding::kRos1 ? "ros1" : "cdr"));
    LivoxCustomMsg m;
    std::string err;
    REQUIRE(decode(b.data(), b.size(), enc, &m, &err));
    CHECK(m.header.sec == 3);
    CHECK(m.header.frame_id == "f");
    CHECK(m.timebase == timebase);
    CHECK(m.point_num == 2);
    CHECK(m.lidar_id == 7);
    REQUIRE(m.points.size() == 2);
    CHECK(m.points[1].offset_time == 1000);
    CHECK(m.points[1].y == 4.0f);
    CHECK(m.points[1].reflectivity == 200);
    CHECK(m.points[1].line == 3);
    CHECK(m.points[0].tag == 0x10);
    if (enc == Encoding::kCdr) m.header.seq = 0;
    CHECK(encode(m, enc) == b);
    for (std::size_t n = 0; n < b.size(); ++n) {
      LivoxCustomMsg out;
      CHECK_FALSE(decode(b.data(), n, enc, &out, &err));
    }
    CHECK(contains(err, "truncated"));
    CHECK(is_livox_custom_type(enc == Encoding::kRos1 ? "livox_ros_driver/CustomMsg" : "livox_ros_driver2/msg/CustomMsg", enc));
    CHECK_FALSE(is_livox_custom_type("sensor_msgs/PointCloud2", enc));
  }
}
