#pragma once
// Schur-complement marginalisation and the prior factor it produces (DESIGN.md 4, 5.8, 6).
//
// marginalize() linearises the chosen residuals of `problem` at the CURRENT values, forms
//   H = sum J^T W J, g = sum J^T W r   over removed (m) and kept (k) free blocks, and
//   H* = H_kk - H_km H_mm^-1 H_mk,   b* = g_k - H_km H_mm^-1 g_m.
// H* is eigen-decomposed and eigenvalues <= eps * lambda_max are clamped to zero, then
//   J = sqrt(L) V^T,  r0 = sqrt(L)^-1 V^T b*   so that J^T J = H*, J^T r0 = b*.
//
// The PriorFactor residual over the kept blocks (first-estimate Jacobian J frozen at x0):
//   r(x) = r0 + J (x [-] x0),   x [-] x0 = Log(R0^T R) for rotations, v - v0 for vectors.
// Its evaluate() returns J times the exact derivative of (x [-] x0) (JrInv of the rotation
// difference, = I at x0), so the LM model stays consistent away from x0.
//
// Kept blocks are identified by their USER MEMORY POINTERS: add_to(problem) registers them
// (add_rotation_block / add_vector_block return the existing BlockId when the pointer is
// already registered). If the caller moves control points in memory between windows, call
// rebind() with the new addresses in kept-block order.
#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "solver/problem.hpp"
#include "solver/solver.hpp"

namespace trail::solver {

class PriorFactor final : public ResidualBlock {
 public:
  struct KeptBlock {
    BlockKind kind;
    double* data;                 ///< user memory (Matrix3d or Vector3d)
    Eigen::Matrix3d R0;           ///< linearisation point (rotation)
    Eigen::Vector3d v0;           ///< linearisation point (vector)
  };

  PriorFactor() = default;
  bool empty() const { return blocks_.empty(); }
  /// Drops the prior (no kept blocks): an estimate that restarts its window without it.
  void clear();
  int dim() const override { return static_cast<int>(r0_.size()); }
  bool evaluate(double* residual, double* jacobian) const override;

  /// Adds a copy of this prior to `problem` (weight 1, no loss). Returns -1 when empty.
  ResidualId add_to(Problem& problem) const;
  /// Adds this prior itself, by reference, to `problem` (weight 1, no loss): no copy and no
  /// heap allocation, but the prior must outlive the problem's use and stay unchanged while
  /// the problem is solved or marginalised (a Marginalizer must not write into it then: use
  /// a second PriorFactor as the output). Returns -1 when empty.
  ResidualId add_view_to(Problem& problem) const;

  const std::vector<KeptBlock>& blocks() const { return blocks_; }
  void rebind(const std::vector<double*>& data);
  /// Information H* = J^T J over the kept blocks (3 * num_kept square, kept order).
  const Eigen::MatrixXd& information() const { return H_; }
  const Eigen::VectorXd& gradient() const { return b_; }   ///< b* = J^T r0
  const Eigen::MatrixXd& jacobian() const { return J_; }
  const Eigen::VectorXd& r0() const { return r0_; }
  /// Index of a kept block by memory, or -1 (for e.g. trace of the position information).
  int index_of(const void* data) const;
  /// Trace of the 3x3 diagonal information block of kept block i.
  double information_trace(int i) const { return H_.block<3, 3>(3 * i, 3 * i).trace(); }
  int num_clamped_eigenvalues() const { return num_clamped_; }

 private:
  friend class Marginalizer;
  ResidualId add_prior_residual(Problem& problem, ResidualPtr residual) const;
  std::vector<KeptBlock> blocks_;
  Eigen::MatrixXd J_, H_;
  Eigen::VectorXd r0_, b_;
  int num_clamped_ = 0;
};

struct MarginalizationOptions {
  /// true: every residual in the problem enters the Schur step (DESIGN.md 5.8: "every
  /// residual of window k", incl. those on kept blocks only). false: only residuals that
  /// touch a removed block.
  bool use_all_residuals = true;
  double eigenvalue_epsilon = 1e-12;  ///< relative clamp of H*'s eigenvalues
};

struct MarginalizationResult {
  bool ok = false;
  std::string message;
  int num_removed_dof = 0, num_kept_dof = 0, num_residuals_used = 0, num_failed = 0;
  double time_ms = 0;
};

/// Marginalises `remove` (free blocks of problem; fixed ones are ignored) out of the problem's
/// residuals at the current values. Kept blocks: every free, non-removed block touched by a
/// used residual, in BlockId order. Never throws; on failure returns an empty prior.
/// at_current_state: the solver's evaluation of this problem at the current values
/// (Solver::final_linearization()); used instead of evaluating again when its problem is
/// `problem`. Same prior bit for bit.
PriorFactor marginalize(const Problem& problem, const std::vector<BlockId>& remove,
                        const MarginalizationOptions& options = {},
                        MarginalizationResult* result = nullptr,
                        const Linearization* at_current_state = nullptr);

/// marginalize() with its working memory kept across calls, writing into a prior whose storage
/// is reused: once the sizes repeat (a sliding window in steady state) a call makes almost no
/// heap allocation. The same prior bit for bit as marginalize(). Not thread-safe; one per
/// estimator.
class Marginalizer {
 public:
  Marginalizer();
  ~Marginalizer();
  Marginalizer(Marginalizer&&) noexcept;
  Marginalizer& operator=(Marginalizer&&) noexcept;

  /// As marginalize(); *prior is overwritten (cleared on failure). `problem` may hold *prior
  /// itself (PriorFactor::add_view_to, the sliding window's case): the problem is read in
  /// full before *prior is written.
  void run(const Problem& problem, const std::vector<BlockId>& remove, const MarginalizationOptions& options,
           MarginalizationResult* result, const Linearization* at_current_state, PriorFactor* prior);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace trail::solver
