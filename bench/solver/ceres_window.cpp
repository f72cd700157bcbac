#include "ceres_window.hpp"

#ifdef TRAIL_HAVE_CERES
#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include "spline/so3.hpp"

namespace trail::bench {
namespace {

namespace sp = trail::spline;
namespace so3 = trail::so3;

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

}  // namespace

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

}  // namespace trail::bench
#endif
