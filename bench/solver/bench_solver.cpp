// trail_bench_solver [--json] [--quick]: the window solve of DESIGN.md section 10 against
// Ceres (autodiff and with our analytic Jacobians), dense vs CHOLMOD, the Auto crossover
// and long batches. Reported, not asserted (bench/README.md, section "Solver").
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <string>
#include <vector>

#include "ceres_window.hpp"
#include "solver/linear_solver.hpp"
#include "solver/solver.hpp"
#include "spline/so3.hpp"
#include "window_scenario.hpp"

using namespace trail::solver;
using namespace trail::bench;
namespace so3 = trail::so3;

namespace {

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}


struct OurRun { double ms = 0, final_cost = 0; int iterations = 0; SolverResult res; };

OurRun our_solve(const Scenario& s, State* st, int max_iterations, double ftol, int threads,
                 LinearSolverType ls, Solver* solver) {
  Problem P;
  build_problem(s, st, &P);
  SolverOptions o;
  o.max_iterations = max_iterations;
  o.function_tolerance = ftol;
  o.parameter_tolerance = ftol;
  o.num_threads = threads;
  o.linear_solver = ls;
  solver->set_options(o);
  const auto t0 = Clock::now();
  OurRun run;
  run.res = solver->solve(P);
  run.ms = ms_since(t0);
  run.final_cost = run.res.final_cost;
  run.iterations = run.res.iterations;
  return run;
}

/// Dense vs CHOLMOD on the normal equations of a scenario: times and solution difference.
struct LinCompare { int dof = 0; double lin1_ms = 0, lin2_ms = 0, dense_ms = -1, chol_fact_ms = 0, chol_solve_ms = 0, diff = -1; };

LinCompare compare_linear(const Scenario& s, bool with_dense, int reps) {
  State st = initial_state(s);
  Problem P;
  build_problem(s, &st, &P);
  NormalEquations ne;
  SolverOptions o1, o2;
  o2.num_threads = 2;
  Solver s1(o1), s2(o2);
  LinCompare c;
  std::vector<double> t1, t2, td, tf, ts;
  for (int r = 0; r < reps; ++r) {
    auto t = Clock::now();
    s2.linearize(P, &ne);
    t2.push_back(ms_since(t));
    t = Clock::now();
    s1.linearize(P, &ne);
    t1.push_back(ms_since(t));
  }
  // Light damping as in an LM step keeps the comparison about the solvers, not the gauge.
  for (int j = 0; j < ne.H.num_blocks; ++j) {
    const int k = ne.H.col_start[j + 1] - 1;
    for (int p = 0; p < 3; ++p) ne.H.values[9 * k + 4 * p] *= 1.0 + 1e-6;
  }
  c.dof = ne.H.dim();
  c.lin1_ms = median(t1);
  c.lin2_ms = median(t2);
  const Eigen::VectorXd rhs = -ne.g;
  Eigen::VectorXd xc, xd;
  std::string msg;
  auto chol = LinearSolver::create(LinearSolverType::Cholmod);
  chol->factorize(ne.H, &msg);  // symbolic analysis (cached afterwards)
  for (int r = 0; r < reps; ++r) {
    auto t = Clock::now();
    chol->factorize(ne.H, &msg);
    tf.push_back(ms_since(t));
    t = Clock::now();
    chol->solve(rhs, &xc, &msg);
    ts.push_back(ms_since(t));
  }
  c.chol_fact_ms = median(tf);
  c.chol_solve_ms = median(ts);
  if (with_dense) {
    auto dense = LinearSolver::create(LinearSolverType::Dense);
    for (int r = 0; r < std::max(1, reps / 3); ++r) {
      auto t = Clock::now();
      dense->factorize(ne.H, &msg);
      dense->solve(rhs, &xd, &msg);
      td.push_back(ms_since(t));
    }
    c.dense_ms = median(td);
    c.diff = (xd - xc).cwiseAbs().maxCoeff() / std::max(1e-300, xd.cwiseAbs().maxCoeff());
  }
  return c;
}

}  // namespace

