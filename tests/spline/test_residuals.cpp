// Residuals (spline/residuals.hpp): hand-computed sign cases of DESIGN.md section 3, and
// every analytic Jacobian against central differences (the same check as
// `trail_odom jacobians`).
#include <catch2/catch.hpp>

#include <Eigen/Geometry>
#include <random>

#include "spline/jacobian_check.hpp"
#include "spline/residuals.hpp"
#include "spline/so3.hpp"

namespace so3 = trail::so3;
using namespace trail::spline;

namespace {
// Constant body velocity v_W and constant yaw rate wz from R0 = I at p0 = 0; control
// points placed so that the spline represents the motion exactly (c_{s+1} sits at t_s).
SplitSpline constant_motion(const Eigen::Vector3d& v_W, double wz, double dt = 0.02, int n = 12) {
  SplitSpline traj(0.0, dt);
  for (int i = 0; i < n; ++i) {
    const double ti = (i - 1) * dt;
    traj.push_back(so3::Exp(Eigen::Vector3d(0, 0, wz * ti)), v_W * ti);
  }
  return traj;
}
const Eigen::Vector3d kG_W(0.0, 0.0, -9.81);
}  // namespace

TEST_CASE("residuals: a level IMU at rest reads (0, 0, +g)", "[residuals]") {
  const SplitSpline traj = constant_motion(Eigen::Vector3d::Zero(), 0.0);
  const Eigen::Vector3d r =
      accel_residual(traj, 0.05, Eigen::Vector3d::Zero(), Eigen::Vector3d(0, 0, 9.81), kG_W);
  CHECK(r.norm() < 1e-12);
}

TEST_CASE("residuals: a left yaw gives gyro_z > 0", "[residuals]") {
  const SplitSpline traj = constant_motion(Eigen::Vector3d::Zero(), 0.7);
  // Residual is zero for the measurement (0, 0, +0.7).
  const Eigen::Vector3d r =
      gyro_residual(traj, 0.05, Eigen::Vector3d::Zero(), Eigen::Vector3d(0, 0, 0.7));
  CHECK(r.norm() < 1e-10);
  // Bias enters with +: omega + b_g - gyro.
  const Eigen::Vector3d b_g(0.01, -0.02, 0.03);
  CHECK((gyro_residual(traj, 0.05, b_g, Eigen::Vector3d(0, 0, 0.7)) - b_g).norm() < 1e-10);
}

TEST_CASE("residuals: moving at 1 m/s straight at a wall gives Doppler -1 dead ahead",
          "[residuals]") {
  const SplitSpline traj = constant_motion(Eigen::Vector3d(1, 0, 0), 0.0);
  Extrinsic T_I_R;  // radar = IMU frame, x forward
  const Eigen::Vector3d v_R = radar_velocity(traj, 0.05, T_I_R);
  CHECK((v_R - Eigen::Vector3d(1, 0, 0)).norm() < 1e-10);
  CHECK(doppler_residual(traj, 0.05, T_I_R, Eigen::Vector3d::UnitX(), -1.0) ==
        Approx(0.0).margin(1e-10));
  // Radar mounted yawed by +90 deg (its x along the IMU's y), lever arm 0.5 m ahead,
  // IMU yawing left at 2 rad/s while standing: the radar moves along +y_I at 1 m/s, i.e.
  // along its own +x.
  Extrinsic T_I_R2;
  T_I_R2.R = so3::Exp(Eigen::Vector3d(0, 0, M_PI / 2));
  T_I_R2.t = Eigen::Vector3d(0.5, 0, 0);
  const SplitSpline spin = constant_motion(Eigen::Vector3d::Zero(), 2.0);
  CHECK((radar_velocity(spin, 0.05, T_I_R2) - Eigen::Vector3d(1, 0, 0)).norm() < 1e-9);
}

TEST_CASE("residuals: point-to-plane uses the full LiDAR extrinsic", "[residuals]") {
  const SplitSpline traj = constant_motion(Eigen::Vector3d::Zero(), 0.0);
  Extrinsic T_I_L;
  T_I_L.R = so3::Exp(Eigen::Vector3d(0, 0, M_PI / 2));  // LiDAR x = IMU y
  T_I_L.t = Eigen::Vector3d(0, 0, 0.2);
  // Point 3 m along LiDAR x -> IMU (0, 3, 0.2); plane z = 0 with normal +z.
  const double r = point_to_plane_residual(traj, 0.05, T_I_L, Eigen::Vector3d(3, 0, 0),
                                           Eigen::Vector3d::UnitZ(), Eigen::Vector3d(5, -1, 0));
  CHECK(r == Approx(0.2));
  const double r_y = point_to_plane_residual(traj, 0.05, T_I_L, Eigen::Vector3d(3, 0, 0),
                                             Eigen::Vector3d::UnitY(), Eigen::Vector3d::Zero());
  CHECK(r_y == Approx(3.0));
}

