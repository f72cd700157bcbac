// trail_bench_solver [--json] [--quick]: the window solve of DESIGN.md section 10 against
// Ceres (autodiff and with our analytic Jacobians), dense vs CHOLMOD, the Auto crossover
// and long batches. Reported, not asserted (bench/README.md, section "Solver").
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "solver/linear_solver.hpp"
#include "solver/solver.hpp"
#include "spline/residuals.hpp"
#include "spline/so3.hpp"
#include "spline/spline.hpp"

#ifdef TRAIL_HAVE_CERES
#include <ceres/ceres.h>
#include <ceres/rotation.h>
#endif

namespace sp = trail::spline;
namespace so3 = trail::so3;
using namespace trail::solver;

namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }
double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

constexpr double kDt = 0.02;
const Eigen::Vector3d kGravity(0, 0, -9.81);

// Nominal sigmas (DESIGN.md section 4 style): plane 2 cm, Doppler 5 cm/s, IMU per sample.
constexpr double kSigmaPlane = 0.02, kSigmaDoppler = 0.05, kSigmaGyro = 0.01, kSigmaAcc = 0.1;

struct PlaneMeas { double t; Eigen::Vector3d p_L, n_W, q_W; };
struct ImuMeas { double t; Eigen::Vector3d gyro, acc; };
struct DopMeas { double t; Eigen::Vector3d l_R; double doppler, scale; };

/// Synthetic data of one window (or a long batch): a walking trajectory, planes around it.
struct Scenario {
  sp::SplitSpline truth, init;
  Eigen::Vector3d bg_true{0.01, -0.02, 0.005}, ba_true{0.05, 0.02, -0.03};
  sp::Extrinsic T_I_L, T_I_R;
  std::vector<PlaneMeas> planes;
  std::vector<ImuMeas> imu;
  std::vector<DopMeas> dop;
};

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

struct State {
  sp::SplitSpline x;
  Eigen::Vector3d bg = Eigen::Vector3d::Zero(), ba = Eigen::Vector3d::Zero();
};

ResidualWeight plane_weight() { return ResidualWeight(1 / (kSigmaPlane * kSigmaPlane), 1.0, Loss::huber(3.0)); }
ResidualWeight dop_weight(double scale) {
  return ResidualWeight(1 / (kSigmaDoppler * kSigmaDoppler), scale, Loss::cauchy(3.0));
}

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

// ---------------------------------------------------------------- Ceres peers
#ifdef TRAIL_HAVE_CERES
template <class T> using M3 = Eigen::Matrix<T, 3, 3>;
template <class T> using V3 = Eigen::Matrix<T, 3, 1>;

template <class T> M3<T> exp_t(const V3<T>& w) {
  M3<T> R;
  ceres::AngleAxisToRotationMatrix(w.data(), ceres::ColumnMajorAdapter3x3(R.data()));
  return R;
}
template <class T> V3<T> log_t(const M3<T>& R) {
  V3<T> w;
  ceres::RotationMatrixToAngleAxis(ceres::ColumnMajorAdapter3x3(R.data()), w.data());
  return w;
}

/// Templated split-pose spline of one segment (the reference-implementation way).
struct Basis {
  Eigen::Vector4d l, dl, ddl;
  explicit Basis(const sp::SplitSpline& x, double t) {
    const auto seg = x.rot.segment(t);
    sp::cumulative_basis(seg.u, x.dt(), &l, &dl, &ddl);
  }
  template <class T> void rot(const T* const* Rp, M3<T>* R, V3<T>* omega) const {
    M3<T> Rs = Eigen::Map<const M3<T>>(Rp[0]);
    V3<T> w = V3<T>::Zero();
    for (int j = 1; j <= 3; ++j) {
      const M3<T> Ra = Eigen::Map<const M3<T>>(Rp[j - 1]), Rb = Eigen::Map<const M3<T>>(Rp[j]);
      const V3<T> d = log_t<T>(M3<T>(Ra.transpose() * Rb));
      const M3<T> A = exp_t<T>(V3<T>(T(l(j)) * d));
      Rs = Rs * A;
      w = A.transpose() * w + T(dl(j)) * d;
    }
    if (R) *R = Rs;
    if (omega) *omega = w;
  }
  template <class T> V3<T> pos(const T* const* pp, const Eigen::Vector4d& b, bool value) const {
    V3<T> out = value ? V3<T>(Eigen::Map<const V3<T>>(pp[0])) : V3<T>(V3<T>::Zero());
    for (int j = 1; j <= 3; ++j)
      out += T(b(j)) * (Eigen::Map<const V3<T>>(pp[j]) - Eigen::Map<const V3<T>>(pp[j - 1]));
    return out;
  }
};

