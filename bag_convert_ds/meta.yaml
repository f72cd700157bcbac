# trail-odom dataset (DESIGN.md section 7)
sequence: synthetic
gravity: 9.8100000000000005
rates: {imu_hz: 200, lidar_hz: 10, radar_hz: 10, gt_hz: 0}
radar_frame_ms: 18.5
extrinsics:
  T_I_L: {q_xyzw: [0, 0, 0, 1], t: [0, 0, 0]}
  T_I_R: {q_xyzw: [0, 0, 0, 1], t: [0.029999999999999999, 0.029999999999999999, -0.059999999999999998]}
noise:
  gyro_noise: 0.00017000000000000001      # rad/s/sqrt(Hz)
  accel_noise: 0.002     # m/s^2/sqrt(Hz)
  gyro_bias_rw: 2.0000000000000002e-05    # rad/s^2/sqrt(Hz)
  accel_bias_rw: 0.00029999999999999997   # m/s^3/sqrt(Hz)
  doppler_sigma: 0.050000000000000003   # m/s
  lidar_range_sigma: 0.02   # m
num_scans: 9