TEST_CASE("residuals: evaluation with and without Jacobian agree", "[residuals]") {
  std::mt19937_64 rng(8);
  JacobianCheckOptions opt;
  for (int i = 0; i < 50; ++i) {
    const RandomState st = random_state(rng, opt);
    ResidualJacobian<3> J3;
    ResidualJacobian<1> J1;
    CHECK((gyro_residual(st.traj, st.t, st.b_g, st.gyro) -
           gyro_residual(st.traj, st.t, st.b_g, st.gyro, &J3)).norm() == 0.0);
    CHECK((accel_residual(st.traj, st.t, st.b_a, st.acc, st.g_W) -
           accel_residual(st.traj, st.t, st.b_a, st.acc, st.g_W, &J3)).norm() == 0.0);
    CHECK(doppler_residual(st.traj, st.t, st.T_I_R, st.l_R, st.doppler) ==
          Approx(doppler_residual(st.traj, st.t, st.T_I_R, st.l_R, st.doppler, &J1)).epsilon(1e-14));
    CHECK(point_to_plane_residual(st.traj, st.t, st.T_I_L, st.p_L, st.n_W, st.q_W) ==
          point_to_plane_residual(st.traj, st.t, st.T_I_L, st.p_L, st.n_W, st.q_W, &J1));
    CHECK(J1.start_index == st.traj.rot.segment(st.t).s);
  }
}

TEST_CASE("residuals: control points outside the support leave every residual unchanged",
          "[residuals]") {
  std::mt19937_64 rng(23);
  JacobianCheckOptions opt;
  std::normal_distribution<double> n01;
  for (int i = 0; i < 100; ++i) {
    RandomState st = random_state(rng, opt);
    const int n = static_cast<int>(st.traj.size());
    const int s = 1 + static_cast<int>(rng() % static_cast<unsigned>(n - 5));
    st.t = st.traj.t0() + (s + std::uniform_real_distribution<double>(0.0, 1.0)(rng)) * st.traj.dt();
    REQUIRE(st.traj.rot.segment(st.t).s == s);
    Eigen::VectorXd big = Eigen::VectorXd::Zero(24);
    for (int j = 0; j < 3; ++j) {
      big(j) = 0.3 * n01(rng);
      big(12 + j) = 0.5 * n01(rng);
    }
    for (int outside : {s - 1, s + 4}) {
      const SplitSpline p = perturb_split_spline(st.traj, outside, big);
      CHECK((gyro_residual(p, st.t, st.b_g, st.gyro) - gyro_residual(st.traj, st.t, st.b_g, st.gyro))
                .norm() == 0.0);
      CHECK((accel_residual(p, st.t, st.b_a, st.acc, st.g_W) -
             accel_residual(st.traj, st.t, st.b_a, st.acc, st.g_W)).norm() == 0.0);
      CHECK(doppler_residual(p, st.t, st.T_I_R, st.l_R, st.doppler) ==
            doppler_residual(st.traj, st.t, st.T_I_R, st.l_R, st.doppler));
      CHECK(point_to_plane_residual(p, st.t, st.T_I_L, st.p_L, st.n_W, st.q_W) ==
            point_to_plane_residual(st.traj, st.t, st.T_I_L, st.p_L, st.n_W, st.q_W));
    }
  }
}

TEST_CASE("residuals: every Jacobian passes the norm test (trail_odom jacobians check)",
          "[residuals][jacobians]") {
  JacobianCheckOptions opt;  // 1000 states, seed 1, tol 1e-6, h 1e-6, |d_j| <= 1 rad
  const auto results = check_all_jacobians(opt);
  REQUIRE(results.size() == 10);
  for (const auto& r : results) {
    INFO(r.name << ": max_rel_err " << r.max_rel_err << " max_abs_err " << r.max_abs_err);
    CHECK(r.states == opt.states);
    CHECK(r.pass);
  }
}
