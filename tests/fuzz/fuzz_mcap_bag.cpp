// Fuzz target: an MCAP file through BagReader's open and read path (record walk, summary,
// chunk index, zstd / lz4 decompression, CRCs, the log-time merge, message decoding).
#include "tests/fuzz/fuzz_bag.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return trail::fuzz::read_bag_file("fuzz.mcap", data, size);
}
