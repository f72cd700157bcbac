#pragma once
// Internal: the k nearest of a small candidate buffer, shared by the scan grid's and the
// local map's k-nearest searches. Not installed (an _impl header) and not public API.
#include <algorithm>
#include <cassert>
#include <cstddef>
#include <cstdint>

namespace trail::frontend::detail {

/// rank[i] = the number of candidates strictly nearer than d[i]: one compare per pair, which
/// vectorises. True when the distances are all distinct, so these ranks are every tie-break's
/// ranks: rank sum n(n-1)/2 exactly then; each tied pair lowers it by one. False: ties, and
/// the caller ranks again with its tie-break.
inline bool rankDistinct(const float* d, std::size_t n, std::uint32_t* rank) {
  std::size_t sum = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const float di = d[i];
    std::uint32_t r = 0;
    for (std::size_t j = 0; j < n; ++j) r += d[j] < di ? 1u : 0u;
    rank[i] = r;
    sum += r;
  }
  return sum == n * (n - 1) / 2;
}

/// Moves candidate i to slot min(rank, k) of rd/rp, then copies the best m = min(n, k) back.
template <class Payload>
std::size_t placeRanked(float* d, Payload* p, std::size_t n, std::size_t k, float* rd, Payload* rp,
                        const std::uint32_t* rank) {
  const std::size_t m = std::min(n, k);
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t slot = std::min<std::size_t>(rank[i], k);
    rd[slot] = d[i];
    rp[slot] = p[i];
  }
  std::copy(rd, rd + m, d);
  std::copy(rp, rp + m, p);
  return m;
}

/// Keeps the best m = min(n, k) of the n <= 256 candidates (d[i], p[i]) in d/p[0, m),
/// nearest first; of equal distances the one that arrived first (lower i) goes first. Ranks by
/// counting the candidates ahead of each: O(n^2), no data-dependent branch, and the counting
/// loops vectorise (for a few dozen candidates). rd/rp: scratch of k + 1 entries (slot k
/// collects the rejected). Returns m.
template <class Payload>
std::size_t rankSelectByArrival(float* d, Payload* p, std::size_t n, std::size_t k, float* rd, Payload* rp) {
  std::uint32_t rank[256];
  assert(n <= 256);
  if (!rankDistinct(d, n, rank)) {
    for (std::size_t i = 0; i < n; ++i) {
      const float di = d[i];
      std::uint32_t r = 0;
      for (std::size_t j = 0; j < i; ++j) r += d[j] <= di ? 1u : 0u;  // earlier: ahead when not farther
      for (std::size_t j = i + 1; j < n; ++j) r += d[j] < di ? 1u : 0u;  // later: ahead when nearer
      rank[i] = r;
    }
  }
  return placeRanked(d, p, n, k, rd, rp, rank);
}

/// As rankSelectByArrival (n <= 256), but of equal distances the lower id goes first (ids
/// distinct).
inline std::size_t rankSelectById(float* d, std::int32_t* id, std::size_t n, std::size_t k, float* rd,
                                  std::int32_t* rid) {
  std::uint32_t rank[256];
  assert(n <= 256);
  if (!rankDistinct(d, n, rank)) {
    for (std::size_t i = 0; i < n; ++i) {
      const float di = d[i];
      const std::int32_t ii = id[i];
      std::uint32_t r = 0;
      for (std::size_t j = 0; j < n; ++j) r += ((d[j] < di) | ((d[j] == di) & (id[j] < ii))) ? 1u : 0u;
      rank[i] = r;
    }
  }
  return placeRanked(d, id, n, k, rd, rid, rank);
}

}  // namespace trail::frontend::detail