struct PlaneAuto {
  Basis B; PlaneMeas m; sp::Extrinsic E; double sw;
  template <class T>
  bool operator()(const T* R0, const T* R1, const T* R2, const T* R3, const T* p0, const T* p1, const T* p2,
                  const T* p3, T* r) const {
    const T* Rp[4] = {R0, R1, R2, R3};
    const T* pp[4] = {p0, p1, p2, p3};
    M3<T> R;
    B.rot(Rp, &R, (V3<T>*)nullptr);
    const V3<T> x_I = (E.R * m.p_L + E.t).cast<T>();
    const V3<T> x_W = R * x_I + B.pos(pp, B.l, true);
    r[0] = T(sw) * m.n_W.cast<T>().dot(x_W - m.q_W.cast<T>());
    return true;
  }
};
struct GyroAuto {
  Basis B; ImuMeas m; double sw;
  template <class T>
  bool operator()(const T* R0, const T* R1, const T* R2, const T* R3, const T* bg, T* r) const {
    const T* Rp[4] = {R0, R1, R2, R3};
    V3<T> w;
    B.rot(Rp, (M3<T>*)nullptr, &w);
    Eigen::Map<V3<T>> rv(r);
    rv = T(sw) * (w + Eigen::Map<const V3<T>>(bg) - m.gyro.cast<T>());
    return true;
  }
};
struct AccAuto {
  Basis B; ImuMeas m; double sw;
  template <class T>
  bool operator()(const T* R0, const T* R1, const T* R2, const T* R3, const T* p0, const T* p1, const T* p2,
                  const T* p3, const T* ba, T* r) const {
    const T* Rp[4] = {R0, R1, R2, R3};
    const T* pp[4] = {p0, p1, p2, p3};
    M3<T> R;
    B.rot(Rp, &R, (V3<T>*)nullptr);
    const V3<T> a = B.pos(pp, B.ddl, false);
    Eigen::Map<V3<T>> rv(r);
    rv = T(sw) * (R.transpose() * (a - kGravity.cast<T>()) + Eigen::Map<const V3<T>>(ba) - m.acc.cast<T>());
    return true;
  }
};
struct DopAuto {
  Basis B; DopMeas m; sp::Extrinsic E; double sw;
  template <class T>
  bool operator()(const T* R0, const T* R1, const T* R2, const T* R3, const T* p0, const T* p1, const T* p2,
                  const T* p3, T* r) const {
    const T* Rp[4] = {R0, R1, R2, R3};
    const T* pp[4] = {p0, p1, p2, p3};
    M3<T> R;
    V3<T> w;
    B.rot(Rp, &R, &w);
    const V3<T> v = B.pos(pp, B.dl, false);
    const V3<T> v_R = E.R.transpose().cast<T>() * (R.transpose() * v + w.cross(E.t.cast<T>()));
    r[0] = T(sw) * (-m.l_R.cast<T>().dot(v_R) - T(m.doppler));
    return true;
  }
};

