#pragma once
// Free functions for the steps of a window (internal to trail_estimator).
#include <cstdint>
#include <deque>
#include <limits>
#include <memory>
#include <random>
#include <string>
#include <type_traits>
#include <vector>

#include "estimator/options.hpp"
#include "sensors/types.hpp"
#include "spline/residuals.hpp"

namespace trail::estimator {

/// Nominal weights w = 1/sigma^2 of the frozen set (DESIGN.md section 4). IMU: per-sample
/// sigma_d = sigma_c sqrt(f_imu) with the model-error floor in quadrature.
struct WindowWeights {
  double gyro = 0, accel = 0, doppler = 0, lidar = 0;
  double gyro_bias_rw_density2 = 0, accel_bias_rw_density2 = 0;  ///< sigma_rw^2 (per s)
};
WindowWeights nominal_weights(const Options& o, const sensors::Calibration& c);

/// Nominal weight of one Doppler detection in a frame of n detections. With
/// Options::doppler_frame_sigma_mps = s_v > 0: k / (sigma_d^2 + n s_v^2), a floor on the
/// frame's ego-velocity error that its detections share (the gait's velocity that a 0.02 s
/// spline cannot follow is common to the whole frame, so n detections are not n independent
/// measurements); the frame's total weight then saturates at k / s_v^2. s_v = 0: the
/// independent nominal weight k / sigma_d^2 (DESIGN.md section 4) for any n.
double doppler_detection_weight(const WindowWeights& w, const Options& o, int detections_in_frame);

/// Prepends `text` to a diagnostics message ("text; old" or just "text").
void prepend_message(std::string* message, const std::string& text);

/// The upper median of v (element size/2 in order; 0 when empty): the input checks' verdicts.
double upper_median(std::vector<double> v);
/// upper_median, reordering *v in place.
double upper_median_in_place(std::vector<double>* v);

/// The minimum of a time-offset check's cost over a symmetric lag grid, lag_k = lag0 + step
/// k (step may be negative), k = 0 .. J.size() - 1, the middle entry being lag 0.
struct LagMinimum {
  int best = 0;             ///< index of the least cost
  double lag = 0.0;         ///< [s] the parabola's vertex through best and its neighbours
  bool at_edge = false;     ///< best is the first or last lag (the offset may lie beyond)
  double best_cost = 0.0, zero_cost = 0.0, worst_cost = 0.0;  ///< J[best], J[middle], max J
  /// kUndecided: no lag fits clearly (20 %) better than the worst; kOffset: the best lag is
  /// at least note_lag [s] from zero and fits 10 % better than zero shift; kFits otherwise.
  enum class Verdict { kUndecided, kOffset, kFits };
  Verdict verdict(double note_lag) const;
};
LagMinimum lag_minimum(const std::vector<double>& J, double lag0, double step);

/// IMU statistics over [t_from, t_to) for standstill detection.
struct StillStats {
  bool covered = false;  ///< IMU samples span the whole interval
  int samples = 0;
  Eigen::Vector3d mean_gyro = Eigen::Vector3d::Zero();
  Eigen::Vector3d mean_acc = Eigen::Vector3d::Zero();
  double max_gyro = 0;       ///< max |gyro - mean_gyro| [rad/s]
  double acc_norm_std = 0;   ///< std of |acc| [m/s^2]
  double gyro_rms = 0;       ///< RMS of |gyro - mean_gyro| [rad/s] (white noise: sqrt(3) sigma)
};
StillStats standstill_stats(const std::deque<sensors::ImuSample>& imu, double t_from, double t_to);
/// The buffered IMU reaches from t_from to t_to, to within 20 ms at either end (the span
/// standstill_stats can call covered, given enough readings in it).
inline bool imu_spans(const std::deque<sensors::ImuSample>& imu, double t_from, double t_to) {
  return !imu.empty() && imu.front().t <= t_from + 0.02 && imu.back().t >= t_to - 0.02;
}

/// Window membership is exactly half-open, t_a <= t < t_b, with t_b of one window equal to t_a
/// of the next, so every sample belongs to exactly one window, and seg(t) >= seg(t_a): no
/// residual of window k touches a control point an earlier window marginalised.
inline bool in_span(double t, double t_a, double t_b) { return t >= t_a && t < t_b; }

/// IMU readings held at a reference (the spike screen: Options::accel_spike_mps2,
/// gyro_spike_rads), over the readings of one span.
struct SpikeCount {
  int readings = 0;                        ///< in the span
  int accel = 0, gyro = 0;                 ///< held
  double accel_dev = 0.0, gyro_dev = 0.0;  ///< the largest distance the screen judged
  double accel_t = 0.0, gyro_t = 0.0;      ///< the first held reading's time
};
/// Per reading: which of its sensors hold_readings held.
constexpr std::uint8_t kAccelHeld = 1, kGyroHeld = 2;
/// How hold_readings screens one sensor's readings (accelerometer [m/s^2] or gyro [rad/s]).
struct HoldRule {
  Eigen::Vector3d judge = Eigen::Vector3d::Zero();  ///< a reading farther than max from it is held
  Eigen::Vector3d hold = Eigen::Vector3d::Zero();   ///< the value a held reading takes
  double max = 0.0;                                 ///< <= 0: the sensor is not screened
  bool hold_all = false;                            ///< hold every reading of the span
};
/// Holds each reading of [t_from, t_to) that its sensor's rule judges off; with
/// all_over_quarter, every reading of a sensor when over a quarter of them are off.
/// *held (optional): per reading of the span in order, kAccelHeld | kGyroHeld; empty when none
/// was held.
SpikeCount hold_readings(std::deque<sensors::ImuSample>* imu, double t_from, double t_to, const HoldRule& acc,
                         const HoldRule& gyro, bool all_over_quarter, std::vector<std::uint8_t>* held = nullptr);
/// Component-wise (upper) median of the readings of [t_from, t_to); false with fewer than 3.
/// *scratch: working memory, kept by a caller that screens every window.
bool median_reading(const std::deque<sensors::ImuSample>& imu, double t_from, double t_to,
                    Eigen::Vector3d* acc_med, Eigen::Vector3d* gyro_med, std::vector<double>* scratch);
/// The spread of the gyro readings of [t_from, t_to): the norm of the per-axis median
/// absolute deviation about the per-axis median [rad/s]; -1 with fewer than 3 readings.
double gyro_spread(const std::deque<sensors::ImuSample>& imu, double t_from, double t_to,
                   std::vector<double>* scratch);
/// Mean of the readings of [t_from, t_to); false with fewer than 3.
bool mean_reading(const std::deque<sensors::ImuSample>& imu, double t_from, double t_to, Eigen::Vector3d* acc_mean,
                  Eigen::Vector3d* gyro_mean);
/// Spikes about the median: hold_readings judging and holding at median_reading, reading by
/// reading, before the start-up's statistics (a glitch in the still period would read as
/// motion and tilt the gravity).
SpikeCount hold_spikes_about_median(std::deque<sensors::ImuSample>* imu, double t_from, double t_to, double acc_max,
                                    double gyro_max);

/// Prior sigma [rad/s] of b_g measured as the still period's mean gyro: the standard error of
/// that mean (per-axis spread gyro_rms / sqrt(3), over sqrt(samples)), clamped to [lo, hi].
double still_gyro_bias_sigma(const StillStats& still, double lo, double hi);

/// Roll/pitch from a mean specific force (level: acc = (0, 0, +g)), yaw 0: R_W_I.
Eigen::Matrix3d gravity_aligned_rotation(const Eigen::Vector3d& mean_acc_I);

/// World velocity from a RANSAC radar ego-velocity over frames in [t_from, t_to); zero when
/// no fit succeeds.
Eigen::Vector3d initial_velocity_from_radar(const std::deque<sensors::RadarFrame>& radar,
                                            double t_from, double t_to, const Eigen::Matrix3d& R_W_I,
                                            const spline::Extrinsic& T_I_R, std::mt19937_64& rng);

/// Strapdown integration of the IMU from (R, p, v) at t_a to each query time (sorted, >= t_a).
/// Between samples the measurement is held; past the last sample the last one is held. Across
/// a gap (the next sample more than gap_s later) the mean of the readings over the
/// kGapMeanSpan_s before it is held instead: one reading of a walking gait's swing, held for
/// seconds, turns and tilts the propagation far off.
struct NavState {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  Eigen::Vector3d v = Eigen::Vector3d::Zero();
};
std::vector<NavState> propagate_imu(const std::deque<sensors::ImuSample>& imu, double t_a,
                                    const NavState& start, const Eigen::Vector3d& b_g,
                                    const Eigen::Vector3d& b_a, const Eigen::Vector3d& g_W,
                                    const std::vector<double>& query_times,
                                    double gap_s = std::numeric_limits<double>::infinity());
/// The same into *out (cleared first; its memory is reused).
void propagate_imu(const std::deque<sensors::ImuSample>& imu, double t_a, const NavState& start,
                   const Eigen::Vector3d& b_g, const Eigen::Vector3d& b_a, const Eigen::Vector3d& g_W,
                   const std::vector<double>& query_times, double gap_s, std::vector<NavState>* out);

/// [s] the span before an IMU gap whose mean reading bridges it (propagate_imu, and the gap's
/// motion prior on the rate).
constexpr double kGapMeanSpan_s = 0.5;
/// A gyro scale fault (Options::gyro_scale_spread_rads): the window's spread over this many
/// times that of the kGapMeanSpan_s before it (the gait's: up to 7x at the start of walking,
/// 2x otherwise, p99).
constexpr double kScaleSpreadRatio = 4.0;
/// ... and it lasts while the spread stays over this many times the spread before it began.
constexpr double kScaleSpreadHold = 2.0;
/// An accelerometer bridge holds the vertical velocity to its mean before the bridge
/// (imu_gap_velocity_sigma) from this long after it began on: over a short bridge the motion
/// prior's held velocity is the closer guess (the gait's velocity swings about its mean within
/// a step), over a long one the mean (a held velocity drifts where the radar does not see it).
constexpr double kBridgeVelocityDelay_s = 0.5;
/// The mean gyro and accelerometer readings of imu[k] and those up to span_s before it.
struct ImuMean {
  Eigen::Vector3d gyro = Eigen::Vector3d::Zero(), acc = Eigen::Vector3d::Zero();
};
ImuMean imu_mean_before(const std::deque<sensors::ImuSample>& imu, std::size_t k, double span_s);

/// Errors-in-variables directions of a radar line of sight l_R (unit, radar frame) whose
/// elevation and azimuth carry Gaussian noise sigma_el, sigma_az [rad]: Sigma_l = sum u u^T
/// over the returned u (s_el e_el and s_az cos(el) e_az, unit tangents e). A zero sigma gives
/// no vector. Options::doppler_los_sigma_*: each u enters the window as a Doppler factor with
/// LOS u, zero Doppler and weight -w_R (window.cpp).
std::vector<Eigen::Vector3d> los_noise_directions(const Eigen::Vector3d& l_R, double sigma_el,
                                                  double sigma_az);

/// The share beta in [0, 1] of the errors-in-variables correction one radar frame can take.
/// Its Doppler terms carry A = sum w_j l_j l_j^T of ego-velocity information, the correction
/// removes C = sum w_j Sigma_l,j (Sigma_l,j = sum u u^T over los_noise_directions(l_j)); A - C
/// is indefinite once the LOS sigmas rival the frame's angular spread (the radar's narrow
/// elevation: sigma_el ~ 10 deg against a +-15 deg field), and the window's cost is then
/// unbounded below. beta is the largest share with beta C <= max_fraction A (no direction
/// loses more than that fraction of its information): min(1, max_fraction / mu_max), mu_max the
/// largest eigenvalue of C x = mu A x; 1 when C = 0; 0 when A is singular (fewer than three
/// independent lines of sight).
double los_correction_share(const Eigen::Matrix3d& A, const Eigen::Matrix3d& C, double max_fraction);

/// x_W of a LiDAR point at its own time on the spline.
inline Eigen::Vector3d lidar_point_world(const spline::SplitSpline& traj, double t,
                                         const spline::Extrinsic& T_I_L,
                                         const Eigen::Vector3d& p_L) {
  return traj.rot.rotation(t) * (T_I_L.R * p_L + T_I_L.t) + traj.pos.position(t);
}

/// A non-owning reference to a callable taking no arguments: what WorkerArena runs. A
/// lambda passed as std::function would be copied to the heap when its captures outgrow the
/// function's small buffer (every window's stages did); this copies two pointers. The
/// callable must outlive the call it is passed to (a temporary lambda argument does).
class TaskRef {
 public:
  template <class F, class = std::enable_if_t<!std::is_same_v<std::decay_t<F>, TaskRef>>>
  TaskRef(F&& f)  // NOLINT(google-explicit-constructor): lambdas convert implicitly
      : obj_(const_cast<void*>(static_cast<const void*>(std::addressof(f)))),
        call_([](void* o) { (*static_cast<std::remove_reference_t<F>*>(o))(); }) {}
  void operator()() const { call_(obj_); }

