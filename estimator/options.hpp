#pragma once
// The one Options struct of the odometry (DESIGN.md sections 4 and 5). Every weight is given
// as a sigma; every field carries its unit. Defaults are the paper's and the project's single
// frozen nominal weight set (chosen once on the `building` scene; never tuned per scene or
// per mode).
#include <string>

namespace trail::estimator {

/// Radar weighting modes (DESIGN.md section 5, step 6). `rio` runs without LiDAR in fixed
/// windows.
enum class Mode { kLio, kFixed, kAlpha, kGamma, kFull, kRio };

const char* to_string(Mode m);
/// Parses "lio", "fixed", "alpha", "gamma", "full", "rio"; false if unknown.
bool parse_mode(const std::string& s, Mode* m);

struct Options {
  Mode mode = Mode::kFull;

  // --- trajectory -------------------------------------------------------------------
  double knot_dt_s = 0.02;  ///< [s] spline knot spacing
  double rio_window_s = 0.1;  ///< [s] window length in `rio` mode
  double gap_warn_s = 0.25;   ///< [s] windows longer than this are reported as bridging a gap
  double imu_gap_s = 0.05;    ///< [s] IMU samples farther apart than this leave a gap...
  double imu_gap_accel_sigma = 2.0;  ///< [m/s^2] ...bridged by a motion prior p'' ~ 0 every 10 ms
  double imu_gap_gyro_sigma = 0.5;   ///< [rad/s] and omega ~ the mean gyro of the 0.5 s before it
  /// [m/s] and the vertical velocity p'_z ~ its mean over the 0.5 s before the accelerometer
  /// was first bridged (a gap, or readings the spike screen held), on every bridged sample from
  /// 0.5 s into the bridge on; 0: off (the default). It helped `rio` only on a simulated gait
  /// locked to the radar's frame rate, whose aliasing gave the Doppler a vertical velocity bias
  /// (3 s gap, building: 0.47 m of drift without it, 0.33 with); with the gait's cadence
  /// wandering as a walker's does it costs 6 % on average (12 gaps and accelerometer faults,
  /// README). The horizontal stays the Doppler's: a world velocity held through a turn would
  /// be wrong.
  double imu_gap_velocity_sigma = 0.0;
  /// IMU spikes and faults (glitches, a shock, a scale fault): an accelerometer reading
  /// farther than accel_spike_mps2 [m/s^2] from its window's median reading is held at the
  /// specific force the motion solved up to the window's start has there: the IMU propagation
  /// uses it and the solve bridges it like an IMU gap (the motion prior above). All of a
  /// window's readings are held when over a quarter of them are off, or when their median is
  /// that far from the mean reading of the span before the window (a scale fault or an offset).
  /// Likewise the gyro with gyro_spike_rads [rad/s] (held at the solved rate, weighted like a
  /// gap's). The simulated gait stays within 34 m/s^2 and 1.2 rad/s of these references, the
  /// real handheld recording within 9 m/s^2 and 1.1 rad/s. 0 = never.
  double accel_spike_mps2 = 60.0;
  double gyro_spike_rads = 10.0;
  /// A gyro scale fault at walking rates (x10 of the gait's ~0.2 rad/s) stays within
  /// gyro_spike_rads of the median: a window's gyro readings spreading more than
  /// gyro_scale_spread_rads [rad/s] (the norm of their per-axis median absolute deviation)
  /// and over 4x as far as over the 0.5 s before the window are all held, like a scale
  /// fault of the accelerometer. The simulated gait spreads up to 0.49 rad/s (x10: 1.1-4.7),
  /// the real handheld recording up to 0.37. 0 = never (and with gyro_spike_rads 0).
  double gyro_scale_spread_rads = 1.0;

