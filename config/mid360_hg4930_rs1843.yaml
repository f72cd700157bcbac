# Preset for the paper's rig (trail-odom-paper.tex, "Datasets": the in-house Boxi sequences on
# ANYmal, "All methods use the Livox Mid-360 LiDAR, Honeywell HG4930 IMU, and D3 Embedded
# RS-1843AOPU mmWave radar"). The paper gives no extrinsics, topic names or noise values, so
# every number below names its source; "assumed" marks what no datasheet or paper fixed.
#
#   trail_odom run RECORDING.bag --config config/mid360_hg4930_rs1843.yaml --out DIR
#   trail_odom run DATASET_DIR   --config config/mid360_hg4930_rs1843.yaml --out DIR
#
# Replace the extrinsics with your rig's calibration before trusting any result.

estimator:
  mode: full
  knot_dt_s: 0.02          # paper, "State representation": Delta t = 0.02 s
  # Mid-360 specifications (Livox user manual): range precision <= 2 cm at 10 m (1 sigma) and
  # <= 3 cm at 0.2 m; the point-to-plane sigma also carries plane-fit error, so 0.05 m
  # (the Options default, assumed) rather than the raw range precision.
  lidar_sigma: 0.05
  # Mid-360 specifications: detection range 40 m at 10 % reflectivity, 70 m at 80 %.
  # min 0.5 m (assumed) drops returns from the robot's own body.
  min_range_m: 0.5
  max_range_m: 70.0
  # RS-1843AOPU (TI AWR1843AOP inside): the Doppler resolution depends on the chirp
  # configuration (v_res = lambda / (2 N_chirps T_c)); with the ~0.1-0.15 m/s of common
  # 77 GHz configurations, 0.1 m/s per detection is assumed.
  doppler_sigma: 0.1

bag:
  # Topic names are assumed (livox_ros_driver2 defaults for the LiDAR; the IMU and radar
  # names depend on the drivers used): check them with `rosbag info` and edit.
  imu_topic: /hg4930/imu
  lidar_topic: /livox/lidar
  radar_topic: /radar/points
  reorder_window_s: 1.0
  radar:
    # The RS-1843AOPU is read through TI's ti_mmwave_rospkg layout (x, y, z, intensity,
    # velocity) -- assumed; switch layout or fields if the driver differs.
    layout: ti_mmwave
    time_source: header
    # ti_mmwave_rospkg's velocity is the range rate, positive moving away: our convention
    # (DESIGN.md section 3; see config/ti_mmwave_demo.yaml, checked on a recording there).
    doppler_sign: 1
  lidar:
    # livox_ros_driver2 with xfer_format 0 (PointCloud2, PointXYZRTLT): per-point
    # `timestamp` float64, absolute nanoseconds. With xfer_format 1 (livox_ros_driver2 /
    # livox_ros_driver CustomMsg, as FAST-LIO-style recordings use) the reader sees the
    # topic's type and takes timebase + offset_time instead; time_layout does not apply.
    time_layout: absolute_ns
    scan_period_s: 0.1     # Mid-360 user manual: frame rate 10 Hz (typical)
    min_range_m: 0.1       # Mid-360 close-range blind zone ~0.1 m (recalled; assumed)
  calibration:
    gravity: 9.81          # assumed (standard gravity rounded); set the local value
    rates:
      imu_hz: 200          # assumed output rate of the HG4930 as configured (100-600 Hz)
      lidar_hz: 10         # Mid-360 user manual: 10 Hz
      radar_hz: 10         # assumed radar frame rate (TI demo configurations: 10-30 Hz)
    # Radar frame exposure (chirps x chirp time): assumed the 18.5 ms of the simulator's
    # AWR1843-like radar (DESIGN.md section 8); read it from your chirp configuration.
    radar_frame_ms: 18.5
    extrinsics:
      # Placeholders (assumed): the paper publishes no extrinsics. LiDAR and radar both
      # face forward with their axes parallel to the IMU's (x forward, y left, z up);
      # the offsets are typical for a compact sensor head, NOT measured.
      T_I_L: {q_xyzw: [0, 0, 0, 1], t: [0.0, 0.0, 0.10]}
      T_I_R: {q_xyzw: [0, 0, 0, 1], t: [0.10, 0.0, -0.05]}
    noise:
      # HG4930 figures as recalled from Honeywell's HG4930 datasheet, not re-checked here
      # (assumed until read off the datasheet revision of your unit):
      #   gyro angular random walk 0.04 deg/sqrt(h) = 0.04 * (pi/180) / 60 rad/s/sqrt(Hz)
      #   accel velocity random walk 0.03 m/s/sqrt(h) = 0.03 / 60 m/s^2/sqrt(Hz)
      #   gyro in-run bias instability 0.25 deg/h (1.2e-6 rad/s), accel 0.025 mg
      #   (2.5e-4 m/s^2).
      # The datasheet gives bias instability, not a bias random-walk density; the random
      # walks below are assumed (bias instability over ~1 s, rounded up), as is usual when
      # no Allan-variance fit of the unit is at hand.
      gyro_noise: 1.2e-5       # rad/s/sqrt(Hz)   (ARW above)
      accel_noise: 5.0e-4      # m/s^2/sqrt(Hz)   (VRW above)
      gyro_bias_rw: 1.5e-6     # rad/s^2/sqrt(Hz) (assumed)
      accel_bias_rw: 3.0e-4    # m/s^3/sqrt(Hz)   (assumed)
      doppler_sigma: 0.1       # m/s  (assumed, see estimator.doppler_sigma)
      lidar_range_sigma: 0.02  # m    (Mid-360 user manual: range precision <= 2 cm at 10 m)
    # Not used: the Mid-360's built-in IMU (TDK ICM-40609-D per the Livox documentation);
    # the HG4930 is far better. To run on the built-in one instead, change imu_topic to
    # /livox/imu (its acceleration is in g: livox_ros_driver2 publishes it unscaled) and
    # take the noise from the ICM-40609-D datasheet.
