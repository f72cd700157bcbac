// trail_odom demo [--scene tunnel] [--out DIR]: simulate, run lio / fixed / full on the same
// stream, evaluate, print a table, write summary.json and plots.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>

#include "estimator/pipeline.hpp"
#include "sensors/dataset.hpp"
#include "sensors/simulator.hpp"
#include "tools/commands.hpp"
#include "tools/run_support.hpp"

#ifndef TRAIL_TOOLS_DIR
#define TRAIL_TOOLS_DIR "."
#endif

namespace trail::tools {

namespace {

struct DemoArgs {
  std::string scene = "tunnel", out = "out/demo", config;
  std::uint64_t seed = 1;
  double duration = 0.0;
  int points = 0;
  std::vector<std::string> modes{"lio", "fixed", "full"};
  bool no_plots = false, quiet = false, clean = false, verbose = false;
};

int demo(const DemoArgs& a) {
  sensors::Scene scene;
  std::string err;
  if (!sensors::load_scene(a.scene, &scene, &err)) {
    std::cerr << "trail_odom demo: " << err << "\n";
    return 1;
  }
  sensors::SimOptions so;
  so.seed = a.seed;
  so.duration_s = a.duration;
  so.lidar_points_per_scan = a.points;
  so.clean = a.clean;
  std::unique_ptr<sensors::Simulator> sim;
  try {
    sim = std::make_unique<sensors::Simulator>(scene, so);
  } catch (const std::exception& e) {
    std::cerr << "trail_odom demo: " << e.what() << "\n";
    return 1;
  }
  estimator::Options base;
  if (!a.config.empty() && !load_options_yaml(a.config, &base, &err)) {
    std::cerr << "trail_odom demo: " << err << "\n";
    return 1;
  }
  std::vector<estimator::RunRecord> runs(a.modes.size());
  std::vector<std::unique_ptr<estimator::Estimator>> ests;
  std::vector<estimator::Estimator*> ptrs;
  for (std::size_t i = 0; i < a.modes.size(); ++i) {
    estimator::Options o = base;
    if (!estimator::parse_mode(a.modes[i], &o.mode)) {
      std::cerr << "trail_odom demo: unknown mode '" << a.modes[i] << "'\n";
      return 1;
    }
    runs[i].mode = o.mode;
    runs[i].radar_weight_scale = o.radar_weight_scale;
    ests.push_back(std::make_unique<estimator::Estimator>(o, sim->calibration()));
    ptrs.push_back(ests.back().get());
  }
  std::cerr << "demo: scene '" << a.scene << "', " << sim->duration() << " s, "
            << sim->num_chunks() << " scans, modes";
  for (const auto& m : a.modes) std::cerr << ' ' << m;
  std::cerr << "\n";
  estimator::Progress bar("demo", long(sim->num_chunks()), !a.quiet);
  std::vector<std::vector<estimator::ScanResult>> res(ptrs.size());
  sensors::SimChunk ch;
  long done = 0;
  while (sim->next(&ch)) {
    estimator::InputChunk in;
    in.imu = std::move(ch.imu);
    in.radar = std::move(ch.radar);
    in.has_scan = true;
    in.scan = std::move(ch.scan);
    estimator::feed_chunk(in, ptrs, &res, &runs[0].rejections);
    bar.update(++done);
  }
  bar.finish();
  const auto gt = sim->ground_truth(200.0);
  std::filesystem::create_directories(a.out);
  if (!sensors::write_tum(a.out + "/groundtruth.tum", gt, &err)) {
    std::cerr << "trail_odom demo: " << err << "\n";
    return 1;
  }
  std::printf("\nscene %s (%.0f s)\n", a.scene.c_str(), sim->duration());
  std::printf("%-8s %10s %8s %11s %12s %10s %8s %7s\n", "mode", "ATE [m]", "ATE %", "RTE [m/m]",
              "return [m]", "ms/scan", "p99 ms", "failed");
  std::ofstream summary(a.out + "/summary.json");
  summary << "{\n  \"scene\": " << estimator::json_string(a.scene) << ",\n  \"seed\": " << a.seed
          << ",\n  \"runs\": [\n";
  for (std::size_t i = 0; i < ptrs.size(); ++i) {
    auto& run = runs[i];
    for (auto& r : ptrs[i]->finish()) res[i].push_back(std::move(r));
    run.results = std::move(res[i]);
    run.counters = ptrs[i]->counters();
    run.notes = ptrs[i]->notes();
    run.has_metrics = true;
    run.metrics = estimator::evaluate_trajectory(gt, estimator::result_poses(run.results));
    const std::string dir = a.out + "/" + a.modes[i];
    if (!estimator::write_run_outputs(dir, run, &err)) {
      std::cerr << "trail_odom demo: " << err << "\n";
      return 1;
    }
    const auto med = estimator::median_stage_times(run.results);
    const auto p99 = estimator::percentile_stage_times(run.results, 0.99);
    const auto& m = run.metrics;
    std::printf("%-8s %10.3f %8.2f %11.4f %12.3f %10.2f %8.2f %7lld\n", a.modes[i].c_str(),
                m.ate_rmse_m, 100.0 * m.ate_rmse_m / std::max(1e-9, m.path_length_m),
                m.rte_rmse_m_per_m, m.return_drift_m, med.total, p99.total,
                static_cast<long long>(run.counters.scans_failed));
    summary << estimator::summary_json(run, 4) << (i + 1 < ptrs.size() ? ",\n" : "\n");
  }
  // Every note but the passed checks ("ok: ...", several per mode), which are counted unless
  // --verbose: each mode's summary.json lists them all.
  std::size_t quiet_notes = 0;
  for (std::size_t i = 0; i < ptrs.size(); ++i)
    for (const auto& n : runs[i].notes) {
      if (n.rfind("ok: ", 0) != 0 || a.verbose)
        std::cerr << "note (" << a.modes[i] << "): " << n << "\n";
      else
        ++quiet_notes;
    }
  if (quiet_notes > 0)
    std::cerr << "demo: " << quiet_notes << " passed input checks not shown (--verbose prints them; each mode's "
              << "summary.json lists them)\n";
  summary << "  ]\n}\n";
  summary.close();
  std::printf("path length %.1f m; outputs in %s\n", runs[0].metrics.path_length_m, a.out.c_str());
  if (!a.no_plots) {
    const std::string py = "/usr/bin/python3";
    const std::string script = std::string(TRAIL_TOOLS_DIR) + "/plot_demo.py";
    if (std::filesystem::exists(py) && std::filesystem::exists(script)) {
      const std::string cmd = py + " " + script + " " + a.out + " >/dev/null 2>&1";
      if (std::system(cmd.c_str()) != 0)
        std::cerr << "demo: plotting failed (needs python3-matplotlib): " << cmd << "\n";
    } else {
      std::cerr << "demo: plots skipped (" << py << " or " << script << " missing)\n";
    }
  }
  return 0;
}

}  // namespace

void add_demo_command(CLI::App& app) {
  auto a = std::make_shared<DemoArgs>();
  auto* cmd = app.add_subcommand("demo", "Simulate a scene and run lio / fixed / full on it");
  cmd->add_option("--scene", a->scene, "preset name or scene YAML")->capture_default_str();
  cmd->add_option("--out", a->out, "output directory")->capture_default_str();
  cmd->add_option("--seed", a->seed, "simulation seed")->capture_default_str();
  cmd->add_option("--duration", a->duration, "sequence length [s] (0 = scene default)");
  cmd->add_option("--points", a->points, "LiDAR points per scan (0 = default 20000)");
  cmd->add_option("--modes", a->modes, "modes to run")->capture_default_str();
  cmd->add_option("--config", a->config, "YAML file with estimator options");
  cmd->add_flag("--clean", a->clean, "simulate without noise, biases, outliers and moving objects");
  cmd->add_flag("--no-plots", a->no_plots, "skip the PNG plots");
  cmd->add_flag("--quiet", a->quiet, "no progress bar");
  cmd->add_flag("--verbose", a->verbose, "print every note, the passed input checks too");
  cmd->callback([a] {
    const int rc = demo(*a);
    if (rc != 0) std::exit(rc);
  });
}

}  // namespace trail::tools