  // --- nominal weights (sigmas) -----------------------------------------------------
  // IMU densities come from the calibration; these are the model-error floors that a
  // 0.02 s spline needs because it cannot follow gait impacts.
  double gyro_model_sigma = 0.02;    ///< [rad/s] added in quadrature to the white noise
  double accel_model_sigma = 0.25;   ///< [m/s^2]
  double doppler_sigma = 0.1;        ///< [m/s]
  /// [m/s] error floor of a radar frame's ego-velocity shared by its detections; 0 = none
  /// (the DESIGN.md weights). Beyond the paper; see doppler_detection_weight().
  double doppler_frame_sigma_mps = 0.0;
  double lidar_sigma = 0.05;         ///< [m]
  double radar_weight_scale = 1.0;   ///< multiplies w_R (the `fixed-best` comparison)
  double doppler_cauchy_scale = 3.0; ///< Cauchy loss scale [Doppler sigmas]
  /// Line-of-sight angle noise of the radar [rad] (elevation, azimuth): with either > 0 each
  /// Doppler term gets the errors-in-variables correction -w v_R^T Sigma_l v_R (see
  /// window.cpp), which removes the bias a noisy LOS puts into the fitted velocity along the
  /// radar's narrow axis. 0 = the paper's model (the LOS taken as exact). Per frame at most
  /// half of the Doppler information in any direction is removed (los_correction_share);
  /// sigmas that would remove more (elevation ~10 deg on a +-15 deg field) are capped there,
  /// with a warning in notes().
  double doppler_los_sigma_el_rad = 0.0;
  double doppler_los_sigma_az_rad = 0.0;
  double lidar_huber_scale = 2.0;    ///< Huber loss scale [LiDAR sigmas]
  /// [rad/s] start-up prior on b_g when the start is not still (b_g starts at 0). A still
  /// start measures b_g as the mean gyro and takes the standard error of that mean (the
  /// still gyro's spread / sqrt(samples)), at least gyro_bias_still_sigma_min and at most
  /// this: the still period fixes the yaw rate where nothing else in the window does (on
  /// ground-only scans under a large gamma the Doppler's fit pulled b_g by 0.02 rad/s).
  double gyro_bias_prior_sigma = 0.01;
  double gyro_bias_still_sigma_min = 1e-4;  ///< [rad/s] floor of the still start's b_g prior
  double accel_bias_prior_sigma = 0.1;   ///< [m/s^2] start-up prior on b_a
  double anchor_sigma = 1e-6;            ///< p(t0) and yaw(t0) anchors [m], [rad]
  double new_cp_sigma_pos_m = 1.0;    ///< weak prior of a new control point to its IMU value
  double new_cp_sigma_rot_rad = 0.1;  ///< same, rotation
  bool marginalize_doppler_nominal = false;  ///< marginalise Doppler with w_R, not w_R*

  // --- radar -----------------------------------------------------------------------
  double delta_v_mps = 0.3;       ///< velocity gate of the outlier filter [m/s]
  int min_radar_inliers = 5;      ///< below: LIO for the window
  double ransac_threshold_mps = 0.15;  ///< RANSAC ego-velocity inlier threshold [m/s]
  /// [m/s] recovery from a lost velocity (an IMU fault, a shock): when the velocity gate has
  /// rejected 3 in 4 detections or more for 3 windows and RANSAC re-acquires the radar's
  /// ego-velocity, a disagreement beyond this with the estimate (median over the window's
  /// frames) resets the window's velocity to the radar's, carries the position on from the last
  /// fused window (at most 2 s old), keeps only the rotation and b_g of the marginalisation
  /// prior and restarts the local map. 0 = never (the estimate then follows the IMU: the robust
  /// Doppler loss ignores a radar that far off). Only once the Doppler sign check has agreed
  /// and found the scale right (a still start), or, after a start in motion, once 50 moving
  /// frames have passed 3 in 4 detections through the gate (a radar of the wrong sign or unit
  /// fails it in motion); never to a radar the sign check found turned beyond 10 deg.
  double velocity_reset_mps = 1.0;

