// Physics consistency of the clean simulator against the ground truth, hand-computed sign
// cases, and determinism.
#include <catch2/catch.hpp>

#include <Eigen/Geometry>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "sensors/dataset.hpp"
#include "sensors/scene.hpp"
#include "sensors/simulator.hpp"

using namespace trail::sensors;
using Eigen::Vector3d;

namespace {
Scene preset(const std::string& name) {
  Scene s;
  std::string err;
  REQUIRE(load_scene_preset(name, &s, &err));
  return s;
}
SimOptions clean_options(double duration, int points) {
  SimOptions o;
  o.clean = true;
  o.duration_s = duration;
  o.lidar_points_per_scan = points;
  o.seed = 9;
  return o;
}
TrajectoryOptions no_gait() { return TrajectoryOptions().without_gait(); }
}  // namespace

TEST_CASE("clean IMU = interval averages of the ground-truth body rate and specific force", "[simulator]") {
  Simulator sim(preset("building"), clean_options(6.0, 200));
  const Trajectory& traj = sim.trajectory();
  const double g = sim.calibration().gravity, dt = 1.0 / sim.calibration().imu_rate_hz;
  SimChunk c;
  int checked = 0;
  while (sim.next(&c)) {
    for (const ImuSample& s : c.imu) {
      if (checked++ % 7) continue;  // every 7th sample keeps the test fast
      // Independent reference: midpoint rule with 200 sub-samples.
      Vector3d w = Vector3d::Zero(), f = Vector3d::Zero();
      const int n = 200;
      for (int k = 0; k < n; ++k) {
        const TrajectoryState st = traj.state(s.t - dt / 2 + dt * (k + 0.5) / n);
        w += st.omega_I / n;
        f += st.R_W_I.transpose() * (st.a_W - Vector3d(0, 0, -g)) / n;
      }
      INFO("t = " << s.t);
      REQUIRE((s.gyro - w).norm() < 1e-5);
      REQUIRE((s.acc - f).norm() < 1e-4);
    }
  }
  CHECK(checked > 1000);
}

TEST_CASE("level and still reads a_z = +g and zero rate", "[simulator][signs]") {
  Simulator sim(preset("tunnel"), clean_options(3.0, 10));
  SimChunk c;
  REQUIRE(sim.next(&c));
  REQUIRE(!c.imu.empty());
  for (const ImuSample& s : c.imu) {
    CHECK(s.acc.x() == Approx(0.0).margin(1e-12));
    CHECK(s.acc.y() == Approx(0.0).margin(1e-12));
    CHECK(s.acc.z() == Approx(9.81).epsilon(1e-12));
    CHECK(s.gyro.norm() == Approx(0.0).margin(1e-12));
  }
}

TEST_CASE("a left (counter-clockwise) turn reads gyro_z > 0", "[simulator][signs]") {
  Scene s;
  std::string err;
  std::string wps;
  for (int i = 0; i < 36; ++i) {  // a counter-clockwise circle of radius 4 m
    const double a = -M_PI / 2 + 2 * M_PI * i / 36;
    wps += (i ? ", [" : "[") + std::to_string(4 * std::cos(a)) + ", " + std::to_string(4 + 4 * std::sin(a)) + ", 0.6]";
  }
  REQUIRE(parse_scene_yaml("path: {waypoints: [" + wps + "]}\n"
                           "primitives: [{type: plane, normal: [0,0,1], offset: 0}]\n",
                           "ccw", &s, &err));
  SimOptions o = clean_options(30.0, 10);
  o.trajectory = no_gait();
  Simulator sim(s, o);
  SimChunk c;
  double sum_gz = 0.0;
  double min_gz = 1e9;
  while (sim.next(&c))
    for (const ImuSample& m : c.imu)
      if (m.t > 5 && m.t < 25) {
        sum_gz += m.gyro.z();
        min_gz = std::min(min_gz, m.gyro.z());
      }
  CHECK(sum_gz > 0.0);
  CHECK(min_gz > -1e-9);  // a CCW loop never turns right
}

