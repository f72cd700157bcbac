#pragma once
// Internal: buffers kept per problem dimension. An Eigen dynamic matrix or vector frees and
// reallocates whenever its size changes, and a sliding window's dimension alternates
// between a few values (the window covers one more or one fewer control point), so a
// single set of buffers would allocate in a large share of the windows. Holding one set
// per recent dimension makes the steady state allocation-free without changing any
// arithmetic.
#include <cstddef>
#include <memory>
#include <utility>
#include <vector>

namespace trail::solver::detail {

template <class Buffers>
class PerDimension {
 public:
  static constexpr std::size_t kMaxEntries = 8;  ///< recent dimensions kept (oldest evicted)

  /// The buffers for `dim` (default-constructed the first time: their first use sizes them).
  Buffers& get(int dim) {
    for (auto& e : entries_)
      if (e.first == dim) return *e.second;
    if (entries_.size() < kMaxEntries) {
      entries_.emplace_back(dim, std::make_unique<Buffers>());
      return *entries_.back().second;
    }
    auto& e = entries_[next_evict_];
    next_evict_ = (next_evict_ + 1) % kMaxEntries;
    e = {dim, std::make_unique<Buffers>()};
    return *e.second;
  }

 private:
  std::vector<std::pair<int, std::unique_ptr<Buffers>>> entries_;
  std::size_t next_evict_ = 0;
};

}  // namespace trail::solver::detail
