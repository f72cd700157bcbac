#include "sensors/bag/convert.hpp"

#include <vector>

namespace trail::sensors::bag {

DatasetMeta dataset_meta(const BagReader& reader) {
  DatasetMeta m;
  m.sequence = reader.sequence();
  m.calibration = reader.config().calibration;
  // The times written already have the offsets applied.
  m.calibration.radar_time_offset_s = 0.0;
  m.calibration.lidar_time_offset_s = 0.0;
  return m;
}

bool convert_to_dataset(BagReader& reader, const std::string& out_dir, std::string* error,
                        const std::function<void(std::int64_t)>& progress) {
  DatasetWriter writer;
  if (!writer.open(out_dir, error)) return false;
  std::vector<ImuSample> imu;  // written in batches
  std::vector<RadarFrame> one(1);
  auto flush_imu = [&](std::string* err) {
    const bool ok = writer.add_imu(imu, err);
    imu.clear();
    return ok;
  };
  BagSink sink;
  sink.on_imu = [&](const ImuSample& s, std::string* err) {
    imu.push_back(s);
    return imu.size() < 4096 || flush_imu(err);
  };
  sink.on_radar = [&](RadarFrame&& f, std::string* err) {
    one[0] = std::move(f);
    return flush_imu(err) && writer.add_radar(one, err);
  };
  sink.on_scan = [&](LidarScan&& s, std::string* err) {
    return flush_imu(err) && writer.add_scan(s, err);
  };
  if (!reader.read(sink, error, progress)) return false;
  if (!flush_imu(error)) return false;
  return writer.close(dataset_meta(reader), error);
}

}  // namespace trail::sensors::bag