TEST_CASE("walking at a wall: Doppler dead ahead is -speed", "[simulator][signs]") {
  Scene s;
  std::string err;
  // A long straight leg towards a wall at x = 30 (the loop returns along y = 2).
  REQUIRE(parse_scene_yaml("path: {harmonics: 60, waypoints: [[0,0,0.6],[20,0,0.6],[20,2,0.6],[-2,2,0.6],[-2,0,0.6]]}\n"
                           "primitives: [{type: box, center: [31, 0, 2], size: [2, 40, 8], radar_rcs: 20}]\n",
                           "wall", &s, &err));
  SimOptions o = clean_options(20.0, 10);
  o.trajectory = no_gait();
  SensorConfig cfg;
  cfg.T_I_R.R.setIdentity();  // radar looking straight ahead, so dead ahead = along v
  cfg.radar_rays_per_frame = 4000;
  Simulator sim(s, o, cfg);
  SimChunk c;
  int checked = 0;
  while (sim.next(&c)) {
    for (const RadarFrame& f : c.radar) {
      if (f.t < 8.0 || f.t > 14.0) continue;
      const TrajectoryState st = sim.trajectory().state(f.t);
      if (std::abs(st.v_W.y()) > 0.01 || st.v_W.x() < 0.5) continue;
      for (const RadarDetection& d : f.detections) {
        const Vector3d l = d.p_R.normalized();
        if (l.x() < std::cos(2.0 * M_PI / 180)) continue;  // within 2 deg of dead ahead
        CHECK(d.doppler < 0.0);
        CHECK(d.doppler == Approx(-st.v_W.norm()).margin(0.002));
        ++checked;
      }
    }
  }
  CHECK(checked > 5);
}

TEST_CASE("every clean Doppler is -l^T v_R from the ground truth and the extrinsic", "[simulator]") {
  for (const char* name : {"building", "tunnel", "park"}) {
    INFO(name);
    Simulator sim(preset(name), clean_options(8.0, 10));
    const Transform& T_I_R = sim.calibration().T_I_R;
    SimChunk c;
    int n = 0;
    while (sim.next(&c)) {
      for (const RadarFrame& f : c.radar) {
        // Independent v_R from the ground truth: R_I_R^T (R^T p' + omega x t_I_R).
        const TrajectoryState st = sim.trajectory().state(f.t);
        const Vector3d v_R = T_I_R.R.transpose() * (st.R_W_I.transpose() * st.v_W + st.omega_I.cross(T_I_R.t));
        for (const RadarDetection& d : f.detections) {
          const Vector3d l = d.p_R.normalized();
          REQUIRE(d.doppler == Approx(-l.dot(v_R)).margin(1e-9));
          ++n;
        }
      }
    }
    CHECK(n > 200);
  }
}

TEST_CASE("every clean LiDAR point lies on a scene surface", "[simulator]") {
  for (const char* name : {"building", "tunnel", "corridor_loop", "open_field", "park", "airfield"}) {
    INFO(name);
    Simulator sim(preset(name), clean_options(6.0, 300));
    const Transform& T_I_L = sim.calibration().T_I_L;
    SimChunk c;
    int n = 0;
    while (sim.next(&c)) {
      for (const LidarPoint& p : c.scan.points) {
        REQUIRE(p.t >= c.scan.t_start);
        REQUIRE(p.t < c.scan.t_end);
        const Transform T = sim.ground_truth_pose(p.t).T_W_I;
        const Vector3d x_W = T.R * (T_I_L.R * p.p_L.cast<double>() + T_I_L.t) + T.t;
        REQUIRE(sim.scene().distance_to_surface(x_W) < 2e-4);
        ++n;
      }
    }
    CHECK(n > 1500);
  }
}

TEST_CASE("airfield: within 35 m the LiDAR sees the ground alone, beyond it the objects", "[simulator]") {
  // What the preset is for (config/scenes/airfield.yaml): no geometry near the path fixes
  // x, y or yaw; open_field, the same path, does see its vehicles within 35 m.
  for (const char* name : {"airfield", "open_field"}) {
    INFO(name);
    Simulator sim(preset(name), clean_options(0.0, 2000));  // the scene's whole path
    const Transform& T_I_L = sim.calibration().T_I_L;
    SimChunk c;
    int near_ground = 0, near_other = 0, far_other = 0;
    while (sim.next(&c)) {
      for (const LidarPoint& p : c.scan.points) {
        const Transform T = sim.ground_truth_pose(p.t).T_W_I;
        const Vector3d x_W = T.R * (T_I_L.R * p.p_L.cast<double>() + T_I_L.t) + T.t;
        const bool ground = std::abs(x_W.z()) < 1e-3;
        if (p.p_L.norm() < 35.0)
          (ground ? near_ground : near_other)++;
        else if (!ground)
          ++far_other;
      }
    }
    CHECK(near_ground > 10000);
    if (std::string(name) == "airfield") {
      CHECK(near_other == 0);
      CHECK(far_other > 10);  // the far poles and vehicles are there to be seen
    } else {
      CHECK(near_other > 500);
    }
  }
}

