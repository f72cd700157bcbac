// trail_odom run INPUT --out DIR [--config FILE] [--mode full] [--profile]
#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <vector>

#include "tools/commands.hpp"
#include "tools/run_support.hpp"

namespace trail::tools {

namespace {
struct RunArgs {
  std::string input, out, config, mode = "full";
  bool mode_given = false;  ///< --mode on the command line wins over the config's `mode:`
  double radar_weight_scale = 1.0;
  int threads = 0;  // 0: the config's num_threads, else Options' default
  bool profile = false, quiet = false;
};

int run_command(const RunArgs& a) {
  estimator::Options o;
  std::string err;
  if (!a.config.empty() && !load_options_yaml(a.config, &o, &err)) {
    std::cerr << "trail_odom run: " << err << "\n";
    return 1;
  }
  if ((a.mode_given || a.config.empty()) && !estimator::parse_mode(a.mode, &o.mode)) {
    std::cerr << "trail_odom run: unknown mode '" << a.mode
              << "' (lio, fixed, alpha, gamma, full, rio)\n";
    return 1;
  }
  o.radar_weight_scale *= a.radar_weight_scale;
  if (a.threads > 0) o.num_threads = a.threads;
  const std::filesystem::path in(a.input);
  if (!std::filesystem::exists(in)) {
    std::cerr << "trail_odom run: input '" << a.input << "' does not exist\n";
    return 1;
  }
  const bool bag = is_bag_input(a.input);
  if (!bag && !std::filesystem::is_directory(in)) {
    std::cerr << "trail_odom run: '" << a.input
              << "': expected a dataset directory (DESIGN.md section 7) or a ROS bag\n";
    return 1;
  }
  estimator::RunRecord run;
  std::vector<std::string> bag_summary;
  try {
    const bool ok = bag ? run_bag(a.input, a.config, o, a.profile, !a.quiet, &run, &bag_summary, &err)
                        : run_dataset(a.input, o, a.profile, !a.quiet, &run, &err);
    if (!ok) {
      std::cerr << "trail_odom run: " << err << "\n";
      return 1;
    }
  } catch (const std::exception& e) {
    std::cerr << "trail_odom run: " << e.what() << "\n";
    return 1;
  }
  if (!estimator::write_run_outputs(a.out, run, &err)) {
    std::cerr << "trail_odom run: " << err << "\n";
    return 1;
  }
  for (const auto& line : bag_summary) std::cerr << "bag: " << line << "\n";
  for (const auto& n : run.notes) std::cerr << "note: " << n << "\n";
  if (!run.rejections.empty())
    std::cerr << run.rejections.size() << " input message(s) rejected, first: "
              << run.rejections.front() << "\n";
  std::cout << estimator::summary_json(run) << "\n";
  return 0;
}
}  // namespace

void add_run_command(CLI::App& app) {
  auto a = std::make_shared<RunArgs>();
  auto* cmd = app.add_subcommand("run", "Run the odometry on a dataset directory or a ROS bag");
  cmd->add_option("input", a->input,
                  "dataset directory (DESIGN.md section 7), or a ROS bag (ROS 1 .bag, ROS 2 .db3 / .mcap, "
                  "or a ROS 2 bag directory) "
                  "(converted in memory; needs --config with a bag: section)")
      ->required();
  cmd->add_option("--out", a->out, "output directory")->required();
  cmd->add_option("--config", a->config,
                  "YAML file with estimator options (estimator:) and, for bags, bag: settings");
  auto* mode = cmd->add_option("--mode", a->mode,
                               "lio | fixed | alpha | gamma | full | rio (default: the config's "
                               "mode, else full)");
  cmd->add_option("--radar-weight-scale", a->radar_weight_scale,
                  "multiplies the nominal Doppler weight w_R (fixed-best comparison)");
  cmd->add_option("--threads", a->threads,
                  "threads for the solver's evaluation/assembly and the association (1 = serial; "
                  "default: the config's num_threads, else 2); the result is the same for any count")
      ->check(CLI::NonNegativeNumber);
  cmd->add_flag("--profile", a->profile, "also write solver_iterations.csv");
  cmd->add_flag("--quiet", a->quiet, "no progress bar");
  cmd->callback([a, mode] {
    a->mode_given = mode->count() > 0;
    const int rc = run_command(*a);
    if (rc != 0) std::exit(rc);
  });
}

}  // namespace trail::tools
