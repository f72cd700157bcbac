#pragma once
// Dataset directory format (DESIGN.md section 7): reader, writer and TUM trajectories.
//
//   meta.yaml        sequence, gravity, rates {imu_hz, lidar_hz, radar_hz, gt_hz},
//                    radar_frame_ms, [radar_time_offset_s: the radar's stamps run late by
//                    this; the reader subtracts it from radar.csv's times; default 0],
//                    [lidar_time_offset_s: the same for the scans' spans and point times],
//                    extrinsics {T_I_L: {q_xyzw, t}, T_I_R: {q_xyzw, t}},
//                    noise {gyro_noise, accel_noise, gyro_bias_rw, accel_bias_rw,
//                    doppler_sigma, lidar_range_sigma}, num_scans, optional simulation {..}
//   imu.csv          t,gx,gy,gz,ax,ay,az
//   radar.csv        frame,t,x,y,z,doppler,power  (one row per detection; a frame without
//                    detections has no row)
//   lidar/NNNNNN.ply binary little-endian; float x,y,z,intensity; double t; the header
//                    comment "t_start <s> t_end <s>" carries the nominal scan interval
//   groundtruth.tum  optional: t tx ty tz qx qy qz qw (T_W_I)
//
// Errors are results, not exceptions: every function returns false and sets *error to a
// message naming the file and the line (text) or byte offset (PLY). Validation: missing
// file, bad header, non-numeric or extra/missing field, NaN/inf, time going backwards
// (IMU strictly increasing; radar frames strictly increasing in id and t, constant t within
// a frame; PLY point times non-decreasing; TUM strictly increasing), truncated PLY.
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "sensors/types.hpp"

namespace trail::sensors {

struct DatasetMeta {
  std::string sequence = "unnamed";
  Calibration calibration;
  double gt_rate_hz = 0.0;       ///< [Hz] 0 when no ground truth
  std::int64_t num_scans = -1;   ///< -1 when unknown (then the lidar/ folder is listed)
  std::string simulation_yaml;   ///< free-form YAML map written under `simulation:`
};

bool write_meta(const std::string& path, const DatasetMeta& meta, std::string* error);
bool read_meta(const std::string& path, DatasetMeta* meta, std::string* error);

bool read_imu_csv(const std::string& path, std::vector<ImuSample>* out, std::string* error);
bool read_radar_csv(const std::string& path, std::vector<RadarFrame>* out, std::string* error);
bool write_lidar_ply(const std::string& path, const LidarScan& scan, std::string* error);
bool read_lidar_ply(const std::string& path, LidarScan* scan, std::string* error);
bool read_tum(const std::string& path, std::vector<StampedPose>* out, std::string* error);
bool write_tum(const std::string& path, const std::vector<StampedPose>& poses, std::string* error);

/// Path of scan `index` inside a dataset directory: DIR/lidar/NNNNNN.ply.
std::string lidar_scan_path(const std::string& dir, std::int64_t index);

/// Streams a sequence into a dataset directory (created if needed). Call add_* in time
/// order (IMU and radar are appended to the CSVs as they come; each scan is its own file),
/// then close(). Output is byte-for-byte deterministic.
class DatasetWriter {
 public:
  DatasetWriter() = default;
  ~DatasetWriter();
  DatasetWriter(const DatasetWriter&) = delete;
  DatasetWriter& operator=(const DatasetWriter&) = delete;

  bool open(const std::string& dir, std::string* error);
  bool add_imu(const std::vector<ImuSample>& samples, std::string* error);
  bool add_radar(const std::vector<RadarFrame>& frames, std::string* error);
  bool add_scan(const LidarScan& scan, std::string* error);  ///< file named by scan.id
  bool write_ground_truth(const std::vector<StampedPose>& poses, std::string* error);
  /// Writes meta.yaml (num_scans = scans added if meta.num_scans < 0) and closes the CSVs.
  bool close(const DatasetMeta& meta, std::string* error);

 private:
  std::string dir_;
  std::FILE* imu_ = nullptr;
  std::FILE* radar_ = nullptr;
  std::int64_t scans_ = 0;
};

/// Reads a dataset directory. open() loads and validates meta.yaml, imu.csv, radar.csv and
/// groundtruth.tum (if present) and checks that every scan file exists; scans are read one
/// at a time with read_scan() (streaming; a 20k-point scan is ~480 kB).
class DatasetReader {
 public:
  bool open(const std::string& dir, std::string* error);
  const DatasetMeta& meta() const { return meta_; }
  const std::vector<ImuSample>& imu() const { return imu_; }
  const std::vector<RadarFrame>& radar() const { return radar_; }
  const std::vector<StampedPose>& ground_truth() const { return gt_; }
  bool has_ground_truth() const { return has_gt_; }
  std::int64_t num_scans() const { return num_scans_; }
  bool read_scan(std::int64_t index, LidarScan* scan, std::string* error) const;

 private:
  std::string dir_;
  DatasetMeta meta_;
  std::vector<ImuSample> imu_;
  std::vector<RadarFrame> radar_;
  std::vector<StampedPose> gt_;
  bool has_gt_ = false;
  std::int64_t num_scans_ = 0;
};

}  // namespace trail::sensors
