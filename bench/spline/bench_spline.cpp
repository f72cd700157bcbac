// Micro-benchmarks of the spline and residual hot paths (issue 2 goals, single thread:
// point-to-plane + full Jacobian <= 200 ns, accelerometer residual <= 300 ns).
#include <benchmark/benchmark.h>

#include <random>
#include <vector>

#include "spline/jacobian_check.hpp"
#include "spline/residuals.hpp"
#include "spline/spline.hpp"

namespace {

using namespace trail::spline;

// A realistic trajectory: dt = 0.02 s, |d_j| up to 0.1 rad (5 rad/s), 64 query times
// cycled so branch prediction and caches see varied segments.
struct Fixture {
  RandomState st;
  std::vector<double> ts;
  Fixture() {
    JacobianCheckOptions opt;
    opt.num_control_points = 60;
    opt.max_rel_angle = 0.1;
    std::mt19937_64 rng(42);
    st = random_state(rng, opt);
    std::uniform_real_distribution<double> u(st.traj.t_min(), st.traj.t_max());
    for (int i = 0; i < 64; ++i) ts.push_back(u(rng));
  }
  double t(std::size_t i) const { return ts[i & 63]; }
};

const Fixture& fx() {
  static const Fixture f;
  return f;
}

void BM_RdPosition(benchmark::State& state) {
  const auto& f = fx();
  std::size_t i = 0;
  for (auto _ : state) benchmark::DoNotOptimize(f.st.traj.pos.position(f.t(i++)));
}
void BM_RdPositionJac(benchmark::State& state) {
  const auto& f = fx();
  std::size_t i = 0;
  RdJacobian J;
  for (auto _ : state) {
    benchmark::DoNotOptimize(f.st.traj.pos.position(f.t(i++), &J));
    benchmark::DoNotOptimize(J);
  }
}
void BM_RdAcceleration(benchmark::State& state) {
  const auto& f = fx();
  std::size_t i = 0;
  for (auto _ : state) benchmark::DoNotOptimize(f.st.traj.pos.acceleration(f.t(i++)));
}
void BM_So3Rotation(benchmark::State& state) {
  const auto& f = fx();
  std::size_t i = 0;
  for (auto _ : state) benchmark::DoNotOptimize(f.st.traj.rot.rotation(f.t(i++)));
}
void BM_So3RotationJac(benchmark::State& state) {
  const auto& f = fx();
  std::size_t i = 0;
  So3Jacobian J;
  for (auto _ : state) {
    benchmark::DoNotOptimize(f.st.traj.rot.rotation(f.t(i++), &J));
    benchmark::DoNotOptimize(J);
  }
}
void BM_So3AngularVelocity(benchmark::State& state) {
  const auto& f = fx();
  std::size_t i = 0;
  for (auto _ : state) benchmark::DoNotOptimize(f.st.traj.rot.angular_velocity(f.t(i++)));
}
void BM_So3AngularVelocityJac(benchmark::State& state) {
  const auto& f = fx();
  std::size_t i = 0;
  So3Jacobian J;
  for (auto _ : state) {
    benchmark::DoNotOptimize(f.st.traj.rot.angular_velocity(f.t(i++), &J));
    benchmark::DoNotOptimize(J);
  }
}
void BM_So3RotationAndRateJac(benchmark::State& state) {
  const auto& f = fx();
  std::size_t i = 0;
  Eigen::Matrix3d R;
  Eigen::Vector3d w;
  So3Jacobian JR, Jw;
  for (auto _ : state) {
    f.st.traj.rot.rotation_and_rate(f.t(i++), &R, &w, &JR, &Jw);
    benchmark::DoNotOptimize(JR);
    benchmark::DoNotOptimize(Jw);
  }
}

void BM_Gyro(benchmark::State& state) {
  const auto& f = fx();
  const auto& s = f.st;
  std::size_t i = 0;
  for (auto _ : state) benchmark::DoNotOptimize(gyro_residual(s.traj, f.t(i++), s.b_g, s.gyro));
}
void BM_GyroJac(benchmark::State& state) {
  const auto& f = fx();
  const auto& s = f.st;
  std::size_t i = 0;
  ResidualJacobian<3> J;
  for (auto _ : state) {
    benchmark::DoNotOptimize(gyro_residual(s.traj, f.t(i++), s.b_g, s.gyro, &J));
    benchmark::DoNotOptimize(J);
  }
}
void BM_Accel(benchmark::State& state) {
  const auto& f = fx();
  const auto& s = f.st;
  std::size_t i = 0;
  for (auto _ : state)
    benchmark::DoNotOptimize(accel_residual(s.traj, f.t(i++), s.b_a, s.acc, s.g_W));
}
void BM_AccelJac(benchmark::State& state) {
  const auto& f = fx();
  const auto& s = f.st;
  std::size_t i = 0;
  ResidualJacobian<3> J;
  for (auto _ : state) {
    benchmark::DoNotOptimize(accel_residual(s.traj, f.t(i++), s.b_a, s.acc, s.g_W, &J));
    benchmark::DoNotOptimize(J);
  }
}
void BM_Doppler(benchmark::State& state) {
  const auto& f = fx();
  const auto& s = f.st;
  std::size_t i = 0;
  for (auto _ : state)
    benchmark::DoNotOptimize(doppler_residual(s.traj, f.t(i++), s.T_I_R, s.l_R, s.doppler));
}
void BM_DopplerJac(benchmark::State& state) {
  const auto& f = fx();
  const auto& s = f.st;
  std::size_t i = 0;
  ResidualJacobian<1> J;
  for (auto _ : state) {
    benchmark::DoNotOptimize(doppler_residual(s.traj, f.t(i++), s.T_I_R, s.l_R, s.doppler, &J));
    benchmark::DoNotOptimize(J);
  }
}
void BM_PointToPlane(benchmark::State& state) {
  const auto& f = fx();
  const auto& s = f.st;
  std::size_t i = 0;
  for (auto _ : state)
    benchmark::DoNotOptimize(
        point_to_plane_residual(s.traj, f.t(i++), s.T_I_L, s.p_L, s.n_W, s.q_W));
}
void BM_PointToPlaneJac(benchmark::State& state) {
  const auto& f = fx();
  const auto& s = f.st;
  std::size_t i = 0;
  ResidualJacobian<1> J;
  for (auto _ : state) {
    benchmark::DoNotOptimize(
        point_to_plane_residual(s.traj, f.t(i++), s.T_I_L, s.p_L, s.n_W, s.q_W, &J));
    benchmark::DoNotOptimize(J);
  }
}
void BM_BiasRandomWalk(benchmark::State& state) {
  const auto& s = fx().st;
  Eigen::Matrix3d J1, J2;
  for (auto _ : state) {
    benchmark::DoNotOptimize(bias_random_walk_residual(s.b_k, s.b_km1));
    bias_random_walk_jacobian(&J1, &J2);
    benchmark::DoNotOptimize(J1);
    benchmark::DoNotOptimize(J2);
  }
}

}  // namespace

BENCHMARK(BM_RdPosition);
BENCHMARK(BM_RdPositionJac);
BENCHMARK(BM_RdAcceleration);
BENCHMARK(BM_So3Rotation);
BENCHMARK(BM_So3RotationJac);
BENCHMARK(BM_So3AngularVelocity);
BENCHMARK(BM_So3AngularVelocityJac);
BENCHMARK(BM_So3RotationAndRateJac);
BENCHMARK(BM_Gyro);
BENCHMARK(BM_GyroJac);
BENCHMARK(BM_Accel);
BENCHMARK(BM_AccelJac);
BENCHMARK(BM_Doppler);
BENCHMARK(BM_DopplerJac);
BENCHMARK(BM_PointToPlane);
BENCHMARK(BM_PointToPlaneJac);
BENCHMARK(BM_BiasRandomWalk);

BENCHMARK_MAIN();
