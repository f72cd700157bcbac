#pragma once
// The body the whole-bag fuzz targets share (fuzz_ros1_bag, fuzz_mcap_bag): the input
// written to a file of the given name, through BagReader's open and read with the four
// topics of the seed bags. Errors must be messages; IMU samples must come in time order.
#include "sensors/bag/bag_reader.hpp"
#include "tests/fuzz/fuzz_util.hpp"

namespace trail::fuzz {

inline int read_bag_file(const char* file_name, const std::uint8_t* data, std::size_t size) {
  const std::string path = write_temp(file_name, data, size);
  sensors::bag::BagConfig config;
  config.imu_topic = "/imu";
  config.lidar_topic = "/lidar";
  config.radar_topic = "/radar";
  config.radar_trigger_topic = "/radar/trigger";
  sensors::bag::BagReader reader;
  std::string error;
  const bool ok = reader.open(path, config, &error);
  check_error(ok, error);
  if (!ok) return 0;
  std::vector<sensors::ImuSample> imu;
  std::vector<sensors::RadarFrame> radar;
  std::vector<sensors::LidarScan> scans;
  error.clear();
  const bool rok = reader.read_all(&imu, &radar, &scans, &error);
  check_error(rok, error);
  for (std::size_t i = 1; i < imu.size(); ++i) check(imu[i].t > imu[i - 1].t, "IMU samples not in time order");
  return 0;
}

}  // namespace trail::fuzz
