#include "solver/solver.hpp"

#include "solver/grow.hpp"
#include "solver/per_dimension.hpp"
#include "solver/program_impl.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cstdint>
#include <chrono>
#include <cmath>
#include <utility>

namespace trail::solver {

namespace {

using detail::build_program;
using detail::PairRef;
using detail::Program;
using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

struct Evaluation {
  std::vector<double> r, J, cost, w;
  std::vector<char> ok;
  double total_cost = 0;
  int num_failed = 0;
};

}  // namespace

bool SolverOptions::is_valid(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (max_iterations < 0) return fail("max_iterations must be >= 0");
  if (!(function_tolerance >= 0)) return fail("function_tolerance must be >= 0");
  if (!(parameter_tolerance >= 0)) return fail("parameter_tolerance must be >= 0");
  if (!(gradient_tolerance >= 0)) return fail("gradient_tolerance must be >= 0");
  if (!(initial_damping > 0)) return fail("initial_damping must be > 0");
  if (!(min_damping > 0) || !(max_damping >= min_damping)) return fail("need 0 < min_damping <= max_damping");
  if (!(min_diagonal > 0) || !(max_diagonal >= min_diagonal)) return fail("need 0 < min_diagonal <= max_diagonal");
  if (num_threads < 1) return fail("num_threads must be >= 1");
  if (dense_max_dim < 0) return fail("dense_max_dim must be >= 0");
  return true;
}

const char* to_string(Termination t) {
  switch (t) {
    case Termination::FunctionConverged: return "FunctionConverged";
    case Termination::ParameterConverged: return "ParameterConverged";
    case Termination::GradientConverged: return "GradientConverged";
    case Termination::MaxIterations: return "MaxIterations";
    case Termination::LinearSolverFailure: return "LinearSolverFailure";
    case Termination::NumericalFailure: return "NumericalFailure";
    case Termination::InvalidInput: return "InvalidInput";
  }
  return "?";
}

struct Solver::Impl {
  std::unique_ptr<tbb::task_arena> arena;
  int arena_threads = 0;
  std::unique_ptr<LinearSolver> dense, cholmod;
  Program program;
  Evaluation eval, trial;
  std::vector<std::vector<double>> chunk_buf;
  Linearization final_lin;  // problem == nullptr: none held
  // The GN/LM loop's buffers, members so that a solve reuses their storage (no allocation
  // in steady state). An Eigen vector reallocates whenever its size changes, and a sliding
  // window's size alternates between a few values, so the vectors are kept per dimension.
  BlockSparseSymmetric H, Hd;
  struct StepVectors {
    Eigen::VectorXd g, dx, neg_g, D;
  };
  detail::PerDimension<StepVectors> step_vectors;
  std::vector<double> backup;

  bool caller_arena = false;  // SolverOptions::use_caller_arena of the running solve

  template <class F>
  void parallel(int threads, int n, F&& f) {
    if (threads <= 1 || n <= 1) {
      for (int i = 0; i < n; ++i) f(i, i + 1);
      return;
    }
    auto loop = [&] {
      tbb::parallel_for(tbb::blocked_range<int>(0, n), [&](const tbb::blocked_range<int>& r) { f(r.begin(), r.end()); });
    };
    if (caller_arena) return loop();
    if (!arena || arena_threads != threads) {
      arena = std::make_unique<tbb::task_arena>(threads);
      arena_threads = threads;
    }
    arena->execute(loop);
  }

  void evaluate(const Problem& problem, bool jacobians, int threads, Evaluation* E) {
    const Program& P = program;
    const int nr = static_cast<int>(problem.num_residuals());
    E->r.resize(P.r_size);
    if (jacobians) E->J.resize(P.J_size);
    E->cost.resize(nr);
    E->w.resize(nr);
    E->ok.resize(nr);
    // Chunk of 64 residuals per task: evaluation is independent per residual, so any
    // partition gives identical values.
    const int tasks = (nr + 63) / 64;
    parallel(threads, tasks, [&](int t0, int t1) {
      const int i1 = std::min(nr, t1 * 64);
      for (int i = t0 * 64; i < i1; ++i) {
        double* r = E->r.data() + P.r_offset[i];
        double* J = jacobians ? E->J.data() + P.J_offset[i] : nullptr;
        const int dim = problem.residual_dim(i);
        bool ok = problem.residual(i).evaluate(r, J);
        double sq = 0;
        for (int k = 0; k < dim; ++k) sq += r[k] * r[k];
        if (ok && !std::isfinite(sq)) ok = false;
        E->ok[i] = ok;
        if (ok) {
          apply_weight(problem.weight(i), sq, &E->cost[i], &E->w[i]);
        } else {
          E->cost[i] = 0;
          E->w[i] = 0;
        }
      }
    });
    double total = 0;
    int failed = 0;
    for (int i = 0; i < nr; ++i) {
      total += E->cost[i];
      failed += !E->ok[i];
    }
    E->total_cost = total;
    E->num_failed = failed;
  }

