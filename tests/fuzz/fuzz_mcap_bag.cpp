// Fuzz target: an MCAP file through BagReader's open and read path (record walk, summary,
// chunk index, zstd / lz4 decompression, CRCs, the log-time merge, message decoding). The
// config names the four topics of the seed files.
#include "sensors/bag/bag_reader.hpp"
#include "tests/fuzz/fuzz_util.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace trail::sensors;
  using namespace trail::sensors::bag;
  const std::string path = trail::fuzz::write_temp("fuzz.mcap", data, size);
  BagConfig config;
  config.imu_topic = "/imu";
  config.lidar_topic = "/lidar";
  config.radar_topic = "/radar";
  config.radar_trigger_topic = "/radar/trigger";
  BagReader reader;
  std::string error;
  const bool ok = reader.open(path, config, &error);
  trail::fuzz::check_error(ok, error);
  if (!ok) return 0;
  std::vector<ImuSample> imu;
  std::vector<RadarFrame> radar;
  std::vector<LidarScan> scans;
  error.clear();
  const bool rok = reader.read_all(&imu, &radar, &scans, &error);
  trail::fuzz::check_error(rok, error);
  for (std::size_t i = 1; i < imu.size(); ++i)
    trail::fuzz::check(imu[i].t > imu[i - 1].t, "IMU samples not in time order");
  return 0;
}
