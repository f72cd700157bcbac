#pragma once
// Private state of Estimator (internal to trail_estimator; not installed).
#include <array>
#include <chrono>
#include <deque>
#include <limits>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "estimator/estimator.hpp"
#include "estimator/window_steps.hpp"
#include "frontend/frontend.hpp"
#include "solver/marginalization.hpp"
#include "solver/solver.hpp"
#include "spline/spline.hpp"

namespace trail::estimator {

using Eigen::Matrix3d;
using Eigen::Vector3d;

namespace detail {

inline double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}
using Clock = std::chrono::steady_clock;

inline bool finite(const Vector3d& v) { return v.allFinite(); }

inline frontend::Mode weighting_mode(Mode m) {
  switch (m) {
    case Mode::kLio: return frontend::Mode::lio;
    case Mode::kFixed: return frontend::Mode::fixed;
    case Mode::kAlpha: return frontend::Mode::alpha;
    case Mode::kGamma: return frontend::Mode::gamma;
    case Mode::kFull: return frontend::Mode::full;
    case Mode::kRio: return frontend::Mode::fixed;
  }
  return frontend::Mode::fixed;
}

/// Identity of a kept prior block, so the prior survives control-point reallocation and the
/// hand-over b_k -> b_{k-1}.
struct BlockTag {
  enum Kind { kRot, kPos, kBg, kBa } kind;
  int index = 0;
};

/// IMU gap pseudo-sample of a window: the motion prior p'' ~ 0 and omega ~ the mean gyro
/// reading of the kGapMeanSpan_s before the gap (window_steps.hpp).
struct GapSample {
  double t;
  Eigen::Vector3d gyro;
};

/// The window's IMU samples, half-open [t_a, t_b), and the pseudo-samples that bridge its
/// gaps: samples farther apart than imu_gap_s (counting the samples just outside the
/// window) get one every 10 ms, otherwise those control points are free along any
/// direction LiDAR and radar leave weak.
struct ImuWindow {
  std::vector<const sensors::ImuSample*> samples;
  std::vector<GapSample> gaps;
  double gap_total_s = 0.0;  ///< length of the window covered by gaps
  std::vector<const sensors::ImuSample*> sequence;  ///< working list: samples and the one before
};
}  // namespace detail
struct Estimator::Impl {
  Options opt;
  sensors::Calibration calib;
  spline::Extrinsic T_I_L, T_I_R;
  Matrix3d R_L_R;
  Vector3d g_W;
  WindowWeights weights;

  std::deque<sensors::ImuSample> imu;
  std::deque<sensors::RadarFrame> radar;
  std::deque<sensors::LidarScan> scans;
  double last_imu_t = -std::numeric_limits<double>::infinity();
  /// [s] an IMU sample this close before a window end covers it (timestamp rounding).
  static constexpr double kImuCoverTolerance_s = 1e-6;
  double last_radar_t = -std::numeric_limits<double>::infinity();
  double first_imu_t = std::numeric_limits<double>::quiet_NaN();   ///< the first accepted sample's
  double first_scan_t = std::numeric_limits<double>::quiet_NaN();  ///< the first accepted scan's end
  double first_radar_t = std::numeric_limits<double>::quiet_NaN();  ///< the first accepted frame's
  bool radar_clock_warned = false;  ///< finish() has noted that no radar frame was ever used
  bool lidar_clock_warned = false;  ///< finish() has noted that no scan was ever processed
  /// More scans than this waiting for IMU coverage: noted once (10 s at 10 Hz).
  static constexpr std::size_t kPendingScansWarn = 100;
  bool pending_scans_warned = false;
  double last_scan_t = -std::numeric_limits<double>::infinity();