  // A run [i, run_end[i]) of one-dimensional residuals on one block list: its rows are
  // contiguous in E.J and E.r, so A = J^T W J and v = J^T W r are one small GEMM each
  // (scratch reused: no allocation once warm), then one scatter through residual i's pairs.
  // A run holding a failed residual takes the per-residual path. Returns the run's end.
  struct RunScratch {
    std::vector<double> WJ, A, v, wr;
  };
  std::vector<RunScratch> run_scratch;  // per assembly chunk
  int assemble_run(const Problem& problem, const Evaluation& E, int i, RunScratch* S, double* Hc,
                   double* gc) const {
    using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
    const Program& P = program;
    const int end = P.run_end[i];
    const int n = end - i;
    const int cols = 3 * static_cast<int>(problem.residual_blocks(i).size());
    for (int j = i; j < end; ++j)
      if (!E.ok[j] || !(E.w[j] >= 0.0)) {
        for (int q = i; q < end; ++q) assemble_one_dim(E, q, Hc, gc);
        return end;
      }
    const Eigen::Map<const RowMat> J(E.J.data() + P.J_offset[i], n, cols);
    const Eigen::Map<const Eigen::VectorXd> w(E.w.data() + i, n);
    const Eigen::Map<const Eigen::VectorXd> r(E.r.data() + P.r_offset[i], n);
    if (S->WJ.size() < std::size_t(n) * cols) S->WJ.resize(std::size_t(n) * cols);
    if (S->A.size() < std::size_t(cols) * cols) S->A.resize(std::size_t(cols) * cols);
    if (S->v.size() < std::size_t(cols)) S->v.resize(std::size_t(cols));
    if (S->wr.size() < std::size_t(n)) S->wr.resize(std::size_t(n));
    Eigen::Map<RowMat> WJ(S->WJ.data(), n, cols);
    Eigen::Map<RowMat> A(S->A.data(), cols, cols);
    Eigen::Map<Eigen::VectorXd> v(S->v.data(), cols);
    // Robust weights are >= 0: A = U U^T with U = J^T sqrt(W), upper triangle only.
    WJ.noalias() = w.cwiseSqrt().asDiagonal() * J;
    A.setZero();
    A.selfadjointView<Eigen::Upper>().rankUpdate(WJ.transpose());
    Eigen::Map<Eigen::VectorXd> wr(S->wr.data(), n);
    wr = w.cwiseProduct(r);
    v.noalias() = J.transpose() * wr;
    scatter(i, Hc, gc, [&](const PairRef& pr, int p, int s) {
      const int ra = 3 * pr.a + p, cb = 3 * pr.b + s;
      return ra <= cb ? A(ra, cb) : A(cb, ra);
    }, [&](int a, int p) { return v(3 * a + p); });
    return end;
  }

  // Adds residual i's pair blocks M(pr, p, s) to the chunk's H blocks (column-major, the
  // transposed ones mirrored) and its gradient pieces G(local block, p) to g.
  template <class PairValue, class GradValue>
  void scatter(int i, double* Hc, double* gc, PairValue M, GradValue G) const {
    const Program& P = program;
    for (int q = P.pair_start[i]; q < P.pair_end[i]; ++q) {
      const PairRef& pr = P.pairs[q];
      double* dst = Hc + 9 * pr.k;
      for (int p = 0; p < 3; ++p)
        for (int s = 0; s < 3; ++s) {
          const double m = M(pr, p, s);
          if (!pr.transpose)
            dst[p + 3 * s] += m;
          else
            dst[s + 3 * p] += m;
        }
    }
    for (int q = P.grad_start[i]; q < P.grad_end[i]; ++q) {
      const int a = P.grads[q].first, f = P.grads[q].second;
      for (int p = 0; p < 3; ++p) gc[3 * f + p] += G(a, p);
    }
  }

  // One one-dimensional residual, block pair by block pair.
  void assemble_one_dim(const Evaluation& E, int i, double* Hc, double* gc) const {
    const Program& P = program;
    if (!E.ok[i]) return;
    const double W = E.w[i];
    const double* J = E.J.data() + P.J_offset[i];
    const double r = E.r[P.r_offset[i]];
    scatter(
        i, Hc, gc,
        [&](const PairRef& pr, int p, int s) { return W * J[3 * pr.a + p] * J[3 * pr.b + s]; },
        [&](int a, int p) { return W * (J[3 * a + p] * r); });
  }

