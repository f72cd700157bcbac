#pragma once
// Raw bag storage: serialized messages in bag (record-time) order, one implementation per
// container format. Only ros1_bag.cpp sees rosbag headers, only ros2_bag.cpp sqlite and
// only mcap_bag.cpp MCAP records; everything above works on bytes.
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "sensors/bag/messages.hpp"

namespace trail::sensors::bag {

struct TopicInfo {
  std::string name;
  std::string type;         ///< as stored: "sensor_msgs/Imu" (ROS 1), "sensor_msgs/msg/Imu" (ROS 2)
  std::int64_t count = 0;   ///< messages on the topic
};

struct RawMessage {
  const std::string* topic = nullptr;
  std::int64_t bag_time_ns = 0;  ///< record time (the recorder's clock, not the sensor's)
  const std::uint8_t* data = nullptr;
  std::size_t size = 0;
};

class Storage {
 public:
  virtual ~Storage() = default;
  virtual Encoding encoding() const = 0;
  virtual const std::vector<TopicInfo>& topics() const = 0;
  /// Visits the messages on `topics` in bag order; the visitor returns false to stop (then
  /// for_each returns false and leaves *error as the visitor set it).
  virtual bool for_each(const std::vector<std::string>& topics,
                        const std::function<bool(const RawMessage&)>& visit,
                        std::string* error) = 0;
};

class BagWriter;
std::unique_ptr<BagWriter> create_ros1_writer(const std::string& path, std::string* error);
std::unique_ptr<BagWriter> create_ros2_writer(const std::string& path, std::string* error);

/// ROS 1 bag file ("#ROSBAG V2.0"). nullptr + *error on failure.
std::unique_ptr<Storage> open_ros1_storage(const std::string& path, std::string* error);
/// ROS 2 sqlite3 storage: one or more .db3 files read one after the other.
std::unique_ptr<Storage> open_ros2_storage(const std::vector<std::string>& db3_files,
                                           std::string* error);
/// MCAP storage (ROS 2's default since Iron; CDR or ROS 1 message encoding): one or more
/// .mcap files read one after the other.
std::unique_ptr<Storage> open_mcap_storage(const std::vector<std::string>& mcap_files,
                                           std::string* error);

}  // namespace trail::sensors::bag
