// Fuzz target: a ROS 1 bag file through BagReader's open and read path (format detection,
// rosbag_storage, message decoding, radar trigger matching, time ordering).
#include "tests/fuzz/fuzz_bag.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return trail::fuzz::read_bag_file("fuzz.bag", data, size);
}
