// Internal to trail_solver (*_impl.hpp: not installed): the problem's structure as the
// solver sees it, built once per structure change by build_program (program.cpp) and read by
// the evaluation, the assembly and the linear solve (solver.cpp).
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

#include "solver/linear_solver.hpp"
#include "solver/problem.hpp"

namespace trail::solver::detail {

/// One H contribution of a residual: local blocks (a, b) -> stored block k of H.
struct PairRef {
  int a, b;        // local block positions (Jacobian column blocks)
  int k;           // stored block index in H
  bool transpose;  // free(a) > free(b): H(free(b), free(a)) += (J_a^T W J_b)^T
};

/// The problem's structure as seen by the solver: free blocks, H pattern, buffer offsets,
/// assembly chunks. Depends only on the structure, never on the thread count.
struct Program {
  std::vector<BlockId> free_blocks;
  std::vector<int> free_index;  // per BlockId, -1 when fixed / unused
  std::vector<int> r_offset, J_offset;  // per residual, into Evaluation buffers
  std::vector<int> pair_start, pair_end;  // per residual, into pairs (shared by same-block residuals)
  std::vector<PairRef> pairs;
  std::vector<int> grad_start, grad_end;  // per residual, into grads (likewise)
  std::vector<std::pair<int, int>> grads;  // (local block, free index)
  std::vector<int> chunk_start;         // residual ranges
  std::vector<int> run_end;             // per residual: end of its run (see build_program)
  BlockSparseSymmetric H;               // pattern (values zero)
  int r_size = 0, J_size = 0;

  // Scratch of build_program, kept so that rebuilding a program of the same size reuses
  // its capacity (no allocation in steady state).
  std::vector<std::vector<int>> cols;          // per free block: unique lower rows
  std::vector<int> same_as;                    // per residual: root residual or -1
  std::vector<std::pair<std::uint64_t, int>> first_with;  // open-addressing table (hash, residual)
  std::vector<std::pair<int, int>> unique_pairs;
};

/// Fills *P for `problem`'s current structure, reusing P's capacity.
void build_program(const Problem& problem, Program* P);

}  // namespace trail::solver::detail
