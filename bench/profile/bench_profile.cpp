// trail_bench_profile: the profile half of the evaluation suite (issue: scaling, memory,
// allocations, latency). Writes profile.json and profile.md into --out; `trail_odom
// bench-suite --out DIR` includes DIR/profile/profile.{md,json} when they exist.
//
//   scaling     ms per scan (full mode, tunnel) against LiDAR points per scan and against
//               knot spacing / window length (LiDAR rate)
//   memory      peak RSS over a long sequence (default 10 min on bench/profile/long_tunnel.yaml,
//               a 320 m tunnel walked out and back), RSS and local-map size over time
//   allocations heap allocations per steady-state window, counted by a replacement global
//               operator new and by interposing the malloc family (tests/support/alloc_hooks;
//               Eigen allocates with malloc), and the share made inside trail::solver::Solver::solve (found by
//               walking the call stack of each allocation against that function's address
//               range; needs ENABLE_EXPORTS)
//   latency     time from a scan's last point to its pose when measurements are fed one by one
//               in time order as a live system would: data wait (until the IMU covers t_end)
//               + compute (the add/process call that produced the pose)
#include <CLI/CLI.hpp>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <thread>

#include "alloc_counter.hpp"
#include "estimator/pipeline.hpp"
#include "profile_runs.hpp"

using namespace trail::bench;
using Clock = std::chrono::steady_clock;

