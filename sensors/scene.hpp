#pragma once
// Scenes for the simulator: worlds built from analytic primitives, ray cast exactly.
//
// A scene is plain data (primitives + a walking path + optional sensor overrides) and is
// described in YAML (config/scenes/*.yaml are the presets, compiled into the library).
// Scene frame = world frame of the ground truth: z up, gravity (0, 0, -g).
//
// YAML schema (all lengths in metres, angles in degrees):
//   name: tunnel
//   description: "..."
//   duration_s: 62                       # default sequence length (standstill included)
//   path:                                # closed walking loop, started at waypoints[0]
//     speed_mps: 1.0
//     harmonics: 24                      # Fourier harmonics of the smoothed loop
//     waypoints: [[x, y, z], ...]        # IMU positions; the loop closes back to [0]
//   primitives:
//     - {type: plane,    normal: [0,0,1], offset: 0}            # n^T x = offset
//     - {type: box,      center: [..], size: [..], yaw_deg: 0}  # hit from in- or outside
//     - {type: cylinder, base: [..], radius: r, height: h, axis: [0,0,1]}  # capped
//     - {type: sphere,   center: [..], radius: r}
//     - {type: tube,     points: [[..], ...], radius: r}       # polyline centre, mitred
//     - {type: tube_arc, center: [..], arc_radius: R, start_deg: a, sweep_deg: s,
//                        radius: r, segments: n}               # horizontal arc of a tube
//   Every primitive also takes: name, lidar_reflectivity (0..1, default 0.5),
//   radar_rcs (relative radar cross-section, default 1), mirror (bool: may create
//   multipath ghosts; default true for planes and boxes), repeat: {count: n, step: [..]}
//   (n copies shifted by step), and for box/cylinder/sphere
//   motion: {axis: [..], amplitude: a, period_s: T, phase_deg: p}
//   (a moving object: offset(t) = axis * a * sin(2 pi t / T + p); dropped by --clean).
//   sensors: {...}   optional overrides of the sensor configuration (see simulator.hpp).
#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

namespace trail::sensors {

enum class PrimitiveType { kPlane, kBox, kCylinder, kSphere, kTubeSegment };

/// Sinusoidal translation of a moving object: offset(t) = axis * amplitude * sin(w t + phase).
struct Motion {
  bool enabled = false;
  Eigen::Vector3d axis = Eigen::Vector3d::UnitX();  ///< unit direction
  double amplitude_m = 0.0;                         ///< [m]
  double period_s = 1.0;                            ///< [s]
  double phase_rad = 0.0;                           ///< [rad]
  Eigen::Vector3d offset(double t) const;
  Eigen::Vector3d velocity(double t) const;  ///< d offset / dt [m/s]
};

/// One analytic primitive. Fields used depend on the type (see scene YAML schema above).
struct Primitive {
  PrimitiveType type = PrimitiveType::kPlane;
  std::string name;
  // plane: normal (unit) and offset (n^T x = offset)
  // box: center, half (half extents), yaw [rad] about z
  // cylinder: center = base centre, axis (unit), radius, height
  // sphere: center, radius
  // tube segment: center = start point, end = end point, radius; the segment is clipped by
  //   the mitre planes through start (normal clip0, keep clip0^T (x - start) >= 0) and end
  //   (normal clip1, keep clip1^T (x - end) <= 0).
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  double offset = 0.0;
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Vector3d half = Eigen::Vector3d::Ones();
  double yaw = 0.0;
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();
  double radius = 1.0;
  double height = 1.0;
  Eigen::Vector3d end = Eigen::Vector3d::Zero();
  Eigen::Vector3d clip0 = Eigen::Vector3d::UnitX();
  Eigen::Vector3d clip1 = Eigen::Vector3d::UnitX();

