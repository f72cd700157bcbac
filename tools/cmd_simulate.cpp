// trail_odom simulate: writes a simulated sequence in the dataset format (DESIGN.md 7, 8).
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>

#include "sensors/dataset.hpp"
#include "sensors/scene.hpp"
#include "sensors/simulator.hpp"
#include "tools/commands.hpp"

namespace trail::tools {
namespace {

struct SimulateArgs {
  std::string scene = "tunnel";
  std::string out;
  std::string sensors;
  std::uint64_t seed = 1;
  double duration = 0.0;
  bool clean = false;
  bool miscal = false;
  bool no_gait = false;
  bool locked_gait = false;
  double gt_rate = 200.0;
  int points = 0;
  std::string export_ply;
  bool list = false;
};

int run_simulate(const SimulateArgs& a) {
  using namespace trail::sensors;
  if (a.list) {
    for (const auto& n : list_scene_presets()) std::cout << n << "\n";
    return 0;
  }
  std::string err;
  Scene scene;
  if (!load_scene(a.scene, &scene, &err)) throw std::runtime_error(err);
  if (!a.export_ply.empty()) {
    if (!export_scene_ply(scene, a.export_ply, &err)) throw std::runtime_error(err);
    std::cerr << "simulate: scene '" << scene.name() << "' written to " << a.export_ply << "\n";
  }
  if (a.out.empty()) {
    if (a.export_ply.empty()) throw std::runtime_error("simulate: --out DIR is required");
    return 0;
  }
  SensorConfig cfg;
  if (!scene.sensors_yaml().empty() &&
      !parse_sensor_config(scene.sensors_yaml(), a.scene + " sensors", &cfg, &err))
    throw std::runtime_error(err);
  if (!a.sensors.empty()) {
    std::ifstream in(a.sensors);
    if (!in) throw std::runtime_error(a.sensors + ": cannot open sensor config");
    std::stringstream ss;
    ss << in.rdbuf();
    if (!parse_sensor_config(ss.str(), a.sensors, &cfg, &err)) throw std::runtime_error(err);
  }
  SimOptions opt;
  opt.seed = a.seed;
  opt.duration_s = a.duration;
  opt.clean = a.clean;
  opt.miscal = a.miscal;
  opt.gt_rate_hz = a.gt_rate;
  opt.lidar_points_per_scan = a.points;
  if (a.no_gait) opt.trajectory = opt.trajectory.without_gait();
  if (a.locked_gait) opt.trajectory.step_hz_variation = 0.0;
  Simulator sim(scene, opt, cfg);

  DatasetWriter writer;
  if (!writer.open(a.out, &err)) throw std::runtime_error(err);
  SimChunk chunk;
  const std::int64_t n = sim.num_chunks();
  std::int64_t points = 0, detections = 0;
  while (sim.next(&chunk)) {
    if (!writer.add_imu(chunk.imu, &err) || !writer.add_radar(chunk.radar, &err) ||
        !writer.add_scan(chunk.scan, &err))
      throw std::runtime_error(err);
    points += static_cast<std::int64_t>(chunk.scan.points.size());
    for (const auto& f : chunk.radar) detections += static_cast<std::int64_t>(f.detections.size());
    if ((chunk.index + 1) % 10 == 0 || chunk.index + 1 == n)
      std::fprintf(stderr, "\rsimulate %s: scan %lld / %lld (t = %.1f s)", scene.name().c_str(),
                   static_cast<long long>(chunk.index + 1), static_cast<long long>(n), chunk.t_end);
  }
  std::fprintf(stderr, "\n");
  if (!writer.write_ground_truth(sim.ground_truth(opt.gt_rate_hz), &err)) throw std::runtime_error(err);
  DatasetMeta meta;
  meta.sequence = scene.name();
  meta.calibration = sim.calibration();  // nominal, also with --miscal
  meta.gt_rate_hz = opt.gt_rate_hz;
  char sim_yaml[512];
  std::snprintf(sim_yaml, sizeof(sim_yaml),
                "{scene: %s, seed: %llu, duration_s: %.6g, clean: %s, miscal: %s, gait: %s, cadence_variation: %.3g, "
                "points_per_scan: %d, path_length_m: %.3f, speed_mps: %.4f, walk_start_s: %.3f, walk_end_s: %.3f}",
                scene.name().c_str(), static_cast<unsigned long long>(opt.seed), sim.duration(),
                opt.clean ? "true" : "false", opt.miscal ? "true" : "false",
                opt.trajectory.has_gait() ? "true" : "false",
                opt.trajectory.has_gait() ? opt.trajectory.step_hz_variation : 0.0, sim.sensors().lidar_points_per_scan,
                sim.trajectory().loop_length_m() * std::max(1, sim.trajectory().laps()),
                sim.trajectory().speed_mps(), sim.trajectory().walk_start_s(),
                sim.trajectory().walk_end_s());
  meta.simulation_yaml = sim_yaml;
  if (!writer.close(meta, &err)) throw std::runtime_error(err);
  std::cerr << "simulate: wrote " << n << " scans (" << points << " points), " << detections
            << " radar detections to " << a.out << "\n";
  return 0;
}

}  // namespace

void add_simulate_command(CLI::App& app) {
  auto args = std::make_shared<SimulateArgs>();
  auto* cmd = app.add_subcommand("simulate", "simulate a sequence and write it as a dataset directory");
  cmd->add_option("--scene", args->scene, "preset name (tunnel, corridor_loop, open_field, park, "
                                          "building, airfield) or a scene YAML file")->capture_default_str();
  cmd->add_option("--out", args->out, "output dataset directory");
  cmd->add_option("--sensors", args->sensors, "sensor config YAML (overrides the defaults)");
  cmd->add_option("--seed", args->seed, "random seed (same seed, same bytes)")->capture_default_str();
  cmd->add_option("--duration", args->duration, "total length [s] incl. 2 s standstill (0 = scene default)");
  cmd->add_flag("--clean", args->clean, "no noise, biases, outliers, ghosts or moving objects");
  cmd->add_flag("--miscal", args->miscal, "generate with a perturbed rig; meta.yaml stays nominal");
  cmd->add_flag("--no-gait", args->no_gait,
                "drive the path without the legged gait (no 2-20 Hz bob, sway, roll, pitch, yaw or "
                "foot impacts): a motion the estimator's spline can represent almost exactly");
  cmd->add_flag("--locked-gait", args->locked_gait,
                "keep the gait's step frequency at exactly 2 Hz instead of letting it wander by 3 % "
                "as a walker's does: its 10 and 20 Hz harmonics then sit at the same phase in every "
                "10 Hz radar frame and bias the Doppler by a few cm/s");
  cmd->add_option("--gt-rate", args->gt_rate, "ground-truth rate [Hz]")->capture_default_str();
  cmd->add_option("--points", args->points, "LiDAR points per scan (0 = config default 20000)");
  cmd->add_option("--export-scene-ply", args->export_ply, "write the scene geometry as a PLY point cloud");
  cmd->add_flag("--list-scenes", args->list, "print the preset names and exit");
  cmd->callback([args] {
    const int rc = run_simulate(*args);
    if (rc != 0) std::exit(rc);
  });
}

}  // namespace trail::tools