/// R <- R Exp(delta) on a column-major 3x3 stored as 9 doubles.
struct RotationManifold final : ceres::Manifold {
  int AmbientSize() const override { return 9; }
  int TangentSize() const override { return 3; }
  bool Plus(const double* x, const double* d, double* out) const override {
    Eigen::Map<Eigen::Matrix3d>{out} = Eigen::Map<const Eigen::Matrix3d>(x) * so3::Exp(Eigen::Vector3d(d[0], d[1], d[2]));
    return true;
  }
  static void plus_jacobian(const double* x, double* J) {  // 9 x 3 row-major: col k = vec(R hat(e_k))
    const Eigen::Map<const Eigen::Matrix3d> R(x);
    for (int k = 0; k < 3; ++k) {
      const Eigen::Matrix3d D = R * so3::hat(Eigen::Vector3d::Unit(k));
      for (int e = 0; e < 9; ++e) J[3 * e + k] = D(e % 3, e / 3);
    }
  }
  bool PlusJacobian(const double* x, double* J) const override {
    plus_jacobian(x, J);
    return true;
  }
  bool Minus(const double* y, const double* x, double* out) const override {
    Eigen::Map<Eigen::Vector3d>{out} = so3::boxminus(Eigen::Map<const Eigen::Matrix3d>(y), Eigen::Map<const Eigen::Matrix3d>(x));
    return true;
  }
  bool MinusJacobian(const double* x, double* J) const override {  // 3 x 9 = P^T / 2
    double P[27];
    plus_jacobian(x, P);
    for (int k = 0; k < 3; ++k)
      for (int e = 0; e < 9; ++e) J[9 * k + e] = 0.5 * P[3 * e + k];
    return true;
  }
};

/// Ceres cost function around OUR analytic residuals: the 4+4 parameter values are copied
/// into a one-segment spline (Ceres evaluates trial points in its own memory), and the
/// tangent Jacobian J_t is lifted to the ambient 9-vector as J_t P^T / 2 (P^T P = 2 I).
template <int M, bool ROT, bool POS, bool BIAS>
struct AnalyticBase : ceres::CostFunction {
  double t, sw;
  mutable sp::SplitSpline local;
  AnalyticBase(const sp::SplitSpline& x, double t_, double sw_) : t(t_), sw(sw_) {
    const int s = x.rot.segment(t).s;
    local = sp::SplitSpline(x.t0() + s * x.dt(), x.dt());
    for (int k = 0; k < 4; ++k) local.push_back(Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero());
    set_num_residuals(M);
    for (int k = 0; k < 4 * ROT; ++k) mutable_parameter_block_sizes()->push_back(9);
    for (int k = 0; k < 4 * POS; ++k) mutable_parameter_block_sizes()->push_back(3);
    if (BIAS) mutable_parameter_block_sizes()->push_back(3);
  }
  virtual Eigen::Matrix<double, M, 1> eval(const double* bias, sp::ResidualJacobian<M>* J) const = 0;
  bool Evaluate(double const* const* par, double* residuals, double** jac) const override {
    int b = 0;
    if (ROT) for (int k = 0; k < 4; ++k) local.rot.cp(k) = Eigen::Map<const Eigen::Matrix3d>(par[b++]);
    if (POS) for (int k = 0; k < 4; ++k) local.pos.cp(k) = Eigen::Map<const Eigen::Vector3d>(par[b++]);
    const double* bias = BIAS ? par[b] : nullptr;
    sp::ResidualJacobian<M> Js;
    const Eigen::Matrix<double, M, 1> r = eval(bias, jac ? &Js : nullptr);
    for (int i = 0; i < M; ++i) residuals[i] = sw * r(i);
    if (!jac) return true;
    b = 0;
    if (ROT)
      for (int k = 0; k < 4; ++k, ++b) {
        if (!jac[b]) continue;
        double P[27];
        RotationManifold::plus_jacobian(par[b], P);
        for (int i = 0; i < M; ++i)
          for (int e = 0; e < 9; ++e)
            jac[b][9 * i + e] = 0.5 * sw * (Js.d_rot[k](i, 0) * P[3 * e] + Js.d_rot[k](i, 1) * P[3 * e + 1] + Js.d_rot[k](i, 2) * P[3 * e + 2]);
      }
    if (POS)
      for (int k = 0; k < 4; ++k, ++b)
        if (jac[b])
          for (int i = 0; i < M; ++i)
            for (int q = 0; q < 3; ++q) jac[b][3 * i + q] = sw * Js.d_pos[k](i, q);
    if (BIAS && jac[b])
      for (int i = 0; i < M; ++i)
        for (int q = 0; q < 3; ++q) jac[b][3 * i + q] = sw * Js.d_bias(i, q);
    return true;
  }
};
struct PlaneAnalytic final : AnalyticBase<1, true, true, false> {
  PlaneMeas m; sp::Extrinsic E;
  PlaneAnalytic(const sp::SplitSpline& x, const PlaneMeas& m_, const sp::Extrinsic& E_, double sw)
      : AnalyticBase(x, m_.t, sw), m(m_), E(E_) {}
  Eigen::Matrix<double, 1, 1> eval(const double*, sp::ResidualJacobian<1>* J) const override {
    return Eigen::Matrix<double, 1, 1>(sp::point_to_plane_residual(local, t, E, m.p_L, m.n_W, m.q_W, J));
  }
};
struct GyroAnalytic final : AnalyticBase<3, true, false, true> {
  ImuMeas m;
  GyroAnalytic(const sp::SplitSpline& x, const ImuMeas& m_, double sw) : AnalyticBase(x, m_.t, sw), m(m_) {}
  Eigen::Matrix<double, 3, 1> eval(const double* b, sp::ResidualJacobian<3>* J) const override {
    return sp::gyro_residual(local, t, Eigen::Map<const Eigen::Vector3d>(b), m.gyro, J);
  }
};
struct AccAnalytic final : AnalyticBase<3, true, true, true> {
  ImuMeas m;
  AccAnalytic(const sp::SplitSpline& x, const ImuMeas& m_, double sw) : AnalyticBase(x, m_.t, sw), m(m_) {}
  Eigen::Matrix<double, 3, 1> eval(const double* b, sp::ResidualJacobian<3>* J) const override {
    return sp::accel_residual(local, t, Eigen::Map<const Eigen::Vector3d>(b), m.acc, kGravity, J);
  }
};
struct DopAnalytic final : AnalyticBase<1, true, true, false> {
  DopMeas m; sp::Extrinsic E;
  DopAnalytic(const sp::SplitSpline& x, const DopMeas& m_, const sp::Extrinsic& E_, double sw)
      : AnalyticBase(x, m_.t, sw), m(m_), E(E_) {}
  Eigen::Matrix<double, 1, 1> eval(const double*, sp::ResidualJacobian<1>* J) const override {
    return Eigen::Matrix<double, 1, 1>(sp::doppler_residual(local, t, E, m.l_R, m.doppler, J));
  }
};

