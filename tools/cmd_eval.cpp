// trail_odom eval --ref groundtruth.tum --est trajectory.tum [--json]
#include <CLI/CLI.hpp>
#include <cstdio>
#include <iostream>
#include <memory>

#include "estimator/metrics.hpp"
#include "sensors/dataset.hpp"
#include "tools/commands.hpp"

namespace trail::tools {

void add_eval_command(CLI::App& app) {
  struct Args {
    std::string ref, est;
    bool json = false;
    double delta = 1.0, max_dt = 0.01;
  };
  auto a = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("eval", "ATE / RTE of a trajectory against ground truth (evo definitions)");
  cmd->add_option("--ref", a->ref, "reference TUM file")->required();
  cmd->add_option("--est", a->est, "estimated TUM file")->required();
  cmd->add_option("--delta", a->delta, "RTE segment length [m]")->capture_default_str();
  cmd->add_option("--max-dt", a->max_dt, "timestamp matching tolerance [s]")->capture_default_str();
  cmd->add_flag("--json", a->json, "print JSON");
  cmd->callback([a] {
    std::vector<sensors::StampedPose> ref, est;
    std::string err;
    if (!sensors::read_tum(a->ref, &ref, &err) || !sensors::read_tum(a->est, &est, &err)) {
      std::cerr << "trail_odom eval: " << err << "\n";
      std::exit(1);
    }
    const auto m = estimator::evaluate_trajectory(ref, est, a->delta, a->max_dt);
    if (!m.ok) {
      std::cerr << "trail_odom eval: " << m.message << "\n";
      std::exit(1);
    }
    if (a->json) {
      std::printf(
          "{\"matched\": %zu, \"ate_rmse_m\": %.9g, \"ate_max_m\": %.9g, \"rte_rmse_m_per_m\": %.9g, "
          "\"rte_max_m_per_m\": %.9g, \"rte_segments\": %zu, \"path_length_m\": %.9g}\n",
          m.matched, m.ate_rmse_m, m.ate_max_m, m.rte_rmse_m_per_m, m.rte_max_m_per_m,
          m.rte_segments, m.path_length_m);
    } else {
      std::printf("matched poses      %zu\npath length        %.3f m\nATE RMSE           %.4f m (%.3f %% of path)\n"
                  "RTE RMSE           %.4f m/m over %zu segments of %.1f m\n",
                  m.matched, m.path_length_m, m.ate_rmse_m,
                  100.0 * m.ate_rmse_m / std::max(1e-9, m.path_length_m), m.rte_rmse_m_per_m,
                  m.rte_segments, a->delta);
    }
  });
}

}  // namespace trail::tools