 private:
  void* obj_;
  void (*call_)(void*);
};

/// The estimator's worker threads: a TBB task arena of Options::num_threads (opaque, so TBB
/// stays out of the headers). Parallel loops run inside execute() use at most threads().
class WorkerArena {
 public:
  explicit WorkerArena(int threads);
  ~WorkerArena();
  WorkerArena(const WorkerArena&) = delete;
  WorkerArena& operator=(const WorkerArena&) = delete;
  int threads() const { return threads_; }
  void execute(TaskRef f);
  /// background and foreground at the same time when threads() > 1 (else background first),
  /// returning once both are done; an exception from either is rethrown after both finished.
  void run_pair(TaskRef background, TaskRef foreground);

 private:
  struct Impl;
  int threads_ = 1;
  std::unique_ptr<Impl> impl_;
};

/// The spline's pose sampled on a regular grid over [t0, t1] and interpolated in between
/// (translation linearly, rotation to first order along the geodesic of each interval):
/// transforms thousands of LiDAR points with a few dozen spline evaluations. With a 2 ms step
/// the interpolation error is ~step^2/8 |a| + (step |omega|)^2 / 2 * |x|, micrometres at
/// walking speed (tests/estimator/test_window_steps.cpp). Times outside [t0, t1] clamp.
class PoseTable {
 public:
  PoseTable() = default;  ///< empty: reset() before world()
  PoseTable(const spline::SplitSpline& traj, double t0, double t1, double step_s = 0.002);
  /// Re-tabulates [t0, t1] on traj, keeping the table's memory.
  void reset(const spline::SplitSpline& traj, double t0, double t1, double step_s = 0.002);
  /// x_W of a point p_L of the sensor with extrinsic T (body <- sensor) at time t.
  Eigen::Vector3d world(double t, const spline::Extrinsic& T, const Eigen::Vector3d& p_L) const;

 private:
  double t0_ = 0, inv_step_ = 0;
  int n_ = 0;
  std::vector<Eigen::Matrix3d> R_, dR_;  // R_k and R_k hat(Log(R_k^T R_{k+1}))
  std::vector<Eigen::Vector3d> p_, dp_;  // p_k and p_{k+1} - p_k
};

}  // namespace trail::estimator