int main(int argc, char** argv) {
  bool json = false, quick = false;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--json")) json = true;
    if (!std::strcmp(argv[i], "--quick")) quick = true;
  }
  const int reps = quick ? 5 : 21;
  // One window: 8 + 8 control points (5 segments = 0.1 s), biases, 2000 plane, 40 IMU, 100 Doppler.
  const Scenario win = make_scenario(8, 2000, 40, 100, 42);
  Solver solver;

  // Timed: the DESIGN.md section 10 protocol, 6 LM iterations cap and the section 5 tolerances.
  const int iters = 6;
  const double tol = 1e-6;
  // Side by side: every repetition runs ours (1 and 2 threads) and both Ceres peers, so
  // load changes on the shared machine hit all of them alike; medians are reported.
  std::vector<double> ours, ours2, ta, tn;
  OurRun last, last2;
  double ceres_auto = -1, ceres_ana = -1, cost_auto = 0, cost_ana = 0, tight_auto = 0, tight_ana = 0;
  int it_auto = 0, it_ana = 0;
  const int window_reps = quick ? 3 : 9;
  for (int r = 0; r < window_reps; ++r) {
    for (int k = 0; k < 3; ++k) {  // ours is fast: take 3 samples per repetition
      State st = initial_state(win);
      last = our_solve(win, &st, iters, tol, 1, LinearSolverType::Auto, &solver);
      ours.push_back(last.ms);
      State st2 = initial_state(win);
      last2 = our_solve(win, &st2, iters, tol, 2, LinearSolverType::Auto, &solver);
      ours2.push_back(last2.ms);
    }
#ifdef TRAIL_HAVE_CERES
    State a = initial_state(win), b = initial_state(win);
    const CeresRun ra = ceres_solve(win, &a, true, iters, tol);
    const CeresRun rb = ceres_solve(win, &b, false, iters, tol);
    ta.push_back(ra.ms);
    tn.push_back(rb.ms);
    cost_auto = ra.final_cost;
    cost_ana = rb.final_cost;
    it_auto = ra.iterations;
    it_ana = rb.iterations;
#endif
  }
  // Converged (tight) solves for the cost agreement.
  State st_tight = initial_state(win), st_tight_c = initial_state(win);
  const OurRun tight = our_solve(win, &st_tight, 50, 1e-12, 1, LinearSolverType::Dense, &solver);
  const OurRun tight_c = our_solve(win, &st_tight_c, 50, 1e-12, 1, LinearSolverType::Cholmod, &solver);
  double sol_diff = 0;
  for (std::size_t i = 0; i < st_tight.x.size(); ++i) {
    sol_diff = std::max(sol_diff, so3::boxminus(st_tight.x.rot.cp(i), st_tight_c.x.rot.cp(i)).norm());
    sol_diff = std::max(sol_diff, (st_tight.x.pos.cp(i) - st_tight_c.x.pos.cp(i)).norm());
  }
#ifdef TRAIL_HAVE_CERES
  ceres_auto = median(ta);
  ceres_ana = median(tn);
  {
    State a = initial_state(win), b = initial_state(win);
    tight_auto = ceres_solve(win, &a, true, 50, 1e-12).final_cost;
    tight_ana = ceres_solve(win, &b, false, 50, 1e-12).final_cost;
  }
