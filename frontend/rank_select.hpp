#pragma once
// Internal: the k nearest of a small candidate buffer, shared by the scan grid's and the
// local map's k-nearest searches. Not installed as public API.
#include <algorithm>
#include <cstddef>

namespace trail::frontend::detail {

/// Keeps the best m = min(n, k) of the n candidates (d[i], p[i]) in d/p[0, m), nearest first;
/// of equal distances, candidate j goes before i when tie_before(j, i). Ranks by counting
/// the candidates ahead of each (O(n^2) with no data-dependent branch: for a few dozen).
/// rd/rp: scratch of k + 1 entries (slot k collects the rejected). Returns m.
template <class Payload, class TieBefore>
std::size_t rankSelect(float* d, Payload* p, std::size_t n, std::size_t k, float* rd, Payload* rp,
                       TieBefore tie_before) {
  const std::size_t m = std::min(n, k);
  for (std::size_t i = 0; i < n; ++i) {
    const float di = d[i];
    std::size_t r = 0;
    for (std::size_t j = 0; j < n; ++j) r += (d[j] < di) | ((d[j] == di) & tie_before(j, i));
    const std::size_t slot = std::min(r, k);
    rd[slot] = di;
    rp[slot] = p[i];
  }
  std::copy(rd, rd + m, d);
  std::copy(rp, rp + m, p);
  return m;
}

}  // namespace trail::frontend::detail
