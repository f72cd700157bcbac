#pragma once
// Internal (not installed): what the MCAP reader (mcap_bag.cpp) and writer (mcap_writer.cpp)
// share of the format (https://mcap.dev/spec, major version 0): the magic, the record
// opcodes used, the footer's size and the CRC-32 its fields use.
#include <array>
#include <cstddef>
#include <cstdint>

namespace trail::sensors::bag::mcap {

inline constexpr std::uint8_t kMagic[8] = {0x89, 'M', 'C', 'A', 'P', '0', '\r', '\n'};
inline constexpr std::uint64_t kFooterRecordBytes = 1 + 8 + 20;  // opcode, length, content

enum Op : std::uint8_t {
  kHeader = 0x01, kFooter = 0x02, kSchema = 0x03, kChannel = 0x04, kMessage = 0x05,
  kChunk = 0x06, kMessageIndex = 0x07, kChunkIndex = 0x08, kStatistics = 0x0B, kDataEnd = 0x0F,
};

/// CRC-32 (IEEE 802.3, reflected, as zlib's crc32).
inline std::uint32_t crc32(const std::uint8_t* p, std::size_t n, std::uint32_t crc = 0) {
  static const std::array<std::uint32_t, 256> table = [] {
    std::array<std::uint32_t, 256> t{};
    for (std::uint32_t i = 0; i < 256; ++i) {
      std::uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1u) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  crc = ~crc;
  for (std::size_t i = 0; i < n; ++i) crc = table[(crc ^ p[i]) & 0xFFu] ^ (crc >> 8);
  return ~crc;
}

}  // namespace trail::sensors::bag::mcap
