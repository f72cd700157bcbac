#pragma once
// Reading a ROS bag into trail-odom measurements (DESIGN.md sections 3, 5 and 7).
//
//   BagReader r;
//   if (!r.open("run.bag", config, &err)) ...          // format, topics and types checked
//   r.read(sink, &err);                                 // measurements in time order
//   for (auto& line : r.stats().summary()) ...          // what was read, skipped and why
//
// Formats: ROS 1 (file starting "#ROSBAG V2.0"), ROS 2 sqlite3 (a .db3 file, or a bag
// directory whose metadata.yaml lists .db3 files; rosbag2's whole-file zstd compression,
// .db3.zstd / .mcap.zstd, is decompressed to a temporary copy first), MCAP (a .mcap file or such a directory;
// zstd, lz4 or uncompressed chunks; CDR or ROS 1 message encoding). The LiDAR topic may be
// a sensor_msgs/PointCloud2 or a Livox CustomMsg (livox_ros_driver / livox_ros_driver2).
//
// Times are the sensors' header stamps (never the recorder's bag time, which is another
// clock). A radar frame's time is its header stamp — or, when the driver publishes zero
// stamps, its trigger message's stamp — plus radar_frame_ms / 2, minus radar_time_offset_s; a scan's
// span and point times are minus lidar_time_offset_s. Triggers are matched in bag
// order (first in, first out; see TriggerMatch). Data problems are results, not crashes:
// malformed or truncated message bytes and configuration mismatches stop the read with an
// error naming the file, topic and message; non-finite values, zero stamps, time going
// backwards and unmatched radar frames are skipped and counted by reason.
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "sensors/bag/bag_config.hpp"
#include "sensors/bag/cloud.hpp"
#include "sensors/bag/storage.hpp"
#include "sensors/types.hpp"

namespace trail::sensors::bag {

enum class BagFormat { kRos1, kRos2Sqlite, kMcap, kUnknown };

/// Looks at the file's first bytes (or a directory's metadata.yaml). For kRos2Sqlite and
/// kMcap, *files receives the storage files in order. *detail says what was seen.
BagFormat detect_bag_format(const std::string& path, std::vector<std::string>* files,
                            std::string* detail);

/// True if `path` looks like a bag this reader can open or refuse knowingly (ROS 1, ROS 2
/// sqlite3 or MCAP), as opposed to a dataset directory or something else.
bool looks_like_bag(const std::string& path);

struct BagStats {
  std::int64_t messages = 0;  ///< messages read on the configured topics
  std::map<std::string, std::int64_t> messages_per_topic;
  std::int64_t imu_samples = 0;      ///< delivered
  std::int64_t radar_frames = 0;     ///< delivered (including frames without detections)
  std::int64_t radar_frames_empty = 0;
  std::int64_t radar_detections = 0;
  std::int64_t radar_frames_triggered = 0;  ///< timed by a trigger
  std::int64_t triggers = 0;                ///< trigger messages read
  std::int64_t triggers_unmatched = 0;      ///< triggers no radar frame used
  std::int64_t scans = 0;                   ///< delivered
  std::int64_t lidar_points = 0;            ///< delivered
  PointDrops radar_drops, lidar_drops;
  double imu_t_first = 0, imu_t_last = 0;    ///< [s] of the delivered samples
  double radar_t_first = 0, radar_t_last = 0;
  double scan_t_first = 0, scan_t_last = 0;  ///< [s] t_end of the first/last scan
  /// Messages read but not delivered, by reason ("imu: time not increasing", ...).
  std::map<std::string, std::int64_t> skipped;

  std::int64_t skipped_total() const;
  double imu_rate_hz() const;  ///< measured from the delivered samples (0 if < 2)
  /// Human-readable lines: counts, rates, skips and drops.
  std::vector<std::string> summary() const;
};

/// Receives measurements in non-decreasing time order (scans at their t_end; on equal
/// times IMU, then scan, then radar — the order run_dataset feeds a dataset). Ids are
/// consecutive from 0 per stream. Returning false stops the read; set *error to say why.
struct BagSink {
  std::function<bool(const ImuSample&, std::string* error)> on_imu;
  std::function<bool(RadarFrame&&, std::string* error)> on_radar;
  std::function<bool(LidarScan&&, std::string* error)> on_scan;
};

class BagReader {
 public:
  BagReader();
  ~BagReader();
  BagReader(const BagReader&) = delete;
  BagReader& operator=(const BagReader&) = delete;

  /// Detects the format, opens the storage and checks that every configured topic exists
  /// with the expected message type. *config must be valid (BagConfig::is_valid).
  bool open(const std::string& path, const BagConfig& config, std::string* error);
  BagFormat format() const { return format_; }
  const std::vector<TopicInfo>& topics() const;
  /// Messages on the configured topics (for progress).
  std::int64_t message_count() const { return message_count_; }
  /// The sequence name: config.sequence, else the bag's file name without extension.
  const std::string& sequence() const { return sequence_; }
  const BagConfig& config() const { return config_; }

  /// Streams every measurement to `sink` (null callbacks drop that stream). progress, if
  /// given, is called with the number of messages read so far, every 256 messages and at the
  /// end. Can be called more than once; stats() describe the last read.
  bool read(const BagSink& sink, std::string* error,
            const std::function<void(std::int64_t)>& progress = {});
  /// read() into vectors (cleared first; null = drop that stream).
  bool read_all(std::vector<ImuSample>* imu, std::vector<RadarFrame>* radar,
                std::vector<LidarScan>* scans, std::string* error);
  const BagStats& stats() const { return stats_; }

 private:
  std::string path_, sequence_;
  BagConfig config_;
  BagFormat format_ = BagFormat::kUnknown;
  bool lidar_livox_ = false;  ///< the LiDAR topic carries Livox CustomMsg, not PointCloud2
  std::string temp_dir_;  ///< decompressed copies of whole-file-compressed bag files ("" = none)
  void remove_temp_dir();
  std::unique_ptr<Storage> storage_;
  std::int64_t message_count_ = 0;
  BagStats stats_;
};

}  // namespace trail::sensors::bag
