#pragma once
// Block-sparse symmetric normal equations and the linear solvers behind the GN/LM loop
// (DESIGN.md section 6). Every block is 3 x 3 (all parameter blocks have 3 dof).
//
// Storage: upper block triangle, compressed by block column.
//
//   block column j:   stored blocks k in [col_start[j], col_start[j+1])
//                     row_block[k] = i <= j, ascending, the diagonal (i == j) last
//                     values[9k .. 9k+8] = H(i, j), a column-major 3x3
//
//        j=0   j=1   j=2
//   i=0 [ D0 ] [H01] [   ]
//   i=1        [ D1] [H12]       col_start = {0, 1, 3, 5}
//   i=2              [ D2]       row_block = {0, 0, 1, 1, 2}
//
// CHOLMOD is used PRIVATELY (no SuiteSparse type appears here).
#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

namespace trail::solver {

struct BlockSparseSymmetric {
  int num_blocks = 0;
  std::vector<int> col_start;  ///< size num_blocks + 1
  std::vector<int> row_block;  ///< one per stored block
  std::vector<double> values;  ///< 9 per stored block, column-major 3x3 H(i, j)

  int dim() const { return 3 * num_blocks; }
  int num_stored_blocks() const { return static_cast<int>(row_block.size()); }
  /// Index k of stored block (i, j) with i <= j, or -1.
  int find(int i, int j) const;
  /// Builds the pattern from (i, j) pairs (any order, duplicates allowed, i/j swapped to
  /// i <= j); every diagonal block is always stored. Values are zeroed.
  void set_pattern(int num_blocks, std::vector<std::pair<int, int>> pairs);
  /// Same, using *pairs as scratch (reordered and extended): with enough capacity in *pairs
  /// and in this matrix, no allocation.
  void set_pattern(int num_blocks, std::vector<std::pair<int, int>>* pairs);
  /// Full symmetric dense copy.
  Eigen::MatrixXd to_dense() const;
  /// Same into *A (resized; no allocation when it already has the size).
  void to_dense(Eigen::MatrixXd* A) const;
  /// y = H x.
  Eigen::VectorXd multiply(const Eigen::VectorXd& x) const;
  bool same_pattern(const BlockSparseSymmetric& o) const {
    return num_blocks == o.num_blocks && col_start == o.col_start && row_block == o.row_block;
  }
};

enum class LinearSolverType {
  Auto,     ///< Dense when dim <= SolverOptions::dense_max_dim, else Cholmod
  Dense,    ///< Eigen LDLT on the full dense matrix
  Cholmod,  ///< CHOLMOD sparse Cholesky, symbolic analysis cached per pattern
};

/// Factorise-then-solve interface. Failures are reported, never thrown.
class LinearSolver {
 public:
  virtual ~LinearSolver() = default;
  /// Dense or Cholmod (Auto is resolved by the caller).
  static std::unique_ptr<LinearSolver> create(LinearSolverType type);

  /// Numeric factorisation of H (+ symbolic analysis when the pattern changed). Returns false
  /// with a message if H is not positive definite or the backend failed.
  virtual bool factorize(const BlockSparseSymmetric& H, std::string* message) = 0;
  /// Solves H x = rhs with the last successful factorisation.
  virtual bool solve(const Eigen::VectorXd& rhs, Eigen::VectorXd* x, std::string* message) = 0;
  /// Number of symbolic analyses performed so far (Cholmod; 0 for dense).
  virtual int num_symbolic_analyses() const { return 0; }
};

}  // namespace trail::solver
