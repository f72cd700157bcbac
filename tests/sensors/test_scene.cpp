// Ray-primitive intersections against hand-computed cases, the BVH against brute force,
// the presets (load, path clear of obstacles, return to start) and YAML errors.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <fstream>

#include "sensors/random.hpp"
#include "sensors/scene.hpp"
#include "sensors/trajectory.hpp"

using namespace trail::sensors;
using Eigen::Vector3d;

namespace {
Scene scene_from(const std::string& yaml) {
  Scene s;
  std::string err;
  REQUIRE(parse_scene_yaml(yaml, "test", &s, &err));
  return s;
}
const char* kPath = "path: {waypoints: [[0, 0, 0], [1, 0, 0]]}\n";
}  // namespace

TEST_CASE("ray-plane and ray-box intersections are exact", "[scene]") {
  Primitive plane;
  plane.type = PrimitiveType::kPlane;
  plane.normal = Vector3d::UnitZ();
  Hit h;
  REQUIRE(intersect(plane, Vector3d(0, 0, 1), Vector3d(0, 0, -1), 0, 100, 0, &h));
  CHECK(h.t == Approx(1.0));
  CHECK(h.normal.isApprox(Vector3d::UnitZ()));
  CHECK_FALSE(intersect(plane, Vector3d(0, 0, 1), Vector3d(1, 0, 0), 0, 100, 0, &h));
  CHECK_FALSE(intersect(plane, Vector3d(0, 0, 1), Vector3d(0, 0, 1), 0, 100, 0, &h));

  Primitive box;
  box.type = PrimitiveType::kBox;
  box.half = Vector3d(1, 1, 1);
  REQUIRE(intersect(box, Vector3d(-5, 0, 0), Vector3d(1, 0, 0), 0, 100, 0, &h));
  CHECK(h.t == Approx(4.0));
  CHECK(h.normal.isApprox(Vector3d(-1, 0, 0)));
  // From inside: the far face, normal facing the origin.
  REQUIRE(intersect(box, Vector3d(0, 0, 0.5), Vector3d(0, 1, 0), 0, 100, 0, &h));
  CHECK(h.t == Approx(1.0));
  CHECK(h.normal.isApprox(Vector3d(0, -1, 0)));
  box.yaw = M_PI / 4;
  REQUIRE(intersect(box, Vector3d(-5, 0, 0), Vector3d(1, 0, 0), 0, 100, 0, &h));
  CHECK(h.t == Approx(5.0 - std::sqrt(2.0)));
  CHECK_FALSE(intersect(box, Vector3d(-5, 3, 0), Vector3d(1, 0, 0), 0, 100, 0, &h));
}

TEST_CASE("ray-cylinder, sphere and tube intersections are exact", "[scene]") {
  Primitive cyl;
  cyl.type = PrimitiveType::kCylinder;
  cyl.radius = 1.0;
  cyl.height = 2.0;
  Hit h;
  REQUIRE(intersect(cyl, Vector3d(-5, 0, 1), Vector3d(1, 0, 0), 0, 100, 0, &h));
  CHECK(h.t == Approx(4.0));
  REQUIRE(intersect(cyl, Vector3d(0.5, 0, 5), Vector3d(0, 0, -1), 0, 100, 0, &h));
  CHECK(h.t == Approx(3.0));  // top cap
  CHECK(h.normal.isApprox(Vector3d::UnitZ()));
  REQUIRE(intersect(cyl, Vector3d(0, 0, 1), Vector3d(0, 1, 0), 0, 100, 0, &h));
  CHECK(h.t == Approx(1.0));
  CHECK_FALSE(intersect(cyl, Vector3d(-5, 0, 3), Vector3d(1, 0, 0), 0, 100, 0, &h));

  Primitive sph;
  sph.type = PrimitiveType::kSphere;
  sph.radius = 2.0;
  REQUIRE(intersect(sph, Vector3d(-5, 0, 0), Vector3d(1, 0, 0), 0, 100, 0, &h));
  CHECK(h.t == Approx(3.0));
  CHECK(h.normal.isApprox(Vector3d(-1, 0, 0)));

  const Scene tube = scene_from(std::string(kPath) +
                                "primitives: [{type: tube, points: [[0,0,0],[10,0,0]], radius: 1}]\n");
  REQUIRE(tube.cast(Vector3d(5, 0, 0), Vector3d(0, 1, 0), 0, 100, 0, false, &h));
  CHECK(h.t == Approx(1.0));
  CHECK(h.normal.isApprox(Vector3d(0, -1, 0)));
  CHECK_FALSE(tube.cast(Vector3d(5, 0, 0), Vector3d(1, 0, 0), 0, 100, 0, false, &h));  // open end
  REQUIRE(tube.cast(Vector3d(5, 0, 0), Vector3d(1, 1, 0).normalized(), 0, 100, 0, false, &h));
  CHECK(h.t == Approx(std::sqrt(2.0)));
  CHECK_FALSE(tube.cast(Vector3d(9.5, 0, 0), Vector3d(1, 1, 0).normalized(), 0, 100, 0, false, &h));

  const Scene arc = scene_from(std::string(kPath) +
                               "primitives: [{type: tube_arc, center: [0,0,0], arc_radius: 10, "
                               "start_deg: 0, sweep_deg: 90, radius: 1, segments: 90}]\n");
  const double a = 45.5 * M_PI / 180;
  REQUIRE(arc.cast(Vector3d(10 * std::cos(a), 10 * std::sin(a), 0), Vector3d::UnitZ(), 0, 100, 0, false, &h));
  CHECK(h.t == Approx(1.0).epsilon(1e-3));
}

