#pragma once
// What to read from a ROS bag and how: topics, PointCloud2 field names, radar timing, the
// Doppler sign, and the rig calibration written to the dataset's meta.yaml. Loaded from the
// `bag:` section of a YAML preset (config/ti_mmwave_demo.yaml shows every key):
//
//   bag:
//     sequence: name                      # default: the bag's file name
//     imu_topic: /imu                     # sensor_msgs/Imu
//     lidar_topic: ""                     # sensor_msgs/PointCloud2, "" = none
//     radar_topic: ""                     # sensor_msgs/PointCloud2, "" = none
//     radar_trigger_topic: ""             # std_msgs/Header, "" = none
//     reorder_window_s: 1.0
//     radar: {layout: ti_mmwave, time_source: auto, trigger_match: bag_order,
//             trigger_min_latency_s: 0, trigger_max_latency_s: 0.5, doppler_sign: 1,
//             fields: {x: x, y: y, z: z, doppler: velocity, power: intensity}}
//     lidar: {time_layout: ouster, scan_period_s: 0, min_range_m: 0.05,   # or relative_s, absolute_s, absolute_ns, none
//             fields: {x: x, y: y, z: z, intensity: intensity, time: t}}
//     calibration: {gravity, rates: {imu_hz, lidar_hz, radar_hz}, radar_frame_ms, radar_time_offset_s,
//                   lidar_time_offset_s,
//                   extrinsics: {T_I_L: {q_xyzw, t}, T_I_R: {q_xyzw, t}},
//                   noise: {gyro_noise, accel_noise, gyro_bias_rw, accel_bias_rw,
//                           doppler_sigma, lidar_range_sigma}}
//
// Unknown keys are an error naming the file and line (typos must not pass silently).
#include <string>

#include "sensors/types.hpp"

namespace trail::sensors::bag {

/// Radar PointCloud2 layouts of common drivers; each sets the default field names.
enum class RadarLayout {
  kTiMmwave,   ///< ti_mmwave_rospkg: x, y, z, intensity, velocity
  kRio,        ///< rio / mav_sensors: x, y, z, snr_db, v_doppler_mps, noise_db, range
  kColoRadar,  ///< ColoRadar: x, y, z, intensity, range, doppler
};

/// Where a radar frame's time comes from (DESIGN.md section 5, "Time").
enum class RadarTimeSource {
  kHeader,   ///< the cloud's header stamp; a zero stamp is a recorded skip
  kTrigger,  ///< the matched trigger message's stamp
  kAuto,     ///< the header stamp, or the trigger stamp when the header stamp is zero
};

/// How a radar cloud finds its trigger message.
enum class TriggerMatch {
  kBagOrder,  ///< first in, first out in bag order: the oldest unmatched trigger recorded
              ///< between trigger_max_latency_s and trigger_min_latency_s before the cloud
              ///< (older triggers are unmatched; a younger one belongs to a later cloud)
  kSeq,       ///< the trigger with the cloud's header seq (ROS 1 headers only)
};

/// Per-point time layouts of LiDAR drivers.
enum class LidarTimeLayout {
  kOuster,       ///< `t`: offset from the header stamp [ns] (any integer/float datatype)
  kRelativeS,    ///< `time`: offset from the header stamp [s], either sign (velodyne_pointcloud)
  kAbsoluteS,    ///< `timestamp`: absolute [s] (Hesai)
  kAbsoluteNs,   ///< `timestamp`: absolute [ns] (Livox livox_ros_driver2)
  kNone,         ///< no per-point time: every point at the header stamp
};

struct RadarFields {
  std::string x = "x", y = "y", z = "z";
  std::string doppler = "velocity";  ///< radial velocity [m/s]
  std::string power = "intensity";   ///< return power / SNR [dB]; "" = not read (0)
};

struct LidarFields {
  std::string x = "x", y = "y", z = "z";
  std::string intensity = "intensity";  ///< "" = not read (0)
  std::string time = "t";               ///< per-point time field (layout gives its unit)
};

struct RadarReadOptions {
  RadarLayout layout = RadarLayout::kTiMmwave;
  RadarFields fields;  ///< defaults follow `layout` unless set explicitly
  RadarTimeSource time_source = RadarTimeSource::kAuto;
  TriggerMatch trigger_match = TriggerMatch::kBagOrder;
  /// [s] accepted record-time gap trigger -> cloud (bag_order only). With a minimum above
  /// zero a cloud whose own trigger is missing is not given the next frame's trigger.
  double trigger_min_latency_s = 0.0;
  double trigger_max_latency_s = 0.5;
  /// Multiplies every Doppler value when reading, so that the stored value follows our
  /// convention (negative when the target approaches, DESIGN.md section 3). +1 or -1.
  double doppler_sign = 1.0;
};

struct LidarReadOptions {
  LidarTimeLayout time_layout = LidarTimeLayout::kOuster;
  LidarFields fields;          ///< `time` defaults follow `time_layout` unless set
  double scan_period_s = 0.0;  ///< [s] nominal scan length; 0 = 1 / calibration.lidar_rate_hz
  double min_range_m = 0.05;   ///< [m] closer points (drivers' "no return" zeros) are dropped
};

struct BagConfig {
  std::string sequence;  ///< "" = the bag's file name without extension
  std::string imu_topic = "/imu";
  std::string lidar_topic;          ///< "" = no LiDAR
  std::string radar_topic;          ///< "" = no radar
  std::string radar_trigger_topic;  ///< "" = no trigger topic
  /// [s] measurements are delivered in time order; one arriving (in bag order) more than this
  /// behind the newest measurement time seen is a recorded skip.
  double reorder_window_s = 1.0;
  RadarReadOptions radar;
  LidarReadOptions lidar;
  Calibration calibration;  ///< written to meta.yaml; radar_frame_ms gives the frame time

  bool is_valid(std::string* why) const;
};

/// Default field names of a layout.
RadarFields default_radar_fields(RadarLayout layout);
/// Default time field name of a layout ("" for kNone).
std::string default_lidar_time_field(LidarTimeLayout layout);

bool parse_radar_layout(const std::string& s, RadarLayout* out);
bool parse_lidar_time_layout(const std::string& s, LidarTimeLayout* out);
const char* to_string(RadarLayout layout);
const char* to_string(LidarTimeLayout layout);

/// Applies the `bag:` section of a YAML file onto *config (keys not given keep their value).
/// A file without a `bag:` section is an error. false + *error naming file and line.
bool load_bag_config_yaml(const std::string& path, BagConfig* config, std::string* error);
/// Same, from YAML text; `name` is used in messages.
bool load_bag_config_text(const std::string& yaml, const std::string& name, BagConfig* config,
                          std::string* error);

}  // namespace trail::sensors::bag