  bool initialised = false;
  double t_prev_end = 0.0;
  std::unique_ptr<spline::SplitSpline> traj;
  Vector3d bg = Vector3d::Zero(), ba = Vector3d::Zero();
  Vector3d bg_prev = Vector3d::Zero(), ba_prev = Vector3d::Zero();
  /// Control points first initialised (IMU-propagated) by this window's extension, with
  /// their initial values: each gets one weak prior to that value (Options::new_cp_sigma_*).
  std::size_t new_cp_lo = 0;
  double traj_window_t_a = 0.0;  ///< t_a of the window being solved (cache range)
  std::vector<Matrix3d> new_cp_R;
  std::vector<Vector3d> new_cp_p;
  /// extend_spline's and rebind_prior's working lists, kept across windows.
  struct ExtendScratch {
    std::vector<double> times;
    std::vector<NavState> states;
    std::vector<double*> prior_data;
  } extend_scratch;
  /// The window's problems hold it by reference (PriorFactor::add_view_to); the
  /// marginalisation rewrites it in place once it has read the problem.
  solver::PriorFactor prior;
  solver::Marginalizer marginalizer;  ///< its working memory, reused window to window
  /// The window's problems, cleared rather than freed so that their memory is reused: one
  /// for RI initialisation and then each joint round in turn (a problem is only needed until
  /// the next one is built: every round built is solved and becomes the last), one for the
  /// nominal-prior problem of marginalize_doppler_nominal. One shared problem keeps the
  /// window's working set as small as fresh allocations did. Contents are meaningless
  /// outside run_window.
  enum ProblemSlot { kWindowProblem = 0, kNominalProblem = 1, kNumProblems = 2 };
  std::array<solver::Problem, kNumProblems> problems;
  std::vector<detail::BlockTag> prior_tags;
  bool need_reanchor = false;
  /// The prior lost its position and b_a (a velocity reset): anchor p(t_a) and yaw, prior b_a.
  bool reanchor_position = false;
  bool velocity_prior_ok = false;
  frontend::LocalMap map;
  solver::Solver solver;
  // Per-window scratch kept between windows (a 20k-point scan otherwise pays for fresh pages
  // on every call); contents are meaningless outside run_window.
  frontend::ScanPreprocessor preprocessor;
  frontend::VoxelSelector residual_selector;
  frontend::ScanNormalEstimator normal_estimator;
  std::vector<Eigen::Vector3d> map_update_W;  ///< the map update's world points
  std::vector<Eigen::Vector3f> normal_support_L;  ///< diagnose_scan's deskewed support points
  // Deskew tables: the diagnosis (beside the association), the residual points, the map
  // update (beside the marginalisation): one each, as they may run at once.
  PoseTable deskew_poses, residual_poses, map_poses;
  WorkerArena workers;  ///< Options::num_threads: preprocessing beside RI init, normals
  std::mt19937_64 rng{0x7a11u};
  /// Doppler sign check (DESIGN.md 8 / issue: radar alone cannot tell the sign): its own
  /// random stream, so that the check never changes the filter's RANSAC draws.
  std::mt19937_64 sign_rng{0x51a7u};
  bool sign_check_done = false;
  bool doppler_sign_flipped_warned = false;
  bool radar_rotation_warned = false;  ///< the sign check found the radar's velocity turned > 45 deg
  bool doppler_sign_agreed = false;   ///< the sign check's verdict was "agrees"
  bool doppler_scale_warned = false;  ///< it found the Doppler's magnitudes off (a unit?)
  bool radar_angle_warned = false;    ///< it found the radar's velocity turned > kRadarAngleWarn
  std::int64_t radar_gate_verified = 0;  ///< moving frames whose gate kept 3 in 4 detections
  static constexpr std::int64_t kResetVerifiedFrames = 50;
  int gate_miss_windows = 0;  ///< consecutive windows whose velocity gate rejected 3 in 4 or more
  int gamma_ceiling_windows = 0;  ///< consecutive windows with gamma applied >= 0.5 / sphericity_floor
  bool gamma_ceiling_warned = false;
  bool lidar_time_warned = false;  ///< note_lidar_point_times has written its note
  bool lidar_range_warned = false;  ///< note_lidar_point_ranges has written its note
  // Its own strapdown from the standstill (v = 0, the spline's rotation and the biases then,
  // the gyro after): the estimate itself could follow a wrongly signed radar.
  double sign_t0 = 0.0, sign_t = 0.0;
  Vector3d sign_v_W = Vector3d::Zero();
  Matrix3d sign_R_W = Matrix3d::Identity();
  Vector3d sign_bg = Vector3d::Zero(), sign_ba = Vector3d::Zero();  ///< biases at the restart
  /// The current standstill's accelerometer: sum and count of its samples (cleared by each
  /// moving frame). The strapdown's b_a makes it read zero acceleration there.
  Vector3d sign_still_acc = Vector3d::Zero();
  std::int64_t sign_still_n = 0;
  /// Per decided sign-check frame, |v_fit . v| / |v|^2 with v the spline's radar velocity: the Doppler's scale.
  std::vector<double> sign_scale;
  /// A median scale beyond this factor (either way) is noted as a unit or scale error.
  static constexpr double kDopplerScaleWarn = 1.5;
  /// Per moving sign-check frame, the angle [rad] between v_fit and the spline's radar
  /// velocity: a wrong extrinsic rotation turns one against the other.
  std::vector<double> sign_angle;
  /// A median angle between these is noted as a wrong radar rotation [rad] (beyond the
  /// second, a flipped sign); beyond the third the sign votes and the scale are void. The
  /// first in the modes that use the LiDAR, whose map the estimated velocity follows; in `rio`
  /// it is the Doppler's own fit through the spline, which follows the gait less closely.
  /// Right rotations (six scenes x seeds 1-3 and each with --miscal): full 2.7-7.6 deg, lio
  /// 2.9-8.2, rio 5.1-11.8.
  static constexpr double kRadarAngleWarn = 10.0 * M_PI / 180.0;
  static constexpr double kRadarAngleWarnRio = 15.0 * M_PI / 180.0;
  static constexpr double kRadarFlipAngle = 150.0 * M_PI / 180.0;
  static constexpr double kRadarVotesVoidAngle = 45.0 * M_PI / 180.0;
  void check_doppler_sign(const sensors::RadarFrame& f, const Vector3d& v_spline_R);
  /// The sign check's notes (once): after kSignVotes decided frames, at the horizon, or from
  /// finish() when moving frames were seen (a radar turned ~90 deg leaves every frame undecided).
  void conclude_doppler_sign();
  static constexpr std::int64_t kSignVotes = 20;
  /// Radar-IMU alignment (radar_step.cpp, from the sign check's frames): per frame within
  /// kAlignHorizon of the onset of motion, the small rotation (IMU frame) from the strapdown's
  /// velocity to the radar's fitted one; its medians about z and y once the sign check ends.
  std::vector<Vector3d> sign_turn_I;
  /// The same frames' elevation [rad] of the strapdown's velocity in the radar frame, and the
  /// fitted velocity's minus it: the Doppler's elevation noise only draws the fitted velocity
  /// towards the radar's boresight plane (errors in variables), a wrong pitch also away from it.
  std::vector<double> sign_elev_imu, sign_elev_diff;
  static constexpr double kAlignHorizon = 3.0;     ///< [s]
  static constexpr double kAlignMinSpeed = 0.5;    ///< [m/s]
  static constexpr std::size_t kAlignMinFrames = 10;
  static constexpr double kAlignYawWarn = 3.0 * M_PI / 180.0;
  static constexpr double kAlignPitchMargin = 3.0 * M_PI / 180.0;  ///< see conclude_radar_alignment
  bool radar_imu_known = false;
  double radar_imu_yaw = 0.0, radar_imu_pitch = 0.0;  ///< [rad]
  void conclude_radar_alignment();
  /// Radar heading check (radar_step.cpp), in the modes that use the LiDAR: per moving frame the
  /// signed angle about the IMU's z from the spline's velocity to the radar's ego-velocity
  /// (fitted to the detections the velocity gate kept), both brought to the IMU frame through
  /// T_I_R. The estimated velocity follows the LiDAR's map, so a median away from zero is a
  /// yaw disagreement between T_I_R and T_I_L, which the 3-d angle of the sign check (the
  /// Doppler's elevation noise: 2.7-5.9 deg with the right rotation) cannot resolve below 10
  /// deg.
  struct HeadingCheck {
    std::vector<double> yaw;  ///< [rad] per frame
    int no_horizontal = 0;    ///< of those frames, after a window without horizontal geometry
    bool done = false;
  } heading_check;
  static constexpr std::size_t kHeadingFrames = 100;
  static constexpr double kHeadingWarn = 1.5 * M_PI / 180.0;
  /// The previous window's scan had no horizontal geometry: both horizontal directions weak
  /// (d = 2) or too few normals to tell (the radar step runs before the diagnosis).
  bool last_window_no_horizontal = true;
  void check_radar_heading(const sensors::RadarFrame& f, const Vector3d& v_spline_R,
                           const frontend::RadarFilterResult& gated);
  /// Writes the check's note (once; finish() calls it if the frames did not run out).
  void conclude_radar_heading();
  /// A detection kept by the radar filter: its frame's time, LOS (radar frame), Doppler.
  struct DopplerObs {
    double t;
    Vector3d l_R;
    double doppler;
  };
  /// Radar-IMU time offset check (radar_step.cpp): the Doppler of the first kTimeCheckFrames
  /// radar frames after start-up against the solved spline's radar velocity with the frame
  /// times shifted by each lag in +-kTimeLagRange; a clearly lower residual away from zero
  /// shift is noted. Each frame is evaluated once the spline around it is final.
  struct TimeOffsetCheck {
    std::vector<DopplerObs> pending;  ///< detections waiting for their spline, from `head`
    std::size_t head = 0;
    std::vector<double> cost;         ///< per lag: sum of min(r^2, delta_v^2)
    std::vector<Vector3d> v_lag;      ///< one frame's radar velocity per lag
    std::int64_t frames = 0, detections = 0;
    bool done = false;
  } time_check;
  static constexpr double kTimeLagRange = 0.25;  ///< [s] shifts searched, either way
  static constexpr double kTimeLagStep = 0.005;  ///< [s]
  static constexpr std::int64_t kTimeCheckFrames = 300;
  /// Queues a solved window's detections and evaluates those whose spline is final (t_b:
  /// the window end).
  void check_time_offset(const std::vector<DopplerObs>& dop, double t_b);
  /// Writes the check's note (once; finish() calls it if the frames did not run out).
  void conclude_time_offset();
  /// LiDAR tilt check (lidar_step.cpp): in the first scans, the ground's normal (the scan
  /// normals about the IMU's vertical, mapped into the LiDAR frame through T_I_L) against that
  /// vertical. A T_I_L whose roll or pitch is wrong tilts the ground by the error; the map
  /// then lies tilted against gravity and every window fits a compromise. Yaw about the
  /// vertical is invisible to it.
  struct LidarTiltCheck {
    /// Per scan with level surfaces: the rotation vector taking their normal to the vertical
    /// (LiDAR frame).
    std::vector<Vector3d> turn_L;
    int scans = 0;                 ///< scans looked at
    bool done = false;
    bool ready() const { return !done && (int(turn_L.size()) >= kTiltScans || scans >= kTiltMaxScans); }
  } tilt_check;
  static constexpr int kTiltScans = 30;      ///< scans with level surfaces before the verdict
  static constexpr int kTiltMaxScans = 100;  ///< scans looked at before giving up
  static constexpr double kTiltWarn = 2.0 * M_PI / 180.0;  ///< a median tilt beyond this is noted [rad]
  /// One diagnosed scan's normals (LiDAR frame at t_b, R_b = R_W_I(t_b)) into the check
  /// (it may run on a worker: it writes no note; run_window concludes once ready()).
  void check_lidar_tilt(const std::vector<Vector3d>& normals_L, const Matrix3d& R_b);
  /// Writes the check's note (once; finish() calls it if the scans did not run out).
  void conclude_lidar_tilt();
  /// What the residuals shared by a window's solves are built from (all views).
  struct WindowInputs {
    double t_a, t_b;
    bool first;
    const std::vector<const sensors::ImuSample*>& imu;
    const std::vector<std::uint8_t>& held;  ///< per imu sample (kAccelHeld | kGyroHeld), or empty
    const std::vector<detail::GapSample>& gaps;
    const std::vector<DopplerObs>& dop;
    bool radar_on;
  };
  /// The accelerometer bridge (Options::imu_gap_velocity_sigma) for window w: when its
  /// accelerometer is bridged (held readings, gaps) and no bridge is open, the mean vertical
  /// world velocity the solved motion had over the kGapMeanSpan_s before t_a, kept while the
  /// bridge lasts; restart (the first window, a velocity reset) or no bridge: none.
  void update_bridge(const WindowInputs& w, bool restart);
  double bridge_vz = 0.0;
  bool bridge_open = false;
  double bridge_t0 = 0.0;  ///< the first bridged window's t_a
  /// Step 4's degeneracy diagnosis of the preprocessed scan; *ms_normals: its time.
  frontend::Degeneracy diagnose_scan(const std::vector<sensors::LidarPoint>& base, double t_a, double t_b,
                                     double* ms_normals);
  void add_base_residuals(solver::Problem& P, const WindowInputs& w, const std::vector<double>* doppler_scale);
  /// A LiDAR point kept for the point-to-plane residuals: its time and LiDAR-frame position.
  struct PlanePoint {
    double t;
    Vector3d p_L;
  };
  /// Point-to-plane residuals of points[i] against matches[i] for i in `which` (time order:
  /// consecutive points share a spline segment's blocks).
  void add_plane_residuals(solver::Problem& P, const std::vector<PlanePoint>& points,
                           const std::vector<std::optional<frontend::PlaneMatch>>& matches,
                           const std::vector<std::size_t>& which);
  /// A window's LiDAR residual state, shared by its association rounds.
  struct WindowLidar {
    bool possible = false;  ///< a scan, a non-empty map and a mode that uses LiDAR (not window 1)
    std::vector<PlanePoint> points;  ///< residual candidates, time order
    std::vector<std::optional<frontend::PlaneMatch>> assoc;  ///< per point, its last association
    std::vector<Vector3d> x_assoc;  ///< where each point was last associated
    std::vector<Vector3d> x_W;      ///< the points in world on the current spline
    frontend::LocalMap::AssociateScratch assoc_scratch;
    // The re-association rounds' working lists (joint_solve).
    std::vector<std::size_t> good, good_prev, moved;
    std::vector<std::size_t> good_solved;  ///< the plane matches of the last problem solved
    std::vector<Vector3d> x_moved;
    std::vector<std::optional<frontend::PlaneMatch>> reassoc;
    std::vector<std::pair<double, std::size_t>> time_order;  ///< select_residual_points' sort keys
    std::vector<PlanePoint> points_sorted;                   ///< and its output, swapped into points
    /// Empties the lists, keeping their memory (the struct lives across windows).
    void clear() {
      possible = false;
      points.clear();
      assoc.clear();
      x_assoc.clear();
      x_W.clear();
    }
  };
  WindowLidar window_lidar;  ///< the current window's; reused window to window
  /// LiDAR-IMU time offset check (lidar_step.cpp). The solved spline follows both clocks
  /// (measured: a 50 ms offset leaves the scans fitting it best 12-17 ms off), so the scans
  /// are judged against the gyro alone: each scan's matched points deskewed with the gyro's
  /// rotation relative to the scan end, its times shifted by each lag in +-kLidarLagRange,
  /// and the scan registered to its planes again (6 dof, linearised) at every lag; the lag
  /// whose motion distortion fits best is the offset. Each scan is evaluated once the gyro
  /// past it has arrived and its spline is final.
  struct LidarTimeCheck {
    struct Point {
      double t;
      Vector3d x_I;  ///< T_I_L p_L
      Vector3d n_W, q_W;
    };
    struct Scan {
      double t_a, t_b;
      std::vector<Point> points;
    };
    std::vector<Scan> pending;              ///< time order
    std::vector<std::vector<Point>> spare;  ///< the evaluated scans' point lists, for reuse
    std::vector<std::pair<double, Vector3d>> gyro;  ///< the IMU samples' (t, gyro) still needed
    std::vector<double> cost;               ///< per lag: sum over scans of the mean capped residual^2
    // One scan's working tables: per gyro interval its start time, rotation and rate; the
    // rotation on the lag grid; per lag the rotation to the scan end, the normal equations and
    // the cost.
    std::vector<double> tab_t;
    std::vector<Matrix3d> tab_R, grid_R, lag_M;
    std::vector<Vector3d> tab_w;
    std::vector<Eigen::Matrix<double, 6, 6>> lag_H;
    std::vector<Eigen::Matrix<double, 6, 1>> lag_b;
    std::vector<double> lag_cost;
    std::int64_t scans = 0;
    /// Scans before the first with motion (the standstill): their capped residual^2 as
    /// stamped, the reference a moving scan's fit is judged against.
    double still_cost = 0.0;
    std::int64_t still_scans = 0;
    bool moved = false;
    bool done = false;
  } lidar_time_check;
  static constexpr double kLidarLagRange = 0.15;  ///< [s] shifts searched, either way
  static constexpr double kLidarLagStep = 0.005;  ///< [s]
  static constexpr int kLidarTimeScans = 200;     ///< scans with motion before the verdict
  static constexpr std::size_t kLidarTimePoints = 48;  ///< matched points kept per scan
  /// Queues a solved window's matched points (L->good_solved) and evaluates the scans whose
  /// gyro and spline are complete (t_b: the window end).
  void check_lidar_time_offset(const WindowLidar& L, const std::vector<const sensors::ImuSample*>& imu_w,
                               double t_a, double t_b);
  /// One queued scan's cost per lag into lidar_time_check.cost (false: not evaluated).
  bool lidar_time_costs(const LidarTimeCheck::Scan& scan);
  /// Writes the check's note (once; finish() calls it if the scans did not run out).
  void conclude_lidar_time_offset();
  detail::ImuWindow imu_window;  ///< the current window's IMU samples; reused
  std::vector<solver::BlockId> marginalise_remove;  ///< marginalise_window's list; reused
  /// filter_radar's and doppler_scales' results and working memory, reused window to window.
  struct RadarScratch {
    std::vector<DopplerObs> dop;
    frontend::RadarFilterResult filtered;
    std::vector<sensors::RadarFrame> frames;  ///< the window's radar frames
    bool gate_locked = false;  ///< the window re-acquired the radar by RANSAC after a gate lockout
    std::vector<std::pair<double, Vector3d>> reacquired;  ///< then: (t, v_R) of each frame's fit
  } radar_scratch;
  /// Options::velocity_reset_mps: after a re-acquisition whose fits disagree with the
  /// estimate, sets the window's velocity to the radar's, its position from a checkpoint,
  /// reduces the prior to its rotation and b_g and restarts the map. Returns whether it did.
  bool reset_velocity_to_radar(double t_a, ScanDiagnostics* diag);
  bool reduce_prior_to_rotation();
  double first_reset_t = 0.0, last_reset_t = 0.0;
  /// Before the window's spline is extended: holds the window's accelerometer (gyro) readings
  /// that lie more than accel_spike_mps2 (gyro_spike_rads) from the window's median reading --
  /// all of them when over a quarter do, or when that median lies that far from the mean
  /// reading of the span before t_a -- at what the motion solved up to t_a reads there (in
  /// `imu`), and flags them in imu_held: the solve then treats them as an IMU gap's.
  void screen_imu(double t_a, double t_b, ScanDiagnostics* diag);
  /// screen_imu's gyro scale check (Options::gyro_scale_spread_rads): whether the window's gyro
  /// readings are to be held whole; records their spread in diag.
  bool gyro_scale_fault(double t_a, double t_b, ScanDiagnostics* diag);
  /// Adds s's held readings to counters and held_note; false when it held none.
  bool record_held(const SpikeCount& s);
  /// screen_imu: per reading of the window (in the order of ImuWindow::samples), which of its
  /// sensors were held (kAccelHeld | kGyroHeld); empty when none. For the run's note: when the
  /// first readings were held and the largest distance that held any.
  std::vector<std::uint8_t> imu_held;
  std::vector<double> screen_scratch;  ///< screen_imu's medians and spreads
  /// screen_imu: a gyro scale fault seen and not over, and the gyro spread before it began.
  bool gyro_scale_open = false;
  double gyro_scale_base = 0.0;
  struct HeldNote {
    double first_accel_t = 0.0, first_gyro_t = 0.0;
    double accel_max = 0.0, gyro_max = 0.0;
    std::int64_t windows = 0;  ///< windows (start-up included) that held any reading
  } held_note;  // counts: counters.accel_held, gyro_held
  /// The end of the last window that fused every sensor it could use, with most radar
  /// detections in the gate: a reset within kCheckpointAge_s of it restarts from there.
  struct Checkpoint {
    bool valid = false;
    double t = 0.0;
    Vector3d p = Vector3d::Zero(), v = Vector3d::Zero();
  } checkpoint, reset_checkpoint;  ///< the latter: the last reset's p(t_a) and radar velocity
  static constexpr double kCheckpointAge_s = 2.0;
  /// Options::doppler_los_sigma_*: one frame's noise directions per detection (reused), and
  /// the frames whose errors-in-variables correction had to be capped (los_correction_share),
  /// each frame counted once; finish() notes them.
  struct EivScratch {
    std::vector<Eigen::Vector3d> u;     ///< the frame's los_noise_directions, detection by detection
    std::vector<std::size_t> u_begin;   ///< detection j's are u[u_begin[j], u_begin[j + 1])
  } eiv_scratch;
  double eiv_last_frame_t = -std::numeric_limits<double>::infinity();
  std::int64_t eiv_frames = 0, eiv_frames_capped = 0;
  struct WeightsScratch {
    std::vector<Eigen::Vector3d> los;
    frontend::RadarWeights weights;
    std::vector<double> scale;
  } weights_scratch;
  /// LiDAR preprocessing of the window's span [t_a, t_b) (range crop, voxel filter); the
  /// result lives in `preprocessor` until its next run.
  const std::vector<sensors::LidarPoint>& preprocess(const sensors::LidarScan& scan, double t_a, double t_b,
                                                     ScanDiagnostics* diag);
  /// The point-to-plane residual candidates: one per residual voxel, capped, in time order.
  void select_residual_points(const std::vector<sensors::LidarPoint>& base, WindowLidar* L, ScanDiagnostics* diag);
  /// Step 9: the preprocessed scan, deskewed on the solved spline, into the map.
  void insert_scan_into_map(const std::vector<sensors::LidarPoint>& base, double t_a, double t_b);
  /// The LiDAR at t_b on the current spline: where the scan was seen from (the map's
  /// visibility gate; within ~0.1 m of each point's own sensor position at walking speed).
  Vector3d lidar_viewpoint(double t_b) const;
  /// L->x_W from L->points on the current spline.
  void place_residual_points(double t_a, double t_b, WindowLidar* L);
  /// Steps 5-6: LOS coverage, alpha and gamma from the diagnosis; the Doppler terms' weight
  /// scale per inlier (1 where the mode or the gate leaves w_R nominal) and their diagnostics.
  /// The result lives in weights_scratch until the next call.
  const std::vector<double>& doppler_scales(const frontend::Degeneracy& deg, const std::vector<DopplerObs>& dop,
                                            frontend::Mode wmode, ScanDiagnostics* diag);
  /// A note, once per run, when gamma has been applied near its ceiling 1/sphericity_floor
  /// (at least half of it) for kGammaCeilingWindows windows in a row: the scan's normals are nearly parallel
  /// (flat ground alone), and at that gain the Doppler terms claim far more than their noise
  /// allows; the fitted noise can drift the yaw-rate bias (README, airfield).
  void warn_gamma_ceiling(const ScanDiagnostics& diag);
  /// Divergence watch: a window is unfit when a sensor the mode uses delivered plenty and
  /// (nearly) none of it fitted the estimate: the LiDAR at least 10 x min_plane_matches
  /// points on a non-empty map and fewer than min_plane_matches matches, or the radar at
  /// least 4 x min_radar_inliers detections and fewer than min_radar_inliers inliers.
  /// Counted in counters.scans_unfit; kUnfitWindows of the last kUnfitSpan windows unfit
  /// give one warning in notes() (the estimate has most likely left the data).
  void track_fit(bool first, bool lidar_possible, const ScanDiagnostics& diag);
  static constexpr int kUnfitSpan = 20, kUnfitWindows = 10;
  std::uint32_t unfit_mask = 0;  ///< bit i: the window i windows back was unfit
  std::array<double, kUnfitSpan> unfit_t{};  ///< those windows' end times (ring)
  int unfit_pos = 0;
  bool unfit_warned = false;
  /// Start-up: a note when the still accelerometer's magnitude is off the calibration's
  /// gravity by more than kGravityTolerance (relative).
  void check_gravity_magnitude(double mean_acc_norm);
  static constexpr double kGravityTolerance = 0.05;
  /// Start-up: a note when, the accelerometer still, the gyro's spread exceeds
  /// kGyroNoiseWarnRatio times its calibrated white noise.
  void check_gyro_noise(const StillStats& still);
  static constexpr double kGyroNoiseWarnRatio = 10.0;
  /// Start-up: a note when the still period's sample count puts the IMU rate more than
  /// kImuRateTolerance (relative) off the calibration's imu_rate_hz.
  void check_imu_rate(int samples, double span_s);
  static constexpr double kImuRateTolerance = 0.2;
  /// Most of the scan's points outside [t_a, t_b): the window's message says so, and the
  /// notes once (point times relative to the scan start, most likely).
  void note_lidar_point_times(const sensors::LidarScan& scan, double t_a, double t_b, ScanDiagnostics* diag);
  /// Most of the window's points outside the range crop: the same (millimetres, most likely).
  void note_lidar_point_ranges(const sensors::LidarScan& scan, ScanDiagnostics* diag);
  static constexpr int kGammaCeilingWindows = 20;
  /// Step 7's outcome: the last problem solved, its number of plane matches (their indices
  /// into the window's points are in WindowLidar::good_solved) and whether every solve was
  /// usable.
  struct JointSolve {
    solver::Problem* last = nullptr;  ///< one of `problems`
    int matches = 0;
    bool ok = true;
  };
  /// Step 7: <= association_rounds x lm_iterations_per_round; round 0 uses the association
  /// already in *L, later rounds re-associate the points that moved.
  JointSolve joint_solve(const WindowInputs& in, const std::vector<double>& dscale, WindowLidar* L,
                         ScanDiagnostics* diag);
  /// The window's result after its solve: the pose at t_b, the failure and gap notes, the
  /// counters, pruning; diag->ms_total from t_start.
  ScanResult finish_window(double t_a, double t_b, bool first, bool ok, const std::string& gate_note,
                           double imu_gap_total_s, detail::Clock::time_point t_start,
                           ScanDiagnostics* diag);
  /// Step 8: the prior from `last` (linearised at lin when given), keeping c_i, i >= s_b, and
  /// the biases; sets prior, prior_tags, need_reanchor and the diagnostics' prior trace and
  /// marginalisation time.
  void marginalise_window(const solver::Problem& last, const solver::Linearization* lin, int s_a, int s_b,
                          ScanDiagnostics* diag);
  /// The window's radar inliers (DESIGN.md 5 step 2); counts go to diag, a re-acquisition
  /// by RANSAC after a locked-out gate to *gate_note.
  /// The result lives in radar_scratch until the next call.
  const std::vector<DopplerObs>& filter_radar(const std::vector<sensors::RadarFrame>& frames,
                                              ScanDiagnostics* diag, std::string* gate_note);