RotationManifold g_rot_manifold;

struct CeresRun { double ms = 0, final_cost = 0; int iterations = 0; };

CeresRun ceres_solve(const Scenario& s, State* st, bool autodiff, int max_iterations, double ftol) {
  ceres::Problem::Options po;
  po.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem P(po);
  const int n = static_cast<int>(st->x.size());
  for (int i = 0; i < n; ++i) {
    P.AddParameterBlock(st->x.rot.cp(i).data(), 9, &g_rot_manifold);
    P.AddParameterBlock(st->x.pos.cp(i).data(), 3);
  }
  P.AddParameterBlock(st->bg.data(), 3);
  P.AddParameterBlock(st->ba.data(), 3);
  auto R = [&](double t, int k) { return st->x.rot.cp(st->x.rot.segment(t).s + k).data(); };
  auto p = [&](double t, int k) { return st->x.pos.cp(st->x.pos.segment(t).s + k).data(); };
  for (const auto& m : s.planes) {
    const double sw = 1 / kSigmaPlane;
    ceres::CostFunction* cf = autodiff
        ? static_cast<ceres::CostFunction*>(new ceres::AutoDiffCostFunction<PlaneAuto, 1, 9, 9, 9, 9, 3, 3, 3, 3>(
              new PlaneAuto{Basis(st->x, m.t), m, s.T_I_L, sw}))
        : new PlaneAnalytic(st->x, m, s.T_I_L, sw);
    P.AddResidualBlock(cf, new ceres::HuberLoss(3.0), R(m.t, 0), R(m.t, 1), R(m.t, 2), R(m.t, 3), p(m.t, 0),
                       p(m.t, 1), p(m.t, 2), p(m.t, 3));
  }
  for (const auto& m : s.imu) {
    ceres::CostFunction* g = autodiff
        ? static_cast<ceres::CostFunction*>(new ceres::AutoDiffCostFunction<GyroAuto, 3, 9, 9, 9, 9, 3>(
              new GyroAuto{Basis(st->x, m.t), m, 1 / kSigmaGyro}))
        : new GyroAnalytic(st->x, m, 1 / kSigmaGyro);
    P.AddResidualBlock(g, nullptr, R(m.t, 0), R(m.t, 1), R(m.t, 2), R(m.t, 3), st->bg.data());
    ceres::CostFunction* a = autodiff
        ? static_cast<ceres::CostFunction*>(new ceres::AutoDiffCostFunction<AccAuto, 3, 9, 9, 9, 9, 3, 3, 3, 3, 3>(
              new AccAuto{Basis(st->x, m.t), m, 1 / kSigmaAcc}))
        : new AccAnalytic(st->x, m, 1 / kSigmaAcc);
    P.AddResidualBlock(a, nullptr, {R(m.t, 0), R(m.t, 1), R(m.t, 2), R(m.t, 3), p(m.t, 0), p(m.t, 1), p(m.t, 2),
                                    p(m.t, 3), st->ba.data()});
  }
  for (const auto& m : s.dop) {
    const double sw = 1 / kSigmaDoppler;
    ceres::CostFunction* cf = autodiff
        ? static_cast<ceres::CostFunction*>(new ceres::AutoDiffCostFunction<DopAuto, 1, 9, 9, 9, 9, 3, 3, 3, 3>(
              new DopAuto{Basis(st->x, m.t), m, s.T_I_R, sw}))
        : new DopAnalytic(st->x, m, s.T_I_R, sw);
    P.AddResidualBlock(cf, new ceres::ScaledLoss(new ceres::CauchyLoss(3.0), m.scale, ceres::TAKE_OWNERSHIP),
                       R(m.t, 0), R(m.t, 1), R(m.t, 2), R(m.t, 3), p(m.t, 0), p(m.t, 1), p(m.t, 2), p(m.t, 3));
  }
  ceres::Solver::Options o;
  o.minimizer_type = ceres::TRUST_REGION;
  o.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  o.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;  // fastest Ceres option at 54 dof
  o.max_num_iterations = max_iterations;
  o.function_tolerance = ftol;
  o.parameter_tolerance = ftol;
  o.gradient_tolerance = 1e-14;
  o.num_threads = 1;
  o.logging_type = ceres::SILENT;
  ceres::Solver::Summary sum;
  const auto t0 = Clock::now();
  ceres::Solve(o, &P, &sum);
  CeresRun run;
  run.ms = ms_since(t0);
  run.final_cost = sum.final_cost;
  run.iterations = static_cast<int>(sum.iterations.size()) - 1;
  return run;
}
#endif

