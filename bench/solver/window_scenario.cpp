#include "window_scenario.hpp"

#include <cmath>
#include <memory>
#include <random>

#include "spline/so3.hpp"

namespace trail::bench {

namespace sp = trail::spline;
namespace so3 = trail::so3;
using namespace trail::solver;

Scenario make_scenario(int num_cps, int n_plane, int n_imu, int n_dop, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> N(0, 1);
  std::uniform_real_distribution<double> U(0, 1);
  auto randn3 = [&]() -> Eigen::Vector3d { return Eigen::Vector3d(N(rng), N(rng), N(rng)); };
  Scenario s;
  s.truth = sp::SplitSpline(0.0, kDt);
  s.init = sp::SplitSpline(0.0, kDt);
  for (int i = 0; i < num_cps; ++i) {
    const double t = (i - 1) * kDt;
    const Eigen::Matrix3d R = so3::Exp(Eigen::Vector3d(0.05 * std::sin(12 * t), 0.04 * std::cos(9 * t), 0.3 * t));
    const Eigen::Vector3d p(1.0 * t, 0.2 * std::sin(2 * t), 0.03 * std::sin(15 * t));
    s.truth.push_back(R, p);
    s.init.push_back(so3::boxplus(R, 0.01 * randn3()), p + 0.03 * randn3());
  }
  s.T_I_L.R = so3::Exp(Eigen::Vector3d(0.01, -0.02, 0.03));
  s.T_I_L.t = Eigen::Vector3d(0.05, 0.0, 0.1);
  s.T_I_R.R = so3::Exp(Eigen::Vector3d(0.0, 0.35, 0.0));
  s.T_I_R.t = Eigen::Vector3d(0.15, 0.0, -0.05);
  const double t0 = s.truth.t_min(), t1 = s.truth.t_max();
  auto rand_t = [&]() { return std::min(t0 + (t1 - t0) * U(rng), t1 - 1e-9); };
  for (int k = 0; k < n_plane; ++k) {
    const double t = rand_t();
    const Eigen::Matrix3d R = s.truth.rot.rotation(t);
    const Eigen::Vector3d p = s.truth.pos.position(t);
    const Eigen::Vector3d n_W = randn3().normalized();
    const Eigen::Vector3d x_W = p + (3.0 + 10.0 * U(rng)) * randn3().normalized();
    PlaneMeas m;
    m.t = t;
    m.n_W = n_W;
    m.q_W = x_W + kSigmaPlane * N(rng) * n_W;
    m.p_L = s.T_I_L.R.transpose() * (R.transpose() * (x_W - p) - s.T_I_L.t);
    s.planes.push_back(m);
  }
  for (int k = 0; k < n_imu; ++k) {
    ImuMeas m;
    m.t = t0 + (t1 - t0) * (k + 0.5) / n_imu;
    const Eigen::Matrix3d R = s.truth.rot.rotation(m.t);
    m.gyro = s.truth.rot.angular_velocity(m.t) + s.bg_true + kSigmaGyro * randn3();
    m.acc = R.transpose() * (s.truth.pos.acceleration(m.t) - kGravity) + s.ba_true + kSigmaAcc * randn3();
    s.imu.push_back(m);
  }
  for (int k = 0; k < n_dop; ++k) {
    DopMeas m;
    m.t = rand_t();
    m.l_R = Eigen::Vector3d(1.0, 0.6 * (U(rng) - 0.5), 0.3 * (U(rng) - 0.5)).normalized();
    m.doppler = -m.l_R.dot(sp::radar_velocity(s.truth, m.t, s.T_I_R)) + kSigmaDoppler * N(rng);
    m.scale = 1.0 + 2.0 * U(rng);  // plays gamma * alpha_j
    s.dop.push_back(m);
  }
  return s;
}
namespace {

// ---------------------------------------------------------------- our residual blocks
template <int M>
void copy_jacobian(const sp::ResidualJacobian<M>& Js, bool rot, bool pos, bool bias, double* J) {
  const int cols = 3 * (4 * rot + 4 * pos + bias);
  for (int r = 0; r < M; ++r) {
    double* row = J + r * cols;
    int c = 0;
    if (rot)
      for (int k = 0; k < 4; ++k, c += 3)
        for (int q = 0; q < 3; ++q) row[c + q] = Js.d_rot[k](r, q);
    if (pos)
      for (int k = 0; k < 4; ++k, c += 3)
        for (int q = 0; q < 3; ++q) row[c + q] = Js.d_pos[k](r, q);
    if (bias)
      for (int q = 0; q < 3; ++q) row[c + q] = Js.d_bias(r, q);
  }
}

struct PlaneRes final : ResidualBlock {
  const Scenario* s; const sp::SplitSpline* x; PlaneMeas m;
  int dim() const override { return 1; }
  bool evaluate(double* r, double* J) const override {
    sp::ResidualJacobian<1> Js;
    r[0] = sp::point_to_plane_residual(*x, m.t, s->T_I_L, m.p_L, m.n_W, m.q_W, J ? &Js : nullptr);
    if (J) copy_jacobian(Js, true, true, false, J);
    return true;
  }
};
struct GyroRes final : ResidualBlock {
  const sp::SplitSpline* x; const Eigen::Vector3d* bg; ImuMeas m;
  int dim() const override { return 3; }
  bool evaluate(double* r, double* J) const override {
    sp::ResidualJacobian<3> Js;
    Eigen::Map<Eigen::Vector3d> rv(r);
    rv = sp::gyro_residual(*x, m.t, *bg, m.gyro, J ? &Js : nullptr);
    if (J) copy_jacobian(Js, true, false, true, J);
    return true;
  }
};
struct AccRes final : ResidualBlock {
  const sp::SplitSpline* x; const Eigen::Vector3d* ba; ImuMeas m;
  int dim() const override { return 3; }
  bool evaluate(double* r, double* J) const override {
    sp::ResidualJacobian<3> Js;
    Eigen::Map<Eigen::Vector3d> rv(r);
    rv = sp::accel_residual(*x, m.t, *ba, m.acc, kGravity, J ? &Js : nullptr);
    if (J) copy_jacobian(Js, true, true, true, J);
    return true;
  }
};
struct DopRes final : ResidualBlock {
  const Scenario* s; const sp::SplitSpline* x; DopMeas m;
  int dim() const override { return 1; }
  bool evaluate(double* r, double* J) const override {
    sp::ResidualJacobian<1> Js;
    r[0] = sp::doppler_residual(*x, m.t, s->T_I_R, m.l_R, m.doppler, J ? &Js : nullptr);
    if (J) copy_jacobian(Js, true, true, false, J);
    return true;
  }
};

ResidualWeight plane_weight() { return ResidualWeight(1 / (kSigmaPlane * kSigmaPlane), 1.0, Loss::huber(3.0)); }
ResidualWeight dop_weight(double scale) {
  return ResidualWeight(1 / (kSigmaDoppler * kSigmaDoppler), scale, Loss::cauchy(3.0));
}

}  // namespace

void build_problem(const Scenario& s, State* st, Problem* P) {
  const int n = static_cast<int>(st->x.size());
  std::vector<BlockId> rid(n), pid(n);
  for (int i = 0; i < n; ++i) {
    rid[i] = P->add_rotation_block(&st->x.rot.cp(i));
    pid[i] = P->add_vector_block(&st->x.pos.cp(i));
  }
  const BlockId bg = P->add_vector_block(&st->bg), ba = P->add_vector_block(&st->ba);
  auto blocks = [&](double t, bool pos, BlockId bias) {
    const int k = st->x.rot.segment(t).s;
    std::vector<BlockId> b = {rid[k], rid[k + 1], rid[k + 2], rid[k + 3]};
    if (pos) b.insert(b.end(), {pid[k], pid[k + 1], pid[k + 2], pid[k + 3]});
    if (bias >= 0) b.push_back(bias);
    return b;
  };
  for (const auto& m : s.planes) {
    auto r = std::make_unique<PlaneRes>();
    r->s = &s; r->x = &st->x; r->m = m;
    P->add_residual(std::move(r), blocks(m.t, true, -1), plane_weight());
  }
  for (const auto& m : s.imu) {
    auto g = std::make_unique<GyroRes>();
    g->x = &st->x; g->bg = &st->bg; g->m = m;
    P->add_residual(std::move(g), blocks(m.t, false, bg), ResidualWeight(1 / (kSigmaGyro * kSigmaGyro)));
    auto a = std::make_unique<AccRes>();
    a->x = &st->x; a->ba = &st->ba; a->m = m;
    P->add_residual(std::move(a), blocks(m.t, true, ba), ResidualWeight(1 / (kSigmaAcc * kSigmaAcc)));
  }
  for (const auto& m : s.dop) {
    auto r = std::make_unique<DopRes>();
    r->s = &s; r->x = &st->x; r->m = m;
    P->add_residual(std::move(r), blocks(m.t, true, -1), dop_weight(m.scale));
  }
}

State initial_state(const Scenario& s) {
  State st;
  st.x = s.init;
  return st;
}


}  // namespace trail::bench
