// trail_odom run INPUT --out DIR [--config FILE] [--mode full] [--profile]
#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>

#include "tools/commands.hpp"
#include "tools/run_support.hpp"

namespace trail::tools {

namespace {
struct RunArgs {
  std::string input, out, config, mode = "full";
  double radar_weight_scale = 1.0;
  int threads = 1;
  bool profile = false, quiet = false;
};

int run_command(const RunArgs& a) {
  estimator::Options o;
  std::string err;
  if (!a.config.empty() && !load_options_yaml(a.config, &o, &err)) {
    std::cerr << "trail_odom run: " << err << "\n";
    return 1;
  }
  if (!estimator::parse_mode(a.mode, &o.mode)) {
    std::cerr << "trail_odom run: unknown mode '" << a.mode
              << "' (lio, fixed, alpha, gamma, full, rio)\n";
    return 1;
  }
  o.radar_weight_scale *= a.radar_weight_scale;
  o.num_threads = a.threads;
  const std::filesystem::path in(a.input);
  if (!std::filesystem::exists(in)) {
    std::cerr << "trail_odom run: input '" << a.input << "' does not exist\n";
    return 1;
  }
  if (!std::filesystem::is_directory(in)) {
    const std::string ext = in.extension().string();
    std::cerr << "trail_odom run: '" << a.input << "': "
              << (ext == ".bag" || ext == ".db3" || ext == ".mcap"
                      ? "ROS bag input is not supported by this build yet; convert it to a "
                        "dataset directory (DESIGN.md section 7)"
                      : "expected a dataset directory (DESIGN.md section 7)")
              << "\n";
    return 1;
  }
  estimator::RunRecord run;
  try {
    if (!run_dataset(a.input, o, a.profile, !a.quiet, &run, &err)) {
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
  auto* cmd = app.add_subcommand("run", "Run the odometry on a dataset directory");
  cmd->add_option("input", a->input, "dataset directory (DESIGN.md section 7)")->required();
  cmd->add_option("--out", a->out, "output directory")->required();
  cmd->add_option("--config", a->config, "YAML file with estimator options");
  cmd->add_option("--mode", a->mode, "lio | fixed | alpha | gamma | full | rio")->capture_default_str();
  cmd->add_option("--radar-weight-scale", a->radar_weight_scale,
                  "multiplies the nominal Doppler weight w_R (fixed-best comparison)");
  cmd->add_option("--threads", a->threads, "solver assembly threads (1 = serial)");
  cmd->add_flag("--profile", a->profile, "also write solver_iterations.csv");
  cmd->add_flag("--quiet", a->quiet, "no progress bar");
  cmd->callback([a] {
    const int rc = run_command(*a);
    if (rc != 0) std::exit(rc);
  });
}

}  // namespace trail::tools