struct OurRun { double ms = 0, final_cost = 0; int iterations = 0; SolverResult res; };

OurRun our_solve(const Scenario& s, State* st, int max_iterations, double ftol, int threads,
                 LinearSolverType ls, Solver* solver) {
  Problem P;
  build_problem(s, st, &P);
  SolverOptions o;
  o.max_iterations = max_iterations;
  o.function_tolerance = ftol;
  o.parameter_tolerance = ftol;
  o.num_threads = threads;
  o.linear_solver = ls;
  solver->set_options(o);
  const auto t0 = Clock::now();
  OurRun run;
  run.res = solver->solve(P);
  run.ms = ms_since(t0);
  run.final_cost = run.res.final_cost;
  run.iterations = run.res.iterations;
  return run;
}

/// Dense vs CHOLMOD on the normal equations of a scenario: times and solution difference.
struct LinCompare { int dof = 0; double lin1_ms = 0, lin2_ms = 0, dense_ms = -1, chol_fact_ms = 0, chol_solve_ms = 0, diff = -1; };

LinCompare compare_linear(const Scenario& s, bool with_dense, int reps) {
  State st = initial_state(s);
  Problem P;
  build_problem(s, &st, &P);
  NormalEquations ne;
  SolverOptions o1, o2;
  o2.num_threads = 2;
  Solver s1(o1), s2(o2);
  LinCompare c;
  std::vector<double> t1, t2, td, tf, ts;
  for (int r = 0; r < reps; ++r) {
    auto t = Clock::now();
    s2.linearize(P, &ne);
    t2.push_back(ms_since(t));
    t = Clock::now();
    s1.linearize(P, &ne);
    t1.push_back(ms_since(t));
  }
  // Light damping as in an LM step keeps the comparison about the solvers, not the gauge.
  for (int j = 0; j < ne.H.num_blocks; ++j) {
    const int k = ne.H.col_start[j + 1] - 1;
    for (int p = 0; p < 3; ++p) ne.H.values[9 * k + 4 * p] *= 1.0 + 1e-6;
  }
  c.dof = ne.H.dim();
  c.lin1_ms = median(t1);
  c.lin2_ms = median(t2);
  const Eigen::VectorXd rhs = -ne.g;
  Eigen::VectorXd xc, xd;
  std::string msg;
  auto chol = LinearSolver::create(LinearSolverType::Cholmod);
  chol->factorize(ne.H, &msg);  // symbolic analysis (cached afterwards)
  for (int r = 0; r < reps; ++r) {
    auto t = Clock::now();
    chol->factorize(ne.H, &msg);
    tf.push_back(ms_since(t));
    t = Clock::now();
    chol->solve(rhs, &xc, &msg);
    ts.push_back(ms_since(t));
  }
  c.chol_fact_ms = median(tf);
  c.chol_solve_ms = median(ts);
  if (with_dense) {
    auto dense = LinearSolver::create(LinearSolverType::Dense);
    for (int r = 0; r < std::max(1, reps / 3); ++r) {
      auto t = Clock::now();
      dense->factorize(ne.H, &msg);
      dense->solve(rhs, &xd, &msg);
      td.push_back(ms_since(t));
    }
    c.dense_ms = median(td);
    c.diff = (xd - xc).cwiseAbs().maxCoeff() / std::max(1e-300, xd.cwiseAbs().maxCoeff());
  }
  return c;
}

}  // namespace

