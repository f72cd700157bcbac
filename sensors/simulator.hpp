#pragma once
// The simulator of DESIGN.md section 8: IMU, Mid-360-like LiDAR and AWR1843-like radar on
// an analytic legged-robot trajectory through a Scene, generated incrementally in time
// order (one LiDAR period per chunk) so that long runs stream with bounded memory.
//
//   Scene scene;  std::string err;
//   if (!load_scene("tunnel", &scene, &err)) { ... }
//   SimOptions opt;  opt.seed = 7;  opt.duration_s = 30;
//   Simulator sim(scene, opt);                       // throws std::invalid_argument on bad options
//   SimChunk chunk;
//   while (sim.next(&chunk)) { feed(chunk.imu, chunk.radar, chunk.scan); }
//   sim.calibration();                               // the NOMINAL rig (what meta.yaml holds)
//   sim.ground_truth(200.0);                         // T_W_I samples, scene/world frame
//
// Conventions (DESIGN.md section 3): world = scene frame, z up, g_W = (0, 0, -g); IMU
// samples are averages of R^T (p'' - g_W) and omega_I over [t - dt/2, t + dt/2]; radar
// frame x forward, y left, z up; a radar frame's time is its start + radar_frame_ms / 2;
// Doppler = -l^T v_R for static targets (negative when approaching), l = p_R / |p_R|.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "sensors/scene.hpp"
#include "sensors/trajectory.hpp"
#include "sensors/types.hpp"

namespace trail::sensors {

/// Sensor models. Defaults are the simulated rig; a scene's `sensors:` section or a sensor
/// YAML file (same keys, see parse_sensor_config) overrides them.
struct SensorConfig {
  double gravity = 9.81;  ///< [m/s^2]
  // IMU
  double imu_rate_hz = 200.0;       ///< [Hz] 200..400 sensible
  ImuNoise imu_noise;               ///< continuous-time densities
  double gyro_bias_init = 0.002;    ///< [rad/s] sigma of each initial gyro bias component
  double accel_bias_init = 0.05;    ///< [m/s^2] sigma of each initial accel bias component
  // LiDAR
  Transform T_I_L;                  ///< LiDAR -> IMU
  double lidar_rate_hz = 10.0;      ///< [Hz]
  int lidar_points_per_scan = 20000;
  double lidar_range_min_m = 0.1;   ///< [m]
  double lidar_range_max_m = 40.0;  ///< [m]
  double lidar_elev_min_deg = -7.0; ///< [deg]
  double lidar_elev_max_deg = 52.0; ///< [deg]
  double lidar_range_sigma = 0.02;  ///< [m]
  // Radar
  Transform T_I_R;                  ///< radar -> IMU
  double radar_rate_hz = 10.0;      ///< [Hz]
  double radar_frame_ms = 18.5;     ///< [ms] frame exposure
  double radar_phase_s = 0.013;     ///< [s] first frame start
  double radar_az_fov_deg = 60.0;   ///< [deg] half field of view
  double radar_el_fov_deg = 15.0;   ///< [deg] half field of view
  double radar_range_max_m = 30.0;  ///< [m]
  int radar_rays_per_frame = 3000;  ///< candidate rays per frame
  int radar_max_detections = 120;   ///< cap per frame (random subset kept)
  double radar_snr_ref_db = 60.0;   ///< [dB] SNR of rcs 1 at 1 m, normal incidence
  double radar_snr_threshold_db = 14.0;  ///< [dB] 50 % detection probability
  double radar_snr_slope_db = 2.5;  ///< [dB] logistic width
  double radar_cos_power = 2.0;     ///< cos^n incidence law
  double radar_cluster_rcs = 5.0;   ///< reflectors at least this strong return clusters
  double radar_az_sigma_deg = 1.0;  ///< [deg]
  double radar_el_sigma_deg = 4.0;  ///< [deg]
  double radar_range_sigma = 0.04;  ///< [m]
  double doppler_sigma = 0.05;      ///< [m/s]
  double doppler_resolution = 0.03; ///< [m/s] quantisation step
  double doppler_max = 4.0;         ///< [m/s] unambiguous velocity (wrap-around)
  double radar_outlier_rate = 0.12; ///< clutter fraction of the detections
  double radar_ghost_rate = 0.06;   ///< share of candidate rays that follow a mirror bounce
  // Miscalibration magnitudes used by SimOptions::miscal
  double miscal_rot_deg = 0.5;       ///< [deg] extrinsic rotation error
  double miscal_trans_m = 0.01;      ///< [m] extrinsic translation error
  double miscal_dt_min_s = 0.001;    ///< [s] sensor time offset, magnitude range
  double miscal_dt_max_s = 0.005;    ///< [s]
  double miscal_imu_scale = 0.003;   ///< sigma of IMU scale factor errors
  double miscal_imu_misalign_deg = 0.1;  ///< [deg] sigma of IMU axis misalignment

