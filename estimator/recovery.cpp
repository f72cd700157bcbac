// IMU faults. The spike screen (Options::accel_spike_mps2, gyro_spike_rads): readings far
// from the solved motion are held at it before the window's spline is extended (screen_imu;
// called from run_window first); the vertical velocity prior of an accelerometer bridge, held
// readings or an IMU gap (update_bridge). Recovery from a lost velocity (Options::velocity_reset_mps):
// after the radar's gate has locked out and RANSAC re-acquired it far from the estimate, the
// window starts again from the radar (reset_velocity_to_radar), keeping the prior's rotation
// and gyro bias (reduce_prior_to_rotation). Called from run_window after the radar filter.
#include <Eigen/Geometry>
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "estimator/estimator_impl.hpp"
#include "spline/residuals.hpp"

namespace trail::estimator {

using namespace detail;

bool Estimator::Impl::record_held(const SpikeCount& s) {
  if (s.accel == 0 && s.gyro == 0) return false;
  if (s.accel > 0) {
    if (counters.accel_held == 0) held_note.first_accel_t = s.accel_t;
    counters.accel_held += s.accel;
    held_note.accel_max = std::max(held_note.accel_max, s.accel_dev);
  }
  if (s.gyro > 0) {
    if (counters.gyro_held == 0) held_note.first_gyro_t = s.gyro_t;
    counters.gyro_held += s.gyro;
    held_note.gyro_max = std::max(held_note.gyro_max, s.gyro_dev);
  }
  ++held_note.windows;
  return true;
}

// A gyro scale fault at walking rates keeps the readings near their median; it shows as a
// spread some times that of the readings before (Options::gyro_scale_spread_rads). Once seen,
// the fault lasts while the spread stays over kScaleSpreadHold times the spread from before it
// (the readings held before a window would not tell a lasting fault from motion).
bool Estimator::Impl::gyro_scale_fault(double t_a, double t_b, ScanDiagnostics* diag) {
  if (!(opt.gyro_scale_spread_rads > 0.0 && opt.gyro_spike_rads > 0.0)) return false;
  const double spread = gyro_spread(imu, t_a, t_b, &screen_scratch);
  diag->gyro_spread = std::max(spread, 0.0);
  if (gyro_scale_open) {
    gyro_scale_open = spread > kScaleSpreadHold * gyro_scale_base;
  } else {
    const double before = gyro_spread(imu, t_a - kGapMeanSpan_s, t_a, &screen_scratch);
    gyro_scale_open = spread > opt.gyro_scale_spread_rads && before >= 0.0 && spread > kScaleSpreadRatio * before;
    if (gyro_scale_open) gyro_scale_base = before;
  }
  return gyro_scale_open;
}

void Estimator::Impl::screen_imu(double t_a, double t_b, ScanDiagnostics* diag) {
  // What the solved motion reads at t_a, in the IMU frame: specific force and rate (biases in).
  const Matrix3d R_a = traj->rot.rotation(t_a);
  const Vector3d f_ref = R_a.transpose() * (traj->pos.acceleration(t_a) - g_W) + ba;
  const Vector3d w_ref = traj->rot.angular_velocity(t_a) + bg;
  // A spike is a reading far from the window's median reading, and holds only itself: the
  // gait moves the readings through a window by up to ~70 m/s^2 from what the motion read at
  // its start (a foot impact, the gait's 10-20 Hz), but by half that from their median. The
  // sensor itself is suspect, and all of its readings in the window are held, when over a
  // quarter of them are spikes (a scale fault while the median reads little), or when their
  // median is that far from the mean reading of the span before the window, as long as it (a
  // fault that scales or offsets the readings, or spikes in over half of them): from window
  // to window the gait moves that mean by under 10 m/s^2, against up to 30 between the median
  // and the solved motion at t_a. Held readings take the solved motion's values; the
  // propagation and every later reader see them, the next window's check too.
  Vector3d acc_med, gyro_med, acc_before, gyro_before;
  if (!median_reading(imu, t_a, t_b, &acc_med, &gyro_med, &screen_scratch)) {
    acc_med = f_ref;  // too few readings for a median: judged against the solved motion
    gyro_med = w_ref;
  }
  if (!mean_reading(imu, t_a - (t_b - t_a), t_a, &acc_before, &gyro_before)) {
    acc_before = f_ref;  // no readings before (an IMU gap): the solved motion
    gyro_before = w_ref;
  }
  const double acc_off = (acc_med - acc_before).norm(), gyro_off = (gyro_med - gyro_before).norm();
  const bool gyro_scaled = gyro_scale_fault(t_a, t_b, diag);
  SpikeCount s = hold_readings(&imu, t_a, t_b, {acc_med, f_ref, opt.accel_spike_mps2, acc_off > opt.accel_spike_mps2},
                               {gyro_med, w_ref, opt.gyro_spike_rads, gyro_off > opt.gyro_spike_rads || gyro_scaled},
                               true, &imu_held);
  s.accel_dev = std::max(s.accel_dev, acc_off);
  s.gyro_dev = std::max(s.gyro_dev, gyro_off);
  diag->accel_dev_max = s.accel_dev;
  diag->gyro_dev_max = s.gyro_dev;
  diag->accel_held = s.accel;
  diag->gyro_held = s.gyro;
  if (!record_held(s)) return;
  char buf[240];
  std::string text;
  if (s.accel > 0) {
    std::snprintf(buf, sizeof buf, "accelerometer held (%d of %d readings, up to %.0f m/s^2 off)",
                  s.accel, s.readings, s.accel_dev);
    text = buf;
  }
  if (s.gyro > 0) {
    if (gyro_scaled)
      std::snprintf(buf, sizeof buf, "gyro held (%d of %d readings, spread %.2f rad/s: a scale fault?)", s.gyro,
                    s.readings, diag->gyro_spread);
    else
      std::snprintf(buf, sizeof buf, "gyro held (%d of %d readings, up to %.1f rad/s off)", s.gyro, s.readings,
                    s.gyro_dev);
    text += (text.empty() ? "" : "; ") + std::string(buf);
  }
  prepend_message(&diag->message, text);
}

// The vertical velocity an accelerometer bridge holds to (Options::imu_gap_velocity_sigma): the
// mean of the solved motion's over the kGapMeanSpan_s before the first bridged window, kept
// while the bridge lasts. Taken afresh each window it followed the Doppler's own drift in what
// the radar barely sees, and `rio` drifted more than with no velocity prior at all; holding all
// three axes held a world velocity through the tunnel's bends (x10 accelerometer from 8 s to
// the end: 14 m instead of 4). A velocity reset's window re-seeds the velocity from the radar:
// no prior from before it.
void Estimator::Impl::update_bridge(const WindowInputs& w, bool restart) {
  const bool bridged = !w.gaps.empty() || std::any_of(w.held.begin(), w.held.end(), [](std::uint8_t h) {
    return (h & kAccelHeld) != 0;
  });
  if (!bridged || restart) bridge_open = false;
  if (bridged && !restart && !bridge_open && opt.imu_gap_velocity_sigma > 0.0 &&
      w.t_a - kGapMeanSpan_s >= traj->pos.t_min()) {
    constexpr int kSteps = 50;
    bridge_vz = 0.0;
    for (int i = 0; i < kSteps; ++i)
      bridge_vz += traj->pos.velocity(w.t_a - kGapMeanSpan_s * (double(i) + 0.5) / kSteps).z();
    bridge_vz /= double(kSteps);
    bridge_open = true;
    bridge_t0 = w.t_a;
  }
}

// The position control points and b_a, which a fault corrupts, marginalised out of the
// prior; false (and the prior dropped) when nothing is left or the marginalisation fails.
bool Estimator::Impl::reduce_prior_to_rotation() {
  bool partial = false;
  if (!prior.empty()) {
    solver::Problem& Q = problems[kNominalProblem];
    Q.clear();
    prior.add_view_to(Q);  // block i of the prior is block id i of Q
    bool aligned = Q.num_blocks() == prior.blocks().size() && prior_tags.size() == prior.blocks().size();
    for (std::size_t i = 0; aligned && i < prior.blocks().size(); ++i)
      aligned = Q.block_data(solver::BlockId(i)) == prior.blocks()[i].data;
    std::vector<solver::BlockId> drop;
    std::vector<BlockTag> kept;
    for (std::size_t i = 0; aligned && i < prior_tags.size(); ++i) {
      if (prior_tags[i].kind == BlockTag::kPos || prior_tags[i].kind == BlockTag::kBa)
        drop.push_back(solver::BlockId(i));
      else
        kept.push_back(prior_tags[i]);
    }
    solver::MarginalizationResult mr;
    if (aligned) marginalizer.run(Q, drop, {}, &mr, nullptr, &prior);  // reads Q in full, then writes prior
    partial = aligned && mr.ok && !prior.empty() && prior.blocks().size() == kept.size();
    if (partial) prior_tags = kept;
  }
  if (!partial) {
    prior.clear();
    prior_tags.clear();
  }
  return partial;
}

// Recovery from a lost velocity. An IMU fault (a shock, a saturated or mis-scaled
// accelerometer) can carry the estimate's velocity metres per second away within a window;
// the gate then rejects every detection, the map no longer matches, and the robust Doppler
// loss gives the re-acquired radar no pull at that distance: the estimate follows the IMU off
// for good (tunnel, accelerometer x10 for 1 s: 1.6 km ATE over 62 s). When the re-acquired
// ego-velocity disagrees with the estimate by more than velocity_reset_mps, the window starts
// again from the radar: the position control points from the window's first segment on move
// to a constant velocity, the radar's rotated into the world with the window's rotation (the
// gyro's: a shock rarely corrupts it), the prior keeps only its rotation and b_g, and the
// window anchors p(t_a) and yaw. p(t_a) is the checkpoint's position (the end of the last
// window that fused its sensors with most radar detections in the gate) carried on at the mean
// of its velocity and the radar's, when the checkpoint is at most kCheckpointAge_s old (a fault
// of a second, its lockouts and resets), or else the last reset's (a lasting fault: the resets
// then chain into a radar odometry); otherwise the drifted p(t_a) stays. The local map, which
// the drifted windows have filled, restarts with the scans.
bool Estimator::Impl::reset_velocity_to_radar(double t_a, ScanDiagnostics* diag) {
  if (!(opt.velocity_reset_mps > 0.0) || !radar_scratch.gate_locked || radar_scratch.reacquired.empty()) return false;
  // Only a radar the checks found right in sign and scale (a km/h Doppler also locks the
  // gate out, and its RANSAC fit is 3.6x the truth), or, after a start in motion (no sign
  // check), one whose frames passed the gate in motion kResetVerifiedFrames times.
  const bool vouched = doppler_sign_agreed || radar_gate_verified >= kResetVerifiedFrames;
  // Nor a radar whose velocity the sign check found turned (a rotation error: at speed its
  // fit parts from the estimate by more than the threshold without any fault).
  if (!vouched || doppler_scale_warned || radar_rotation_warned || radar_angle_warned) return false;
  std::vector<double> off;
  Vector3d v_sum = Vector3d::Zero();
  for (const auto& [t, v_R] : radar_scratch.reacquired) {
    if (!traj->contains(t)) continue;
    off.push_back((v_R - spline::radar_velocity(*traj, t, T_I_R)).norm());
    // v_R = R_R_I (R_W_I^T v_W + omega x t_I_R), solved for v_W.
    const Matrix3d R_W_I = traj->rot.rotation(t);
    const Vector3d omega = traj->rot.angular_velocity(t);
    v_sum += R_W_I * (T_I_R.R * v_R - omega.cross(T_I_R.t));
  }
  if (off.empty()) return false;
  const double disagreement = upper_median(off);
  if (!(disagreement > opt.velocity_reset_mps)) return false;
  const Vector3d v_W = v_sum / double(off.size());
  auto recent = [&](const Checkpoint& c) { return c.valid && t_a >= c.t && t_a - c.t <= kCheckpointAge_s; };
  const bool from_checkpoint = recent(checkpoint) || recent(reset_checkpoint);
  const Checkpoint& from = recent(checkpoint) ? checkpoint : reset_checkpoint;
  const Vector3d p_now = traj->pos.position(t_a);
  // From the checkpoint at the mean of its velocity and the radar's (exact under a constant
  // acceleration).
  const Vector3d p_a = from_checkpoint ? Vector3d(from.p + 0.5 * (from.v + v_W) * (t_a - from.t)) : p_now;
  const double from_t = from.t;
  const std::size_t i0 = std::size_t(std::max(0, traj->pos.segment(t_a).s));
  // Control point i sits at t_{i-1} (extend_spline): a line through them is the spline's.
  for (std::size_t i = i0; i < traj->size(); ++i)
    traj->pos.cp(i) = v_W * (traj->t0() + (double(i) - 1.0) * traj->dt() - t_a);
  const Vector3d shift = p_a - traj->pos.position(t_a);
  for (std::size_t i = i0; i < traj->size(); ++i) traj->pos.cp(i) += shift;
  for (std::size_t k = 0; k < new_cp_p.size(); ++k)
    if (new_cp_lo + k >= i0 && new_cp_lo + k < traj->size()) new_cp_p[k] = traj->pos.cp(new_cp_lo + k);
  // The prior keeps the rotation and b_g (the gyro was not at fault; in `rio` nothing else
  // holds the heading); the window anchors p(t_a) instead of the prior's positions.
  const bool partial = reduce_prior_to_rotation();
  need_reanchor = !partial;
  reanchor_position = partial;
  // A lasting fault leaves no fused window: the next reset chains from this one (its start
  // and the radar's velocity; the window's end still carries the faulty IMU).
  reset_checkpoint = {true, t_a, p_a, v_W};
  const bool map_restarted = !map.empty();
  map.clear();
  gate_miss_windows = 0;
  ++counters.velocity_resets;
  if (counters.velocity_resets == 1) first_reset_t = diag->t;
  last_reset_t = diag->t;
  char buf[320];
  if (from_checkpoint)
    std::snprintf(buf, sizeof buf,
                  "velocity reset to the radar's [%.2f %.2f %.2f] m/s (world; the estimate's was %.2f m/s off), "
                  "position from t = %.2f s (moved %.2f m)%s",
                  v_W.x(), v_W.y(), v_W.z(), disagreement, from_t, (p_a - p_now).norm(),
                  map_restarted ? "; local map restarted" : "");
  else
    std::snprintf(buf, sizeof buf,
                  "velocity reset to the radar's [%.2f %.2f %.2f] m/s (world; the estimate's was %.2f m/s off)%s",
                  v_W.x(), v_W.y(), v_W.z(), disagreement, map_restarted ? "; local map restarted" : "");
  prepend_message(&diag->message, buf);
  return true;
}

}  // namespace trail::estimator