TEST_CASE("noisy radar has 10-30 % outliers and IMU biases are non-zero", "[simulator]") {
  SimOptions o;
  o.duration_s = 8.0;
  o.lidar_points_per_scan = 10;
  Simulator sim(preset("building"), o);
  SimChunk c;
  int n = 0, out = 0;
  Vector3d mean_gyro = Vector3d::Zero();
  int n_imu = 0;
  while (sim.next(&c)) {
    for (const ImuSample& s : c.imu)
      if (s.t < 1.9) {
        mean_gyro += s.gyro;
        ++n_imu;
      }
    for (const RadarFrame& f : c.radar) {
      const Vector3d v_R = sim.radar_velocity(f.t);
      for (const RadarDetection& d : f.detections) {
        ++n;
        if (std::abs(d.doppler + d.p_R.normalized().dot(v_R)) > 0.3) ++out;
      }
    }
  }
  const double rate = static_cast<double>(out) / n;
  INFO("outlier rate " << rate);
  CHECK(rate > 0.07);  // random-Doppler clutter and moving objects; ghosts are Doppler-consistent
  CHECK(rate < 0.30);
  CHECK((mean_gyro / n_imu).norm() > 1e-4);
}

TEST_CASE("miscal perturbs the rig but the nominal calibration is unchanged", "[simulator]") {
  SimOptions o = clean_options(3.0, 10);
  Simulator nominal(preset("tunnel"), o);
  o.miscal = true;
  Simulator mis(preset("tunnel"), o);
  CHECK(mis.calibration().T_I_R.R.isApprox(nominal.calibration().T_I_R.R));
  CHECK(mis.calibration().T_I_L.t.isApprox(nominal.calibration().T_I_L.t));
  const Eigen::AngleAxisd dR(mis.miscalibration().T_I_L.R.transpose() * nominal.calibration().T_I_L.R);
  CHECK(dR.angle() * 180 / M_PI == Approx(0.5).epsilon(1e-6));
  CHECK((mis.miscalibration().T_I_R.t - nominal.calibration().T_I_R.t).norm() == Approx(0.01));
  CHECK(std::abs(mis.miscalibration().lidar_dt_s) >= 0.001);
  CHECK(std::abs(mis.miscalibration().radar_dt_s) <= 0.005);
  CHECK_FALSE(mis.miscalibration().accel_M.isIdentity(1e-6));
}

namespace {
std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
void write_sequence(const std::string& dir, std::uint64_t seed) {
  std::filesystem::remove_all(dir);
  SimOptions o;
  o.seed = seed;
  o.duration_s = 2.5;
  o.lidar_points_per_scan = 500;
  o.miscal = true;
  Simulator sim(preset("park"), o);
  DatasetWriter w;
  std::string err;
  REQUIRE(w.open(dir, &err));
  SimChunk c;
  while (sim.next(&c)) {
    REQUIRE(w.add_imu(c.imu, &err));
    REQUIRE(w.add_radar(c.radar, &err));
    REQUIRE(w.add_scan(c.scan, &err));
  }
  REQUIRE(w.write_ground_truth(sim.ground_truth(200), &err));
  DatasetMeta m;
  m.calibration = sim.calibration();
  m.gt_rate_hz = 200;
  REQUIRE(w.close(m, &err));
}
}  // namespace

TEST_CASE("same seed, same bytes; another seed, other bytes", "[simulator]") {
  write_sequence("sim_seed_a", 42);
  write_sequence("sim_seed_b", 42);
  write_sequence("sim_seed_c", 43);
  int files = 0;
  for (const auto& e : std::filesystem::recursive_directory_iterator("sim_seed_a")) {
    if (!e.is_regular_file()) continue;
    const auto rel = std::filesystem::relative(e.path(), "sim_seed_a");
    INFO(rel.string());
    REQUIRE(slurp(e.path()) == slurp(std::filesystem::path("sim_seed_b") / rel));
    ++files;
  }
  CHECK(files == 4 + 25);
  CHECK(slurp("sim_seed_a/imu.csv") != slurp("sim_seed_c/imu.csv"));
  CHECK(slurp("sim_seed_a/radar.csv") != slurp("sim_seed_c/radar.csv"));
  for (const char* d : {"sim_seed_a", "sim_seed_b", "sim_seed_c"}) std::filesystem::remove_all(d);
}
