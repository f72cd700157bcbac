#pragma once
// The measurements of trail_bench_profile: scaling, memory over a long sequence, and an
// event-by-event stream (latency, or heap allocations per window). Each run builds its own
// simulator and estimator; bench_profile.cpp formats the results.
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "estimator/options.hpp"
#include "tools/bench_suite.hpp"

#ifndef TRAIL_PROFILE_DIR
#define TRAIL_PROFILE_DIR "."
#endif

namespace trail::bench {

struct ProfileArgs {
  std::string out = "out/suite/profile";
  std::string scene = "tunnel";
  std::string memory_scene = std::string(TRAIL_PROFILE_DIR) + "/long_tunnel.yaml";
  double scaling_duration = 15.0;  ///< [s] per scaling run
  double memory_duration = 600.0;  ///< [s] the long sequence
  double stream_duration = 20.0;   ///< [s] allocations and latency
  std::vector<int> points{1000, 2000, 5000, 10000, 20000};
  bool quick = false, skip_memory = false;
  std::uint64_t seed = 1;
  int threads = estimator::Options{}.num_threads;  ///< the estimator's default
};

/// Medians (and the p99 total) over the post-start-up scans of one `full` run [ms].
struct ScalingRow {
  int points = 0;
  double knot_dt = 0.02, window = 0.1;
  long scans = 0;
  double med_total = 0, p99_total = 0, med_opt = 0, med_map = 0, med_ri = 0, med_rw = 0;
  double med_plane = 0, med_lidar_pts = 0, ate = 0;
};

/// `points` raw LiDAR points per scan (0: the scene's), knot spacing [s], LiDAR rate [Hz]
/// (0: the scene's).
ScalingRow run_scaling(const ProfileArgs& a, int points, double knot_dt, double lidar_hz);

struct MemSample {
  double t = 0, rss = 0, path = 0, dist = 0;  ///< [s], [MB], [m], [m] from the start
  std::size_t map_points = 0, map_cells = 0;
};

struct MemResult {
  double duration = 0, peak_rss = 0, rss_before = 0, path = 0, max_dist = 0;
  double ate = std::numeric_limits<double>::quiet_NaN();  ///< [m] `full` ATE
  std::size_t max_map_points = 0, max_map_cells = 0;
  long scans = 0;
  std::vector<MemSample> samples;  ///< every 10 s, and the end
};

MemResult run_memory(const ProfileArgs& a);

struct StreamResult {
  long windows = 0;
  // allocations per steady-state window
  std::vector<double> new_per_window, malloc_per_window, bytes_per_window, period_total;
  std::vector<std::vector<double>> group_per_window;  ///< per alloc_groups() entry
  bool solve_found = false;
  // latency [ms]
  std::vector<double> compute_ms, e2e_ms;
  double imu_period_ms = 0;
};

/// Feeds every measurement separately in time order (scans at t_end) and calls process()
/// after each, as a live system would. With count set, counts allocations instead of timing.
StreamResult run_stream(const ProfileArgs& a, bool count);

// Formatting and statistics: the evaluation suite's helpers (tools/bench_suite_util.cpp).
inline std::string num(double v) { return tools::suite::num(v, 6); }  ///< JSON; "null" if not finite
inline std::string fx(double v, int d) { return tools::suite::fixed(v, d); }  ///< "n/a" if not finite
inline double pctl(std::vector<double> v, double q) { return tools::suite::percentile(std::move(v), q); }
using tools::suite::cpu_model;
double peak_rss_mb();  ///< [MB] this process's peak resident set

}  // namespace trail::bench