int main(int argc, char** argv) {
  bool json = false, quick = false;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--json")) json = true;
    if (!std::strcmp(argv[i], "--quick")) quick = true;
  }
  const int reps = quick ? 5 : 21;
  // One window: 8 + 8 control points (5 segments = 0.1 s), biases, 2000 plane, 40 IMU, 100 Doppler.
  const Scenario win = make_scenario(8, 2000, 40, 100, 42);
  Solver solver;

  // Timed: the DESIGN.md section 10 protocol, 6 LM iterations cap and the section 5 tolerances.
  const int iters = 6;
  const double tol = 1e-6;
  // Side by side: every repetition runs ours (1 and 2 threads) and both Ceres peers, so
  // load changes on the shared machine hit all of them alike; medians are reported.
  std::vector<double> ours, ours2, ta, tn;
  OurRun last, last2;
  double ceres_auto = -1, ceres_ana = -1, cost_auto = 0, cost_ana = 0, tight_auto = 0, tight_ana = 0;
  int it_auto = 0, it_ana = 0;
  const int window_reps = quick ? 3 : 9;
  for (int r = 0; r < window_reps; ++r) {
    for (int k = 0; k < 3; ++k) {  // ours is fast: take 3 samples per repetition
      State st = initial_state(win);
      last = our_solve(win, &st, iters, tol, 1, LinearSolverType::Auto, &solver);
      ours.push_back(last.ms);
      State st2 = initial_state(win);
      last2 = our_solve(win, &st2, iters, tol, 2, LinearSolverType::Auto, &solver);
      ours2.push_back(last2.ms);
    }
#ifdef TRAIL_HAVE_CERES
    State a = initial_state(win), b = initial_state(win);
    const CeresRun ra = ceres_solve(win, &a, true, iters, tol);
    const CeresRun rb = ceres_solve(win, &b, false, iters, tol);
    ta.push_back(ra.ms);
    tn.push_back(rb.ms);
    cost_auto = ra.final_cost;
    cost_ana = rb.final_cost;
    it_auto = ra.iterations;
    it_ana = rb.iterations;
#endif
  }
  // Converged (tight) solves for the cost agreement.
  State st_tight = initial_state(win), st_tight_c = initial_state(win);
  const OurRun tight = our_solve(win, &st_tight, 50, 1e-12, 1, LinearSolverType::Dense, &solver);
  const OurRun tight_c = our_solve(win, &st_tight_c, 50, 1e-12, 1, LinearSolverType::Cholmod, &solver);
  double sol_diff = 0;
  for (std::size_t i = 0; i < st_tight.x.size(); ++i) {
    sol_diff = std::max(sol_diff, so3::boxminus(st_tight.x.rot.cp(i), st_tight_c.x.rot.cp(i)).norm());
    sol_diff = std::max(sol_diff, (st_tight.x.pos.cp(i) - st_tight_c.x.pos.cp(i)).norm());
  }
