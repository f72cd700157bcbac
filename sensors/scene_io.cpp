// Scene input and output: the YAML scene format (DESIGN.md section 8), the compiled-in
// presets (config/scenes/*.yaml) and the PLY export. The geometry is in scene.cpp.
#include <yaml-cpp/yaml.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <sstream>

#include "sensors/scene.hpp"

namespace trail::sensors {

namespace detail {
struct PresetText {
  const char* name;
  const char* yaml;
};
extern const PresetText kScenePresets[];
extern const int kNumScenePresets;
}  // namespace detail

namespace {

constexpr double kPi = 3.14159265358979323846;

struct ParseError {
  std::string message;
};

std::string where(const YAML::Node& n) {
  return "line " + std::to_string(n.Mark().line + 1);
}

double get_double(const YAML::Node& n, const char* key, double fallback, bool required = false) {
  const YAML::Node v = n[key];
  if (!v) {
    if (required) throw ParseError{where(n) + ": missing key '" + key + "'"};
    return fallback;
  }
  try {
    const double x = v.as<double>();
    if (!std::isfinite(x)) throw ParseError{where(v) + ": '" + key + "' is not finite"};
    return x;
  } catch (const YAML::Exception&) {
    throw ParseError{where(v) + ": '" + key + "' must be a number"};
  }
}

// An integer setting in [lo, hi]; checked as a double first, since a double outside int's
// range does not convert.
int get_int(const YAML::Node& n, const char* key, int fallback, int lo, int hi) {
  const double x = get_double(n, key, fallback);
  if (!(x == std::floor(x) && x >= lo && x <= hi))
    throw ParseError{where(n[key] ? n[key] : n) + ": '" + key + "' must be an integer in [" +
                     std::to_string(lo) + ", " + std::to_string(hi) + "]"};
  return static_cast<int>(x);
}

// Upper bound on the primitives of one scene (after tubes are split and repeats expanded):
// far above any real scene, low enough that a typo like `count: 100000` on a long tube is
// an error instead of gigabytes of primitives.
constexpr std::size_t kMaxPrimitives = 1000000;

Eigen::Vector3d to_vec3(const YAML::Node& v, const std::string& key) {
  if (!v.IsSequence() || v.size() != 3)
    throw ParseError{where(v) + ": '" + key + "' must be a list of 3 numbers"};
  Eigen::Vector3d out;
  for (int i = 0; i < 3; ++i) {
    try {
      out[i] = v[i].as<double>();
    } catch (const YAML::Exception&) {
      throw ParseError{where(v) + ": '" + key + "' must be a list of 3 numbers"};
    }
    if (!std::isfinite(out[i])) throw ParseError{where(v) + ": '" + key + "' is not finite"};
  }
  return out;
}

Eigen::Vector3d get_vec3(const YAML::Node& n, const char* key, const Eigen::Vector3d& fallback,
                         bool required = false) {
  const YAML::Node v = n[key];
  if (!v) {
    if (required) throw ParseError{where(n) + ": missing key '" + key + "'"};
    return fallback;
  }
  return to_vec3(v, key);
}

Eigen::Vector3d unit(const Eigen::Vector3d& v, const YAML::Node& n, const char* key) {
  if (v.norm() < 1e-9) throw ParseError{where(n) + ": '" + key + "' must be non-zero"};
  return v.normalized();
}

void positive(double v, const YAML::Node& n, const char* key) {
  if (!(v > 0.0)) throw ParseError{where(n) + ": '" + key + "' must be > 0"};
}

// Appends mitred tube segments along a polyline.
void add_tube(const std::vector<Eigen::Vector3d>& pts, double radius, const Primitive& proto,
              std::vector<Primitive>* out) {
  const int n = static_cast<int>(pts.size());
  for (int i = 0; i + 1 < n; ++i) {
    Primitive seg = proto;
    seg.type = PrimitiveType::kTubeSegment;
    seg.center = pts[i];
    seg.end = pts[i + 1];
    seg.radius = radius;
    seg.axis = (pts[i + 1] - pts[i]).normalized();
    const Eigen::Vector3d prev = i > 0 ? Eigen::Vector3d((pts[i] - pts[i - 1]).normalized()) : seg.axis;
    const Eigen::Vector3d next =
        i + 2 < n ? Eigen::Vector3d((pts[i + 2] - pts[i + 1]).normalized()) : seg.axis;
    seg.clip0 = (prev + seg.axis).normalized();  // bisector planes: mitre joints
    seg.clip1 = (seg.axis + next).normalized();
    if (!proto.name.empty()) seg.name = proto.name + "#" + std::to_string(i);
    out->push_back(seg);
  }
}

void parse_primitive(const YAML::Node& n, std::vector<Primitive>* out) {
  if (!n.IsMap()) throw ParseError{where(n) + ": a primitive must be a map"};
  if (!n["type"]) throw ParseError{where(n) + ": primitive without 'type'"};
  const std::string type = n["type"].as<std::string>();
  Primitive p;
  p.name = n["name"] ? n["name"].as<std::string>() : type;
  p.lidar_reflectivity = get_double(n, "lidar_reflectivity", 0.5);
  p.radar_rcs = get_double(n, "radar_rcs", 1.0);
  if (p.lidar_reflectivity < 0.0 || p.lidar_reflectivity > 1.0)
    throw ParseError{where(n) + ": 'lidar_reflectivity' must be in [0, 1]"};
  if (p.radar_rcs < 0.0) throw ParseError{where(n) + ": 'radar_rcs' must be >= 0"};
  std::vector<Primitive> made;
  if (type == "plane") {
    p.type = PrimitiveType::kPlane;
    p.normal = unit(get_vec3(n, "normal", Eigen::Vector3d::Zero(), true), n, "normal");
    p.offset = get_double(n, "offset", 0.0);
    p.mirror = true;
    made.push_back(p);
  } else if (type == "box") {
    p.type = PrimitiveType::kBox;
    p.center = get_vec3(n, "center", Eigen::Vector3d::Zero(), true);
    p.half = 0.5 * get_vec3(n, "size", Eigen::Vector3d::Zero(), true);
    if (p.half.minCoeff() <= 0.0) throw ParseError{where(n) + ": 'size' must be > 0"};
    p.yaw = get_double(n, "yaw_deg", 0.0) * kPi / 180.0;
    p.mirror = true;
    made.push_back(p);
  } else if (type == "cylinder") {
    p.type = PrimitiveType::kCylinder;
    p.center = get_vec3(n, "base", Eigen::Vector3d::Zero(), true);
    p.axis = unit(get_vec3(n, "axis", Eigen::Vector3d::UnitZ()), n, "axis");
    p.radius = get_double(n, "radius", 0.0, true);
    p.height = get_double(n, "height", 0.0, true);
    positive(p.radius, n, "radius");
    positive(p.height, n, "height");
    made.push_back(p);
  } else if (type == "sphere") {
    p.type = PrimitiveType::kSphere;
    p.center = get_vec3(n, "center", Eigen::Vector3d::Zero(), true);
    p.radius = get_double(n, "radius", 0.0, true);
    positive(p.radius, n, "radius");
    made.push_back(p);
  } else if (type == "tube") {
    const YAML::Node pts = n["points"];
    if (!pts || !pts.IsSequence() || pts.size() < 2)
      throw ParseError{where(n) + ": 'points' must list >= 2 points"};
    std::vector<Eigen::Vector3d> v;
    for (const auto& q : pts) v.push_back(to_vec3(q, "points"));
    for (size_t i = 1; i < v.size(); ++i)
      if ((v[i] - v[i - 1]).norm() < 1e-6) throw ParseError{where(n) + ": repeated tube point"};
    const double r = get_double(n, "radius", 0.0, true);
    positive(r, n, "radius");
    add_tube(v, r, p, &made);
  } else if (type == "tube_arc") {
    const Eigen::Vector3d c = get_vec3(n, "center", Eigen::Vector3d::Zero(), true);
    const double R = get_double(n, "arc_radius", 0.0, true);
    const double a0 = get_double(n, "start_deg", 0.0) * kPi / 180.0;
    const double sweep = get_double(n, "sweep_deg", 0.0, true) * kPi / 180.0;
    const int segs = get_int(n, "segments", 24, 1, 10000);
    const double r = get_double(n, "radius", 0.0, true);
    positive(R, n, "arc_radius");
    positive(r, n, "radius");
    if (segs < 1 || std::abs(sweep) < 1e-9) throw ParseError{where(n) + ": empty arc"};
    std::vector<Eigen::Vector3d> v;
    for (int i = 0; i <= segs; ++i) {
      const double a = a0 + sweep * i / segs;
      v.push_back(c + R * Eigen::Vector3d(std::cos(a), std::sin(a), 0.0));
    }
    add_tube(v, r, p, &made);
  } else {
    throw ParseError{where(n) + ": unknown primitive type '" + type + "'"};
  }
  if (n["mirror"]) {
    for (auto& m : made) m.mirror = n["mirror"].as<bool>();
  }
  if (const YAML::Node mo = n["motion"]) {
    if (made.size() != 1 || made[0].type == PrimitiveType::kPlane ||
        made[0].type == PrimitiveType::kTubeSegment)
      throw ParseError{where(mo) + ": 'motion' is only for box, cylinder and sphere"};
    Motion& m = made[0].motion;
    m.enabled = true;
    m.axis = unit(get_vec3(mo, "axis", Eigen::Vector3d::Zero(), true), mo, "axis");
    m.amplitude_m = get_double(mo, "amplitude", 0.0, true);
    m.period_s = get_double(mo, "period_s", 0.0, true);
    positive(m.period_s, mo, "period_s");
    m.phase_rad = get_double(mo, "phase_deg", 0.0) * kPi / 180.0;
  }
  int count = 1;
  Eigen::Vector3d step = Eigen::Vector3d::Zero();
  if (const YAML::Node rep = n["repeat"]) {
    if (!rep["count"]) throw ParseError{where(rep) + ": missing key 'count'"};
    count = get_int(rep, "count", 1, 1, 100000);
    step = get_vec3(rep, "step", Eigen::Vector3d::Zero(), true);
  }
  if (out->size() + made.size() * static_cast<std::size_t>(count) > kMaxPrimitives)
    throw ParseError{where(n) + ": more than " + std::to_string(kMaxPrimitives) +
                     " primitives in the scene (tube segments and repeats included)"};
  for (int k = 0; k < count; ++k) {
    for (Primitive m : made) {
      const Eigen::Vector3d s = static_cast<double>(k) * step;
      m.center += s;
      m.end += s;
      if (m.type == PrimitiveType::kPlane) m.offset += m.normal.dot(s);
      if (count > 1) m.name += "[" + std::to_string(k) + "]";
      out->push_back(m);
    }
  }
}

}  // namespace

bool parse_scene_yaml(const std::string& text, const std::string& source, Scene* scene,
                      std::string* error) {
  try {
    const YAML::Node root = YAML::Load(text);
    if (!root.IsMap()) throw ParseError{"top level must be a map"};
    Scene s;
    s.name_ = root["name"] ? root["name"].as<std::string>() : "unnamed";
    s.description_ = root["description"] ? root["description"].as<std::string>() : "";
    s.default_duration_s_ = get_double(root, "duration_s", 62.0);
    positive(s.default_duration_s_, root, "duration_s");
    const YAML::Node path = root["path"];
    if (!path) throw ParseError{where(root) + ": missing key 'path'"};
    s.path_.speed_mps = get_double(path, "speed_mps", 1.0);
    positive(s.path_.speed_mps, path, "speed_mps");
    s.path_.harmonics = get_int(path, "harmonics", 24, 1, 200);
    const YAML::Node wps = path["waypoints"];
    if (!wps || !wps.IsSequence() || wps.size() < 2)
      throw ParseError{where(path) + ": 'waypoints' must list >= 2 points"};
    for (const auto& w : wps) s.path_.waypoints.push_back(to_vec3(w, "waypoints"));
    const YAML::Node prims = root["primitives"];
    if (!prims || !prims.IsSequence() || prims.size() == 0)
      throw ParseError{where(root) + ": 'primitives' must be a non-empty list"};
    for (const auto& p : prims) parse_primitive(p, &s.prims_);
    if (root["sensors"]) {
      YAML::Emitter e;
      e << root["sensors"];
      s.sensors_yaml_ = e.c_str();
    }
    s.finalize();
    *scene = std::move(s);
    return true;
  } catch (const ParseError& e) {
    if (error) *error = source + ": " + e.message;
  } catch (const YAML::Exception& e) {
    if (error)
      *error = source + ": line " + std::to_string(e.mark.line + 1) + ": " + e.msg;
  }
  return false;
}

std::vector<std::string> list_scene_presets() {
  std::vector<std::string> names;
  for (int i = 0; i < detail::kNumScenePresets; ++i) names.push_back(detail::kScenePresets[i].name);
  return names;
}

std::string scene_preset_yaml(const std::string& name) {
  for (int i = 0; i < detail::kNumScenePresets; ++i)
    if (name == detail::kScenePresets[i].name) return detail::kScenePresets[i].yaml;
  return "";
}

bool load_scene_preset(const std::string& name, Scene* scene, std::string* error) {
  const std::string text = scene_preset_yaml(name);
  if (text.empty()) {
    if (error) {
      std::string all;
      for (const auto& n : list_scene_presets()) all += (all.empty() ? "" : ", ") + n;
      *error = "unknown scene preset '" + name + "' (presets: " + all + ")";
    }
    return false;
  }
  return parse_scene_yaml(text, "preset " + name, scene, error);
}

bool load_scene_file(const std::string& path, Scene* scene, std::string* error) {
  std::ifstream in(path);
  if (!in) {
    if (error) *error = path + ": cannot open scene file";
    return false;
  }
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_scene_yaml(ss.str(), path, scene, error);
}

bool load_scene(const std::string& name_or_path, Scene* scene, std::string* error) {
  if (!scene_preset_yaml(name_or_path).empty())
    return load_scene_preset(name_or_path, scene, error);
  const bool looks_like_file = name_or_path.find('/') != std::string::npos ||
                               name_or_path.find(".yaml") != std::string::npos ||
                               name_or_path.find(".yml") != std::string::npos;
  if (looks_like_file) return load_scene_file(name_or_path, scene, error);
  return load_scene_preset(name_or_path, scene, error);
}

bool export_scene_ply(const Scene& scene, const std::string& path, std::string* error,
                      int rays_per_station, double max_range_m) {
  std::vector<Eigen::Vector3f> pts;
  std::vector<float> inten;
  const auto& wp = scene.path().waypoints;
  std::vector<Eigen::Vector3d> stations;
  for (size_t i = 0; i < wp.size(); ++i) {
    const Eigen::Vector3d a = wp[i], b = wp[(i + 1) % wp.size()];
    const int n = std::max(1, static_cast<int>(std::ceil((b - a).norm() / 2.0)));
    for (int k = 0; k < n; ++k) stations.push_back(a + (b - a) * (static_cast<double>(k) / n));
  }
  const double golden = kPi * (3.0 - std::sqrt(5.0));
  for (const auto& o : stations) {
    for (int i = 0; i < rays_per_station; ++i) {
      // Fibonacci sphere: uniform omnidirectional rays.
      const double z = 1.0 - 2.0 * (i + 0.5) / rays_per_station;
      const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
      const Eigen::Vector3d d(r * std::cos(golden * i), r * std::sin(golden * i), z);
      Hit h;
      if (!scene.cast(o, d, 1e-6, max_range_m, 0.0, false, &h)) continue;
      pts.push_back(h.point.cast<float>());
      inten.push_back(static_cast<float>(scene.primitives()[h.primitive].lidar_reflectivity));
    }
  }
  std::ofstream out(path, std::ios::binary);
  if (!out) {
    if (error) *error = path + ": cannot open for writing";
    return false;
  }
  out << "ply\nformat binary_little_endian 1.0\ncomment trail-odom scene " << scene.name()
      << "\nelement vertex " << pts.size()
      << "\nproperty float x\nproperty float y\nproperty float z\nproperty float intensity\n"
         "end_header\n";
  for (size_t i = 0; i < pts.size(); ++i) {
    float v[4] = {pts[i].x(), pts[i].y(), pts[i].z(), inten[i]};
    out.write(reinterpret_cast<const char*>(v), sizeof(v));
  }
  if (!out) {
    if (error) *error = path + ": write failed";
    return false;
  }
  return true;
}

}  // namespace trail::sensors
