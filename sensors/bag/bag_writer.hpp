#pragma once
// Writes small ROS bags from already-serialized messages (messages.hpp encode()): a ROS 1
// .bag through rosbag_storage, a ROS 2 sqlite3 .db3 file with the rosbag2 schema, or an MCAP
// file (chunked, indexed, with a summary). For test fixtures and round trips; recording real
// data is ROS's job.
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "sensors/bag/messages.hpp"

namespace trail::sensors::bag {

/// Chunk compression of an MCAP file.
enum class McapCompression { kNone, kZstd, kLz4 };

class BagWriter {
 public:
  /// Creates (overwrites) `path`: a ROS 1 bag for Encoding::kRos1, a .db3 file for kCdr.
  static std::unique_ptr<BagWriter> create(const std::string& path, Encoding encoding,
                                           std::string* error);
  /// Creates (overwrites) an MCAP file with `encoding`'s profile (kCdr: "ros2", message
  /// encoding cdr; kRos1: "ros1"), chunks of about chunk_bytes before compression.
  static std::unique_ptr<BagWriter> create_mcap(const std::string& path, Encoding encoding,
                                                McapCompression compression, std::string* error,
                                                std::size_t chunk_bytes = 512 * 1024);
  virtual ~BagWriter() = default;
  /// `type` as in the bag's own naming (type_name()); ROS 1 known types get their md5sum and
  /// definition, others "*". bag_time_ns > 0.
  virtual bool write(const std::string& topic, const std::string& type,
                     std::int64_t bag_time_ns, const std::vector<std::uint8_t>& bytes,
                     std::string* error) = 0;
  virtual bool close(std::string* error) = 0;
};

}  // namespace trail::sensors::bag
