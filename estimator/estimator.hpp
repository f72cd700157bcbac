#pragma once
// trail::estimator::Estimator - the embeddable TRaIL-Odom odometry.
//
// Feed IMU samples, radar frames and LiDAR scans in time order (each stream on its own);
// every LiDAR scan closes a window [t_end,k-1, t_end,k) that is processed as soon as IMU
// data cover t_end,k (DESIGN.md section 5). process() returns the per-scan results that
// became ready. Nothing aborts a run: bad input is rejected with a message, degraded windows
// are recorded in the diagnostics.
//
// Thread-safety: an Estimator is not thread-safe; feed and read it from one thread (or guard
// it). Separate Estimator objects share nothing. Internally a window may use up to
// Options::num_threads TBB worker threads (an arena per Estimator).
//
// Memory: a window's working memory (its problems, the prior, the deskew tables, the radar
// and LiDAR lists) is kept across windows, so once the sizes have been seen a steady-state
// window makes a few dozen small heap allocations (none inside the solve; measured in
// trail_bench_profile, bounded by tests/estimator/test_estimator_alloc.cpp).
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "estimator/options.hpp"
#include "sensors/types.hpp"

namespace trail::spline {
struct SplitSpline;
}

namespace trail::estimator {

/// Per-scan diagnostics (one row of diagnostics.csv).
struct ScanDiagnostics {
  std::int64_t scan_id = 0;
  double t = 0.0;                 ///< window end t_end,k [s]
  std::string window_mode;        ///< what was solved: mode name, "lio", "rio", "imu", "startup"
  std::string status = "ok";      ///< "ok", "startup", "degraded_lio", "degraded_rio", "imu_only", "skipped"
  std::string message;            ///< human-readable reason when not "ok"
  int d = 0;                      ///< weak subspace dimension
  double lambda[3] = {0, 0, 0};   ///< eigenvalues of N
  int normals = 0;
  double sphericity = 0.0;
  double gamma_raw = 1.0;
  double gamma_applied = 1.0;
  bool coverage_ok = false;
  double cond_M = 0.0;
  int radar_frames = 0;
  int radar_points = 0;
  int radar_inliers = 0;
  int radar_dropped_late = 0;
  bool radar_ransac = false;
  int lidar_points = 0;
  int lidar_dropped_overlap = 0;
  double alpha_min = 1.0, alpha_mean = 1.0, alpha_max = 1.0;
  double prior_pos_info_trace = 0.0;
  int plane_matches = 0;
  int association_rounds = 0;  ///< joint solves run (a round with unchanged matches is skipped)
  int iterations = 0;
  double final_cost = 0.0;
  /// The largest distance of the window's accelerometer [m/s^2] and gyro [rad/s] readings from
  /// what the motion solved up to the window's start reads there, and the readings held for
  /// it (Options::accel_spike_mps2, gyro_spike_rads).
  double accel_dev_max = 0.0, gyro_dev_max = 0.0;
  int accel_held = 0, gyro_held = 0;
  /// The spread of the window's gyro readings [rad/s] (Options::gyro_scale_spread_rads).
  double gyro_spread = 0.0;
  // Stage times [ms], accounted as the paper's runtime table does: `reweight` is the scan
  // normals, the degeneracy diagnosis and alpha/gamma; `optimisation` includes the LiDAR
  // preprocessing (crop, voxel, deskew, residual selection), the scan-to-map association, the
  // joint solves and the marginalisation. `total` is the window's wall-clock time. With
  // num_threads > 1 some stages overlap (preprocessing beside RI initialisation, the first
  // association beside the normals, the map update beside the marginalisation): `mapping` is
  // then the map update's own time and the stage times sum to more than `total`.
  double ms_ri_init = 0.0, ms_reweight = 0.0, ms_optimisation = 0.0, ms_mapping = 0.0,
         ms_total = 0.0;
  // Parts of `optimisation` [ms], for profiling: the preprocessing's own time (it runs beside
  // RI initialisation when num_threads > 1, so only the part RI did not hide is counted in
  // `optimisation`), the scan-to-map association (all rounds), the joint solves (problem
  // build included) and the marginalisation.
  double ms_preprocess = 0.0, ms_association = 0.0, ms_joint_solve = 0.0, ms_marginalisation = 0.0;
};

/// One solver iteration, for `run --profile`.
struct IterationRecord {
  std::int64_t scan_id = 0;
  std::string stage;  ///< "ri_init" or "joint/<round>"
  int iteration = 0;
  double cost = 0.0, step_norm = 0.0, damping = 0.0;
  int residuals = 0;
  double ms_evaluate = 0.0, ms_assemble = 0.0, ms_factorise = 0.0, ms_solve = 0.0,
         ms_update = 0.0;
};

struct ScanResult {
  bool has_pose = false;               ///< false for scans consumed by start-up
  double t = 0.0;                      ///< t_end,k [s]
  sensors::Transform T_W_I;            ///< pose at t_end,k, emitted right after the solve
  Eigen::Vector3d v_W = Eigen::Vector3d::Zero();  ///< [m/s]
  Eigen::Vector3d b_g = Eigen::Vector3d::Zero();
  Eigen::Vector3d b_a = Eigen::Vector3d::Zero();
  ScanDiagnostics diag;
};

/// Result of feeding one measurement.
struct InputStatus {
  bool accepted = true;
  std::string message;  ///< why it was rejected
};

/// Counters over the whole run.
struct RunCounters {
  std::int64_t imu_rejected = 0, radar_rejected = 0, lidar_rejected = 0;
  std::int64_t radar_frames_used = 0, radar_frames_dropped_late = 0;
  /// Accepted frames that no window used: before the first window (start-up) or left behind.
  /// used + unused + dropped_late + rejected = every frame fed (+ frames still buffered).
  std::int64_t radar_frames_unused = 0;
  /// Doppler sign check: frames (platform faster than 0.3 m/s) whose robust ego-velocity fit
  /// agrees with the IMU-propagated radar velocity as configured, or only with the sign flipped.
  std::int64_t doppler_sign_agree = 0, doppler_sign_flipped = 0;
  std::int64_t scans_processed = 0, scans_failed = 0;
  /// Windows whose sensors delivered plenty but none of it fitted the estimate (LiDAR points
  /// without plane matches, radar detections without gate inliers): see Estimator::notes().
  std::int64_t scans_unfit = 0;
  /// Windows whose velocity was reset to the radar's (Options::velocity_reset_mps).
  std::int64_t velocity_resets = 0;
  /// IMU readings held (Options::accel_spike_mps2, gyro_spike_rads).
  std::int64_t accel_held = 0, gyro_held = 0;
};

class Estimator {
 public:
  /// Throws std::invalid_argument if the options are invalid (message names the field).
  Estimator(const Options& options, const sensors::Calibration& calibration);
  ~Estimator();
  Estimator(const Estimator&) = delete;
  Estimator& operator=(const Estimator&) = delete;

