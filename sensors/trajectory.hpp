#pragma once
// Analytic ground-truth trajectory of the simulator (DESIGN.md section 8). Eigen only — it
// deliberately shares no code with spline/.
//
// p(t) = c(s(t)) + E(t) g(t),   s(t) = v h(t),   h'(t) = E(t)
//   c(s): the scene's closed waypoint polygon smoothed to a truncated Fourier series
//         (C-infinity, periodic in arc length s);
//   E(t): speed envelope built from the C-infinity smoothstep S(x) = f(x)/(f(x)+f(1-x)),
//         f(x) = exp(-1/x): exactly 0 during the start standstill and the end standstill,
//         1 while walking; h is its integral (tabulated to ~1e-15);
//   g(t): gait — harmonics 2..20 Hz of the step frequency plus Gaussian foot-impact bumps
//         (sigma ~12 ms) on height, roll, pitch and yaw.
// R_W_I(t) = Rz(yaw) Ry(pitch) Rx(roll), yaw = heading of c'(s) + gait. Position, velocity,
// acceleration and body rate are all analytic.
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "sensors/scene.hpp"
#include "sensors/types.hpp"

namespace trail::sensors {

/// Everything the sensors need from the truth at one instant.
struct TrajectoryState {
  double t = 0.0;
  Eigen::Matrix3d R_W_I = Eigen::Matrix3d::Identity();
  Eigen::Vector3d p_W = Eigen::Vector3d::Zero();      ///< [m]
  Eigen::Vector3d v_W = Eigen::Vector3d::Zero();      ///< p' [m/s]
  Eigen::Vector3d a_W = Eigen::Vector3d::Zero();      ///< p'' [m/s^2]
  Eigen::Vector3d omega_I = Eigen::Vector3d::Zero();  ///< body rate [rad/s], R^T R' = [omega]x
};

struct TrajectoryOptions {
  double standstill_s = 2.0;      ///< [s] still at the start (>= 1 s required by start-up)
  double end_standstill_s = 1.0;  ///< [s] still at the end
  double ramp_s = 2.0;            ///< [s] speed ramp up/down length
  double step_hz = 2.0;           ///< [Hz] gait fundamental (step frequency), its mean
  /// RMS relative variation of the step frequency about step_hz: a seeded sum of slow
  /// (3-20 s) sinusoids, as a walker's cadence wanders. 0 locks the gait at step_hz; with the
  /// radar and LiDAR at 10 Hz a locked 2 Hz gait puts its 10 and 20 Hz harmonics at the same
  /// phase in every radar frame, which biases the frames' mean velocity by a few cm/s.
  double step_hz_variation = 0.03;
  int gait_harmonics = 10;        ///< harmonics k = 1..n of step_hz (2..20 Hz)
  double bob_m = 0.012;           ///< [m] height oscillation, first harmonic
  double sway_m = 0.004;          ///< [m] horizontal vibration, first harmonic
  double roll_deg = 1.5;          ///< [deg] first harmonic
  double pitch_deg = 1.0;         ///< [deg]
  double yaw_deg = 1.0;           ///< [deg]
  double impact_m = 0.002;        ///< [m] foot-impact height bump
  double impact_deg = 0.3;        ///< [deg] foot-impact pitch/roll bump
  double impact_sigma_s = 0.012;  ///< [s] width of an impact

  /// These options with every gait amplitude zero: the path alone, as a wheeled platform
  /// would drive it. The estimator's 0.02 s spline can represent such a trajectory almost
  /// exactly, which the gait's 2-20 Hz content deliberately prevents.
  TrajectoryOptions without_gait() const {
    TrajectoryOptions t = *this;
    t.bob_m = t.sway_m = t.roll_deg = t.pitch_deg = t.yaw_deg = 0.0;
    t.impact_m = t.impact_deg = 0.0;
    return t;
  }
  bool has_gait() const {
    return bob_m != 0.0 || sway_m != 0.0 || roll_deg != 0.0 || pitch_deg != 0.0 || yaw_deg != 0.0 ||
           impact_m != 0.0 || impact_deg != 0.0;
  }
};

class Trajectory {
 public:
  /// duration_s: total length including both standstills. The walking speed is adjusted
  /// (within ~25 % of path.speed_mps) so that a whole number of laps ends back at the
  /// start; a sequence too short for one lap walks part of it at the nominal speed.
  Trajectory(const PathSpec& path, double duration_s, std::uint64_t seed,
             const TrajectoryOptions& options = TrajectoryOptions());

  TrajectoryState state(double t) const;
  Transform pose(double t) const;  ///< T_W_I(t)

  double duration() const { return duration_; }
  double speed_mps() const { return speed_; }
  double loop_length_m() const { return loop_length_; }
  int laps() const { return laps_; }
  double walk_start_s() const { return t_a_; }
  /// Time after which the robot is still again.
  double walk_end_s() const { return t_b_ + ramp_; }

  /// C-infinity smoothstep and its first two derivatives (exposed for tests).
  static void smoothstep(double x, double* s, double* ds, double* dds);

 private:
  struct Harmonic {
    double amp, freq_hz, phase;
  };
  struct Channel {
    std::vector<Harmonic> harmonics;
    double impact_amp = 0.0;        // Gaussian bump amplitude
    bool alternate = false;         // impact sign alternates left/right foot
  };
  void curve(double s, Eigen::Vector3d* c, Eigen::Vector3d* dc, Eigen::Vector3d* ddc) const;
  void envelope(double t, double* e, double* de, double* dde, double* h) const;
  double ramp_integral(double x) const;  // G(x) = int_0^x S
  struct Modulation {
    double cycles, rate, phase;  // cycles * sin(rate t + phase), rate [rad/s]
  };
  /// The gait's phase in cycles minus step_hz t, and its first two time derivatives.
  void phase_offset(double t, double* m, double* dm, double* ddm) const;
  void channel(const Channel& ch, double t, double m, double dm, double ddm, double* v, double* dv,
               double* ddv) const;
  double impact_time(std::int64_t k) const;

  TrajectoryOptions opt_;
  std::uint64_t seed_;
  double duration_ = 0.0, speed_ = 1.0, loop_length_ = 0.0;
  int laps_ = 0;
  double t_a_ = 0.0, t_b_ = 0.0, ramp_ = 1.0;
  Eigen::Vector3d a0_ = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> fa_, fb_;  // Fourier cos/sin coefficients, k = 1..K
  std::vector<double> g_table_;           // G at x = i / N
  Channel ch_[6];                         // x, y, z, roll, pitch, yaw
  std::vector<Modulation> cadence_;       // empty: a gait locked at step_hz
  double m_a_ = 0.0;                      // phase_offset at t_a_
  std::vector<double> impact_t_;          // impact k at gait cycle k + 0.25 after t_a_ (no jitter)
};

}  // namespace trail::sensors
