// The TRaIL-Odom window loop (DESIGN.md section 5). The steps of one window read in order in
// Impl::run_window(); helpers are free functions in window_steps.cpp.
#include "estimator/estimator.hpp"
#include "estimator/estimator_impl.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <limits>
#include <optional>
#include <random>
#include <stdexcept>

#include "estimator/factors.hpp"
#include "estimator/window_steps.hpp"
#include "frontend/frontend.hpp"
#include "solver/marginalization.hpp"
#include "solver/solver.hpp"
#include "spline/residuals.hpp"
#include "spline/so3.hpp"

namespace trail::estimator {

using namespace detail;

// ------------------------------------------------------------------------------------
// Input

Estimator::Estimator(const Options& options, const sensors::Calibration& calibration) {
  std::string why;
  if (!options.is_valid(&why)) throw std::invalid_argument(why);
  if (!calibration.is_valid(&why)) throw std::invalid_argument("Calibration: " + why);
  impl_ = std::make_unique<Impl>(options, calibration);
}
Estimator::~Estimator() = default;

InputStatus Estimator::add_imu(const sensors::ImuSample& s) {
  auto& I = *impl_;
  if (!std::isfinite(s.t) || !finite(s.gyro) || !finite(s.acc)) {
    ++I.counters.imu_rejected;
    return {false, "IMU sample at t=" + std::to_string(s.t) + " has a non-finite value; rejected"};
  }
  if (s.t <= I.last_imu_t) {
    ++I.counters.imu_rejected;
    return {false, "IMU sample at t=" + std::to_string(s.t) + " is not after the previous one (" +
                       std::to_string(I.last_imu_t) + "); rejected"};
  }
  I.last_imu_t = s.t;
  if (!std::isfinite(I.first_imu_t)) I.first_imu_t = s.t;
  I.imu.push_back(s);
  return {};
}

InputStatus Estimator::add_radar(sensors::RadarFrame f) {
  auto& I = *impl_;
  if (!std::isfinite(f.t)) {
    ++I.counters.radar_rejected;
    return {false, "radar frame " + std::to_string(f.id) + " has a non-finite time; rejected"};
  }
  if (f.t <= I.last_radar_t) {
    ++I.counters.radar_rejected;
    return {false, "radar frame " + std::to_string(f.id) + " at t=" + std::to_string(f.t) +
                       " is not after the previous frame; rejected"};
  }
  I.last_radar_t = f.t;
  if (!std::isfinite(I.first_radar_t)) I.first_radar_t = f.t;
  if (I.initialised && f.t < I.t_prev_end) {
    // DESIGN.md 5 (time): a frame for a window already closed is dropped and counted.
    ++I.counters.radar_frames_dropped_late;
    ++I.pending_dropped_late;
    return {false, "radar frame " + std::to_string(f.id) + " arrived after its window closed; dropped"};
  }
  I.radar.push_back(std::move(f));
  return {};
}

InputStatus Estimator::add_lidar(sensors::LidarScan scan) {
  auto& I = *impl_;
  if (!std::isfinite(scan.t_end) || !std::isfinite(scan.t_start) || scan.t_end <= scan.t_start) {
    ++I.counters.lidar_rejected;
    return {false, "LiDAR scan " + std::to_string(scan.id) + " has an invalid time span; rejected"};
  }
  if (scan.t_end <= I.last_scan_t) {
    ++I.counters.lidar_rejected;
    return {false, "LiDAR scan " + std::to_string(scan.id) + " ends at t=" +
                       std::to_string(scan.t_end) + ", not after the previous scan; rejected"};
  }
  I.last_scan_t = scan.t_end;
  if (!std::isfinite(I.first_scan_t)) I.first_scan_t = scan.t_end;
  if (I.opt.mode == Mode::kRio) return {};  // radar-inertial: LiDAR is not used
  I.scans.push_back(std::move(scan));
  return {};
}

std::vector<ScanResult> Estimator::process() {
  std::vector<ScanResult> out;
  impl_->process(false, &out);
  return out;
}
void Estimator::process(std::vector<ScanResult>* results) {
  results->clear();
  impl_->process(false, results);
}
std::vector<ScanResult> Estimator::finish() {
  auto& I = *impl_;
  std::vector<ScanResult> out;
  I.process(true, &out);
  // Frames past the last window end can no longer be used: account for them.
  I.counters.radar_frames_unused += std::int64_t(I.radar.size());
  I.radar.clear();
  if (!I.sign_angle.empty()) I.conclude_doppler_sign();
  I.conclude_time_offset();
  I.conclude_radar_heading();
  I.conclude_lidar_tilt();
  I.conclude_lidar_time_offset();
  if (I.counters.velocity_resets > 0) {
    char buf[480];
    std::snprintf(buf, sizeof buf,
                  "warning: the estimate's velocity was lost and reset to the radar's %lld time(s) (from t = %.2f to "
                  "%.2f s; velocity_reset_mps %.2f): an IMU fault or shock? Each reset carried the position on from "
                  "the last fused window at the radar's velocity, kept the rotation and gyro bias of the prior and "
                  "restarted the local map (see the windows' messages); the poses in between are not to be trusted",
                  static_cast<long long>(I.counters.velocity_resets), I.first_reset_t, I.last_reset_t,
                  I.opt.velocity_reset_mps);
    I.notes.push_back(buf);
  }
  if (I.counters.accel_held > 0 || I.counters.gyro_held > 0) {
    const long long windows = static_cast<long long>(I.held_note.windows);
    const long long processed = static_cast<long long>(std::max<std::int64_t>(1, I.counters.scans_processed));
    std::string parts;
    char buf[320];
    if (I.counters.accel_held > 0) {
      std::snprintf(buf, sizeof buf, "accelerometer %lld (from t = %.2f s, up to %.0f m/s^2 off; accel_spike_mps2 %.0f)",
                    static_cast<long long>(I.counters.accel_held), I.held_note.first_accel_t, I.held_note.accel_max,
                    I.opt.accel_spike_mps2);
      parts = buf;
    }
    if (I.counters.gyro_held > 0) {
      std::snprintf(buf, sizeof buf, "gyro %lld (from t = %.2f s, up to %.1f rad/s off; gyro_spike_rads %.1f)",
                    static_cast<long long>(I.counters.gyro_held), I.held_note.first_gyro_t, I.held_note.gyro_max,
                    I.opt.gyro_spike_rads);
      parts += (parts.empty() ? "" : ", ") + std::string(buf);
    }
    std::snprintf(buf, sizeof buf, " in %lld of %lld windows", windows, processed);
    std::string text = "warning: IMU readings far from the others around them were held: " + parts + buf +
                       ": spikes or an IMU fault. They were held at the solved motion and bridged like an IMU gap "
                       "(a reading off its window's median; all of a window's readings of a sensor when over a "
                       "quarter were off or their median was off the readings before the window; at start-up, "
                       "before any motion is solved, from the median of the still period; see the windows' messages)";
    // Held in over 1 window in 20: more likely the platform's own motion than glitches.
    if (20 * windows > processed)
      text += ". Held in over 1 window in 20: if that is the platform's own motion (hard impacts, fast turns), "
              "raise the thresholds above the largest distances named here";
    I.notes.push_back(text);
  }
  if (I.eiv_frames_capped > 0) {
    char buf[400];
    std::snprintf(buf, sizeof buf,
                  "warning: doppler_los_sigma: the errors-in-variables correction was capped in %lld of %lld radar frames "
                  "(at most half of a frame's Doppler information is removed in any direction; beyond that "
                  "the cost turns indefinite): the LOS sigmas (%.1f deg elevation, %.1f deg azimuth) rival the "
                  "frames' angular spread",
                  static_cast<long long>(I.eiv_frames_capped), static_cast<long long>(I.eiv_frames),
                  I.opt.doppler_los_sigma_el_rad * 180.0 / M_PI, I.opt.doppler_los_sigma_az_rad * 180.0 / M_PI);
    I.notes.push_back(buf);
  }
  // Radar frames came but not one fell inside a window: the radar's stamps are on another
  // clock (or offset by far more than a window), and every window ran without radar.
  if (I.opt.mode != Mode::kLio && I.counters.radar_frames_used == 0 && std::isfinite(I.first_radar_t) &&
      I.counters.scans_processed > 0 && !I.radar_clock_warned) {
    I.radar_clock_warned = true;
    char buf[320];
    std::snprintf(buf, sizeof buf,
                  "warning: no radar frame fell inside a window: the radar's times run from %.3f to %.3f s, "
                  "the windows from %.3f to %.3f s: radar and IMU on different clocks?",
                  I.first_radar_t, I.last_radar_t, I.traj ? I.traj->t0() : 0.0, I.t_prev_end);
    I.notes.push_back(buf);
  }
  // Scans came but none was processed: their ends never met the IMU's span (scans before
  // the IMU's first sample wait for start-up data forever; scans after its last one are
  // skipped).
  if (I.opt.mode != Mode::kRio && I.counters.scans_processed == 0 && std::isfinite(I.first_scan_t) &&
      std::isfinite(I.first_imu_t) && !I.lidar_clock_warned) {
    I.lidar_clock_warned = true;
    const bool apart = I.last_scan_t < I.first_imu_t || I.first_scan_t > I.last_imu_t;
    char buf[320];
    std::snprintf(buf, sizeof buf,
                  "warning: no LiDAR scan was processed: the scans end from %.3f to %.3f s, the IMU runs from "
                  "%.3f to %.3f s%s",
                  I.first_scan_t, I.last_scan_t, I.first_imu_t, I.last_imu_t,
                  apart ? ": LiDAR and IMU on different clocks?" : "");
    I.notes.push_back(buf);
  }
  return out;
}

const spline::SplitSpline& Estimator::trajectory() const {
  static const spline::SplitSpline empty;
  return impl_->traj ? *impl_->traj : empty;
}
bool Estimator::pose_at(double t, sensors::Transform* T) const {
  const auto& tr = impl_->traj;
  if (!tr || !tr->contains(t)) return false;
  T->R = tr->rot.rotation(t);
  T->t = tr->pos.position(t);
  return true;
}
bool Estimator::initialised() const { return impl_->initialised; }
const RunCounters& Estimator::counters() const { return impl_->counters; }
void Estimator::enable_profile(bool on) { impl_->profile = on; }
const std::vector<IterationRecord>& Estimator::iteration_log() const { return impl_->iteration_log; }
const std::vector<std::string>& Estimator::notes() const { return impl_->notes; }

// ------------------------------------------------------------------------------------
// Scheduling

void Estimator::Impl::process(bool at_end, std::vector<ScanResult>* out_results) {
  std::vector<ScanResult>& out = *out_results;
  const bool rio = opt.mode == Mode::kRio;
  while (true) {
    double t_b;
    const sensors::LidarScan* scan = nullptr;
    if (rio) {
      if (imu.empty()) break;
      t_b = initialised ? t_prev_end + opt.rio_window_s
                        : imu.front().t + opt.still_duration_s + opt.rio_window_s;
    } else {
      if (scans.empty()) break;
      scan = &scans.front();
      t_b = scan->t_end;
    }
    // DESIGN.md 5 (time): the window waits until the IMU covers t_b. Sensors on one clock
    // tick together, but their times are computed separately (k / f_imu, k / f_lidar) and
    // may land an ulp apart: without the tolerance a scan whose end falls on an IMU tick
    // waited a whole IMU period (5 ms at 200 Hz) in a third of the cases.
    if (last_imu_t < t_b - kImuCoverTolerance_s) {
      if (at_end && scan) {
        ScanResult r;
        r.t = t_b;
        r.diag.scan_id = scan->id;
        r.diag.t = t_b;
        r.diag.status = "skipped";
        r.diag.message = "IMU data end before the scan end";
        out.push_back(r);
        scans.pop_front();
        continue;
      }
      break;
    }
    ScanResult r;
    if (!initialised) {
      const double t0 = rio ? t_b - opt.rio_window_s : std::max(scan->t_start, imu.front().t);
      r = startup(t0, t_b, scan);
    } else {
      ScanDiagnostics d;
      d.scan_id = scan ? scan->id : counters.scans_processed;
      r = run_window(t_prev_end, t_b, scan, false, d);
    }
    out.push_back(std::move(r));
    if (scan) scans.pop_front();
  }
  // Scans held for IMU data to cover their ends: a few while the IMU catches up; many mean
  // the IMU stream lags far behind or is on another clock (and memory grows with them).
  if (!pending_scans_warned && scans.size() > kPendingScansWarn) {
    pending_scans_warned = true;
    char imu_at[64];
    if (std::isfinite(last_imu_t))
      std::snprintf(imu_at, sizeof imu_at, "the IMU reaches %.3f s", last_imu_t);
    else
      std::snprintf(imu_at, sizeof imu_at, "no IMU sample yet");
    char buf[320];
    std::snprintf(buf, sizeof buf,
                  "warning: %zu LiDAR scans are waiting for IMU data to cover their ends (the oldest ends at "
                  "%.3f s, %s): the IMU stream lags far behind, or LiDAR and IMU are on different clocks",
                  scans.size(), scans.front().t_end, imu_at);
    notes.push_back(buf);
  }
}

void Estimator::Impl::prune(double t_keep) {
  // The IMU keeps kGapMeanSpan_s before the reading in effect at t_keep too: across a gap
  // (the next reading beyond t_keep), propagate_imu and the gap's prior take their mean.
  std::size_t k0 = 0;
  while (k0 < imu.size() && imu[k0].t < t_keep) ++k0;
  const double t_imu = k0 > 0 ? std::min(t_keep, imu[k0 - 1].t - kGapMeanSpan_s) : t_keep;
  while (imu.size() > 2 && imu[1].t < t_imu) imu.pop_front();
  while (!radar.empty() && radar.front().t < t_keep) {
    radar.pop_front();
    ++counters.radar_frames_unused;
  }
}

// ------------------------------------------------------------------------------------
// Start-up (DESIGN.md section 5: the gauge)

// At a still start the accelerometer reads gravity alone; a magnitude far from the
// calibration's gravity is a unit or scale error (an accelerometer in g reads ~1), which no
// bias can absorb. The run goes on (LiDAR and radar still carry it), warned.
void Estimator::Impl::check_gravity_magnitude(double mean_acc_norm) {
  const double g = calib.gravity;
  if (!(g > 0.0) || std::abs(mean_acc_norm / g - 1.0) <= kGravityTolerance) return;
  const double ratio = mean_acc_norm / g;
  const char* cause = std::abs(mean_acc_norm - 1.0) < 0.1 ? "accelerometer in g, not m/s^2?"
                                                          : "accelerometer unit or scale, or the calibration's gravity?";
  char buf[320];
  std::snprintf(buf, sizeof buf,
                "warning: start-up: the still accelerometer reads %.3f m/s^2, gravity is %.3f m/s^2 (%.0f %% off): "
                "%s The IMU residuals cannot fit that",
                mean_acc_norm, g, 100.0 * std::abs(ratio - 1.0), cause);
  notes.push_back(buf);
}

// The IMU weights are per sample, sigma_c sqrt(f) with f the calibration's rate: a stream at
// another rate is weighted wrongly (too little at twice the rate, too much at half), and the
// gyro check compares with the wrong noise. Noted, not corrected.
void Estimator::Impl::check_imu_rate(int samples, double span_s) {
  const double f_cal = calib.imu_rate_hz;
  if (!(f_cal > 0.0) || !(span_s > 0.0) || samples < 5) return;
  const double f = double(samples) / span_s;
  if (std::abs(f / f_cal - 1.0) <= kImuRateTolerance) return;
  char buf[256];
  std::snprintf(buf, sizeof buf,
                "warning: start-up: the IMU delivers %.0f samples/s, the calibration says imu_rate_hz %.0f: the "
                "per-sample IMU weights assume the calibration's rate",
                f, f_cal);
  notes.push_back(buf);
}

// While the accelerometer says still, the gyro's spread is its white noise: sigma =
// gyro_noise sqrt(f) per axis. A spread tens of times that is a unit error (deg/s read as
// rad/s: 57.3x) far more often than real motion with a constant specific force, and the
// start-up would call the platform moving and the run go wrong. Warned, not corrected.
void Estimator::Impl::check_gyro_noise(const StillStats& still) {
  const double sigma = calib.imu_noise.gyro_noise * std::sqrt(calib.imu_rate_hz);
  if (!(sigma > 0.0) || still.acc_norm_std > opt.still_max_acc_std_mps2) return;
  const double ratio = still.gyro_rms / (std::sqrt(3.0) * sigma);
  if (!(ratio > kGyroNoiseWarnRatio)) return;
  const bool deg = ratio > 25.0 && ratio < 130.0;  // 57.3 within the noise figure's usual error
  char buf[384];
  std::snprintf(buf, sizeof buf,
                "warning: start-up: with the accelerometer still (std |acc| %.3f m/s^2) the gyro spreads %.3g rad/s "
                "RMS, %.0fx its calibrated white noise (%.3g rad/s per axis at %.0f Hz): %s",
                still.acc_norm_std, still.gyro_rms, ratio, sigma, calib.imu_rate_hz,
                deg ? "gyro in deg/s, not rad/s?" : "vibration, or a wrong gyro unit or noise figure?");
  notes.push_back(buf);
}

ScanResult Estimator::Impl::startup(double t0, double t_b, const sensors::LidarScan* scan) {
  ScanDiagnostics diag;
  diag.scan_id = scan ? scan->id : 0;
  diag.t = t_b;
  ScanResult res;
  res.t = t_b;
  // As standstill_stats decides coverage, so that a span is screened (and counted) once.
  const bool covered = imu_spans(imu, t0 - opt.still_duration_s, t0);
  // Spikes in the start-up span (the still period and the first window) are held at its
  // median before they can read as motion or tilt the gravity (the later windows' screen,
  // screen_imu, needs a solved motion).
  const SpikeCount spikes =
      covered ? hold_spikes_about_median(&imu, t0 - opt.still_duration_s, t_b, opt.accel_spike_mps2,
                                         opt.gyro_spike_rads)
              : SpikeCount{};
  const StillStats still = standstill_stats(imu, t0 - opt.still_duration_s, t0);
  if (!still.covered) {
    diag.status = "startup";
    diag.window_mode = "startup";
    diag.message = "waiting for " + std::to_string(opt.still_duration_s) + " s of IMU data";
    res.diag = diag;
    prune(t_b - 1.0 - opt.still_duration_s);
    while (!radar.empty() && radar.front().t < t_b) {
      radar.pop_front();
      ++counters.radar_frames_unused;
    }
    return res;
  }
  if (record_held(spikes)) {
    char buf[200];
    std::snprintf(buf, sizeof buf, "start-up: %d accelerometer and %d gyro reading(s) held at the span's median", spikes.accel,
                  spikes.gyro);
    diag.message = buf;
  }
  const bool is_still = still.max_gyro <= opt.still_max_gyro_rads &&
                        still.acc_norm_std <= opt.still_max_acc_std_mps2;
  const Matrix3d R0 = gravity_aligned_rotation(still.mean_acc);
  if (is_still) check_gravity_magnitude(still.mean_acc.norm());
  check_gyro_noise(still);
  check_imu_rate(still.samples, opt.still_duration_s);
  bg = is_still ? still.mean_gyro : Vector3d::Zero();
  ba.setZero();
  traj = std::make_unique<spline::SplitSpline>(t0, opt.knot_dt_s);
  Vector3d v0_W = Vector3d::Zero();
  if (!is_still) {
    // Not still: velocity from a radar ego-velocity fit of the first frames; gravity
    // direction from the mean specific force (uncorrected for acceleration; noted).
    v0_W = initial_velocity_from_radar(radar, t0 - 0.5, t_b, R0, T_I_R, rng);
    notes.push_back("start-up: platform not still (max |gyro| " + std::to_string(still.max_gyro) +
                    " rad/s, std |acc| " + std::to_string(still.acc_norm_std) +
                    " m/s^2); initialised from radar ego-velocity, roll/pitch from mean acc");
    prepend_message(&diag.message, "start-up while moving: radar ego-velocity initialisation");
  }
  // Every control point covering [t0, t_b] is (R0, p) with p from constant velocity (zero when
  // still). Control point i "sits" at t_{i-1}.
  while (!traj->contains(t_b)) {
    const double t_sit = t0 + (double(traj->size()) - 1.0) * opt.knot_dt_s;
    traj->push_back(R0, v0_W * (t_sit - t0));
  }
  t_prev_end = t0;
  initialised = true;
  velocity_prior_ok = true;
  sign_t0 = sign_t = t0;
  sign_v_W.setZero();
  sign_R_W = R0;
  sign_bg = bg;
  sign_ba = ba;
  if (!is_still) {
    sign_check_done = true;
    notes.push_back("radar Doppler sign not checked: the check needs a still start");
  }
  while (!radar.empty() && radar.front().t < t0) {
    radar.pop_front();
    ++counters.radar_frames_unused;
  }
  anchor_R0_ = R0;
  bias_init_g_ = bg;
  bias_init_g_sigma_ = is_still ? still_gyro_bias_sigma(still, opt.gyro_bias_still_sigma_min,
                                                        opt.gyro_bias_prior_sigma)
                                : opt.gyro_bias_prior_sigma;
  return run_window(t0, t_b, scan, true, diag);
}

}  // namespace trail::estimator
