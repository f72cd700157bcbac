// Window step 2 (DESIGN.md section 5): the radar outlier filter, and the input checks that
// ride on its frames: the Doppler sign and scale, the radar-IMU alignment (against the sign
// check's strapdown), the radar heading against the LiDAR-led estimate, the radar time offset.
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "estimator/estimator_impl.hpp"
#include "spline/residuals.hpp"
#include "spline/so3.hpp"

namespace trail::estimator {

using namespace detail;

// The radar's ego-velocity against the IMU's own strapdown over the first kAlignHorizon
// seconds of motion: the rotation between them about the IMU's z (yaw) and y (pitch). It needs
// no LiDAR and so checks T_I_R in every mode, rio too; where the LiDAR is used, the heading
// check's disagreement is T_I_R's when this sees it, T_I_L's when it does not. Measured
// (scene-default lengths, the six scenes x seeds 1-3, 15-18 frames each): yaw -0.6..+0.9 deg
// (full), -0.9..+2.0 (rio) with the right rotation, T_I_R turned 5 deg about z 5.0 (rio) / 6.6
// (full); pitch about y +0.9..+5.6 with the right rotation (the Doppler's elevation noise), a
// pitch error p about p + 3.5; the real recording: yaw +0.7, pitch -7.2 (it climbs 3.09 m over
// its 24 m loop; T_I_R turned +8.7 deg about y would level it). The pitch verdict is on the
// elevation in the radar frame (see below).
void Estimator::Impl::conclude_radar_alignment() {
  if (doppler_sign_flipped_warned || radar_rotation_warned || sign_turn_I.size() < kAlignMinFrames) return;
  std::vector<double> y, z;
  for (const Vector3d& r : sign_turn_I) {
    y.push_back(r.y());
    z.push_back(r.z());
  }
  radar_imu_yaw = upper_median(std::move(z));
  radar_imu_pitch = upper_median(std::move(y));
  radar_imu_known = true;
  const double yaw = radar_imu_yaw * 180.0 / M_PI, pitch = radar_imu_pitch * 180.0 / M_PI;
  // Pitch: the Doppler's elevation noise only draws the fitted velocity towards the radar's
  // boresight plane (errors in variables: its elevation e_fit shrinks towards 0 from the
  // strapdown's e_imu, never past it), so E = median e_imu and D = median (e_fit - e_imu), with
  // s = sign(E), satisfy -|E| <= s D <= 0 up to noise whatever the noise. Beyond that, by more
  // than kAlignPitchMargin, T_I_R's pitch is wrong; inside it a pitch error cannot be told from
  // the noise. Measured (six scenes x seeds 1-3 x {rio, lio, full}): right rotation s D -5.5 to
  // -0.9 deg at E +16 to +21; T_I_R pitched -10 deg: s D +4.6 to +7.3 (warned), -5: -0.4 to +2.4,
  // +5 / +10: -7.5 to -15.4 at E +22 to +31 (not judged); the real recording E +1.6, D -8.8
  // (across the plane: warned), and turned +8.7 deg (level) E -7.0, D -0.9.
  const double E = upper_median(sign_elev_imu), D = upper_median(sign_elev_diff);
  const double sD = E >= 0.0 ? D : -D, aE = std::abs(E);
  const bool pitch_away = sD > kAlignPitchMargin, pitch_across = sD < -aE - kAlignPitchMargin;
  const Eigen::Quaterniond q_pitch(Eigen::AngleAxisd(-radar_imu_pitch, Vector3d::UnitY()) * T_I_R.R);
  char buf[720];
  if (pitch_away || pitch_across) {
    std::snprintf(buf, sizeof buf,
                  "warning: the radar's ego-velocity lies %+.1f deg in elevation (radar frame) from the IMU's own "
                  "strapdown velocity, which lies at %+.1f (median over %zu frames of the first %.0f s of "
                  "motion): %s the radar's boresight plane, which the Doppler's elevation noise cannot do (it only "
                  "draws the fitted velocity towards that plane): T_I_R's pitch looks off; about the IMU's y the "
                  "radar reads %+.1f deg, and turned by %+.1f deg about it T_I_R is q_xyzw [%.6f, %.6f, %.6f, %.6f] "
                  "(about the IMU's z it reads %+.1f)",
                  D * 180.0 / M_PI, E * 180.0 / M_PI, sign_elev_diff.size(), kAlignHorizon,
                  pitch_away ? "farther from" : "across", pitch, -pitch, q_pitch.x(), q_pitch.y(), q_pitch.z(),
                  q_pitch.w(), yaw);
    notes.push_back(buf);
  }
  if (std::abs(radar_imu_yaw) >= kAlignYawWarn) {
    const Eigen::Quaterniond q(Eigen::AngleAxisd(-radar_imu_yaw, Vector3d::UnitZ()) * T_I_R.R);
    std::snprintf(buf, sizeof buf,
                  "warning: the radar's ego-velocity lies %+.1f deg about the IMU's z from the IMU's own strapdown "
                  "velocity (median over %zu frames of the first %.0f s of motion; a right rotation reads within 2.5): "
                  "T_I_R's yaw looks off by that much; turned by %+.1f deg about the IMU's z it is q_xyzw [%.6f, "
                  "%.6f, %.6f, %.6f] (pitch about the IMU's y reads %+.1f)",
                  yaw, sign_turn_I.size(), kAlignHorizon, -yaw, q.x(), q.y(), q.z(), q.w(), pitch);
    notes.push_back(buf);
  } else if (!pitch_away && !pitch_across) {
    std::snprintf(buf, sizeof buf,
                  "ok: radar-IMU alignment check: the radar's ego-velocity lies %+.1f deg about the IMU's z and "
                  "%+.1f about its y from the IMU's own strapdown velocity (median over %zu frames of the first "
                  "%.0f s of motion): T_I_R's yaw fits; in elevation (radar frame) it lies %+.1f deg from the "
                  "strapdown's %+.1f, towards the radar's boresight plane as the Doppler's elevation noise draws "
                  "it, so a pitch error there cannot be told from that noise (turned by %+.1f deg about the IMU's "
                  "y, T_I_R would read 0 about it: q_xyzw [%.6f, %.6f, %.6f, %.6f])",
                  yaw, pitch, sign_turn_I.size(), kAlignHorizon, D * 180.0 / M_PI, E * 180.0 / M_PI, -pitch,
                  q_pitch.x(), q_pitch.y(), q_pitch.z(), q_pitch.w());
    notes.push_back(buf);
  }
}

void Estimator::Impl::conclude_doppler_sign() {
  if (sign_check_done) return;
  sign_check_done = true;
  // The frames' direction first: a radar whose extrinsic rotation is wrong sees the
  // ego-velocity turned. Measured on the six scenes (seeds 1-3 and --miscal) with the right
  // rotation: a median of 2.7-8.2 deg in full and lio, 5.1-11.8 in rio, most of it the
  // Doppler's elevation noise (errors in variables) and the gait. Turned far from both 0 and
  // 180 deg, the sign votes and the scale (a projection) mean nothing, and the rotation is
  // what to name.
  double turned = 0.0;
  if (sign_angle.size() >= std::size_t(kSignVotes / 2)) turned = upper_median(sign_angle);
  const double warn_at = opt.mode == Mode::kRio ? kRadarAngleWarnRio : kRadarAngleWarn;
  if (turned > warn_at && turned < kRadarFlipAngle) {
    radar_angle_warned = true;
    const bool votes_void = turned > kRadarVotesVoidAngle;
    radar_rotation_warned = votes_void;  // too far turned for RANSAC re-acquisition too
    // With the LiDAR in use the estimated velocity follows its map, so the angle is the
    // radar's against the LiDAR's: a wrong T_I_L yaw shows here too (measured, building:
    // T_I_L turned 20 deg about z reads 14 deg).
    const bool lidar_used = opt.mode != Mode::kRio;
    char buf[480];
    std::snprintf(buf, sizeof buf,
                  "warning: the radar's ego-velocity points %.0f deg away from the estimated velocity (median "
                  "over %zu moving frames): check the rotation of T_I_R (radar -> IMU)%s%s",
                  turned * 180.0 / M_PI, sign_angle.size(),
                  lidar_used ? ", or of T_I_L (LiDAR -> IMU): the estimated velocity follows the LiDAR's map, "
                               "so this compares the two"
                             : "",
                  votes_void ? "; the Doppler sign and scale cannot be checked against it" : "");
    notes.push_back(buf);
    if (votes_void) return;
  }
  const std::int64_t n = counters.doppler_sign_agree + counters.doppler_sign_flipped;
  const std::string counts = std::to_string(counters.doppler_sign_agree) + " agree, " +
                             std::to_string(counters.doppler_sign_flipped) + " flipped";
  doppler_sign_flipped_warned = n >= kSignVotes / 2 && counters.doppler_sign_flipped * 4 > n * 3;
  if (doppler_sign_flipped_warned)
    notes.push_back("warning: radar Doppler sign disagrees with the IMU (" + counts +
                    " of the moving frames); check doppler_sign in the config");
  else if (n >= kSignVotes / 2 && counters.doppler_sign_agree * 4 > n * 3) {
    doppler_sign_agreed = true;
    notes.push_back("ok: radar Doppler sign agrees with the IMU (" + counts + ")");
  }
  else
    notes.push_back("radar Doppler sign check undecided (" + counts + ")");
  conclude_radar_alignment();
  // The same frames give the Doppler's scale, v_fit against the spline's velocity: a unit
  // error (km/h reads 3.6x, cm/s 100x) passes the sign check, then fails the velocity gate
  // and misleads RANSAC (measured on the six scenes: 0.92-1.03 with the right unit).
  if (sign_scale.size() >= std::size_t(kSignVotes / 2)) {
    const double med = upper_median(sign_scale);
    if (med > kDopplerScaleWarn || med < 1.0 / kDopplerScaleWarn) {
      doppler_scale_warned = true;
      char buf[320];
      std::snprintf(buf, sizeof buf,
                    "warning: radar Doppler magnitudes are %.3gx the estimated velocity (median over %zu moving "
                    "frames): Doppler unit or scale? (km/h reads 3.6x, cm/s 100x)",
                    med, sign_scale.size());
      notes.push_back(buf);
    }
  }
}

// Radar alone cannot tell the Doppler sign: flipping it flips the fitted ego-velocity. From
// a still start an IMU strapdown velocity (v = 0 when motion begins, the gyro-integrated
// rotation, the biases of the standstill) runs beside the estimate for kHorizon seconds; once
// |v_R| > 0.3 m/s each frame's RANSAC fit v_fit is compared with it: closer to v_imu means
// the configured sign, closer to -v_imu the opposite. After kSignVotes decided frames the check
// ends; a clear majority for the flipped sign is a warning in the notes (the velocity filter
// then rejects most detections, so the windows run as LIO and say so). The same frames give
// the Doppler's scale against v_spline_R, the spline's radar velocity at the frame (the
// velocity gate's prediction), and the first seconds the radar-IMU alignment.
void Estimator::Impl::check_doppler_sign(const sensors::RadarFrame& f, const Vector3d& v_spline_R) {
  constexpr double kMinSpeed = 0.3;  // [m/s]
  constexpr double kHorizon = 10.0;  // [s] strapdown drift bound, from the onset of motion
  constexpr double kStillSpeed = 0.05;  // [m/s]
  constexpr double kStillAcc = 0.3;     // [m/s^2] | |acc| - g | while still

  // The strapdown restarts while the platform stands still: the estimate stands still
  // (Doppler ~ 0 whatever its sign, so the estimate is right) and so does the IMU since the
  // last frame (a wrongly signed radar can drag a moving estimate through zero; a vehicle
  // cruising straight reads still on the IMU alone). The horizon counts from the onset of
  // motion.
  // The samples since the last frame, from the estimator's buffer (the window's own list
  // starts at the window: the interval between the previous window's last frame and this
  // window's first sample would be one held sample, ~85 ms of a legged gait).
  const auto first = std::upper_bound(imu.begin(), imu.end(), sign_t,
                                      [](double t, const sensors::ImuSample& m) { return t < m.t; });
  bool imu_still = true;
  Vector3d acc_sum = Vector3d::Zero();
  std::int64_t acc_n = 0;
  for (auto it = first; it != imu.end() && it->t <= f.t; ++it) {
    imu_still = imu_still && (it->gyro - sign_bg).norm() < opt.still_max_gyro_rads &&
                std::abs(it->acc.norm() - g_W.norm()) < kStillAcc;
    acc_sum += it->acc;
    ++acc_n;
  }
  if (traj->pos.velocity(f.t).norm() < kStillSpeed && imu_still) {
    sign_v_W.setZero();
    sign_R_W = traj->rot.rotation(f.t);
    sign_bg = bg;
    // b_a from the standstill's own accelerometer, so that with this rotation the strapdown
    // starts at zero acceleration: acc = R^T (a - g) + b_a with a = 0. The estimate's b_a need
    // not fit its rotation there (a horizontal b_a and a tilt look alike at rest, and the
    // window's IMU terms carry a 0.25 m/s^2 model floor): in lio on park it sat 0.07 m/s^2
    // off, which over 3 s turned the strapdown's velocity by 5-6 deg (the radar-IMU
    // alignment check then misread a right T_I_R).
    sign_still_acc += acc_sum;
    sign_still_n += acc_n;
    sign_ba = sign_still_n > 0 ? Vector3d(sign_still_acc / double(sign_still_n) + sign_R_W.transpose() * g_W) : ba;
    sign_t0 = sign_t = f.t;
    return;
  }
  sign_still_acc.setZero();  // a new standstill starts its own mean
  sign_still_n = 0;
  if (f.t - sign_t0 > kHorizon) {
    conclude_doppler_sign();
    return;
  }
  // Its own rotation too, the gyro integrated at the IMU's rate from the spline's at the
  // restart, and the biases of the restart: the estimate's rotation and biases follow a wrongly
  // signed radar (the tunnel: the strapdown on the spline's rotation gained 5 m/s vertically
  // in 1.6 s; on the current b_a it turned backwards within 2 s).
  // Each sample averages the interval centred on it, so between two samples the mean of both.
  // Measured (park, clean data with the gait, 3 s from the onset of motion): within 2 cm/s of
  // the true velocity; with the window's list and the left sample, 2-4x the true speed.
  Vector3d gyro = first != imu.begin() ? std::prev(first)->gyro : Vector3d::Zero();
  for (auto it = first; it != imu.end() && it->t <= f.t; ++it) {
    const sensors::ImuSample& prev = it != imu.begin() ? *std::prev(it) : *it;
    const double dt = it->t - sign_t;
    const Vector3d w = 0.5 * (prev.gyro + it->gyro) - sign_bg;
    const Vector3d acc = 0.5 * (prev.acc + it->acc) - sign_ba;
    const Matrix3d R_mid = sign_R_W * so3::Exp(0.5 * dt * w);
    sign_v_W += (R_mid * acc + g_W) * dt;
    sign_R_W = sign_R_W * so3::Exp(dt * w);
    sign_t = it->t;
    gyro = it->gyro;
  }
  const Vector3d v_imu =
      T_I_R.R.transpose() * (sign_R_W.transpose() * sign_v_W + Vector3d(gyro - sign_bg).cross(T_I_R.t));
  if (v_imu.norm() <= kMinSpeed || f.detections.size() < 5) return;
  frontend::EgoVelocityOptions eo;
  eo.inlier_threshold_mps = opt.ransac_threshold_mps;
  const frontend::EgoVelocity ev = frontend::ransacEgoVelocity(f.detections, sign_rng, eo);
  if (!ev.ok) return;
  // Before the undecided-frame test: a radar turned by ~90 deg leaves every frame undecided.
  if (v_spline_R.norm() > kMinSpeed && ev.v_R.norm() > kMinSpeed)
    sign_angle.push_back(std::acos(std::clamp(ev.v_R.normalized().dot(v_spline_R.normalized()), -1.0, 1.0)));
  const double e_same = (ev.v_R - v_imu).norm(), e_flip = (ev.v_R + v_imu).norm();
  if (std::abs(e_same - e_flip) < 0.5 * kMinSpeed) return;  // undecided frame
  // The radar against the IMU alone, in the first seconds of motion (the strapdown's error
  // grows with time): the small rotation from the strapdown's velocity to the radar's, in the
  // IMU frame. Only for the configured sign: a flipped one is the vote's business.
  if (e_same < e_flip && f.t - sign_t0 <= kAlignHorizon && v_imu.norm() > kAlignMinSpeed &&
      ev.v_R.norm() > kAlignMinSpeed) {
    const Vector3d a = T_I_R.R * ev.v_R, b = T_I_R.R * v_imu;
    sign_turn_I.push_back(b.cross(a) / (a.norm() * b.norm()));
    auto elevation = [](const Vector3d& v) { return std::atan2(v.z(), v.head<2>().norm()); };
    sign_elev_imu.push_back(elevation(v_imu));
    sign_elev_diff.push_back(elevation(ev.v_R) - elevation(v_imu));
  }
  // The scale against the spline's velocity: the strapdown's error grows over its horizon,
  // while the spline's velocity, carried by LiDAR and IMU, stays within a few per cent of the
  // radar's.
  if (v_spline_R.norm() > kMinSpeed)
    sign_scale.push_back(std::abs(ev.v_R.dot(v_spline_R)) / v_spline_R.squaredNorm());
  if (e_same < e_flip)
    ++counters.doppler_sign_agree;
  else
    ++counters.doppler_sign_flipped;
  if (counters.doppler_sign_agree + counters.doppler_sign_flipped >= kSignVotes) conclude_doppler_sign();
}

// A radar whose stamps run late or early against the IMU passes every other check: its
// Doppler is right, only at the wrong time, and under motion each window then fits the
// radar's velocity a little off the IMU's. After start-up each solved window's detections
// are queued; once the spline has settled kTimeLagRange + 0.05 s past a frame, the frame's
// Doppler is compared with the spline's radar velocity at t - lag for every lag on a 5 ms
// grid over +-kTimeLagRange (a residual capped at delta_v, so outliers count once). Over
// kTimeCheckFrames frames the lag of least residual is the radar's offset; the solved spline
// carries some of the radar's own timing (measured, full mode: 50 ms shows as 45-50 ms on
// the six scenes, 10 ms as 6 on the tunnel), so this is a check, not a calibration. Cost: one
// spline evaluation per lag and frame, for the first ~30 s of radar.
void Estimator::Impl::check_time_offset(const std::vector<DopplerObs>& dop, double t_b) {
  TimeOffsetCheck& c = time_check;
  if (c.done) return;
  const int lags = int(std::lround(2.0 * kTimeLagRange / kTimeLagStep)) + 1;
  if (c.cost.empty()) {
    c.cost.assign(std::size_t(lags), 0.0);
    c.v_lag.resize(std::size_t(lags));
    c.pending.reserve(4096);
  }
  c.pending.insert(c.pending.end(), dop.begin(), dop.end());
  const double t_ready = t_b - kTimeLagRange - 0.05;
  const double cap = opt.delta_v_mps * opt.delta_v_mps;
  double t_frame = NAN;
  bool usable = false;
  while (c.head < c.pending.size() && c.pending[c.head].t <= t_ready) {
    const DopplerObs& o = c.pending[c.head++];
    if (o.t != t_frame) {
      t_frame = o.t;
      usable = traj->contains(o.t - kTimeLagRange) && traj->contains(o.t + kTimeLagRange);
      if (usable) {
        ++c.frames;
        // Lag k is kTimeLagRange - k kTimeLagStep. Stamps late by lag: the detection saw the
        // velocity at t - lag.
        for (int k = 0; k < lags; ++k)
          c.v_lag[std::size_t(k)] = spline::radar_velocity(*traj, o.t - kTimeLagRange + kTimeLagStep * k, T_I_R);
      }
    }
    if (!usable) continue;
    ++c.detections;
    for (int k = 0; k < lags; ++k) {
      const double r = o.doppler + o.l_R.dot(c.v_lag[std::size_t(k)]);
      c.cost[std::size_t(k)] += std::min(r * r, cap);
    }
  }
  if (c.head > c.pending.size() / 2) {
    c.pending.erase(c.pending.begin(), c.pending.begin() + std::ptrdiff_t(c.head));
    c.head = 0;
  }
  if (c.frames >= kTimeCheckFrames) conclude_time_offset();
}

// Radar heading check: see HeadingCheck. Measured (20 s, seeds 1-3, the first 100 moving
// frames): the right calibration reads +0.2..+0.9 deg on the six scenes in `lio` and `full`
// (per frame ~1 deg spread); T_I_L or T_I_R turned 5 deg about z reads 4.5-6.0 in `lio`, 1.9-3.1
// in `full` (where the estimate leans towards the radar). `lio` on airfield's bare ground
// reads 2.4-4.0: nothing but the gyro holds its heading there, and the note says so.
void Estimator::Impl::check_radar_heading(const sensors::RadarFrame& f, const Vector3d& v_spline_R,
                                          const frontend::RadarFilterResult& gated) {
  HeadingCheck& c = heading_check;
  // rio: the estimated velocity is the radar's own. A flipped sign, or a radar turned past 45
  // deg, has its warning from the sign check already (between 10 and 45 deg both warn; this
  // one gives the turn's sign and the rotations that fix it).
  if (opt.mode == Mode::kRio || doppler_sign_flipped_warned || radar_rotation_warned) {
    c.done = true;
    return;
  }
  constexpr double kMinSpeed = 0.3;  // [m/s], horizontal
  const Vector3d b = T_I_R.R * v_spline_R;
  if (gated.inliers.size() < 8 || b.head<2>().norm() < kMinSpeed) return;
  // The radar's own velocity: least squares over the detections the velocity gate kept (the
  // gate, 0.3 m/s, is wider than the turn it looks for: 5 deg at 1 m/s is 0.09 m/s). Fixed-size
  // algebra: no allocation per frame.
  Matrix3d A = Matrix3d::Zero();
  Vector3d rhs = Vector3d::Zero();
  for (std::size_t k = 0; k < gated.inliers.size(); ++k) {
    const Vector3d& l = gated.los_R[k];
    A.noalias() += l * l.transpose();
    rhs -= l * f.detections[gated.inliers[k]].doppler;  // doppler = -l . v_R
  }
  Eigen::SelfAdjointEigenSolver<Matrix3d> es;
  es.computeDirect(A, Eigen::EigenvaluesOnly);
  if (!(es.eigenvalues()(0) > 1e-4 * es.eigenvalues()(2))) return;
  const Vector3d a = T_I_R.R * A.ldlt().solve(rhs);
  if (!a.allFinite() || a.head<2>().norm() < kMinSpeed) return;
  if (c.yaw.capacity() == 0) c.yaw.reserve(kHeadingFrames);
  // From the estimate's horizontal velocity to the radar's, counter-clockwise positive.
  c.yaw.push_back(std::atan2(b.x() * a.y() - b.y() * a.x(), a.x() * b.x() + a.y() * b.y()));
  c.no_horizontal += last_window_no_horizontal ? 1 : 0;
  if (c.yaw.size() >= kHeadingFrames) conclude_radar_heading();
}

void Estimator::Impl::conclude_radar_heading() {
  HeadingCheck& c = heading_check;
  if (c.done) return;
  c.done = true;
  if (c.yaw.empty()) return;  // no moving frame (or rio): nothing to say
  constexpr std::size_t kMinFrames = 30;
  char buf[1100];
  if (c.yaw.size() < kMinFrames) {
    std::snprintf(buf, sizeof buf, "radar heading check: too few moving radar frames to tell (%zu)", c.yaw.size());
    notes.push_back(buf);
    return;
  }
  const double m = upper_median(c.yaw);
  const double deg = m * 180.0 / M_PI;
  // Judged on kHeadingFrames frames only: a run that ends sooner has its first seconds of
  // motion, the speed ramp among them, where a right calibration read up to +1.7 deg (park,
  // lio, 9 s, 44 frames; +0.1 to +1.7 over six scenes x 3 seeds x {lio, full}).
  if (c.yaw.size() < kHeadingFrames && std::abs(m) >= kHeadingWarn) {
    std::snprintf(buf, sizeof buf,
                  "radar heading check: the radar's ego-velocity lies %+.2f deg about the IMU's z from the "
                  "estimated velocity (median over %zu moving frames, fewer than the %zu it judges on): not judged",
                  deg, c.yaw.size(), kHeadingFrames);
    notes.push_back(buf);
    return;
  }
  if (std::abs(m) < kHeadingWarn) {
    std::snprintf(buf, sizeof buf,
                  "ok: radar heading check: the radar's ego-velocity lies %+.2f deg about the IMU's z from the "
                  "estimated velocity (median over %zu moving frames): the yaws of T_I_R and T_I_L agree",
                  deg, c.yaw.size());
    notes.push_back(buf);
    return;
  }
  // The fix either way, about the IMU's z (pre-multiplied): T_I_R back by the angle, or T_I_L
  // on by it.
  const Eigen::Quaterniond q_R(Eigen::AngleAxisd(-m, Vector3d::UnitZ()) * T_I_R.R);
  const Eigen::Quaterniond q_L(Eigen::AngleAxisd(m, Vector3d::UnitZ()) * T_I_L.R);
  const bool radar_used = opt.mode != Mode::kLio;
  const bool no_horizontal = 2 * c.no_horizontal > int(c.yaw.size());
  if (no_horizontal && !radar_used) {
    // lio on bare ground: nothing but the gyro holds the estimate's heading, so the angle is
    // its drift as much as any extrinsic (airfield, right calibration: +2.3 to +4.3 deg, while
    // the radar-IMU alignment check read +0.2).
    std::snprintf(buf, sizeof buf,
                  "radar heading check: the radar's ego-velocity lies %+.2f deg about the IMU's z from the "
                  "estimated velocity (median over %zu moving frames): not judged, as most of these windows' "
                  "scans had no horizontal geometry (d = 2 or too few normals) and in lio only the gyro held the "
                  "estimate's heading%s",
                  deg, c.yaw.size(),
                  radar_imu_known ? " (the radar-IMU alignment check above judges T_I_R's yaw without it)" : "");
    notes.push_back(buf);
    return;
  }
  // Which of the two: the radar-IMU alignment check compares the radar with the IMU alone.
  std::string attribution;
  if (radar_imu_known) {
    char a[200];
    const bool radar_off = std::abs(radar_imu_yaw) >= kAlignYawWarn && radar_imu_yaw * m > 0.0;
    std::snprintf(a, sizeof a,
                  radar_off ? ". Against the IMU's own strapdown the radar lies %+.1f deg about z too: T_I_R is the "
                              "likelier one"
                            : ". Against the IMU's own strapdown the radar lies only %+.1f deg about z: T_I_L is the "
                              "likelier one",
                  radar_imu_yaw * 180.0 / M_PI);
    attribution = a;
  }
  std::snprintf(buf, sizeof buf,
                "warning: the radar's ego-velocity lies %+.1f deg about the IMU's z from the estimated velocity "
                "(median over %zu moving frames; a right calibration reads under 1): the yaws of T_I_R and T_I_L "
                "disagree (the estimated velocity follows the LiDAR's map). Turning T_I_R by %+.1f deg about the "
                "IMU's z (q_xyzw [%.6f, %.6f, %.6f, %.6f]) or T_I_L by %+.1f (q_xyzw [%.6f, %.6f, %.6f, %.6f]) "
                "would align them%s%s%s",
                deg, c.yaw.size(), -deg, q_R.x(), q_R.y(), q_R.z(), q_R.w(), deg, q_L.x(), q_L.y(), q_L.z(), q_L.w(),
                radar_used ? "; where the radar is used the estimate leans towards it: the error may be up to twice "
                             "this (5 deg read as 1.9-3.1 in full)"
                           : "",
                no_horizontal ? "; most of these windows' scans had no horizontal geometry (d = 2 or too few normals), "
                              "so the estimate's heading rested on the radar and the gyro"
                            : "",
                attribution.c_str());
  notes.push_back(buf);
}

void Estimator::Impl::conclude_time_offset() {
  TimeOffsetCheck& c = time_check;
  if (c.done) return;
  c.done = true;
  c.pending = {};
  if (c.detections == 0) return;  // no radar used after start-up: nothing to say
  if (doppler_sign_flipped_warned) {
    // Wrongly signed Doppler fits no lag; its best one would name a meaningless offset.
    notes.push_back("radar time offset check not concluded: the Doppler sign disagrees with the IMU (above)");
    return;
  }
  constexpr std::int64_t kMinDetections = 2000;
  constexpr double kNoteLag = 0.015;  // [s] smaller offsets are not noted
  char buf[480];
  if (c.detections < kMinDetections) {
    std::snprintf(buf, sizeof buf, "radar time offset check: too few Doppler detections to tell (%lld)",
                  static_cast<long long>(c.detections));
    notes.push_back(buf);
    return;
  }
  // Lag k is kTimeLagRange - k kTimeLagStep; sub-grid by the parabola through the best.
  const LagMinimum m = lag_minimum(c.cost, kTimeLagRange, -kTimeLagStep);
  const double lag = m.lag;
  const double n = double(c.detections);
  const double rms_best = std::sqrt(m.best_cost / n), rms_zero = std::sqrt(m.zero_cost / n);
  const LagMinimum::Verdict verdict = m.verdict(kNoteLag);
  if (verdict == LagMinimum::Verdict::kUndecided) {
    std::snprintf(buf, sizeof buf,
                  "radar time offset check undecided: the Doppler fits every shift within +-%.0f ms about "
                  "equally (too little motion?)",
                  1e3 * kTimeLagRange);
  } else if (verdict == LagMinimum::Verdict::kOffset) {
    const bool edge = m.at_edge;
    std::snprintf(buf, sizeof buf,
                  "warning: radar stamps look %.0f ms %s against the IMU%s: the Doppler fits best with the frame "
                  "times shifted by that much (residual RMS %.3f m/s, %.3f as stamped; %lld detections in %lld "
                  "frames); check the radar's time stamping (driver latency, trigger, radar_frame_ms), or set "
                  "the calibration's radar_time_offset_s to %.3f",
                  1e3 * std::abs(lag), lag > 0 ? "late" : "early", edge ? " or more (the search ends there)" : "",
                  rms_best, rms_zero, static_cast<long long>(c.detections), static_cast<long long>(c.frames),
                  calib.radar_time_offset_s + lag);
  } else {
    std::snprintf(buf, sizeof buf,
                  "ok: radar time offset check: the Doppler fits the stamps (best shift %+.1f ms, residual RMS "
                  "%.3f m/s; %lld detections in %lld frames)",
                  1e3 * lag, rms_best, static_cast<long long>(c.detections), static_cast<long long>(c.frames));
  }
  notes.push_back(buf);
}

// DESIGN.md 5 step 2 (a deliberate refinement of the paper): keep a detection when its
// Doppler is within delta_v of v_R predicted on the IMU-propagated spline at the frame's
// own time; RANSAC ego-velocity when no usable prediction exists.
const std::vector<Estimator::Impl::DopplerObs>& Estimator::Impl::filter_radar(
    const std::vector<sensors::RadarFrame>& frames, ScanDiagnostics* diag, std::string* gate_note) {
  const bool use_radar_mode = opt.mode != Mode::kLio;
  // A gate that rejected (nearly) everything for kGateLockout windows in a row while the
  // radar saw plenty (more than 3 in 4 detections: a velocity off along the radar's axis
  // still passes the few detections that look across it, and those agree with the wrong
  // velocity; on the six scenes and the real recording no `full` or `rio` window keeps
  // fewer than a quarter) means the prediction, not the radar, is wrong: re-acquire by RANSAC
  // — only once the Doppler sign check has concluded the sign is right: a flipped sign also
  // empties the gate, and RANSAC on flipped Doppler would carry the estimate backwards (as
  // would RANSAC on a radar whose rotation the check found wrong).
  constexpr int kGateLockout = 3;
  const bool gate_locked = gate_miss_windows >= kGateLockout && sign_check_done && !doppler_sign_flipped_warned &&
                           !radar_rotation_warned;
  std::vector<DopplerObs>& dop = radar_scratch.dop;
  dop.clear();
  radar_scratch.gate_locked = gate_locked;
  radar_scratch.reacquired.clear();
  for (const auto& f : frames) {
    diag->radar_points += int(f.detections.size());
    frontend::RadarFilterResult& fr = radar_scratch.filtered;
    fr.inliers.clear();
    fr.los_R.clear();
    fr.num_invalid = fr.num_outliers = 0;
    if (velocity_prior_ok && traj->contains(f.t) && !gate_locked) {
      frontend::RadarFilterOptions ro;
      ro.delta_v_mps = opt.delta_v_mps;
      const Eigen::Vector3d v_pred = spline::radar_velocity(*traj, f.t, T_I_R);
      if (!sign_check_done) check_doppler_sign(f, v_pred);
      frontend::filterByVelocity(f.detections, v_pred, ro, &fr);
      if (!heading_check.done) check_radar_heading(f, v_pred, fr);
      // In motion a radar of the wrong sign or unit fails the gate: frames that pass 3 in 4
      // detections vouch for it (reset_velocity_to_radar, after a start in motion).
      if (v_pred.norm() > kAlignMinSpeed && f.detections.size() >= std::size_t(4 * opt.min_radar_inliers) &&
          4 * fr.inliers.size() >= 3 * f.detections.size())
        ++radar_gate_verified;
    } else {
      frontend::EgoVelocityOptions eo;
      eo.inlier_threshold_mps = opt.ransac_threshold_mps;
      const frontend::EgoVelocity ev = frontend::ransacEgoVelocity(f.detections, rng, eo);
      diag->radar_ransac = true;
      if (gate_locked && ev.ok && ev.inliers.size() >= std::size_t(opt.min_radar_inliers))
        radar_scratch.reacquired.emplace_back(f.t, ev.v_R);
      if (ev.ok) {
        for (std::size_t j : ev.inliers) {
          Eigen::Vector3d l;
          if (frontend::lineOfSight(f.detections[j], 1e-3, &l)) {
            fr.inliers.push_back(j);
            fr.los_R.push_back(l);
          }
        }
      }
    }
    for (std::size_t k = 0; k < fr.inliers.size(); ++k)
      dop.push_back({f.t, fr.los_R[k], f.detections[fr.inliers[k]].doppler});
  }
  diag->radar_inliers = int(dop.size());
  counters.radar_frames_used += std::int64_t(frames.size());
  if (gate_locked) {
    *gate_note = "radar gate rejected " + std::to_string(gate_miss_windows) +
                 " windows in a row: re-acquired by RANSAC";
    gate_miss_windows = 0;
  } else if (!diag->radar_ransac && use_radar_mode &&
             diag->radar_points >= 4 * opt.min_radar_inliers &&
             4 * int(dop.size()) < diag->radar_points) {
    ++gate_miss_windows;
  } else {
    gate_miss_windows = 0;
  }
  return dop;
}

}  // namespace trail::estimator
