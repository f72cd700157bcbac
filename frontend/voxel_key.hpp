#pragma once
// Internal: integer voxel coordinates packed into one 64-bit hash key (21 bits per axis,
// +-1e6 cells). Not installed as public API.
#include <Eigen/Core>
#include <cmath>
#include <cstdint>

namespace trail::frontend::detail {

inline std::uint64_t packVoxel(std::int64_t x, std::int64_t y, std::int64_t z) {
  constexpr std::int64_t kOff = std::int64_t{1} << 20;
  constexpr std::uint64_t kMask = (std::uint64_t{1} << 21) - 1;
  return (static_cast<std::uint64_t>(x + kOff) & kMask) |
         ((static_cast<std::uint64_t>(y + kOff) & kMask) << 21) |
         ((static_cast<std::uint64_t>(z + kOff) & kMask) << 42);
}

/// splitmix64 finaliser: the identity hash of std::unordered_map clusters packed keys.
struct VoxelHash {
  std::size_t operator()(std::uint64_t k) const {
    k ^= k >> 30;
    k *= 0xbf58476d1ce4e5b9ULL;
    k ^= k >> 27;
    k *= 0x94d049bb133111ebULL;
    k ^= k >> 31;
    return static_cast<std::size_t>(k);
  }
};

}  // namespace trail::frontend::detail