#ifdef TRAIL_HAVE_CERES
  ceres_auto = median(ta);
  ceres_ana = median(tn);
  {
    State a = initial_state(win), b = initial_state(win);
    tight_auto = ceres_solve(win, &a, true, 50, 1e-12).final_cost;
    tight_ana = ceres_solve(win, &b, false, 50, 1e-12).final_cost;
  }
#endif
  const double window_ms = median(ours);

  // Dense vs CHOLMOD: window, the Auto crossover, and long batches (per segment 20 plane,
  // 2 IMU, 5 Doppler residuals).
  const LinCompare lc_win = compare_linear(win, true, reps);
  std::vector<std::pair<int, LinCompare>> cross;
  for (int ncp : {4, 5, 6, 8, 16, 24, 32, 48, 64, 96}) {
    const Scenario sc = make_scenario(ncp, 400 * (ncp - 3), 8 * (ncp - 3), 20 * (ncp - 3), 7);
    cross.emplace_back(ncp, compare_linear(sc, true, reps));
  }
  std::vector<std::pair<int, LinCompare>> batches;
  for (int ncp : {250, 1000, 10000}) {
    if (quick && ncp > 1000) continue;
    const Scenario sc = make_scenario(ncp, 20 * (ncp - 3), 2 * (ncp - 3), 5 * (ncp - 3), 11);
    batches.emplace_back(ncp, compare_linear(sc, ncp <= 250, ncp >= 10000 ? 3 : 5));
  }
  double max_diff = std::max(lc_win.diff, 0.0);
  for (auto& c : cross) max_diff = std::max(max_diff, c.second.diff);
  for (auto& c : batches) max_diff = std::max(max_diff, c.second.diff);
  int crossover = -1;
  for (auto& c : cross)
    if (crossover < 0 && c.second.chol_fact_ms + c.second.chol_solve_ms < c.second.dense_ms) crossover = c.second.dof;

  const SolverResult& R = last.res;
  if (json) {
    std::printf("{\n");
    std::printf("  \"window_ms\": %.4f,\n  \"window_ms_2_threads\": %.4f,\n", window_ms, median(ours2));
    std::printf("  \"window_iterations\": %d,\n  \"window_final_cost\": %.10g,\n", last.iterations, last.final_cost);
    std::printf("  \"window_stage_ms\": {\"evaluate\": %.4f, \"assemble\": %.4f, \"factorize\": %.4f, \"solve\": %.4f, \"update\": %.4f},\n",
                R.evaluate_ms, R.assemble_ms, R.factorize_ms, R.solve_ms, R.update_ms);
    std::printf("  \"ceres_autodiff_ms\": %.4f,\n  \"ceres_analytic_ms\": %.4f,\n", ceres_auto, ceres_ana);
    std::printf("  \"ceres_iterations\": [%d, %d],\n", it_auto, it_ana);
    std::printf("  \"speedup_vs_ceres_autodiff\": %.3f,\n  \"speedup_vs_ceres_analytic\": %.3f,\n",
                ceres_auto > 0 ? ceres_auto / window_ms : -1.0, ceres_ana > 0 ? ceres_ana / window_ms : -1.0);
    std::printf("  \"final_cost_6_iterations\": {\"ours\": %.10g, \"ceres_autodiff\": %.10g, \"ceres_analytic\": %.10g},\n",
                last.final_cost, cost_auto, cost_ana);
    std::printf("  \"final_cost_converged\": {\"ours\": %.12g, \"ceres_autodiff\": %.12g, \"ceres_analytic\": %.12g},\n",
                tight.final_cost, tight_auto, tight_ana);
    std::printf("  \"max_rel_cost_diff_converged_vs_ceres\": %.3g,\n",
                tight_auto > 0 ? std::max(std::abs(tight.final_cost - tight_auto), std::abs(tight.final_cost - tight_ana)) / tight_auto : -1.0);
    std::printf("  \"max_solution_diff_dense_vs_cholmod\": %.3g,\n", max_diff);
    std::printf("  \"window_state_diff_dense_vs_cholmod\": %.3g,\n", sol_diff);
    std::printf("  \"dense_cholmod_crossover_dof\": %d,\n", crossover);
    auto row = [](int ncp, const LinCompare& c) {
      std::printf("{\"control_points\": %d, \"dof\": %d, \"linearize_ms_1t\": %.4f, \"linearize_ms_2t\": %.4f, \"dense_ms\": %.4f, \"cholmod_factorize_ms\": %.4f, \"cholmod_solve_ms\": %.4f, \"rel_diff\": %.3g}",
                  ncp, c.dof, c.lin1_ms, c.lin2_ms, c.dense_ms, c.chol_fact_ms, c.chol_solve_ms, c.diff);
    };
    std::printf("  \"linear\": [");
    row(8, lc_win);
    for (auto& c : cross) { std::printf(", "); row(c.first, c.second); }
    std::printf("],\n  \"batches\": [");
    for (std::size_t i = 0; i < batches.size(); ++i) { if (i) std::printf(", "); row(batches[i].first, batches[i].second); }
    std::printf("]\n}\n");
    return 0;
  }
  std::printf("window (8+8 cps + biases, %zu plane, %zu IMU, %zu Doppler), <= %d LM iterations, 1 thread\n",
              win.planes.size(), win.imu.size(), win.dop.size(), iters);
  std::printf("  ours             %8.3f ms  (%d it, cost %.6g; 2 threads %.3f ms)\n", window_ms, last.iterations, last.final_cost, median(ours2));
  std::printf("    stages: evaluate %.3f  assemble %.3f  factorize %.3f  solve %.3f  update %.3f ms\n",
              R.evaluate_ms, R.assemble_ms, R.factorize_ms, R.solve_ms, R.update_ms);
  std::printf("  ceres autodiff   %8.3f ms  (%d it, cost %.6g)  speedup %.1fx\n", ceres_auto, it_auto, cost_auto, ceres_auto / window_ms);
  std::printf("  ceres analytic   %8.3f ms  (%d it, cost %.6g)  speedup %.1fx\n", ceres_ana, it_ana, cost_ana, ceres_ana / window_ms);
  std::printf("  converged cost: ours %.12g  ceres autodiff %.12g  ceres analytic %.12g\n", tight.final_cost, tight_auto, tight_ana);
  std::printf("  dense vs CHOLMOD converged state diff %.3g\n", sol_diff);
  std::printf("\n%6s %7s %10s %10s %10s %10s %10s %9s\n", "cps", "dof", "lin 1t", "lin 2t", "dense", "chol fac", "chol sol", "rel diff");
  auto prow = [](int ncp, const LinCompare& c) {
    std::printf("%6d %7d %10.3f %10.3f %10.3f %10.3f %10.3f %9.2g\n", ncp, c.dof, c.lin1_ms, c.lin2_ms, c.dense_ms, c.chol_fact_ms, c.chol_solve_ms, c.diff);
  };
  prow(8, lc_win);
  for (auto& c : cross) prow(c.first, c.second);
  for (auto& c : batches) prow(c.first, c.second);
  std::printf("crossover (CHOLMOD faster from) %d dof; max rel diff dense vs CHOLMOD %.3g\n", crossover, max_diff);
  return 0;
}