#endif
  const double window_ms = median(ours);

  // Dense vs CHOLMOD: window, the Auto crossover, and long batches (per segment 20 plane,
  // 2 IMU, 5 Doppler residuals).
  const LinCompare lc_win = compare_linear(win, true, reps);
  std::vector<std::pair<int, LinCompare>> cross;
  for (int ncp : {4, 5, 6, 8, 16, 24, 32, 48, 64, 96}) {
    const Scenario sc = make_scenario(ncp, 400 * (ncp - 3), 8 * (ncp - 3), 20 * (ncp - 3), 7);
    cross.emplace_back(ncp, compare_linear(sc, true, reps));
  }
  std::vector<std::pair<int, LinCompare>> batches;
  for (int ncp : {250, 1000, 10000}) {
    if (quick && ncp > 1000) continue;
    const Scenario sc = make_scenario(ncp, 20 * (ncp - 3), 2 * (ncp - 3), 5 * (ncp - 3), 11);
    batches.emplace_back(ncp, compare_linear(sc, ncp <= 250, ncp >= 10000 ? 3 : 5));
  }
  double max_diff = std::max(lc_win.diff, 0.0);
  for (auto& c : cross) max_diff = std::max(max_diff, c.second.diff);
  for (auto& c : batches) max_diff = std::max(max_diff, c.second.diff);
  int crossover = -1;
  for (auto& c : cross)
    if (crossover < 0 && c.second.chol_fact_ms + c.second.chol_solve_ms < c.second.dense_ms) crossover = c.second.dof;

  const SolverResult& R = last.res;
  if (json) {
    std::printf("{\n");
    std::printf("  \"window_ms\": %.4f,\n  \"window_ms_2_threads\": %.4f,\n", window_ms, median(ours2));
    std::printf("  \"window_iterations\": %d,\n  \"window_final_cost\": %.10g,\n", last.iterations, last.final_cost);
    std::printf("  \"window_stage_ms\": {\"evaluate\": %.4f, \"assemble\": %.4f, \"factorize\": %.4f, \"solve\": %.4f, \"update\": %.4f},\n",
                R.evaluate_ms, R.assemble_ms, R.factorize_ms, R.solve_ms, R.update_ms);
    std::printf("  \"ceres_autodiff_ms\": %.4f,\n  \"ceres_analytic_ms\": %.4f,\n", ceres_auto, ceres_ana);
    std::printf("  \"ceres_iterations\": [%d, %d],\n", it_auto, it_ana);
    std::printf("  \"speedup_vs_ceres_autodiff\": %.3f,\n  \"speedup_vs_ceres_analytic\": %.3f,\n",
                ceres_auto > 0 ? ceres_auto / window_ms : -1.0, ceres_ana > 0 ? ceres_ana / window_ms : -1.0);
    std::printf("  \"final_cost_6_iterations\": {\"ours\": %.10g, \"ceres_autodiff\": %.10g, \"ceres_analytic\": %.10g},\n",
                last.final_cost, cost_auto, cost_ana);
    std::printf("  \"final_cost_converged\": {\"ours\": %.12g, \"ceres_autodiff\": %.12g, \"ceres_analytic\": %.12g},\n",
                tight.final_cost, tight_auto, tight_ana);
    std::printf("  \"max_rel_cost_diff_converged_vs_ceres\": %.3g,\n",
                tight_auto > 0 ? std::max(std::abs(tight.final_cost - tight_auto), std::abs(tight.final_cost - tight_ana)) / tight_auto : -1.0);
    std::printf("  \"max_solution_diff_dense_vs_cholmod\": %.3g,\n", max_diff);
    std::printf("  \"window_state_diff_dense_vs_cholmod\": %.3g,\n", sol_diff);
    std::printf("  \"dense_cholmod_crossover_dof\": %d,\n", crossover);
    auto row = [](int ncp, const LinCompare& c) {
      std::printf("{\"control_points\": %d, \"dof\": %d, \"linearize_ms_1t\": %.4f, \"linearize_ms_2t\": %.4f, \"dense_ms\": %.4f, \"cholmod_factorize_ms\": %.4f, \"cholmod_solve_ms\": %.4f, \"rel_diff\": %.3g}",
                  ncp, c.dof, c.lin1_ms, c.lin2_ms, c.dense_ms, c.chol_fact_ms, c.chol_solve_ms, c.diff);
    };
    std::printf("  \"linear\": [");
    row(8, lc_win);
    for (auto& c : cross) { std::printf(", "); row(c.first, c.second); }
    std::printf("],\n  \"batches\": [");
    for (std::size_t i = 0; i < batches.size(); ++i) { if (i) std::printf(", "); row(batches[i].first, batches[i].second); }
    std::printf("]\n}\n");
    return 0;
  }
  std::printf("window (8+8 cps + biases, %zu plane, %zu IMU, %zu Doppler), <= %d LM iterations, 1 thread\n",
              win.planes.size(), win.imu.size(), win.dop.size(), iters);
  std::printf("  ours             %8.3f ms  (%d it, cost %.6g; 2 threads %.3f ms)\n", window_ms, last.iterations, last.final_cost, median(ours2));
  std::printf("    stages: evaluate %.3f  assemble %.3f  factorize %.3f  solve %.3f  update %.3f ms\n",
              R.evaluate_ms, R.assemble_ms, R.factorize_ms, R.solve_ms, R.update_ms);
  std::printf("  ceres autodiff   %8.3f ms  (%d it, cost %.6g)  speedup %.1fx\n", ceres_auto, it_auto, cost_auto, ceres_auto / window_ms);
  std::printf("  ceres analytic   %8.3f ms  (%d it, cost %.6g)  speedup %.1fx\n", ceres_ana, it_ana, cost_ana, ceres_ana / window_ms);
  std::printf("  converged cost: ours %.12g  ceres autodiff %.12g  ceres analytic %.12g\n", tight.final_cost, tight_auto, tight_ana);
  std::printf("  dense vs CHOLMOD converged state diff %.3g\n", sol_diff);
  std::printf("\n%6s %7s %10s %10s %10s %10s %10s %9s\n", "cps", "dof", "lin 1t", "lin 2t", "dense", "chol fac", "chol sol", "rel diff");
  auto prow = [](int ncp, const LinCompare& c) {
    std::printf("%6d %7d %10.3f %10.3f %10.3f %10.3f %10.3f %9.2g\n", ncp, c.dof, c.lin1_ms, c.lin2_ms, c.dense_ms, c.chol_fact_ms, c.chol_solve_ms, c.diff);
  };
  prow(8, lc_win);
  for (auto& c : cross) prow(c.first, c.second);
  for (auto& c : batches) prow(c.first, c.second);
  std::printf("crossover (CHOLMOD faster from) %d dof; max rel diff dense vs CHOLMOD %.3g\n", crossover, max_diff);
  return 0;
}

