#pragma once
// Internal: integer voxel coordinates packed into one 64-bit hash key (21 bits per axis,
// +-1e6 cells). Installed only because local_map.hpp's members use FlatKeyIndex; namespace
// detail, not public API.
#include <Eigen/Core>
#include <cmath>
#include <cstdint>

namespace trail::frontend::detail {

/// floor(x) as an integer without a libm call (x86-64 has no inline floor below SSE4.1):
/// exact for finite |x| < 2^62, the voxel range.
inline std::int64_t floorToInt(double x) {
  const auto i = static_cast<std::int64_t>(x);  // truncation towards zero
  return i - static_cast<std::int64_t>(x < static_cast<double>(i));
}

/// One axis of a packed key: the cell coordinate offset by 2^20, wrapped to 21 bits.
inline std::uint32_t voxelField(std::int64_t c) {
  constexpr std::int64_t kOff = std::int64_t{1} << 20;
  constexpr std::uint64_t kMask = (std::uint64_t{1} << 21) - 1;
  return static_cast<std::uint32_t>(static_cast<std::uint64_t>(c + kOff) & kMask);
}

inline std::uint64_t packVoxel(std::int64_t x, std::int64_t y, std::int64_t z) {
  return std::uint64_t{voxelField(x)} | (std::uint64_t{voxelField(y)} << 21) | (std::uint64_t{voxelField(z)} << 42);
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

#include <vector>

namespace trail::frontend::detail {

/// Open-addressing (linear probing) map from packed voxel keys to uint32 values. No erase:
/// owners rebuild it after bulk removal. Const lookups are thread-safe. Key and value share
/// a slot, so a hit costs one cache line (the lookups are cache misses on big maps).
class FlatKeyIndex {
 public:
  static constexpr std::uint64_t kEmpty = ~std::uint64_t{0};  // packVoxel never yields it
  static constexpr std::uint32_t kNone = ~std::uint32_t{0};

  std::uint32_t find(std::uint64_t key) const {
    if (slots_.empty()) return kNone;
    for (std::size_t i = VoxelHash{}(key) & mask_;; i = (i + 1) & mask_) {
      const Slot& s = slots_[i];
      if (s.key == key) return s.value;
      if (s.key == kEmpty) return kNone;
    }
  }
  /// Empties the index and sizes it for n keys without growing (load factor <= 1/2).
  void reset(std::size_t n) { allocate(capacityFor(n)); }
  /// Inserts a key known to be absent.
  void insert(std::uint64_t key, std::uint32_t value) {
    if (2 * (size_ + 1) > slots_.size()) grow();
    put(key, value);
  }
  void clear() {
    slots_.clear();
    size_ = 0;
    mask_ = 0;
  }
  std::size_t size() const { return size_; }
  /// Rebuild from parallel arrays (after the owner removed entries).
  void rebuild(const std::vector<std::uint64_t>& keys) {
    allocate(capacityFor(keys.size()));
    for (std::size_t i = 0; i < keys.size(); ++i) put(keys[i], static_cast<std::uint32_t>(i));
  }

 private:
  struct Slot {
    std::uint64_t key = kEmpty;
    std::uint32_t value = kNone;
  };
  static std::size_t capacityFor(std::size_t n) {
    std::size_t cap = 16;
    while (cap < 2 * n + 2) cap *= 2;
    return cap;
  }
  void allocate(std::size_t cap) {
    slots_.assign(cap, Slot{});
    mask_ = cap - 1;
    size_ = 0;
  }
  void put(std::uint64_t key, std::uint32_t value) {
    std::size_t i = VoxelHash{}(key) & mask_;
    while (slots_[i].key != kEmpty) i = (i + 1) & mask_;
    slots_[i] = Slot{key, value};
    ++size_;
  }
  void grow() {
    std::vector<Slot> old;
    old.swap(slots_);
    allocate(old.empty() ? 16 : 2 * old.size());
    for (const Slot& s : old)
      if (s.key != kEmpty) put(s.key, s.value);
  }

  std::vector<Slot> slots_;
  std::size_t mask_ = 0;
  std::size_t size_ = 0;
};

}  // namespace trail::frontend::detail
