#pragma once
// PointCloud2 -> radar detections / LiDAR points. Fields are located by name and read
// through their PointField datatype and offset, honouring point_step, row_step and
// is_bigendian, so any driver's layout works as long as the names are configured.
#include <cstdint>
#include <string>
#include <vector>

#include "sensors/bag/bag_config.hpp"
#include "sensors/bag/messages.hpp"
#include "sensors/types.hpp"

namespace trail::sensors::bag {

/// One named field of a cloud, ready to read as double.
class FieldReader {
 public:
  /// false + *error when the field is missing, has an unknown datatype or count 0, or does
  /// not fit inside point_step.
  bool init(const PointCloud2Msg& cloud, const std::string& name, std::string* error);
  double read(const std::uint8_t* point) const;
  bool valid() const { return size_ > 0; }

 private:
  std::uint32_t offset_ = 0;
  std::uint8_t datatype_ = 0;
  int size_ = 0;
  bool swap_ = false;
};

/// Checks the cloud's geometry (point_step > 0, row_step >= width * point_step,
/// data.size() >= row_step * height, without overflow). A truncated cloud is an error.
bool check_cloud_geometry(const PointCloud2Msg& cloud, std::string* error);

/// Counts of points a conversion dropped (not errors: organised clouds carry NaN and
/// zero-range "no return" points by design).
struct PointDrops {
  std::int64_t non_finite = 0;
  std::int64_t too_close = 0;
  std::int64_t bad_time = 0;  ///< LiDAR: a negative offset from the header stamp
};

/// Radar cloud -> detections (radar frame). Doppler is multiplied by opt.doppler_sign;
/// a missing power field name ("") gives power 0.
bool radar_detections(const PointCloud2Msg& cloud, const RadarReadOptions& opt,
                      std::vector<RadarDetection>* out, PointDrops* drops, std::string* error);

/// LiDAR cloud -> scan with absolute per-point times, sorted by time (stable). t_start is
/// the header stamp for offset/none layouts, the earliest point time for absolute ones and
/// the earlier of the two for relative_s (velodyne: offsets of either sign);
/// t_end = max(t_start + scan_period_s, last point time + 1 us), so every point lies in
/// [t_start, t_end). Points with a negative time offset are dropped (bad_time).
bool lidar_scan(const PointCloud2Msg& cloud, const LidarReadOptions& opt, double scan_period_s,
                LidarScan* out, PointDrops* drops, std::string* error);

/// Livox CustomMsg -> scan: point times timebase + offset_time (absolute, the driver's clock),
/// sorted (stable); t_start the earliest, t_end as lidar_scan's. opt's time layout and field
/// names do not apply (the message has fixed fields); min_range_m does; intensity is the
/// reflectivity.
bool livox_scan(const LivoxCustomMsg& msg, const LidarReadOptions& opt, double scan_period_s, LidarScan* out,
                PointDrops* drops);

/// Builds a cloud (little-endian, height 1) from named float/double/uint32 columns; used to
/// write test bags. `columns[i]` holds one value per point for fields[i].
PointCloud2Msg make_cloud(const HeaderMsg& header, const std::vector<PointFieldMsg>& fields,
                          std::uint32_t point_step,
                          const std::vector<std::vector<double>>& columns,
                          bool big_endian = false);

}  // namespace trail::sensors::bag