  void assemble(const Problem& problem, const Evaluation& E, int threads, BlockSparseSymmetric* H,
                Eigen::VectorXd* g) {
    const Program& P = program;
    const int nchunks = static_cast<int>(P.chunk_start.size()) - 1;
    const std::size_t nh = P.H.values.size();
    const int nf = P.H.num_blocks;
    // Grown, never shrunk: a window with fewer chunks must not free buffers the next one
    // would allocate again.
    if (chunk_buf.size() < std::size_t(nchunks)) chunk_buf.resize(nchunks);
    if (run_scratch.size() < std::size_t(nchunks)) run_scratch.resize(nchunks);
    parallel(threads, nchunks, [&](int c0, int c1) {
      for (int c = c0; c < c1; ++c) {
        std::vector<double>& buf = chunk_buf[c];
        detail::assign_grown(buf, nh + 3 * nf, 0.0);
        double* Hc = buf.data();
        double* gc = buf.data() + nh;
        for (int i = P.chunk_start[c]; i < P.chunk_start[c + 1]; ++i) {
          if (P.run_end[i] > i + 1) {
            i = assemble_run(problem, E, i, &run_scratch[c], Hc, gc) - 1;
            continue;
          }
          if (!E.ok[i]) continue;
          const int dim = problem.residual_dim(i);
          if (dim == 1) {  // point-to-plane and Doppler outside a run
            assemble_one_dim(E, i, Hc, gc);
            continue;
          }
          const double W = E.w[i];
          const int cols = 3 * static_cast<int>(problem.residual_blocks(i).size());
          const double* r = E.r.data() + P.r_offset[i];
          const double* J = E.J.data() + P.J_offset[i];
          // M(p, s) = sum_rows W J_a(row, p) J_b(row, s).
          scatter(i, Hc, gc, [&](const PairRef& pr, int p, int s) {
            double m = 0.0;
            for (int row = 0; row < dim; ++row)
              m += J[row * cols + 3 * pr.a + p] * J[row * cols + 3 * pr.b + s];
            return W * m;
          }, [&](int a, int p) {
            double v = 0.0;
            for (int row = 0; row < dim; ++row) v += J[row * cols + 3 * a + p] * r[row];
            return W * v;
          });
        }
      }
    });
    // Deterministic reduction: every entry sums the chunks in chunk order.
    if (H->num_blocks != P.H.num_blocks || !H->same_pattern(P.H)) *H = P.H;
    g->resize(3 * nf);
    const std::size_t total = nh + 3 * nf;
    const int pieces = static_cast<int>(std::min<std::size_t>(64, (total + 4095) / 4096));
    double* Hv = H->values.data();
    double* gv = g->data();
    parallel(threads, std::max(1, pieces), [&](int t0, int t1) {
      const std::size_t e0 = total * t0 / std::max(1, pieces), e1 = total * t1 / std::max(1, pieces);
      for (std::size_t e = e0; e < e1; ++e) {
        double s = 0;
        for (int c = 0; c < nchunks; ++c) s += chunk_buf[c][e];
        if (e < nh)
          Hv[e] = s;
        else
          gv[e - nh] = s;
      }
    });
  }