  Matrix3d anchor_R0_ = Matrix3d::Identity();  ///< R(t0) at start-up (yaw anchor)
  Vector3d bias_init_g_ = Vector3d::Zero();     ///< b_g from the still period
  double bias_init_g_sigma_ = 0.01;              ///< [rad/s] its prior sigma (start_up)

  RunCounters counters;
  int pending_dropped_late = 0;
  bool profile = false;
  std::vector<IterationRecord> iteration_log;
  std::vector<std::string> notes;

  Impl(const Options& o, const sensors::Calibration& c)
      : opt(o), calib(c), map(map_options(o)), solver(solver_options(o, 1)), workers(o.num_threads) {
    T_I_L.R = c.T_I_L.R;
    T_I_L.t = c.T_I_L.t;
    T_I_R.R = c.T_I_R.R;
    T_I_R.t = c.T_I_R.t;
    R_L_R = c.T_I_L.R.transpose() * c.T_I_R.R;
    g_W = Vector3d(0.0, 0.0, -c.gravity);
    weights = nominal_weights(o, c);
  }

  static frontend::LocalMapOptions map_options(const Options& o) {
    frontend::LocalMapOptions m;
    m.radius_m = o.map_radius_m;
    m.min_point_spacing_m = o.map_voxel_m;
    m.visibility_check = o.map_visibility_check;
    m.max_plane_curvature = o.map_max_plane_curvature;
    m.max_points_per_cell = static_cast<std::size_t>(o.map_max_points_per_cell);
    return m;
  }
  static solver::SolverOptions solver_options(const Options& o, int max_iterations) {
    solver::SolverOptions s;
    s.max_iterations = std::max(1, max_iterations);
    s.function_tolerance = o.relative_cost_tolerance;
    s.parameter_tolerance = o.step_tolerance;
    s.num_threads = o.num_threads;
    return s;
  }

  // ---------------------------------------------------------------------------------
  /// Appends the results of every window whose data are complete to *out.
  void process(bool at_end, std::vector<ScanResult>* out);
  ScanResult startup(double t0, double t_b, const sensors::LidarScan* scan);
  ScanResult run_window(double t_a, double t_b, const sensors::LidarScan* scan, bool first,
                        ScanDiagnostics diag);
  solver::SolverResult solve(solver::Problem& P, int iterations, std::int64_t scan_id,
                             const std::string& stage);
  void rebind_prior();
  void extend_spline(double t_a, double t_b);
  void prune(double t_keep);
};

}  // namespace trail::estimator
