// `trail_odom jacobians`: analytic vs central-difference Jacobians of every spline quantity
// and residual at N random states (DESIGN.md section 4; logic in spline/jacobian_check).
#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <string>

#include "spline/jacobian_check.hpp"
#include "tools/commands.hpp"

namespace trail::tools {

namespace {

struct JacobiansArgs {
  bool json = false;
  int states = 1000;
  std::uint64_t seed = 1;
};

std::string json_number(double x) {
  if (!std::isfinite(x)) return "null";  // JSON has no NaN/inf
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.6e", x);
  return buf;
}

int run_jacobians(const JacobiansArgs& args) {
  spline::JacobianCheckOptions opt;
  opt.states = args.states;
  opt.seed = args.seed;
  const auto results = spline::check_all_jacobians(opt);
  bool all_pass = true;
  for (const auto& r : results) all_pass = all_pass && r.pass;

  if (args.json) {
    std::cout << "{\"residuals\":[";
    for (std::size_t i = 0; i < results.size(); ++i) {
      const auto& r = results[i];
      std::cout << (i ? "," : "") << "{\"name\":\"" << r.name << "\",\"states\":" << r.states
                << ",\"max_abs_err\":" << json_number(r.max_abs_err)
                << ",\"max_rel_err\":" << json_number(r.max_rel_err)
                << ",\"pass\":" << (r.pass ? "true" : "false") << "}";
    }
    std::cout << "],\"tolerance\":" << json_number(opt.tol) << ",\"states\":" << opt.states
              << ",\"seed\":" << opt.seed << ",\"pass\":" << (all_pass ? "true" : "false")
              << "}\n";
  } else {
    std::printf("Analytic vs central-difference Jacobians: %d random states, seed %llu, h = %g,\n"
                "pass if ||J_a - J_n||_F <= %g max(1, ||J_n||_F) at every state.\n\n",
                opt.states, static_cast<unsigned long long>(opt.seed), opt.h, opt.tol);
    std::printf("%-26s %14s %14s  %s\n", "residual", "max abs err", "max rel err", "pass");
    for (const auto& r : results) {
      std::printf("%-26s %14.3e %14.3e  %s\n", r.name.c_str(), r.max_abs_err, r.max_rel_err,
                  r.pass ? "yes" : "NO");
    }
    std::printf("\n%s\n", all_pass ? "all Jacobians pass" : "FAILED: some Jacobians exceed the tolerance");
  }
  return all_pass ? 0 : 1;
}

}  // namespace

void add_jacobians_command(CLI::App& app) {
  auto args = std::make_shared<JacobiansArgs>();
  auto* cmd = app.add_subcommand(
      "jacobians", "Check every analytic Jacobian against central differences at random states");
  cmd->add_flag("--json", args->json, "Print the result as JSON");
  cmd->add_option("--states", args->states, "Random states per residual (default 1000)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--seed", args->seed, "Random seed (default 1)");
  cmd->callback([args] {
    const int rc = run_jacobians(*args);
    if (rc != 0) std::exit(rc);
  });
}

}  // namespace trail::tools
