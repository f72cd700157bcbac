#pragma once
// Ceres peers of the window solve (bench/README.md, section "Solver"): the same scenario as
// residuals of Ceres, with automatic differentiation or with our analytic Jacobians.
#ifdef TRAIL_HAVE_CERES
#include "window_scenario.hpp"

namespace trail::bench {

struct CeresRun {
  double ms = 0, final_cost = 0;
  int iterations = 0;
};

/// Solves *st with Ceres LM (dense normal Cholesky, one thread); autodiff or our Jacobians.
CeresRun ceres_solve(const Scenario& s, State* st, bool autodiff, int max_iterations, double ftol);

}  // namespace trail::bench
#endif
