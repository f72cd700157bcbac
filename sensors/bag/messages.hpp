#pragma once
// The ROS message types trail-odom reads (std_msgs/Header, sensor_msgs/Imu,
// sensor_msgs/PointCloud2, and Livox's CustomMsg, the point format livox_ros_driver and
// livox_ros_driver2 publish with xfer_format 1), decoded by hand from their serialized bytes — ROS 1
// serialization (little-endian, packed, uint32-length strings and arrays) or ROS 2 CDR
// (encapsulation header, natural alignment, NUL-terminated strings) — so no
// message-generation package is needed. Encoders are the exact inverses (used to write
// test bags). Decoding is bounds-checked: short or inconsistent bytes are an error, never a
// read past the end.
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace trail::sensors::bag {

enum class Encoding {
  kRos1,  ///< ROS 1 serialization (rosbag V2.0)
  kCdr,   ///< ROS 2 CDR with its 4-byte encapsulation header (rosbag2 sqlite3 storage)
};

struct HeaderMsg {
  std::uint32_t seq = 0;     ///< ROS 1 only (0 in ROS 2)
  std::int64_t sec = 0;      ///< stamp seconds
  std::uint32_t nsec = 0;    ///< stamp nanoseconds, < 1e9
  std::string frame_id;

  double stamp_s() const { return double(sec) + 1e-9 * double(nsec); }
  bool stamp_is_zero() const { return sec == 0 && nsec == 0; }
};

struct ImuMsg {
  HeaderMsg header;
  Eigen::Vector4d orientation_xyzw = Eigen::Vector4d(0, 0, 0, 1);
  Eigen::Vector3d angular_velocity = Eigen::Vector3d::Zero();     ///< [rad/s]
  Eigen::Vector3d linear_acceleration = Eigen::Vector3d::Zero();  ///< [m/s^2]
};

/// sensor_msgs/PointField datatype constants.
enum PointFieldType : std::uint8_t {
  kInt8 = 1, kUint8 = 2, kInt16 = 3, kUint16 = 4, kInt32 = 5, kUint32 = 6, kFloat32 = 7,
  kFloat64 = 8,
};
/// Size in bytes of a PointField datatype; 0 for an unknown one.
int point_field_size(std::uint8_t datatype);

struct PointFieldMsg {
  std::string name;
  std::uint32_t offset = 0;
  std::uint8_t datatype = kFloat32;
  std::uint32_t count = 1;
};

struct PointCloud2Msg {
  HeaderMsg header;
  std::uint32_t height = 1, width = 0;
  std::vector<PointFieldMsg> fields;
  bool is_bigendian = false;
  std::uint32_t point_step = 0, row_step = 0;
  std::vector<std::uint8_t> data;
  bool is_dense = true;
};

/// One point of a Livox CustomMsg (livox_ros_driver{,2} CustomPoint.msg).
struct LivoxPointMsg {
  std::uint32_t offset_time = 0;  ///< [ns] after the message's timebase
  float x = 0, y = 0, z = 0;      ///< [m], LiDAR frame
  std::uint8_t reflectivity = 0, tag = 0, line = 0;
};

/// livox_ros_driver{,2}/CustomMsg: header, timebase (the first point's time [ns], on the
/// driver's clock), point_num, lidar_id, 3 reserved bytes, the points.
struct LivoxCustomMsg {
  HeaderMsg header;
  std::uint64_t timebase = 0;
  std::uint32_t point_num = 0;
  std::uint8_t lidar_id = 0;
  std::vector<LivoxPointMsg> points;
};

/// True for the type names the Livox drivers publish CustomMsg under (livox_ros_driver or
/// livox_ros_driver2; "pkg/CustomMsg" in ROS 1, "pkg/msg/CustomMsg" in ROS 2).
bool is_livox_custom_type(const std::string& type, Encoding enc);

/// ROS type names as a bag stores them: ROS 1 "sensor_msgs/Imu", ROS 2 "sensor_msgs/msg/Imu".
std::string type_name(const std::string& package, const std::string& msg, Encoding enc);

bool decode(const std::uint8_t* bytes, std::size_t size, Encoding enc, HeaderMsg* out,
            std::string* error);
bool decode(const std::uint8_t* bytes, std::size_t size, Encoding enc, ImuMsg* out,
            std::string* error);
bool decode(const std::uint8_t* bytes, std::size_t size, Encoding enc, PointCloud2Msg* out,
            std::string* error);
bool decode(const std::uint8_t* bytes, std::size_t size, Encoding enc, LivoxCustomMsg* out,
            std::string* error);

std::vector<std::uint8_t> encode(const HeaderMsg& msg, Encoding enc);
std::vector<std::uint8_t> encode(const ImuMsg& msg, Encoding enc);
std::vector<std::uint8_t> encode(const PointCloud2Msg& msg, Encoding enc);
std::vector<std::uint8_t> encode(const LivoxCustomMsg& msg, Encoding enc);

/// ROS 1 md5sum and message definition of the three types (written into ROS 1 bags'
/// connection records so that ROS tools accept them).
struct Ros1TypeInfo {
  const char* datatype;
  const char* md5sum;
  const char* definition;
};
Ros1TypeInfo ros1_header_type();
Ros1TypeInfo ros1_imu_type();
Ros1TypeInfo ros1_point_cloud2_type();
/// The info of one of those three by its ROS 1 name ("sensor_msgs/Imu"); nullptr for others.
const Ros1TypeInfo* find_ros1_type(const std::string& datatype);

}  // namespace trail::sensors::bag
