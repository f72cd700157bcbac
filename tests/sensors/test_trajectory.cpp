// The analytic ground truth: derivatives against central differences, standstill.
#include <catch2/catch.hpp>

#include <Eigen/Geometry>

#include "sensors/scene.hpp"
#include "sensors/trajectory.hpp"

using namespace trail::sensors;
using Eigen::Vector3d;

namespace {
Vector3d vee_log(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}
}  // namespace

TEST_CASE("smoothstep derivatives match central differences", "[trajectory]") {
  for (double x : {0.05, 0.2, 0.5, 0.77, 0.95}) {
    double s, ds, dds, sp, dsp, ddsp, sm, dsm, ddsm;
    const double h = 1e-5;
    Trajectory::smoothstep(x, &s, &ds, &dds);
    Trajectory::smoothstep(x + h, &sp, &dsp, &ddsp);
    Trajectory::smoothstep(x - h, &sm, &dsm, &ddsm);
    CHECK(ds == Approx((sp - sm) / (2 * h)).epsilon(1e-6).margin(1e-9));
    CHECK(dds == Approx((dsp - dsm) / (2 * h)).epsilon(1e-6).margin(1e-6));
  }
}

TEST_CASE("trajectory velocity, acceleration and body rate are the true derivatives", "[trajectory]") {
  Scene scene;
  std::string err;
  REQUIRE(load_scene_preset("building", &scene, &err));
  const Trajectory traj(scene.path(), 30.0, 3);
  const double h = 1e-5;
  for (double t = 1.5; t < 29.0; t += 0.0371) {
    const TrajectoryState s = traj.state(t), sp = traj.state(t + h), sm = traj.state(t - h);
    const Vector3d v_num = (sp.p_W - sm.p_W) / (2 * h);
    const Vector3d a_num = (sp.v_W - sm.v_W) / (2 * h);
    const Vector3d w_num = (vee_log(s.R_W_I.transpose() * sp.R_W_I) - vee_log(s.R_W_I.transpose() * sm.R_W_I)) / (2 * h);
    INFO("t = " << t);
    REQUIRE((s.v_W - v_num).norm() < 1e-6 * std::max(1.0, v_num.norm()));
    REQUIRE((s.a_W - a_num).norm() < 1e-5 * std::max(1.0, a_num.norm()));
    REQUIRE((s.omega_I - w_num).norm() < 1e-6 * std::max(1.0, w_num.norm()));
  }
}

TEST_CASE("the robot stands still at the start and walks at about 1 m/s", "[trajectory]") {
  Scene scene;
  std::string err;
  REQUIRE(load_scene_preset("tunnel", &scene, &err));
  const Trajectory traj(scene.path(), 62.0, 1);
  const TrajectoryState s0 = traj.state(0.0);
  for (double t = 0.0; t <= 1.99; t += 0.01) {
    const TrajectoryState s = traj.state(t);
    REQUIRE(s.v_W.norm() == 0.0);
    REQUIRE(s.a_W.norm() == 0.0);
    REQUIRE(s.omega_I.norm() == 0.0);
    REQUIRE((s.p_W - s0.p_W).norm() == 0.0);
  }
  double mean_speed = 0;
  int n = 0;
  for (double t = 5; t < 55; t += 0.1, ++n) mean_speed += traj.state(t).v_W.norm();
  mean_speed /= n;
  CHECK(mean_speed > 0.8);
  CHECK(mean_speed < 1.3);
  double peak_acc = 0;
  for (double t = 5; t < 55; t += 0.002) peak_acc = std::max(peak_acc, traj.state(t).a_W.norm());
  CHECK(peak_acc > 2.0);  // foot impacts and gait
}

// The radar and LiDAR run at 10 Hz. A gait locked at 2 Hz puts its 10 and 20 Hz harmonics and
// its footfalls at the same phase in every radar frame, so the frames' mean of the gait's
// velocity is not its mean (zero): the Doppler then reads a steady velocity the robot does not
// have. The cadence wanders as a walker's does (TrajectoryOptions::step_hz_variation), and the
// aliased part averages out.
TEST_CASE("the gait's cadence wanders, so 10 Hz samples of its velocity average out", "[trajectory]") {
  Scene scene;
  std::string err;
  REQUIRE(load_scene_preset("building", &scene, &err));
  auto frame_mean = [&](const TrajectoryOptions& o, std::uint64_t seed) {
    const Trajectory with(scene.path(), 62.0, seed, o), without(scene.path(), 62.0, seed, o.without_gait());
    Vector3d sum = Vector3d::Zero();
    int n = 0;
    for (double t = 0.0223; t < 62.0; t += 0.1)
      if (t > with.walk_start_s() + 3.0 && t < with.walk_end_s() - 3.0) {
        sum += with.state(t).v_W - without.state(t).v_W;
        ++n;
      }
    return Vector3d(sum / n);
  };
  TrajectoryOptions locked;
  locked.step_hz_variation = 0.0;
  double locked_max = 0.0;
  for (std::uint64_t seed : {1, 2, 3}) {
    const Vector3d l = frame_mean(locked, seed), c = frame_mean(TrajectoryOptions(), seed);
    INFO("seed " << seed << ": locked " << l.transpose() << ", with the cadence " << c.transpose() << " m/s");
    locked_max = std::max(locked_max, l.cwiseAbs().maxCoeff());
    CHECK(c.cwiseAbs().maxCoeff() < 0.008);  // 0.003-0.006 m/s
  }
  CHECK(locked_max > 0.03);  // 0.025-0.073 m/s vertically
}