  double lidar_reflectivity = 0.5;  ///< [0..1]
  double radar_rcs = 1.0;           ///< relative radar cross-section
  bool mirror = false;              ///< planar faces may produce multipath ghosts
  Motion motion;                    ///< moving object (box, cylinder, sphere only)
};

/// Result of a ray cast. t is the ray parameter (distance for a unit direction).
struct Hit {
  double t = 0.0;                                   ///< [m]
  Eigen::Vector3d point = Eigen::Vector3d::Zero();  ///< world [m]
  Eigen::Vector3d normal = Eigen::Vector3d::Zero(); ///< unit, facing the ray origin
  int primitive = -1;                               ///< index into Scene::primitives()
  bool planar = false;                              ///< hit a flat face (plane or box)
};

/// Ray-primitive intersection, exact. Returns the smallest t in (t_min, t_max) or false.
/// `time` is used only for moving primitives. dir must be unit length.
bool intersect(const Primitive& prim, const Eigen::Vector3d& origin, const Eigen::Vector3d& dir,
               double t_min, double t_max, double time, Hit* hit);

/// The walking path of a scene (closed loop of IMU positions).
struct PathSpec {
  double speed_mps = 1.0;                  ///< [m/s] nominal walking speed
  int harmonics = 24;                      ///< Fourier harmonics of the smoothed loop
  std::vector<Eigen::Vector3d> waypoints;  ///< [m] polygon, closes back to the first
};

class Scene {
 public:
  Scene() = default;

  const std::string& name() const { return name_; }
  const std::string& description() const { return description_; }
  double default_duration_s() const { return default_duration_s_; }
  const PathSpec& path() const { return path_; }
  const std::vector<Primitive>& primitives() const { return prims_; }
  /// Raw YAML text of the optional `sensors:` section ("" when absent).
  const std::string& sensors_yaml() const { return sensors_yaml_; }

  /// Nearest hit along origin + t dir, t in (t_min, t_max). With include_moving = false the
  /// moving objects are ignored (as with --clean). `time` positions the moving objects.
  bool cast(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double t_min,
            double t_max, double time, bool include_moving, Hit* hit) const;

  /// Distance from x to the nearest static surface (for tests; exact for all types).
  double distance_to_surface(const Eigen::Vector3d& x, bool include_moving = false,
                             double time = 0.0) const;

  /// Adds a primitive (tests, programmatic scenes); call finalize() afterwards.
  void add(const Primitive& prim);
  void set_path(const PathSpec& path) { path_ = path; }
  void set_name(const std::string& name) { name_ = name; }
  /// Builds the acceleration structure; must be called after the last add().
  void finalize();

 private:
  friend bool parse_scene_yaml(const std::string&, const std::string&, Scene*, std::string*);
  struct Node {
    Eigen::Vector3d lo, hi;
    int left = -1, right = -1;  // children (internal) or -1
    int first = 0, count = 0;   // leaf range into bvh_prims_
  };
  int build(int first, int count, int depth);
  std::string name_ = "unnamed";
  std::string description_;
  double default_duration_s_ = 62.0;
  PathSpec path_;
  std::vector<Primitive> prims_;
  std::string sensors_yaml_;
  std::vector<int> unbounded_;  // static primitives without a finite box (planes)
  std::vector<int> moving_;
  std::vector<int> bvh_prims_;  // static bounded primitives, BVH order
  std::vector<Eigen::Vector3d> prim_lo_, prim_hi_;
  std::vector<Node> nodes_;
};

/// Parses scene YAML text; `source` names the text in error messages. Returns false and
/// sets *error (naming source, line and key) on any problem.
bool parse_scene_yaml(const std::string& text, const std::string& source, Scene* scene,
                      std::string* error);
/// Names of the presets compiled into the library (tunnel, corridor_loop, ...).
std::vector<std::string> list_scene_presets();
/// YAML text of a preset, or "" if unknown.
std::string scene_preset_yaml(const std::string& name);
bool load_scene_preset(const std::string& name, Scene* scene, std::string* error);
bool load_scene_file(const std::string& path, Scene* scene, std::string* error);
/// A preset name or a path to a .yaml file.
bool load_scene(const std::string& name_or_path, Scene* scene, std::string* error);

/// Writes the static scene surfaces visible from the walking path as a binary PLY point
/// cloud (float x, y, z, intensity): omnidirectional rays of `rays_per_station` from a
/// station every 2 m of the path polygon, up to max_range_m.
bool export_scene_ply(const Scene& scene, const std::string& path, std::string* error,
                      int rays_per_station = 20000, double max_range_m = 60.0);

}  // namespace trail::sensors
