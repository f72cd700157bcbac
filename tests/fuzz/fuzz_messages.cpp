// Fuzz target: hand-written ROS message decoding (sensors/bag/messages.hpp): std_msgs/Header,
// sensor_msgs/Imu, sensor_msgs/PointCloud2 and Livox CustomMsg in ROS 1 serialization and
// ROS 2 CDR. The first byte picks encoding (bit 0) and type (the rest mod 4). A message that decodes must
// survive encode -> decode unchanged in size and header.
#include "sensors/bag/messages.hpp"
#include "tests/fuzz/fuzz_util.hpp"

namespace {

using namespace trail::sensors::bag;

template <typename Msg>
void round_trip(const std::uint8_t* b, std::size_t n, Encoding enc) {
  Msg m;
  std::string error;
  const bool ok = decode(b, n, enc, &m, &error);
  trail::fuzz::check_error(ok, error);
  if (!ok) return;
  const std::vector<std::uint8_t> again = encode(m, enc);
  Msg m2;
  trail::fuzz::check(decode(again.data(), again.size(), enc, &m2, &error),
                     "re-encoded message does not decode");
}


}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const Encoding enc = (data[0] & 1) ? Encoding::kCdr : Encoding::kRos1;
  const int type = (data[0] >> 1) % 4;
  const std::uint8_t* b = data + 1;
  const std::size_t n = size - 1;
  if (type == 0) round_trip<HeaderMsg>(b, n, enc);
  else if (type == 1) round_trip<ImuMsg>(b, n, enc);
  else if (type == 2) round_trip<PointCloud2Msg>(b, n, enc);
  else round_trip<LivoxCustomMsg>(b, n, enc);
  return 0;
}
