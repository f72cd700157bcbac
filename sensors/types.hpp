#pragma once
// Measurement and calibration types shared by the dataset readers, the simulator, the
// frontend and the estimator. Plain data; times are absolute seconds (double).
#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

namespace trail::sensors {

struct ImuSample {
  double t = 0.0;                                   ///< [s]
  Eigen::Vector3d gyro = Eigen::Vector3d::Zero();   ///< body rate [rad/s], IMU frame
  Eigen::Vector3d acc = Eigen::Vector3d::Zero();    ///< specific force [m/s^2], IMU frame
};

struct RadarDetection {
  Eigen::Vector3d p_R = Eigen::Vector3d::Zero();  ///< position in the radar frame [m]
  double doppler = 0.0;  ///< radial velocity [m/s], negative when the target approaches
  double power = 0.0;    ///< return power / SNR [dB], informational
};

struct RadarFrame {
  std::int64_t id = 0;
  double t = 0.0;  ///< frame time [s]: header (or trigger) time + radar_frame_ms/2
  std::vector<RadarDetection> detections;
};

struct LidarPoint {
  Eigen::Vector3f p_L = Eigen::Vector3f::Zero();  ///< LiDAR frame, at its own time [m]
  float intensity = 0.0f;
  double t = 0.0;  ///< absolute point time [s]
};

struct LidarScan {
  std::int64_t id = 0;
  double t_start = 0.0;  ///< [s] first point time (nominal scan start)
  double t_end = 0.0;    ///< [s] nominal scan end; points lie in [t_start, t_end)
  std::vector<LidarPoint> points;
};

/// Rigid transform T_A_B: x_A = R x_B + t.
struct Transform {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
};

struct StampedPose {
  double t = 0.0;
  Transform T_W_I;
};

/// IMU noise as continuous-time densities (DESIGN.md section 4).
struct ImuNoise {
  double gyro_noise = 1.7e-4;     ///< [rad/s/sqrt(Hz)]
  double accel_noise = 2.0e-3;    ///< [m/s^2/sqrt(Hz)]
  double gyro_bias_rw = 2.0e-5;   ///< [rad/s^2/sqrt(Hz)]
  double accel_bias_rw = 3.0e-4;  ///< [m/s^3/sqrt(Hz)]
};

/// Everything about the rig a run needs (meta.yaml of the dataset format).
struct Calibration {
  Transform T_I_L;              ///< LiDAR -> IMU
  Transform T_I_R;              ///< radar -> IMU
  double gravity = 9.81;        ///< [m/s^2]
  double imu_rate_hz = 200.0;   ///< [Hz]
  double lidar_rate_hz = 10.0;  ///< [Hz]
  double radar_rate_hz = 10.0;  ///< [Hz]
  double radar_frame_ms = 18.5; ///< radar frame exposure [ms]
  /// [s] the radar's stamps run late by this against the IMU; the dataset and bag readers
  /// subtract it from every frame time (0: none). The estimator takes RadarFrame::t as given
  /// (a program feeding it applies the offset itself); its radar time offset check measures
  /// what is left (README "Input checks").
  double radar_time_offset_s = 0.0;
  /// [s] the LiDAR's stamps (scan span and point times) run late by this against the IMU;
  /// the readers subtract it, as for the radar. The estimator takes LidarScan times as given;
  /// its LiDAR time offset check measures what is left.
  double lidar_time_offset_s = 0.0;
  ImuNoise imu_noise;
  double doppler_sigma = 0.05;  ///< [m/s]
  double lidar_range_sigma = 0.02;  ///< [m]

  /// Gravity and rates > 0, radar_frame_ms >= 0, time offsets under 10 s, every noise
  /// density > 0, extrinsics finite with rotations orthonormal (det +1); all finite. The
  /// dataset and bag readers and the Estimator refuse a calibration that fails (why: the
  /// field and the rule).
  bool is_valid(std::string* why) const;
};

}  // namespace trail::sensors
