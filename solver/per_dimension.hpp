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

  /// The buffers for `dim`; `init(dim, &buffers)` sizes a new set (once per dimension).
  template <class Init>
  Buffers& get(int dim, Init&& init) {
    for (auto& e : entries_)
      if (e.first == dim) return *e.second;
    if (entries_.size() < kMaxEntries) {
      entries_.emplace_back(dim, std::make_unique<Buffers>());
      init(dim, entries_.back().second.get());
      return *entries_.back().second;
    }
    auto& e = entries_[next_evict_];
    next_evict_ = (next_evict_ + 1) % kMaxEntries;
    e.first = dim;
    e.second = std::make_unique<Buffers>();
    init(dim, e.second.get());
    return *e.second;
  }
  std::size_t size() const { return entries_.size(); }

 private:
  std::vector<std::pair<int, std::unique_ptr<Buffers>>> entries_;
  std::size_t next_evict_ = 0;
};

}  // namespace trail::solver::detail
