#pragma once
// Gauss-Newton / Levenberg-Marquardt over a Problem (DESIGN.md section 6).
//
// Per iteration: evaluate residuals + Jacobians (parallel, TBB) -> assemble H, g block-sparse
// with the per-residual weights in the same loop (deterministic chunked reduction) ->
// factorise (dense LDLT or CHOLMOD, symbolic analysis cached per pattern) -> solve ->
// update the user's memory (undone if LM rejects the step).
//
//   Solver solver(options);              // reuse it across windows: caches survive
//   SolverResult res = solver.solve(problem);
//   if (!res.usable()) log(res.message);
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "solver/linear_solver.hpp"
#include "solver/problem.hpp"

namespace trail::solver {

enum class Algorithm { LevenbergMarquardt, GaussNewton };

struct SolverOptions {
  Algorithm algorithm = Algorithm::LevenbergMarquardt;
  int max_iterations = 10;               ///< outer iterations (accepted + rejected steps)
  double function_tolerance = 1e-6;      ///< stop when |cost change| <= tol * cost
  double parameter_tolerance = 1e-6;     ///< stop when |delta|_2 <= tol  [local units: rad, m]
  double gradient_tolerance = 1e-10;     ///< stop when max |g_i| <= tol
  double initial_damping = 1e-4;         ///< LM mu, relative to diag(H)
  double min_damping = 1e-12;
  double max_damping = 1e12;             ///< LM gives up (LinearSolverFailure) beyond this
  double min_diagonal = 1e-6;            ///< LM damping uses mu * clamp(H_ii, min, max)
  double max_diagonal = 1e32;
  int num_threads = 1;                   ///< 1 = serial path; results identical bit for bit
  /// With num_threads > 1: run the parallel loops in the caller's TBB task arena instead of
  /// the solver's own one (an embedding that already runs inside an arena of its threads
  /// saves the switch between arenas). Changes no result.
  bool use_caller_arena = false;
  LinearSolverType linear_solver = LinearSolverType::Auto;
  int dense_max_dim = 128;               ///< Auto: dense LDLT up to this many dof (measured crossover, bench/README.md)
  bool log_iterations = false;           ///< fill SolverResult::iterations_log
  /// Evaluate Jacobians at the last permitted trial point too, so that after solve()
  /// final_linearization() describes the final state (marginalize() then needs no evaluation
  /// of its own). Costs the Jacobians of one evaluation; changes no result.
  bool final_jacobians = false;
  /// Called whenever the solver has written the user's memory (a step applied or undone),
  /// before the next evaluation: the place to refresh caches derived from the state, e.g.
  /// spline::So3Spline::update_cache. Runs on the calling thread. Optional.
  std::function<void()> state_changed;

  bool is_valid(std::string* why) const;
};

enum class Termination {
  FunctionConverged,    ///< relative cost change below function_tolerance
  ParameterConverged,   ///< step norm below parameter_tolerance
  GradientConverged,    ///< max |g| below gradient_tolerance (includes "no free blocks")
  MaxIterations,
  LinearSolverFailure,  ///< not positive definite (GN) / damping exhausted (LM) / backend error
  NumericalFailure,     ///< non-finite cost or step
  InvalidInput,         ///< invalid options or problem
};
const char* to_string(Termination t);

/// One row of `run --profile`'s solver_iterations.csv.
struct IterationLog {
  int iteration = 0;
  double cost = 0;          ///< cost before the step
  double new_cost = 0;      ///< cost after the (trial) step
  double step_norm = 0;
  double gradient_max = 0;  ///< max |g_i| at the linearisation point
  double damping = 0;       ///< LM mu used for this step (0 for GN)
  bool accepted = false;
  double evaluate_ms = 0, assemble_ms = 0, factorize_ms = 0, solve_ms = 0, update_ms = 0;
};

struct SolverResult {
  Termination termination = Termination::InvalidInput;
  int iterations = 0;             ///< outer iterations performed
  int accepted_steps = 0;
  double initial_cost = 0;
  double final_cost = 0;
  /// Why it stopped. The normal terminations (converged, MaxIterations) give a short fixed
  /// text naming the tolerance ("function tol", "parameter tol", "gradient tol",
  /// "max iterations"); failures give details.
  std::string message;
  int num_failed_residuals = 0;   ///< residuals whose evaluate() returned false (last eval)
  int num_free_dof = 0;
  LinearSolverType linear_solver_used = LinearSolverType::Dense;
  bool symbolic_reused = false;   ///< CHOLMOD analysis came from the cache on every factorisation
  // Per-stage wall times over the whole solve [ms].
  double evaluate_ms = 0, assemble_ms = 0, factorize_ms = 0, solve_ms = 0, update_ms = 0;
  double total_ms = 0;
  std::vector<IterationLog> iterations_log;  ///< only with options.log_iterations

  bool converged() const {
    return termination == Termination::FunctionConverged ||
           termination == Termination::ParameterConverged ||
           termination == Termination::GradientConverged;
  }
  /// The state is a valid estimate (converged or ran out of iterations).
  bool usable() const { return converged() || termination == Termination::MaxIterations; }
};

/// Residuals and Jacobians of every residual of one problem at one state, as the solver
/// evaluated them: residual i has dim_i values at r + r_offset[i], its row-major
/// dim_i x (3 * blocks) Jacobian at J + J_offset[i], its robust weight w[i] and ok[i]
/// (false: evaluate() failed or was not finite). Views into the solver's buffers.
struct Linearization {
  const Problem* problem = nullptr;
  const double* r = nullptr;
  const double* J = nullptr;
  const double* w = nullptr;
  const char* ok = nullptr;
  const int* r_offset = nullptr;
  const int* J_offset = nullptr;
};

/// The assembled normal equations at the current state: H dx = -g with g = J^T W r.
struct NormalEquations {
  BlockSparseSymmetric H;
  Eigen::VectorXd g;
  double cost = 0;
  int num_failed = 0;
  std::vector<BlockId> free_blocks;  ///< block id of each block row/column of H
};

class Solver {
 public:
  explicit Solver(SolverOptions options = {});
  ~Solver();
  Solver(Solver&&) noexcept;
  Solver& operator=(Solver&&) noexcept;

  const SolverOptions& options() const { return options_; }
  void set_options(const SolverOptions& o) { options_ = o; }

  /// Minimises the problem's cost, updating the user's memory in place.
  SolverResult solve(Problem& problem);

  /// Evaluates and assembles the normal equations once (no step), with options().num_threads.
  /// Exposed for tests, benchmarks and diagnostics.
  bool linearize(const Problem& problem, NormalEquations* out, std::string* message = nullptr);

  /// After a solve() with options().final_jacobians: the evaluation at the final state of
  /// that problem. Valid until the next solve()/linearize() or until the problem or its
  /// parameter values change; nullptr when no such evaluation is held.
  const Linearization* final_linearization() const;

 private:
  struct Impl;
  SolverOptions options_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace trail::solver