  InputStatus add_imu(const sensors::ImuSample& sample);
  InputStatus add_radar(sensors::RadarFrame frame);
  InputStatus add_lidar(sensors::LidarScan scan);

  /// Processes every window whose data are complete; returns their results in order.
  std::vector<ScanResult> process();
  /// The same into *results (cleared first): with the vector kept across calls, a
  /// steady-state window makes no heap allocation in the median
  /// (tests/estimator/test_estimator_alloc.cpp).
  void process(std::vector<ScanResult>* results);
  /// Processes what is left at the end of a recording (windows covered by IMU data).
  std::vector<ScanResult> finish();

  /// The trajectory so far (valid range: [t_min(), t_max())).
  const spline::SplitSpline& trajectory() const;
  /// T_W_I at t if the spline covers t.
  bool pose_at(double t, sensors::Transform* T_W_I) const;
  bool initialised() const;
  const RunCounters& counters() const;
  /// Per-iteration solver log (only filled when enable_profile(true)).
  void enable_profile(bool on);
  const std::vector<IterationRecord>& iteration_log() const;
  /// Start-up notes, the input checks' findings and the divergence watch, in order, one line
  /// each: "warning: ..." a likely problem in the input, the calibration or the estimate (the
  /// text names what to check; "warning: the estimate no longer fits the measurements" when
  /// most recent windows kept none of their data: counters().scans_unfit; "warning: the
  /// estimate's velocity was lost and reset to the radar's" after Options::velocity_reset_mps
  /// recovered it: counters().velocity_resets, each reset window's message), "ok: ..." a check
  /// that found nothing wrong, anything else information (e.g. a check that could not decide,
  /// a start while moving). A live embedder can poll it between process() calls.
  const std::vector<std::string>& notes() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace trail::estimator
