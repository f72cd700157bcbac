#include "sensors/types.hpp"

#include <Eigen/LU>
#include <cmath>

namespace trail::sensors {

namespace {
bool valid_transform(const Transform& T) {
  if (!T.R.allFinite() || !T.t.allFinite()) return false;
  return (T.R.transpose() * T.R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-6 && T.R.determinant() > 0.0;
}
}  // namespace

bool Calibration::is_valid(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  // Written as !(x > 0) so that NaN fails too.
  if (!(gravity > 0.0) || !std::isfinite(gravity)) return fail("gravity must be finite and > 0");
  if (!(imu_rate_hz > 0.0 && lidar_rate_hz > 0.0 && radar_rate_hz > 0.0) || !std::isfinite(imu_rate_hz) ||
      !std::isfinite(lidar_rate_hz) || !std::isfinite(radar_rate_hz))
    return fail("rates (imu_hz, lidar_hz, radar_hz) must be finite and > 0");
  if (!(radar_frame_ms >= 0.0) || !std::isfinite(radar_frame_ms)) return fail("radar_frame_ms must be finite and >= 0");
  if (!(std::abs(radar_time_offset_s) < 10.0))
    return fail("radar_time_offset_s must be finite and under 10 s in magnitude");
  if (!(std::abs(lidar_time_offset_s) < 10.0))
    return fail("lidar_time_offset_s must be finite and under 10 s in magnitude");
  const ImuNoise& n = imu_noise;
  for (const double v : {n.gyro_noise, n.accel_noise, n.gyro_bias_rw, n.accel_bias_rw, doppler_sigma, lidar_range_sigma})
    if (!(v > 0.0) || !std::isfinite(v))
      return fail("noise: every density and sigma (gyro_noise, accel_noise, gyro_bias_rw, accel_bias_rw, "
                  "doppler_sigma, lidar_range_sigma) must be finite and > 0");
  if (!valid_transform(T_I_L)) return fail("extrinsic T_I_L must be finite with an orthonormal rotation");
  if (!valid_transform(T_I_R)) return fail("extrinsic T_I_R must be finite with an orthonormal rotation");
  return true;
}

}  // namespace trail::sensors
