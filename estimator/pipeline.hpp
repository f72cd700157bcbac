#pragma once
// Running the estimator over a recorded or simulated sequence, and writing its outputs
// (trajectory.tum, diagnostics.csv, summary.json, solver_iterations.csv). Shared by the
// command-line tool and the benchmarks; no globals.
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "estimator/estimator.hpp"
#include "estimator/metrics.hpp"
#include "sensors/types.hpp"

namespace trail::estimator {

/// A time-ordered chunk of input: IMU samples, radar frames and at most one LiDAR scan
/// (arriving at its t_end).
struct InputChunk {
  std::vector<sensors::ImuSample> imu;
  std::vector<sensors::RadarFrame> radar;
  bool has_scan = false;
  sensors::LidarScan scan;
};

/// Feeds a chunk to each estimator in global time order (scans at their t_end) and returns
/// the results that became ready, per estimator. Rejected inputs are counted by the
/// estimator and their messages appended to *rejections (if given).
void feed_chunk(InputChunk& chunk, const std::vector<Estimator*>& estimators,
                std::vector<std::vector<ScanResult>>* results,
                std::vector<std::string>* rejections = nullptr);

/// Everything a run produced.
struct RunRecord {
  Mode mode = Mode::kFull;
  double radar_weight_scale = 1.0;
  std::vector<ScanResult> results;
  RunCounters counters;
  std::vector<IterationRecord> iterations;
  std::vector<std::string> notes;
  std::vector<std::string> rejections;
  bool has_metrics = false;
  TrajectoryMetrics metrics;
};

/// Poses of the results that have one (T_W_I at each scan end).
std::vector<sensors::StampedPose> result_poses(const std::vector<ScanResult>& results);

/// Median of per-scan stage times over scans with a pose.
struct StageTimes {
  double ri_init = 0, reweight = 0, optimisation = 0, mapping = 0, total = 0;
};
StageTimes median_stage_times(const std::vector<ScanResult>& results);
StageTimes percentile_stage_times(const std::vector<ScanResult>& results, double q);

/// s as a JSON string literal: quotes, backslashes and control characters escaped.
std::string json_string(const std::string& s);

/// summary.json object of one run (without the surrounding braces' trailing newline).
std::string summary_json(const RunRecord& run, int indent = 0);

/// Writes trajectory.tum, diagnostics.csv, summary.json (and solver_iterations.csv when the
/// run has iteration records) into dir (created). false + *error on failure.
bool write_run_outputs(const std::string& dir, const RunRecord& run, std::string* error);

/// Writes diagnostics.csv only.
bool write_diagnostics_csv(const std::string& path, const std::vector<ScanResult>& results,
                           std::string* error);

/// A one-line progress bar on stderr ("[#####.....] 52% scan 310/600"), only on a TTY or
/// when forced; silent otherwise.
class Progress {
 public:
  Progress(std::string label, long total, bool enabled);
  void update(long done);
  void finish();

 private:
  std::string label_;
  long total_;
  bool enabled_;
  int last_percent_ = -1;
};

}  // namespace trail::estimator
