# An airfield-like open field: a ground plane, a few distant poles and parked vehicles
# (d = 2 at times: the ground fixes z, roll, pitch; little constrains x, y).
name: open_field
description: "ground plane, distant poles and vehicles, one moving car"
duration_s: 62
path:
  speed_mps: 1.0
  harmonics: 24
  waypoints: [[0, -5, 0.6], [8, -5, 0.6], [8, 5, 0.6], [-8, 5, 0.6], [-8, -5, 0.6]]
primitives:
  - {type: plane, name: ground, normal: [0, 0, 1], offset: 0, lidar_reflectivity: 0.2, radar_rcs: 0.3}
  - {type: cylinder, name: pole_a, base: [28, 6, 0], radius: 0.12, height: 6, radar_rcs: 15}
  - {type: cylinder, name: pole_b, base: [-24, 18, 0], radius: 0.12, height: 6, radar_rcs: 15}
  - {type: cylinder, name: pole_c, base: [5, -30, 0], radius: 0.12, height: 6, radar_rcs: 15}
  - {type: cylinder, name: post, base: [-30, -10, 0], radius: 0.06, height: 1.2, radar_rcs: 6,
     repeat: {count: 6, step: [0, 4, 0]}}
  - {type: box, name: van, center: [22, -18, 1.1], size: [5, 2, 2.2], yaw_deg: 30,
     lidar_reflectivity: 0.6, radar_rcs: 20}
  - {type: box, name: car, center: [-20, -22, 0.75], size: [4.5, 1.8, 1.5], yaw_deg: -10,
     lidar_reflectivity: 0.6, radar_rcs: 20}
  - {type: box, name: moving_car, center: [0, 22, 0.75], size: [4.5, 1.8, 1.5],
     lidar_reflectivity: 0.6, radar_rcs: 20, motion: {axis: [1, 0, 0], amplitude: 20, period_s: 20}}