  LinearSolver* linear_solver(LinearSolverType type, int dim, int dense_max_dim, LinearSolverType* used) {
    if (type == LinearSolverType::Auto)
      type = dim <= dense_max_dim ? LinearSolverType::Dense : LinearSolverType::Cholmod;
    *used = type;
    auto& slot = type == LinearSolverType::Dense ? dense : cholmod;
    if (!slot) slot = LinearSolver::create(type);
    return slot.get();
  }
};

Solver::Solver(SolverOptions options) : options_(options), impl_(std::make_unique<Impl>()) {}
Solver::~Solver() = default;
Solver::Solver(Solver&&) noexcept = default;
Solver& Solver::operator=(Solver&&) noexcept = default;

bool Solver::linearize(const Problem& problem, NormalEquations* out, std::string* message) {
  std::string why;
  if (!options_.is_valid(&why)) {
    if (message) *message = why;
    return false;
  }
  impl_->final_lin = Linearization{};
  impl_->caller_arena = options_.use_caller_arena;
  build_program(problem, &impl_->program);
  impl_->evaluate(problem, true, options_.num_threads, &impl_->eval);
  impl_->assemble(problem, impl_->eval, options_.num_threads, &out->H, &out->g);
  out->cost = impl_->eval.total_cost;
  out->num_failed = impl_->eval.num_failed;
  out->free_blocks = impl_->program.free_blocks;
  return true;
}

const Linearization* Solver::final_linearization() const {
  return impl_->final_lin.problem ? &impl_->final_lin : nullptr;
}

SolverResult Solver::solve(Problem& problem) {
  const auto t_start = Clock::now();
  SolverResult res;
  const SolverOptions& o = options_;
  std::string why;
  if (!o.is_valid(&why)) {
    res.termination = Termination::InvalidInput;
    res.message = "invalid options: " + why;
    return res;
  }
  Impl& I = *impl_;
  I.final_lin = Linearization{};
  I.caller_arena = o.use_caller_arena;
  const int threads = o.num_threads;
  const bool lm = o.algorithm == Algorithm::LevenbergMarquardt;

  build_program(problem, &I.program);
  const Program& P = I.program;
  const int nf = static_cast<int>(P.free_blocks.size());
  res.num_free_dof = 3 * nf;

  auto t = Clock::now();
  I.evaluate(problem, true, threads, &I.eval);
  res.evaluate_ms += ms_since(t);
  res.initial_cost = res.final_cost = I.eval.total_cost;
  res.num_failed_residuals = I.eval.num_failed;
  if (!std::isfinite(I.eval.total_cost)) {
    res.termination = Termination::InvalidInput;
    res.message = "initial cost is not finite";
    res.total_ms = ms_since(t_start);
    return res;
  }
  if (nf == 0) {
    res.termination = Termination::GradientConverged;
    res.message = "no free parameter blocks";
    res.total_ms = ms_since(t_start);
    return res;
  }

  LinearSolver* ls = I.linear_solver(o.linear_solver, 3 * nf, o.dense_max_dim, &res.linear_solver_used);
  const int analyses_before = ls->num_symbolic_analyses();

  BlockSparseSymmetric& H = I.H;
  BlockSparseSymmetric& Hd = I.Hd;
  Impl::StepVectors& V = I.step_vectors.get(3 * nf);
  Eigen::VectorXd &g = V.g, &dx = V.dx, &neg_g = V.neg_g, &D = V.D;
  std::vector<double>& backup = I.backup;
  double mu = o.initial_damping, nu = 2.0;
  bool need_assemble = true;
  res.termination = Termination::MaxIterations;
  // The normal terminations' messages fit std::string's small buffer (<= 15 chars): a
  // steady-state solve allocates nothing (tests/solver/test_solver_alloc.cpp).
  res.message = "max iterations";

  for (int iter = 0; iter < o.max_iterations; ++iter) {
    IterationLog log;
    log.iteration = iter;
    log.cost = I.eval.total_cost;
    res.iterations = iter + 1;
    if (need_assemble) {
      t = Clock::now();
      I.assemble(problem, I.eval, threads, &H, &g);
      log.assemble_ms = ms_since(t);
      res.assemble_ms += log.assemble_ms;
      need_assemble = false;
      D.resize(3 * nf);
      for (int j = 0; j < nf; ++j) {
        const int k = H.col_start[j + 1] - 1;  // diagonal is last in its column
        for (int p = 0; p < 3; ++p)
          D(3 * j + p) = std::clamp(H.values[9 * k + 4 * p], o.min_diagonal, o.max_diagonal);
      }
    }
    log.gradient_max = g.cwiseAbs().maxCoeff();
    if (log.gradient_max <= o.gradient_tolerance) {
      res.iterations = iter;
      res.termination = Termination::GradientConverged;
      res.message = "gradient tol";
      break;
    }

    Hd = H;
    if (lm) {
      for (int j = 0; j < nf; ++j) {
        const int k = Hd.col_start[j + 1] - 1;
        for (int p = 0; p < 3; ++p) Hd.values[9 * k + 4 * p] += mu * D(3 * j + p);
      }
    }
    log.damping = lm ? mu : 0.0;
    t = Clock::now();
    std::string msg;
    const bool fact_ok = ls->factorize(Hd, &msg);
    log.factorize_ms = ms_since(t);
    res.factorize_ms += log.factorize_ms;
    if (!fact_ok) {
      if (o.log_iterations) res.iterations_log.push_back(log);
      if (lm && mu * nu <= o.max_damping) {
        mu *= nu;
        nu *= 2;
        continue;
      }
      res.termination = Termination::LinearSolverFailure;
      res.message = msg;
      break;
    }
    t = Clock::now();
    neg_g = -g;
    const bool solve_ok = ls->solve(neg_g, &dx, &msg);
    log.solve_ms = ms_since(t);
    res.solve_ms += log.solve_ms;
    if (!solve_ok) {
      if (o.log_iterations) res.iterations_log.push_back(log);
      res.termination = Termination::LinearSolverFailure;
      res.message = msg;
      break;
    }
    log.step_norm = dx.norm();
    if (!std::isfinite(log.step_norm)) {
      if (o.log_iterations) res.iterations_log.push_back(log);
      res.termination = Termination::NumericalFailure;
      res.message = "non-finite step";
      break;
    }
    if (log.step_norm <= o.parameter_tolerance) {
      if (o.log_iterations) res.iterations_log.push_back(log);
      res.termination = Termination::ParameterConverged;
      res.message = "parameter tol";
      break;
    }

    // Apply the step to the user's memory, keeping a backup.
    t = Clock::now();
    backup.resize(9 * static_cast<std::size_t>(nf));
    for (int f = 0; f < nf; ++f) {
      const BlockId b = P.free_blocks[f];
      const int n = problem.block_kind(b) == BlockKind::Rotation ? 9 : 3;
      std::copy(problem.block_data(b), problem.block_data(b) + n, backup.data() + 9 * f);
      problem.plus(b, dx.data() + 3 * f);
    }
    if (o.state_changed) o.state_changed();
    log.update_ms = ms_since(t);

    // The last permitted iteration needs no Jacobians at the trial point.
    const bool last_iteration = iter + 1 == o.max_iterations;
    t = Clock::now();
    I.evaluate(problem, !last_iteration || o.final_jacobians, threads, &I.trial);
    log.evaluate_ms = ms_since(t);
    res.evaluate_ms += log.evaluate_ms;
    const double new_cost = I.trial.total_cost;
    log.new_cost = new_cost;
    bool accept = std::isfinite(new_cost) && I.trial.num_failed <= I.eval.num_failed;
    double rho = 0;
    if (accept && lm) {
      const double model = 0.5 * (mu * dx.dot(D.cwiseProduct(dx)) - g.dot(dx));
      rho = model > 0 ? (log.cost - new_cost) / model : -1.0;
      accept = rho > 1e-3;
    }
    log.accepted = accept;
    if (accept) {
      std::swap(I.eval, I.trial);
      need_assemble = true;
      ++res.accepted_steps;
      if (lm) {
        const double tmp = 2.0 * rho - 1.0;
        mu = std::clamp(mu * std::max(1.0 / 3.0, 1.0 - tmp * tmp * tmp), o.min_damping, o.max_damping);
        nu = 2.0;
      }
    } else {
      t = Clock::now();
      for (int f = 0; f < nf; ++f) {
        const BlockId b = P.free_blocks[f];
        const int n = problem.block_kind(b) == BlockKind::Rotation ? 9 : 3;
        std::copy(backup.data() + 9 * f, backup.data() + 9 * f + n, problem.block_data(b));
      }
      if (o.state_changed) o.state_changed();
      log.update_ms += ms_since(t);
    }
    res.update_ms += log.update_ms;
    if (o.log_iterations) res.iterations_log.push_back(log);

    if (!accept) {
      if (!lm) {
        res.termination = Termination::NumericalFailure;
        res.message = "Gauss-Newton step gave a non-finite cost or failed residuals";
        break;
      }
      if (mu * nu > o.max_damping) {
        res.termination = Termination::LinearSolverFailure;
        res.message = "LM damping exceeded max_damping without a successful step";
        break;
      }
      mu *= nu;
      nu *= 2;
      continue;
    }
    if (std::abs(log.cost - new_cost) <= o.function_tolerance * log.cost) {
      res.termination = Termination::FunctionConverged;
      res.message = "function tol";
      break;
    }
  }
  res.final_cost = I.eval.total_cost;
  res.num_failed_residuals = I.eval.num_failed;
  // I.eval is always the evaluation at the current state (a rejected step is undone); with
  // final_jacobians every evaluation of the loop carried Jacobians.
  if (o.final_jacobians) {
    I.final_lin.problem = &problem;
    I.final_lin.r = I.eval.r.data();
    I.final_lin.J = I.eval.J.data();
    I.final_lin.w = I.eval.w.data();
    I.final_lin.ok = I.eval.ok.data();
    I.final_lin.r_offset = P.r_offset.data();
    I.final_lin.J_offset = P.J_offset.data();
  }
  res.symbolic_reused = res.linear_solver_used == LinearSolverType::Cholmod &&
                        ls->num_symbolic_analyses() == analyses_before;
  res.total_ms = ms_since(t_start);
  return res;
}

}  // namespace trail::solver
