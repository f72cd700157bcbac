#pragma once
// Internal to trail_odom: the evaluation suite's arguments and per-run results, shared by the
// runs (cmd_bench_suite.cpp) and the report writer (bench_suite_report.cpp).
#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

#include "estimator/pipeline.hpp"

namespace trail::tools::suite {

using Clock = std::chrono::steady_clock;

// DESIGN.md's five scenes and airfield (beyond them: ground only, LIO drifts; in no goal set
// but the per-scene ones).
inline const std::vector<std::string> kAllScenes{"tunnel", "park", "open_field", "corridor_loop",
                                          "building", "airfield"};
inline const std::vector<std::string> kDegenerate{"tunnel", "park", "open_field"};
inline const std::vector<std::string> kConstrained{"corridor_loop", "building"};
inline constexpr double kDefaultEta = 2.0;  // estimator::Options default; its run is `full`
// Gamma histogram bin edges (gamma = 1 / sphericity >= 1); the last bin is open.
inline const std::vector<double> kGammaEdges{1.0, 1.5, 2.0, 3.0, 5.0, 10.0, 20.0, 50.0, 100.0};

struct SuiteArgs {
  std::string out = "out/suite";
  bool quick = false, no_plots = false, quiet = false;
  std::vector<std::uint64_t> seeds{1, 2, 3};
  std::vector<std::string> scenes = kAllScenes;
  double duration = 0.0;  // 0 = scene default (quick: 8 s)
  int jobs = 1;
  std::vector<double> ks{3, 10, 30, 100, 1000};
  std::vector<double> etas{0, 0.5, 1.25, 1.75, 2, 3, 4};
  std::string eta_scene = "tunnel";
  double gamma_max = 10.0;  // the capped-gamma variant beyond the paper (0 = not run)
  // The LOS-noise (errors-in-variables) Doppler correction variants, beyond the paper:
  // fixed and full with Options::doppler_los_sigma_* set (both 0 = not run).
  double los_sigma_el_deg = 4.0, los_sigma_az_deg = 1.0;
  // lio, fixed and full with the plane association's curvature gate
  // (Options::map_max_plane_curvature), beyond DESIGN.md 5.7 (0 = not run).
  double plane_curvature = 0.02;
  // fixed and full with the per-frame Doppler floor (Options::doppler_frame_sigma_mps),
  // beyond DESIGN.md section 4 (0 = not run).
  double doppler_frame_sigma = 0.04;
  // full with its Doppler terms marginalised at the nominal w_R (Options::
  // marginalize_doppler_nominal, DESIGN.md 5.8's option; false = not run).
  bool marginalize_nominal = true;
  std::string commit;  // source revision to print; default: git describe of the source tree
};

// Small helpers (bench_suite_util.cpp).
bool contains(const std::vector<std::string>& v, const std::string& s);
std::string num(double v, int prec = 9);  ///< JSON number ("null" when not finite)
std::string fixed(double v, int digits);
std::string sig3(double v);  ///< three significant digits (0.0531, 5.52, 123)
std::string pct(double v);
std::string k_label(double k);
using estimator::json_string;  ///< JSON string literal (estimator/pipeline.hpp)
double percentile(std::vector<double> v, double q);
double mean(const std::vector<double>& v);
std::string cpu_model();
std::string shell_line(const std::string& cmd);
double load_average();

struct Variant {
  std::string label;  // "lio", "fixed", "fixed_k10", "alpha", "gamma", "full", "full_eta0.5"
  estimator::Mode mode = estimator::Mode::kFull;
  double k = 1.0;
  double eta = kDefaultEta;
  double gamma_max = 0.0;  // Options::gamma_max
  double los_el = 0.0, los_az = 0.0;  // Options::doppler_los_sigma_* [rad]
  double plane_curvature = 0.0;       // Options::map_max_plane_curvature
  double frame_sigma = 0.0;           // Options::doppler_frame_sigma_mps
  bool marginalize_nominal = false;   // Options::marginalize_doppler_nominal
};

struct RunStats {
  Variant variant;
  bool completed = false;  // ran to the end, a result per scan, metrics computed
  std::string error;
  long scans_expected = 0, scans_with_pose = 0, scans_lost = 0, scans_degraded = 0;
  long scans_failed = 0;
  estimator::TrajectoryMetrics m;
  bool success = false;  // completed, ATE <= 10 % of path, no lost scans
  std::string fail_reason;
  estimator::StageTimes med, p99;
};

struct StageSamples {
  std::vector<double> ri_init, reweight, optimisation, mapping, total;
  void append(const StageSamples& o) {
    auto cat = [](std::vector<double>& a, const std::vector<double>& b) {
      a.insert(a.end(), b.begin(), b.end());
    };
    cat(ri_init, o.ri_init);
    cat(reweight, o.reweight);
    cat(optimisation, o.optimisation);
    cat(mapping, o.mapping);
    cat(total, o.total);
  }
};

struct GammaSamples {
  std::vector<double> applied, raw;  // post-startup scans of the `full` run
  long d0 = 0, d1 = 0, d2 = 0, gate_on = 0;
  void append(const GammaSamples& o) {
    applied.insert(applied.end(), o.applied.begin(), o.applied.end());
    raw.insert(raw.end(), o.raw.begin(), o.raw.end());
    d0 += o.d0;
    d1 += o.d1;
    d2 += o.d2;
    gate_on += o.gate_on;
  }
};

struct TaskResult {
  std::string scene;
  std::uint64_t seed = 0;
  double duration_s = 0, wall_s = 0, sim_s = 0;
  long scans = 0;
  std::string error;  // simulation could not start
  std::vector<RunStats> runs;
  StageSamples stages;  // `full`
  GammaSamples gamma;   // `full`
};

/// Writes suite.md and suite.json into a.out.
void write_reports(const SuiteArgs& a, const std::vector<TaskResult>& tasks, double wall_s,
                   double load_start, const std::string& rev, bool all_completed);

}  // namespace trail::tools::suite
