#pragma once
// Internal: std::vector::assign(n, value) reallocates to exactly n whenever n exceeds the
// capacity, so a buffer sized by a window that grows a little at a time (one more LiDAR
// point, one more residual) would be reallocated on every such window. assign_grown
// reserves geometrically first, as push_back does: over a slow growth it allocates a few
// times only. The contents are exactly those of assign.
#include <algorithm>
#include <cstddef>
#include <vector>

namespace trail::solver::detail {

template <class T>
void assign_grown(std::vector<T>& v, std::size_t n, const typename std::vector<T>::value_type& value) {
  if (n > v.capacity()) v.reserve(std::max(n, v.capacity() + v.capacity() / 2));
  v.assign(n, value);
}

}  // namespace trail::solver::detail
