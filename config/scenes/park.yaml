# A park: ground plane with sparse trees (trunk + crown), benches and lamp posts; weak in
# the horizontal plane.
name: park
description: "ground, sparse trees and benches, a pedestrian"
duration_s: 62
path:
  speed_mps: 1.0
  harmonics: 24
  waypoints: [[0, 0, 0.6], [9, 0, 0.6], [9, 11, 0.6], [-9, 11, 0.6], [-9, 0, 0.6]]
primitives:
  - {type: plane, name: ground, normal: [0, 0, 1], offset: 0, lidar_reflectivity: 0.2, radar_rcs: 0.3}
  - {type: cylinder, name: trunk_1, base: [4, 4, 0], radius: 0.2, height: 3, radar_rcs: 6}
  - {type: sphere, name: crown_1, center: [4, 4, 3.8], radius: 1.5, lidar_reflectivity: 0.3, radar_rcs: 0.5}
  - {type: cylinder, name: trunk_2, base: [-5, 6, 0], radius: 0.25, height: 3, radar_rcs: 6}
  - {type: sphere, name: crown_2, center: [-5, 6, 4.0], radius: 1.8, lidar_reflectivity: 0.3, radar_rcs: 0.5}
  - {type: cylinder, name: trunk_3, base: [14, 3, 0], radius: 0.2, height: 3, radar_rcs: 6}
  - {type: sphere, name: crown_3, center: [14, 3, 3.6], radius: 1.4, lidar_reflectivity: 0.3, radar_rcs: 0.5}
  - {type: cylinder, name: trunk_4, base: [-13, 8, 0], radius: 0.3, height: 3.5, radar_rcs: 6}
  - {type: sphere, name: crown_4, center: [-13, 8, 4.5], radius: 2.0, lidar_reflectivity: 0.3, radar_rcs: 0.5}
  - {type: cylinder, name: trunk_5, base: [3, 15, 0], radius: 0.2, height: 3, radar_rcs: 6}
  - {type: cylinder, name: trunk_6, base: [-4, -4, 0], radius: 0.2, height: 3, radar_rcs: 6}
  - {type: cylinder, name: trunk_7, base: [12, -6, 0], radius: 0.25, height: 3, radar_rcs: 6}
  - {type: cylinder, name: trunk_8, base: [20, 12, 0], radius: 0.3, height: 4, radar_rcs: 6}
  - {type: cylinder, name: trunk_9, base: [-18, -2, 0], radius: 0.3, height: 4, radar_rcs: 6}
  - {type: cylinder, name: trunk_10, base: [6, 21, 0], radius: 0.25, height: 4, radar_rcs: 6}
  - {type: box, name: bench_1, center: [2, -2, 0.25], size: [1.8, 0.5, 0.5], lidar_reflectivity: 0.5, radar_rcs: 4}
  - {type: box, name: bench_2, center: [-6, 2.5, 0.25], size: [1.8, 0.5, 0.5], yaw_deg: 90, radar_rcs: 4}
  - {type: box, name: bench_3, center: [11.5, 7, 0.25], size: [1.8, 0.5, 0.5], yaw_deg: 80, radar_rcs: 4}
  - {type: cylinder, name: lamp_post, base: [-11, 13, 0], radius: 0.08, height: 4, radar_rcs: 12}
  - {type: cylinder, name: lamp_post_2, base: [11, -2.5, 0], radius: 0.08, height: 4, radar_rcs: 12}
  - {type: cylinder, name: pedestrian, base: [0, 14, 0], radius: 0.25, height: 1.7, radar_rcs: 2,
     motion: {axis: [1, 0, 0], amplitude: 8, period_s: 16}}
