// The solver's program: free blocks, the H pattern, buffer offsets, shared pair lists,
// assembly chunks and runs, derived from a problem's structure alone.
#include "solver/program_impl.hpp"

#include "solver/grow.hpp"

#include <algorithm>

namespace trail::solver::detail {

void build_program(const Problem& problem, Program* P) {
  const int nb = static_cast<int>(problem.num_blocks());
  const int nr = static_cast<int>(problem.num_residuals());
  assign_grown(P->free_index, nb, -1);
  P->free_blocks.clear();
  for (int i = 0; i < nr; ++i)
    for (BlockId b : problem.residual_blocks(i))
      if (!problem.is_fixed(b)) P->free_index[b] = 0;
  for (int b = 0; b < nb; ++b)
    if (P->free_index[b] == 0) {
      P->free_index[b] = static_cast<int>(P->free_blocks.size());
      P->free_blocks.push_back(b);
    }
  const int nf = static_cast<int>(P->free_blocks.size());

  // Column-wise unique row lists (columns are short: a linear scan beats a sort).
  auto& cols = P->cols;
  if (cols.size() < static_cast<std::size_t>(nf)) cols.resize(nf);
  for (int j = 0; j < nf; ++j) cols[j].clear();
  P->r_offset.resize(nr);
  P->J_offset.resize(nr);
  assign_grown(P->pair_start, nr, 0);
  assign_grown(P->pair_end, nr, 0);
  assign_grown(P->grad_start, nr, 0);
  assign_grown(P->grad_end, nr, 0);
  P->pairs.clear();
  P->grads.clear();
  int r_size = 0, J_size = 0;
  // Residuals on the same block list (every LiDAR point of one spline segment, say) share
  // one pair list: derived, inserted into the H pattern and looked up once.
  // first_with maps a block-list hash to the first residual with that hash (linear probing;
  // key collisions of different lists are detected by comparing the lists).
  auto& same_as = P->same_as;
  assign_grown(same_as, nr, -1);
  std::size_t table_size = 16;
  while (table_size < 2 * static_cast<std::size_t>(nr)) table_size *= 2;
  const std::size_t mask = table_size - 1;
  auto& first_with = P->first_with;
  assign_grown(first_with, table_size, {0, -1});
  for (int i = 0; i < nr; ++i) {
    const auto& blocks = problem.residual_blocks(i);
    const int dim = problem.residual_dim(i);
    const int nloc = static_cast<int>(blocks.size());
    P->r_offset[i] = r_size;
    P->J_offset[i] = J_size;
    r_size += dim;
    J_size += dim * 3 * nloc;
    std::uint64_t h = 1469598103934665603ull;
    for (BlockId b : blocks) h = (h ^ static_cast<std::uint64_t>(b)) * 1099511628211ull;
    std::size_t slot = (h ^ (h >> 29)) & mask;
    while (first_with[slot].second >= 0 && first_with[slot].first != h) slot = (slot + 1) & mask;
    const bool inserted = first_with[slot].second < 0;
    if (inserted) first_with[slot] = {h, i};
    if (!inserted && problem.residual_blocks(first_with[slot].second) == blocks) {
      const int j = first_with[slot].second;
      same_as[i] = j;
      P->pair_start[i] = P->pair_start[j];
      P->pair_end[i] = P->pair_end[j];
      P->grad_start[i] = P->grad_start[j];
      P->grad_end[i] = P->grad_end[j];
      continue;
    }
    P->pair_start[i] = static_cast<int>(P->pairs.size());
    P->grad_start[i] = static_cast<int>(P->grads.size());
    for (int a = 0; a < nloc; ++a) {
      const int fa = P->free_index[blocks[a]];
      if (fa < 0) continue;
      P->grads.emplace_back(a, fa);
      for (int b = a; b < nloc; ++b) {
        const int fb = P->free_index[blocks[b]];
        if (fb < 0) continue;
        const int lo = std::min(fa, fb), hi = std::max(fa, fb);
        auto& col = cols[hi];
        if (std::find(col.begin(), col.end(), lo) == col.end()) col.push_back(lo);
        P->pairs.push_back({a, b, -1, fa > fb});
      }
    }
    P->pair_end[i] = static_cast<int>(P->pairs.size());
    P->grad_end[i] = static_cast<int>(P->grads.size());
  }
  P->r_size = r_size;
  P->J_size = J_size;

  auto& unique_pairs = P->unique_pairs;
  unique_pairs.clear();
  for (int j = 0; j < nf; ++j)
    for (int i : cols[j]) unique_pairs.emplace_back(i, j);
  P->H.set_pattern(nf, &unique_pairs);

  for (int i = 0; i < nr; ++i) {
    const auto& blocks = problem.residual_blocks(i);
    if (same_as[i] >= 0) continue;  // shares its root's pairs
    for (int q = P->pair_start[i]; q < P->pair_end[i]; ++q) {
      PairRef& pr = P->pairs[q];
      pr.k = P->H.find(P->free_index[blocks[pr.a]], P->free_index[blocks[pr.b]]);
    }
  }

  // Fixed chunking (structure only): at most 8 chunks, >= 256 residuals each, and the
  // per-chunk accumulators bounded to ~32 MB in total.
  const std::size_t per_chunk = P->H.values.size() + 3 * static_cast<std::size_t>(nf);
  int chunks = std::clamp(nr / 256, 1, 8);
  const std::size_t budget = std::size_t(4) << 20;  // doubles
  while (chunks > 1 && per_chunk * chunks > budget) --chunks;
  P->chunk_start.resize(chunks + 1);
  for (int c = 0; c <= chunks; ++c) P->chunk_start[c] = static_cast<int>((static_cast<long>(nr) * c) / chunks);

  // Runs: consecutive one-dimensional residuals on the same block list inside one chunk
  // (LiDAR points of one spline segment, added in time order). Assembly sums a run's
  // J^T W J densely and scatters it once. run_end[i] is set at the first residual of a run.
  assign_grown(P->run_end, nr, 0);
  for (int c = 0; c < chunks; ++c) {
    const int e = P->chunk_start[c + 1];
    for (int i = P->chunk_start[c]; i < e;) {
      const int root = same_as[i] >= 0 ? same_as[i] : i;
      int j = i + 1;
      if (problem.residual_dim(i) == 1)
        while (j < e && problem.residual_dim(j) == 1 && same_as[j] == root) ++j;
      P->run_end[i] = j;
      i = j;
    }
  }
}

}  // namespace trail::solver::detail
