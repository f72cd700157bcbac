# An airfield apron: the open_field path on a ground plane whose objects all stand beyond
# ~35 m, so the scan's geometry is the ground alone (d = 2 in every window: x, y and yaw
# unconstrained by the LiDAR). Beyond DESIGN.md's five scenes: open_field's vehicles at
# ~20 m give the LiDAR x-y and yaw there, and LIO does not drift on it; here it does
# (LIO ATE 3-9 m). The radar still sees the far poles and vehicles (strong RCS) and the
# ground. Not part of the suite's degenerate set; run it with `bench-suite --scenes airfield`.
name: airfield
description: "ground plane, poles and vehicles beyond 35 m, one moving car; LiDAR x-y/yaw free"
duration_s: 62
path:
  speed_mps: 1.0
  harmonics: 24
  waypoints: [[0, -5, 0.6], [8, -5, 0.6], [8, 5, 0.6], [-8, 5, 0.6], [-8, -5, 0.6]]
primitives:
  - {type: plane, name: ground, normal: [0, 0, 1], offset: 0, lidar_reflectivity: 0.2, radar_rcs: 0.3}
  - {type: cylinder, name: pole_a, base: [46, 10, 0], radius: 0.12, height: 6, radar_rcs: 15}
  - {type: cylinder, name: pole_b, base: [-40, 30, 0], radius: 0.12, height: 6, radar_rcs: 15}
  - {type: cylinder, name: pole_c, base: [8, -48, 0], radius: 0.12, height: 6, radar_rcs: 15}
  - {type: cylinder, name: post, base: [-50, -16, 0], radius: 0.06, height: 1.2, radar_rcs: 6,
     repeat: {count: 6, step: [0, 4, 0]}}
  - {type: box, name: van, center: [40, -34, 1.1], size: [5, 2, 2.2], yaw_deg: 30,
     lidar_reflectivity: 0.6, radar_rcs: 20}
  - {type: box, name: car, center: [-38, -40, 0.75], size: [4.5, 1.8, 1.5], yaw_deg: -10,
     lidar_reflectivity: 0.6, radar_rcs: 20}
  - {type: box, name: moving_car, center: [0, 42, 0.75], size: [4.5, 1.8, 1.5],
     lidar_reflectivity: 0.6, radar_rcs: 20, motion: {axis: [1, 0, 0], amplitude: 20, period_s: 20}}