TEST_CASE("BVH cast agrees with brute force over all primitives", "[scene]") {
  for (const auto& name : list_scene_presets()) {
    Scene s;
    std::string err;
    REQUIRE(load_scene_preset(name, &s, &err));
    Rng rng(5);
    int hits = 0;
    for (int i = 0; i < 3000; ++i) {
      const Vector3d o(rng.uniform(-8, 8), rng.uniform(-4, 4), rng.uniform(0.2, 2.5));
      const Vector3d d = Vector3d(rng.normal(), rng.normal(), rng.normal()).normalized();
      Hit a, b;
      const bool ha = s.cast(o, d, 1e-6, 80, 0.0, true, &a);
      bool hb = false;
      double best = 80;
      for (size_t k = 0; k < s.primitives().size(); ++k) {
        Hit h;
        if (intersect(s.primitives()[k], o, d, 1e-6, best, 0.0, &h)) {
          best = h.t;
          hb = true;
          b = h;
        }
      }
      REQUIRE(ha == hb);
      if (ha) {
        ++hits;
        REQUIRE(a.t == Approx(b.t).margin(1e-12));
      }
    }
    CHECK(hits > 100);
  }
}

TEST_CASE("presets load, the path stays clear of obstacles and returns to start", "[scene]") {
  const auto names = list_scene_presets();
  REQUIRE(names.size() == 6);
  for (const char* want : {"tunnel", "corridor_loop", "open_field", "park", "building", "airfield"})
    CHECK(std::find(names.begin(), names.end(), want) != names.end());
  for (const auto& name : names) {
    INFO(name);
    Scene s;
    std::string err;
    REQUIRE(load_scene_preset(name, &s, &err));
    const Trajectory traj(s.path(), s.default_duration_s(), 1);
    CHECK(traj.laps() >= 1);
    CHECK(traj.speed_mps() > 0.75);
    CHECK(traj.speed_mps() < 1.35);
    double min_clear = 1e9;
    for (double t = 0; t <= traj.duration(); t += 0.05)
      min_clear = std::min(min_clear, s.distance_to_surface(traj.state(t).p_W));
    CHECK(min_clear > 0.3);
    CHECK((traj.state(traj.duration()).p_W - traj.state(0).p_W).norm() < 1e-6);
  }
}

TEST_CASE("scene YAML errors name the source and line", "[scene]") {
  Scene s;
  std::string err;
  CHECK_FALSE(parse_scene_yaml(std::string(kPath) + "primitives:\n  - {type: blob}\n", "x.yaml", &s, &err));
  CHECK(err.find("x.yaml: line 3") != std::string::npos);
  CHECK(err.find("unknown primitive type 'blob'") != std::string::npos);
  CHECK_FALSE(parse_scene_yaml(std::string(kPath) + "primitives:\n  - {type: sphere, radius: 1}\n", "x.yaml", &s, &err));
  CHECK(err.find("missing key 'center'") != std::string::npos);
  CHECK_FALSE(parse_scene_yaml(std::string(kPath) + "primitives:\n  - {type: sphere, center: [0, a, 0], radius: 1}\n",
                               "x.yaml", &s, &err));
  CHECK(err.find("3 numbers") != std::string::npos);
  CHECK_FALSE(parse_scene_yaml("primitives: [{type: plane, normal: [0,0,1]}]\n", "x.yaml", &s, &err));
  CHECK(err.find("missing key 'path'") != std::string::npos);
  CHECK_FALSE(parse_scene_yaml("a: [1, 2\n", "x.yaml", &s, &err));
  CHECK(err.find("x.yaml: line") != std::string::npos);
  CHECK_FALSE(load_scene_preset("nope", &s, &err));
  CHECK(err.find("tunnel") != std::string::npos);
  CHECK_FALSE(load_scene_file("/nonexistent/scene.yaml", &s, &err));
  CHECK(err.find("/nonexistent/scene.yaml") != std::string::npos);
}

TEST_CASE("a scene exports as a PLY point cloud", "[scene]") {
  Scene s;
  std::string err;
  REQUIRE(load_scene_preset("building", &s, &err));
  const std::string path = "test_scene_export.ply";
  REQUIRE(export_scene_ply(s, path, &err, 500));
  std::ifstream in(path, std::ios::binary);
  std::string header;
  std::getline(in, header);
  CHECK(header == "ply");
  std::remove(path.c_str());
}