  SensorConfig();  ///< sets the default extrinsics
  bool IsValid(std::string* why) const;
};

/// Applies the keys of a YAML text (the `sensors:` layout) onto *config.
///   gravity, imu: {rate_hz, gyro_noise, accel_noise, gyro_bias_rw, accel_bias_rw,
///   gyro_bias_init, accel_bias_init}, lidar: {rate_hz, points_per_scan, range_min_m,
///   range_max_m, elevation_min_deg, elevation_max_deg, range_sigma_m,
///   T_I_L: {rpy_deg: [..], t: [..]} or {q_xyzw: [..], t: [..]}}, radar: {rate_hz, frame_ms,
///   az_fov_deg, el_fov_deg, range_max_m, rays_per_frame, max_detections, az_sigma_deg,
///   el_sigma_deg, doppler_sigma, doppler_resolution, doppler_max, outlier_rate, ghost_rate,
///   T_I_R: {...}}, miscal: {rot_deg, trans_m, dt_min_s, dt_max_s, imu_scale, imu_misalign_deg}
bool parse_sensor_config(const std::string& yaml_text, const std::string& source,
                         SensorConfig* config, std::string* error);

struct SimOptions {
  std::uint64_t seed = 1;
  double duration_s = 0.0;  ///< [s] total incl. 2 s start standstill; 0 = scene default
  bool clean = false;   ///< no noise, biases, quantisation, outliers, ghosts, moving objects
  bool miscal = false;  ///< data from a perturbed rig; calibration() stays nominal
  double gt_rate_hz = 200.0;       ///< [Hz] rate of ground_truth() used by the writer
  int lidar_points_per_scan = 0;   ///< 0 = sensor config value
  double imu_rate_hz = 0.0;        ///< [Hz] 0 = sensor config value
  TrajectoryOptions trajectory;    ///< gait and timing of the ground truth
  bool IsValid(std::string* why) const;
};

/// One LiDAR period [t_begin, t_end): every measurement whose (stamped) time falls in it.
struct SimChunk {
  std::int64_t index = 0;
  double t_begin = 0.0, t_end = 0.0;
  std::vector<ImuSample> imu;
  std::vector<RadarFrame> radar;  ///< frames whose frame time lies in the chunk
  LidarScan scan;                 ///< points stamped in [t_begin, t_end)
};

/// The true rig when SimOptions::miscal is set (identity perturbation otherwise).
struct Miscalibration {
  Transform T_I_L, T_I_R;       ///< true extrinsics used to generate the data
  double lidar_dt_s = 0.0;      ///< data stamped t were taken at true time t + dt
  double radar_dt_s = 0.0;
  Eigen::Matrix3d gyro_M = Eigen::Matrix3d::Identity();   ///< gyro = gyro_M omega + ...
  Eigen::Matrix3d accel_M = Eigen::Matrix3d::Identity();  ///< acc = accel_M f + ...
};

class Simulator {
 public:
  Simulator(const Scene& scene, const SimOptions& options);
  Simulator(const Scene& scene, const SimOptions& options, const SensorConfig& sensors);
  ~Simulator();
  Simulator(const Simulator&) = delete;
  Simulator& operator=(const Simulator&) = delete;

  /// Produces the next chunk; false when the sequence is exhausted.
  bool next(SimChunk* out);
  void reset();  ///< restart from t = 0 (same output again)
  std::int64_t num_chunks() const;
  double duration() const;

  const Calibration& calibration() const;  ///< nominal rig (meta.yaml)
  const Miscalibration& miscalibration() const;
  const SensorConfig& sensors() const;
  const SimOptions& options() const;
  const Scene& scene() const;
  const Trajectory& trajectory() const;

  StampedPose ground_truth_pose(double t) const;  ///< T_W_I(t)
  std::vector<StampedPose> ground_truth(double rate_hz) const;  ///< t = 0, 1/rate, ... <= T

  /// Exact (clean) measurement models, exposed for tests and tools.
  ImuSample ideal_imu(double t) const;   ///< interval average, true rig, no noise/bias
  Eigen::Vector3d radar_velocity(double t) const;  ///< v_R at true time t (true rig)

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace trail::sensors
