# A long road/bike tunnel: LiDAR-degenerate along its axis (d = 1 most of the time).
# Tube radius 2.6 m, centre 1.6 m above a flat floor; straight for 85 m, then a gentle
# curve. Sparse fixtures: ceiling lamps every 15 m, a continuous cable tray, shallow ring
# joints every 10 m, a closed portal 25 m behind the start.
name: tunnel
description: "straight + curved tube, sparse lamps / cable tray / joints; axis weak"
duration_s: 62
path:
  speed_mps: 1.0
  harmonics: 40
  # out and back along the axis (U-turn at x = 28), IMU 0.6 m above the floor
  waypoints: [[0, 0, 0.6], [28, 0, 0.6], [28, 1.4, 0.6], [-2, 1.4, 0.6], [-2, 0, 0.6]]
primitives:
  - {type: plane, name: floor, normal: [0, 0, 1], offset: 0, lidar_reflectivity: 0.25, radar_rcs: 0.3}
  - {type: tube, name: tube, points: [[-25, 0, 1.6], [60, 0, 1.6]], radius: 2.6,
     lidar_reflectivity: 0.35, radar_rcs: 1.0}
  - {type: tube_arc, name: curve, center: [60, 150, 1.6], arc_radius: 150, start_deg: -90,
     sweep_deg: 20, segments: 10, radius: 2.6, lidar_reflectivity: 0.35}
  - {type: box, name: portal, center: [-25.1, 0, 2], size: [0.2, 6, 4.4], lidar_reflectivity: 0.5}
  - {type: tube, name: joint, points: [[-20, 0, 1.6], [-19.85, 0, 1.6]], radius: 2.56,
     lidar_reflectivity: 0.3, repeat: {count: 8, step: [10, 0, 0]}}
  - {type: box, name: lamp, center: [-17, 0.0, 4.05], size: [0.7, 0.3, 0.12],
     lidar_reflectivity: 0.9, radar_rcs: 12, repeat: {count: 5, step: [15, 0, 0]}}
  - {type: box, name: cable_tray, center: [17, 2.05, 2.9], size: [84, 0.35, 0.1],
     lidar_reflectivity: 0.4, radar_rcs: 4}
  - {type: box, name: niche_sign, center: [20, -2.45, 1.6], size: [0.4, 0.05, 0.6],
     lidar_reflectivity: 0.95, radar_rcs: 6}
  - {type: box, name: cyclist, center: [40, -1.2, 0.9], size: [1.7, 0.5, 1.6], radar_rcs: 4,
     motion: {axis: [1, 0, 0], amplitude: 12, period_s: 40}}
