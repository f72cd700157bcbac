# A rectangular loop of 2.4 m wide corridors (outer 22 x 14 m, 3 m high) around a block;
# the corridors are weak along their axis, the four corners constrain everything.
name: corridor_loop
description: "rectangular corridor loop, door frames, informative corners"
duration_s: 62
path:
  speed_mps: 1.0
  harmonics: 24
  waypoints: [[0, -5.8, 0.6], [9.8, -5.8, 0.6], [9.8, 5.8, 0.6], [-9.8, 5.8, 0.6], [-9.8, -5.8, 0.6]]
primitives:
  - {type: box, name: outer, center: [0, 0, 1.5], size: [22, 14, 3], lidar_reflectivity: 0.5}
  - {type: box, name: block, center: [0, 0, 1.5], size: [17.2, 9.2, 3], lidar_reflectivity: 0.5}
  - {type: box, name: door_s, center: [-6, -6.98, 1.05], size: [1.1, 0.06, 2.1],
     lidar_reflectivity: 0.7, radar_rcs: 2, repeat: {count: 3, step: [6, 0, 0]}}
  - {type: box, name: door_n, center: [-4, 6.98, 1.05], size: [1.1, 0.06, 2.1],
     lidar_reflectivity: 0.7, radar_rcs: 2, repeat: {count: 2, step: [8, 0, 0]}}
  - {type: box, name: extinguisher, center: [10.95, -1, 0.8], size: [0.1, 0.25, 0.5], radar_rcs: 8}
  - {type: box, name: radiator, center: [-10.9, 2, 0.5], size: [0.12, 1.2, 0.6], radar_rcs: 10}
  - {type: box, name: ceiling_lamp, center: [-8, -5.8, 2.95], size: [1.2, 0.3, 0.08],
     lidar_reflectivity: 0.9, radar_rcs: 5, repeat: {count: 5, step: [4, 0, 0]}}
  - {type: cylinder, name: person, base: [0, 6.6, 0], radius: 0.25, height: 1.7, radar_rcs: 2,
     motion: {axis: [1, 0, 0], amplitude: 6, period_s: 14}}