int main(int argc, char** argv) {
  ProfileArgs a;
  CLI::App app{"trail_bench_profile - scaling, memory, allocations and latency of the estimator"};
  app.add_option("--out", a.out, "output directory")->capture_default_str();
  app.add_option("--scene", a.scene, "scene of the scaling, allocation and latency parts")->capture_default_str();
  app.add_option("--memory-scene", a.memory_scene, "scene of the memory part")->capture_default_str();
  app.add_option("--scaling-duration", a.scaling_duration, "[s] per scaling run")->capture_default_str();
  app.add_option("--memory-duration", a.memory_duration, "[s] the long sequence")->capture_default_str();
  app.add_option("--stream-duration", a.stream_duration, "[s] allocation and latency runs")->capture_default_str();
  app.add_option("--points", a.points, "LiDAR points per scan of the scaling table")->capture_default_str();
  app.add_flag("--quick", a.quick, "short runs (6 s scaling, 60 s memory, 12 s streams)");
  app.add_flag("--skip-memory", a.skip_memory, "skip the long sequence");
  app.add_option("--threads", a.threads, "estimator threads (solver evaluation/assembly, association)")
      ->check(CLI::PositiveNumber);
  CLI11_PARSE(app, argc, argv);
  if (a.quick) {  // explicit durations win
    if (!app.count("--scaling-duration")) a.scaling_duration = 6.0;
    if (!app.count("--memory-duration")) a.memory_duration = 60.0;
    if (!app.count("--stream-duration")) a.stream_duration = 12.0;
  }
  std::filesystem::create_directories(a.out);
  const std::string cpu = cpu_model();
  const unsigned hw = std::thread::hardware_concurrency();
  double load[1] = {0};
  getloadavg(load, 1);
  const auto t_start = Clock::now();

  std::vector<ScalingRow> pts_rows, knot_rows;
  for (int p : a.points) {
    std::cerr << "profile: scaling, " << p << " points per scan\n";
    pts_rows.push_back(run_scaling(a, p, 0.02, 0));
  }
  const std::vector<std::pair<double, double>> knot_cfg{{0.01, 10}, {0.02, 10}, {0.04, 10}, {0.02, 5}, {0.02, 20}};
  for (const auto& [dt, hz] : knot_cfg) {
    std::cerr << "profile: scaling, knot dt " << dt << " s, LiDAR " << hz << " Hz\n";
    knot_rows.push_back(run_scaling(a, 0, dt, hz));
  }
  std::cerr << "profile: latency\n";
  const StreamResult lat = run_stream(a, false);
  std::cerr << "profile: allocations\n";
  const StreamResult al = run_stream(a, true);
  MemResult mem;
  if (!a.skip_memory) {
    std::cerr << "profile: memory over " << a.memory_duration << " s\n";
    mem = run_memory(a);
  }
  const double wall = std::chrono::duration<double>(Clock::now() - t_start).count();

  // ---------------------------------------------------------------- outputs
  std::ostringstream md, js;
  const std::string label = std::string(a.quick ? "quick, " : "") + a.scene + ", seed " + std::to_string(a.seed);
  md << "### Profile (`trail_bench_profile --out " << a.out << (a.quick ? " --quick" : "") << "`)\n\n";
  md << "CPU: " << cpu << ", " << hw << " hardware threads, " << a.threads << " estimator thread" << (a.threads == 1 ? "" : "s") << ", load average "
     << fx(load[0], 2) << " at the start; " << fx(wall / 60.0, 1) << " min. `full` mode, scene "
     << a.scene << ", seed " << a.seed << ", medians over post-start-up scans.\n\n";
  md << "#### Scaling with LiDAR points per scan (" << fx(a.scaling_duration, 0) << " s runs)\n\n";
  md << "| raw points | points after crop | plane matches | RI-init | reweight | optimisation | mapping | total median | total p99 | ATE [m] |\n";
  md << "|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& r : pts_rows)
    md << "| " << r.points << " | " << fx(r.med_lidar_pts, 0) << " | " << fx(r.med_plane, 0) << " | "
       << fx(r.med_ri, 2) << " | " << fx(r.med_rw, 3) << " | " << fx(r.med_opt, 2) << " | "
       << fx(r.med_map, 2) << " | " << fx(r.med_total, 2) << " | " << fx(r.p99_total, 2) << " | "
       << fx(r.ate, 3) << " |\n";
  const ScalingRow* r20 = nullptr;
  for (const auto& r : pts_rows)
    if (r.points == 20000) r20 = &r;
  if (r20)
    md << "\nGoal: median total <= 5 ms per scan with 20k raw points and >= 1500 plane matches: "
       << fx(r20->med_total, 2) << " ms with " << fx(r20->med_plane, 0) << " matches, "
       << (r20->med_total <= 5.0 && r20->med_plane >= 1500 ? "met" : "**missed**")
       << "; reweighting <= 0.2 ms: " << fx(r20->med_rw, 3) << " ms, " << (r20->med_rw <= 0.2 ? "met" : "**missed**")
       << ".\n";
  md << "\n#### Scaling with knot spacing and window length (20k points; window = LiDAR period)\n\n";
  md << "| knot dt [s] | window [s] | plane matches | optimisation | total median | total p99 | ATE [m] |\n|---|---|---|---|---|---|---|\n";
  for (const auto& r : knot_rows)
    md << "| " << r.knot_dt << " | " << r.window << " | " << fx(r.med_plane, 0) << " | " << fx(r.med_opt, 2)
       << " | " << fx(r.med_total, 2) << " | " << fx(r.p99_total, 2) << " | " << fx(r.ate, 3) << " |\n";
  md << "\nAt 5 and 20 Hz each scan still holds 20k points, so the per-second cost scales with "
        "the rate.\n";

  md << "\n#### Latency (measurements fed one by one in time order, " << lat.windows << " steady-state scans)\n\n";
  md << "| | median [ms] | p99 [ms] |\n|---|---|---|\n";
  md << "| compute: the add + process() call that returned the pose | " << fx(pctl(lat.compute_ms, 0.5), 2)
     << " | " << fx(pctl(lat.compute_ms, 0.99), 2) << " |\n";
  md << "| scan's last point -> pose (waiting for the IMU to cover t_end + compute) | "
     << fx(pctl(lat.e2e_ms, 0.5), 2) << " | " << fx(pctl(lat.e2e_ms, 0.99), 2) << " |\n";
  md << "\nGoal p99 <= 10 ms (last point -> pose): " << fx(pctl(lat.e2e_ms, 0.99), 2) << " ms, "
     << (pctl(lat.e2e_ms, 0.99) <= 10.0 ? "met" : "**missed**") << ". The IMU period is "
     << fx(lat.imu_period_ms, 1) << " ms, so the data wait is at most that.\n";

  md << "\n#### Heap allocations per steady-state window (" << al.windows << " windows)\n\n";
  md << "Counted by a replacement global operator new and by the interposed malloc family "
        "(Eigen allocates through malloc; tests/support/alloc_hooks); `inside Solver::solve` = allocations whose call stack "
        "passes through `trail::solver::Solver::solve`"
     << (al.solve_found ? "" : " (**symbol not found: not isolated**)")
     << ", likewise for the other functions (nested calls count in each enclosing row).\n\n";
  md << "| per window | median | p99 | max |\n|---|---|---|---|\n";
  auto arow = [&](const char* n, const std::vector<double>& v, int d = 0) {
    md << "| " << n << " | " << fx(pctl(v, 0.5), d) << " | " << fx(pctl(v, 0.99), d) << " | "
       << fx(v.empty() ? std::nan("") : *std::max_element(v.begin(), v.end()), d) << " |\n";
  };
  arow("operator new (the window's process() call)", al.new_per_window);
  arow("malloc family: malloc, calloc, realloc, the aligned ones (same call)", al.malloc_per_window);
  arow("bytes requested (same call)", al.bytes_per_window);
  for (std::size_t g = 0; g < al.group_per_window.size(); ++g)
    arow(alloc_groups()[g].label, al.group_per_window[g]);
  arow("all allocations per scan period (input buffering included)", al.period_total);
  const std::vector<double> none;
  const auto& in_solve = al.group_per_window.empty() ? none : al.group_per_window[kSolveGroup];
  md << "\nGoal: no allocation in solver assembly and solve: median " << fx(pctl(in_solve, 0.5), 0)
     << " per window inside Solver::solve, "
     << (al.solve_found && pctl(in_solve, 0.99) == 0 ? "met" : "**missed**")
     << ".\n";

  if (!a.skip_memory) {
    const trail::estimator::Options o;
    md << "\n#### Memory over a long sequence (`" << std::filesystem::path(a.memory_scene).filename().string()
       << "`, " << fx(mem.duration, 0) << " s, " << mem.scans << " scans, path " << fx(mem.path, 0)
       << " m, up to " << fx(mem.max_dist, 0) << " m from the start)\n\n";
    md << "Peak RSS " << fx(mem.peak_rss, 1) << " MB (goal <= 500 MB: "
       << (mem.peak_rss <= 500 ? "met" : "**missed**") << "; " << fx(mem.rss_before, 1)
       << " MB before the run); `full` ATE " << fx(mem.ate, 3)
       << " m. `map points` is a shadow `frontend::LocalMap` with the estimator's options (radius "
       << o.map_radius_m << " m, spacing " << o.map_voxel_m
       << " m) fed the ground-truth-posed scans (the estimator does not expose its own map); "
          "RSS includes it.\n\n";
    md << "| t [s] | path [m] | from start [m] | RSS [MB] | map points | map cells |\n|---|---|---|---|---|---|\n";
    const std::size_t n = mem.samples.size();
    const std::size_t step = std::max<std::size_t>(1, n / 12);
    for (std::size_t i = 0; i < n; i += step) {
      const auto& x = mem.samples[i];
      md << "| " << fx(x.t, 0) << " | " << fx(x.path, 0) << " | " << fx(x.dist, 0) << " | " << fx(x.rss, 1)
         << " | " << x.map_points << " | " << x.map_cells << " |\n";
      if (i + step >= n && i + 1 != n) i = n - 1 - step;  // always show the last sample
    }
    // Bounded: the map's size at the farthest point against its size one map radius out.
    std::size_t at_radius = 0;
    double rss_radius = 0;
    for (const auto& x : mem.samples)
      if (x.dist >= o.map_radius_m && at_radius == 0) at_radius = x.map_points, rss_radius = x.rss;
    const auto& last = mem.samples.back();
    md << "\nMap: at most " << mem.max_map_points << " points / " << mem.max_map_cells
       << " cells over the whole run";
    if (at_radius > 0)
      md << "; " << at_radius << " points when the robot was first " << o.map_radius_m
         << " m from the start, at most " << mem.max_map_points << " after " << fx(mem.path, 0)
         << " m of path (" << fx(double(mem.max_map_points) / double(at_radius), 2)
         << "x); RSS " << fx(rss_radius, 1) << " MB then, " << fx(last.rss, 1) << " MB at the end";
    md << ".\n";
  }
  md << "\nRerun: `cmake -B build -DTRAIL_BUILD_BENCH=ON && cmake --build build --target "
        "trail_bench_profile && build/bench/profile/trail_bench_profile --out "
     << a.out << (a.quick ? " --quick" : "") << "`, then `trail_odom bench-suite --out "
     << std::filesystem::path(a.out).parent_path().string() << "` to include it in suite.md.\n";

  auto vec_stats = [&](const std::vector<double>& v) {
    return "{\"median\": " + num(pctl(v, 0.5)) + ", \"p99\": " + num(pctl(v, 0.99)) + ", \"max\": " +
           num(v.empty() ? std::nan("") : *std::max_element(v.begin(), v.end())) + "}";
  };
  auto scaling_js = [&](const std::vector<ScalingRow>& rows) {
    std::ostringstream o;
    o << "[";
    for (std::size_t i = 0; i < rows.size(); ++i) {
      const auto& r = rows[i];
      o << (i ? ", " : "") << "{\"points\": " << r.points << ", \"knot_dt_s\": " << num(r.knot_dt)
        << ", \"window_s\": " << num(r.window) << ", \"scans\": " << r.scans
        << ", \"lidar_points_median\": " << num(r.med_lidar_pts) << ", \"plane_matches_median\": "
        << num(r.med_plane) << ", \"ri_init_median_ms\": " << num(r.med_ri)
        << ", \"reweight_median_ms\": " << num(r.med_rw) << ", \"optimisation_median_ms\": "
        << num(r.med_opt) << ", \"mapping_median_ms\": " << num(r.med_map)
        << ", \"total_median_ms\": " << num(r.med_total) << ", \"total_p99_ms\": " << num(r.p99_total)
        << ", \"ate_m\": " << num(r.ate) << "}";
    }
    o << "]";
    return o.str();
  };
  js << "{\"label\": " << trail::estimator::json_string(label) << ", \"quick\": " << (a.quick ? "true" : "false")
     << ", \"cpu\": " << trail::estimator::json_string(cpu) << ", \"hardware_threads\": " << hw
     << ", \"estimator_threads\": " << a.threads << ", \"load_average_start\": "
     << num(load[0]) << ", \"wall_s\": " << num(wall) << ",\n  \"scaling\": {\"duration_s\": "
     << num(a.scaling_duration) << ", \"points\": " << scaling_js(pts_rows)
     << ",\n    \"knots\": " << scaling_js(knot_rows) << "},\n";
  js << "  \"latency_ms\": {\"scans\": " << lat.windows << ", \"compute\": " << vec_stats(lat.compute_ms)
     << ", \"last_point_to_pose\": " << vec_stats(lat.e2e_ms) << ", \"imu_period_ms\": "
     << num(lat.imu_period_ms) << "},\n";
  js << "  \"allocations_per_window\": {\"windows\": " << al.windows << ", \"solve_isolated\": "
     << (al.solve_found ? "true" : "false") << ", \"operator_new\": " << vec_stats(al.new_per_window)
     << ", \"malloc\": " << vec_stats(al.malloc_per_window) << ", \"bytes\": "
     << vec_stats(al.bytes_per_window) << ", \"per_scan_period\": " << vec_stats(al.period_total)
     << ", \"inside\": [";
  for (std::size_t g = 0; g < al.group_per_window.size(); ++g)
    js << (g ? ", " : "") << "{\"function\": \"" << alloc_groups()[g].prefix << "\", \"resolved\": "
       << alloc_groups()[g].n << ", \"per_window\": " << vec_stats(al.group_per_window[g]) << "}";
  js << "]}";
  if (!a.skip_memory) {
    js << ",\n  \"memory\": {\"scene\": "
       << trail::estimator::json_string(std::filesystem::path(a.memory_scene).filename().string())
       << ", \"duration_s\": " << num(mem.duration) << ", \"scans\": " << mem.scans
       << ", \"path_m\": " << num(mem.path) << ", \"max_distance_from_start_m\": " << num(mem.max_dist)
       << ", \"peak_rss_mb\": " << num(mem.peak_rss) << ", \"rss_before_mb\": " << num(mem.rss_before)
       << ", \"ate_m\": " << num(mem.ate) << ", \"max_map_points\": " << mem.max_map_points
       << ", \"max_map_cells\": " << mem.max_map_cells << ", \"samples\": [";
    for (std::size_t i = 0; i < mem.samples.size(); ++i) {
      const auto& x = mem.samples[i];
      js << (i ? ", " : "") << "{\"t_s\": " << num(x.t) << ", \"path_m\": " << num(x.path)
         << ", \"distance_m\": " << num(x.dist) << ", \"rss_mb\": " << num(x.rss)
         << ", \"map_points\": " << x.map_points << ", \"map_cells\": " << x.map_cells << "}";
    }
    js << "]}";
  }
  js << "\n}\n";
  std::ofstream(a.out + "/profile.md") << md.str();
  std::ofstream(a.out + "/profile.json") << js.str();
  std::cerr << "profile: done in " << fx(wall / 60.0, 1) << " min; wrote " << a.out << "/profile.{md,json}\n";
  return 0;
}

