# Indoors: a 28 x 18 x 3 m floor split by a wall with two doors, stub walls, pillars,
# furniture and a staircase. Many planes in all directions: well constrained.
name: building
description: "rooms, doors, pillars, stairs, furniture; well constrained"
duration_s: 62
path:
  speed_mps: 1.0
  harmonics: 24
  # south room west->east, through the east door, north room east->west, west door back
  waypoints: [[0, -4.5, 0.6], [9, -4.5, 0.6], [9, 4.5, 0.6], [-9, 4.5, 0.6], [-9, -4.5, 0.6]]
primitives:
  - {type: box, name: shell, center: [0, 0, 1.5], size: [28, 18, 3], lidar_reflectivity: 0.5}
  - {type: box, name: wall_w, center: [-12, 0, 1.5], size: [4, 0.2, 3]}
  - {type: box, name: wall_c, center: [0, 0, 1.5], size: [16, 0.2, 3]}
  - {type: box, name: wall_e, center: [12, 0, 1.5], size: [4, 0.2, 3]}
  - {type: box, name: stub_1, center: [-3, -7.75, 1.5], size: [0.2, 2.5, 3]}
  - {type: box, name: stub_2, center: [4, -7.75, 1.5], size: [0.2, 2.5, 3]}
  - {type: box, name: stub_3, center: [-4, 7.75, 1.5], size: [0.2, 2.5, 3]}
  - {type: box, name: stub_4, center: [3, 7.75, 1.5], size: [0.2, 2.5, 3]}
  - {type: box, name: pillar, center: [-4.5, -2, 1.5], size: [0.5, 0.5, 3], radar_rcs: 3,
     repeat: {count: 2, step: [9, 0, 0]}}
  - {type: box, name: pillar_n, center: [-4.5, 2, 1.5], size: [0.5, 0.5, 3], radar_rcs: 3,
     repeat: {count: 2, step: [9, 0, 0]}}
  - {type: box, name: table_1, center: [-6, -7, 0.375], size: [1.6, 0.8, 0.75], radar_rcs: 2}
  - {type: box, name: table_2, center: [6, 7, 0.375], size: [1.6, 0.8, 0.75], radar_rcs: 2}
  - {type: box, name: cabinet_1, center: [13.6, -5, 1], size: [0.6, 2, 2], radar_rcs: 4}
  - {type: box, name: cabinet_2, center: [-13.6, 5, 1], size: [0.6, 2, 2], radar_rcs: 4}
  - {type: box, name: step_1, center: [12, 5.25, 0.085], size: [3, 0.5, 0.17]}
  - {type: box, name: step_2, center: [12, 5.75, 0.17], size: [3, 0.5, 0.34]}
  - {type: box, name: step_3, center: [12, 6.25, 0.255], size: [3, 0.5, 0.51]}
  - {type: box, name: step_4, center: [12, 6.75, 0.34], size: [3, 0.5, 0.68]}
  - {type: box, name: step_5, center: [12, 7.25, 0.425], size: [3, 0.5, 0.85]}
  - {type: box, name: step_6, center: [12, 7.75, 0.51], size: [3, 0.5, 1.02]}
  - {type: box, name: step_7, center: [12, 8.25, 0.595], size: [3, 0.5, 1.19]}
  - {type: box, name: landing, center: [12, 8.75, 0.68], size: [3, 0.5, 1.36]}
  - {type: box, name: radiator, center: [-8, -8.9, 0.5], size: [1.2, 0.12, 0.6], radar_rcs: 10,
     repeat: {count: 3, step: [8, 0, 0]}}
  - {type: cylinder, name: visitor, base: [-2, -6.6, 0], radius: 0.25, height: 1.7, radar_rcs: 2,
     motion: {axis: [1, 0, 0], amplitude: 3, period_s: 12}}