  // --- degeneracy and weighting (paper defaults) -------------------------------------
  double tau = 0.2;        ///< weak-direction eigenvalue ratio
  double cond_max = 30.0;  ///< LOS coverage threshold on cond(M) for d = 2
  double eta = 2.0;        ///< alpha sharpness
  double sphericity_floor = 1e-3;  ///< gamma_raw = 1 / max(S, floor), Eq. (gamma-schedule)
  double gamma_max = 0.0;  ///< cap on gamma_applied; 0 = none (the paper). Beyond the paper.
  int min_normals = 50;    ///< fewer: no LiDAR geometry this window

  // --- LiDAR -------------------------------------------------------------------------
  double min_range_m = 0.5;
  double max_range_m = 60.0;
  double normal_voxel_m = 0.5;     ///< subsample for scan normals (one per voxel), in [0.25, 1]: the
                                   ///< 1 m neighbour cell split round(1 / normal_voxel_m) per axis
  int max_normal_samples = 300;    ///< cap on normal candidates (N needs a few hundred)
  int max_normal_support = 2500;   ///< cap on the points the normals' kd-tree is built over
  double residual_voxel_m = 0.4;   ///< subsample for point-to-plane residuals
  /// Cap on point-to-plane residuals per window. 1600 keeps the speed target's >= 1500
  /// matches (tunnel: median 1594) at ~0.6 ms less per scan than 2000; over 3 seeds of every
  /// scene the ATE moved within seed noise (tunnel full 0.0465 -> 0.0461 m, open_field full
  /// 0.0102 -> 0.0109, park 0.00893 -> 0.00878; notes of issue 5).
  int max_plane_residuals = 1600;
  int min_plane_matches = 30;      ///< below: RIO for the window
  double map_voxel_m = 0.2;        ///< local-map voxel size
  double map_radius_m = 60.0;      ///< local map kept within this radius of the robot
  /// Plane association: l_min / trace of the fit's covariance; 0 = none (DESIGN.md 5.7 has
  /// only the 0.1 m distance gate). 0.02, full ATE over 3 seeds (suite Table 4d): building
  /// -48 %, corridor_loop -33 %, tunnel -25 %, park +18 % (curved trunks are rejected).
  double map_max_plane_curvature = 0.0;
  int map_max_points_per_cell = 20;  ///< bound per 1 m map cell (frontend::LocalMapOptions)
  /// Plane association's visibility gate (frontend::LocalMapOptions): a scan point must not
  /// match map points seen from the other side of their surface (a thin wall's far face).
  bool map_visibility_check = true;

  // --- solve -------------------------------------------------------------------------
  int ri_max_iterations = 5;
  int association_rounds = 2;       ///< at most; a round whose matches would not change is skipped
  double reassociation_move_m = 0.02;  ///< [m] a later round re-associates only points that moved more
  int lm_iterations_per_round = 3;
  /// Stop a solve when an accepted step changes the cost by less than this fraction.
  /// DESIGN.md 5.7 says 1e-6; 1e-4 stops one iteration earlier on most windows with the
  /// same ATE on every scene (measured in the notes of issue 5), ~1.5 ms less per scan.
  double relative_cost_tolerance = 1e-4;
  double step_tolerance = 1e-6;
  /// Threads for the solver's evaluation/assembly, the plane association and the scan
  /// normals; with more than one, LiDAR preprocessing runs beside RI initialisation, the
  /// residual selection and first association beside the normals, and the map update beside
  /// the marginalisation (1 = the serial path). Any
  /// count gives the same trajectory bit for bit (tests/estimator/test_determinism).
  int num_threads = 2;

  // --- start-up ----------------------------------------------------------------------
  double still_duration_s = 1.0;        ///< standstill needed before the first window
  double still_max_gyro_rads = 0.05;    ///< max |gyro| while still [rad/s]
  double still_max_acc_std_mps2 = 0.2;  ///< max std of |acc| while still [m/s^2]

  /// True if every field is in range; otherwise *why names the first bad field.
  bool is_valid(std::string* why) const;
};

}  // namespace trail::estimator
