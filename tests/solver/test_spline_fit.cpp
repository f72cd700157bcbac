// LM on a nonlinear problem with known solution: fit a split-pose cubic B-spline (the
// cumulative form of DESIGN.md section 3, written here independently of spline/) to noisy
// samples of a known trajectory.
#include <catch2/catch.hpp>

#include <random>

#include "solver/solver.hpp"
#include "spline/so3.hpp"

using namespace trail::solver;
namespace so3 = trail::so3;

namespace {

constexpr double kDt = 0.1;

Eigen::Vector4d lambda(double u) {
  // lambda = C [1, u, u^2, u^3]^T (cumulative basis).
  Eigen::Matrix4d C;
  C << 6, 0, 0, 0, 5, 3, -3, 1, 1, 3, 3, -2, 0, 0, 0, 1;
  return C * Eigen::Vector4d(1, u, u * u, u * u * u) / 6.0;
}

Eigen::Matrix3d rot_at(const std::vector<Eigen::Matrix3d>& R, int s, double u) {
  const Eigen::Vector4d l = lambda(u);
  Eigen::Matrix3d out = R[s];
  for (int j = 1; j <= 3; ++j) out = out * so3::Exp(l(j) * so3::Log(R[s + j - 1].transpose() * R[s + j]));
  return out;
}

Eigen::Vector3d pos_at(const std::vector<Eigen::Vector3d>& p, int s, double u) {
  const Eigen::Vector4d l = lambda(u);
  Eigen::Vector3d out = p[s];
  for (int j = 1; j <= 3; ++j) out += l(j) * (p[s + j] - p[s + j - 1]);
  return out;
}

/// r = p(t) - p_meas: analytic Jacobian (scalar basis weights times I).
struct PosSample final : ResidualBlock {
  const std::vector<Eigen::Vector3d>* p;
  int s;
  double u;
  Eigen::Vector3d meas;
  int dim() const override { return 3; }
  bool evaluate(double* r, double* J) const override {
    Eigen::Map<Eigen::Vector3d>{r} = pos_at(*p, s, u) - meas;
    if (J) {
      const Eigen::Vector4d l = lambda(u);
      const double w[4] = {1 - l(1), l(1) - l(2), l(2) - l(3), l(3)};
      Eigen::Map<Eigen::Matrix<double, 3, 12, Eigen::RowMajor>> Jm(J);
      for (int k = 0; k < 4; ++k) Jm.middleCols<3>(3 * k) = w[k] * Eigen::Matrix3d::Identity();
    }
    return true;
  }
};

/// r = Log(R_meas^T R(t)): central-difference Jacobian w.r.t. R_i <- R_i Exp(delta).
struct RotSample final : ResidualBlock {
  std::vector<Eigen::Matrix3d>* R;
  int s;
  double u;
  Eigen::Matrix3d meas;
  int dim() const override { return 3; }
  Eigen::Vector3d value(const std::vector<Eigen::Matrix3d>& Rs) const {
    return so3::Log(meas.transpose() * rot_at(Rs, s, u));
  }
  bool evaluate(double* r, double* J) const override {
    Eigen::Map<Eigen::Vector3d>{r} = value(*R);
    if (J) {
      // Local copy: evaluate() may run concurrently, so never perturb the shared state.
      std::vector<Eigen::Matrix3d> loc(R->begin() + s, R->begin() + s + 4);
      Eigen::Map<Eigen::Matrix<double, 3, 12, Eigen::RowMajor>> Jm(J);
      const double h = 1e-6;
      for (int k = 0; k < 4; ++k)
        for (int c = 0; c < 3; ++c) {
          Eigen::Vector3d e = Eigen::Vector3d::Zero();
          e(c) = h;
          const Eigen::Matrix3d keep = loc[k];
          loc[k] = so3::boxplus(keep, e);
          const Eigen::Vector3d fp = so3::Log(meas.transpose() * rot_at(loc, 0, u));
          loc[k] = so3::boxplus(keep, -e);
          const Eigen::Vector3d fm = so3::Log(meas.transpose() * rot_at(loc, 0, u));
          loc[k] = keep;
          Jm.col(3 * k + c) = (fp - fm) / (2 * h);
        }
    }
    return true;
  }
};

}  // namespace

TEST_CASE("LM fits a split-pose spline to noisy samples and recovers the trajectory", "[solver][lm][spline]") {
  const int n = 24, per_segment = 40;
  const double sigma = 0.01;  // [rad], [m]
  std::mt19937 rng(1234);
  std::normal_distribution<double> N(0.0, 1.0);
  auto noise = [&](double s) -> Eigen::Vector3d { return Eigen::Vector3d(N(rng), N(rng), N(rng)) * s; };

  std::vector<Eigen::Matrix3d> R_true(n), R(n);
  std::vector<Eigen::Vector3d> p_true(n), p(n);
  for (int i = 0; i < n; ++i) {
    const double t = i * kDt;
    R_true[i] = so3::Exp(Eigen::Vector3d(0.3 * std::sin(2 * t), 0.2 * std::cos(1.5 * t), 0.8 * t));
    p_true[i] = Eigen::Vector3d(std::cos(t), std::sin(t), 0.1 * t);
    R[i] = so3::boxplus(R_true[i], noise(0.3));
    p[i] = p_true[i] + noise(0.3);
  }

  for (int threads : {1, 2}) {
    std::vector<Eigen::Matrix3d> R_fit = R;
    std::vector<Eigen::Vector3d> p_fit = p;
    Problem P;
    std::vector<BlockId> rid(n), pid(n);
    for (int i = 0; i < n; ++i) {
      rid[i] = P.add_rotation_block(&R_fit[i]);
      pid[i] = P.add_vector_block(&p_fit[i]);
    }
    std::mt19937 rng_meas(99);
    std::normal_distribution<double> M(0.0, 1.0);
    const ResidualWeight w(1.0 / (sigma * sigma));
    std::vector<std::pair<Eigen::Matrix3d, Eigen::Vector3d>> truth_at_samples;
    for (int s = 0; s + 3 < n; ++s)
      for (int k = 0; k < per_segment; ++k) {
        const double u = (k + 0.5) / per_segment;
        auto pr = std::make_unique<PosSample>();
        pr->p = &p_fit;
        pr->s = s;
        pr->u = u;
        pr->meas = pos_at(p_true, s, u) + sigma * Eigen::Vector3d(M(rng_meas), M(rng_meas), M(rng_meas));
        P.add_residual(std::move(pr), {pid[s], pid[s + 1], pid[s + 2], pid[s + 3]}, w);
        auto rr = std::make_unique<RotSample>();
        rr->R = &R_fit;
        rr->s = s;
        rr->u = u;
        rr->meas = so3::boxplus(rot_at(R_true, s, u),
                                sigma * Eigen::Vector3d(M(rng_meas), M(rng_meas), M(rng_meas)));
        P.add_residual(std::move(rr), {rid[s], rid[s + 1], rid[s + 2], rid[s + 3]}, w);
      }

    // Cost at the truth (the fit must do at least as well).
    std::vector<Eigen::Matrix3d> R_save = R_fit;
    std::vector<Eigen::Vector3d> p_save = p_fit;
    R_fit = R_true;
    p_fit = p_true;
    const double cost_truth = P.evaluate_cost();
    R_fit = R_save;
    p_fit = p_save;

    SolverOptions o;
    o.max_iterations = 50;
    o.num_threads = threads;
    o.function_tolerance = 1e-10;
    Solver solver(o);
    const SolverResult res = solver.solve(P);
    INFO(res.message << " iterations " << res.iterations);
    CHECK(res.converged());
    CHECK(res.final_cost <= cost_truth * (1 + 1e-9));
    // chi^2 per residual dof ~ 1/2 * (1 - dof/m) at the optimum.
    const double dofs = 6.0 * (n - 3) * per_segment;
    CHECK(2 * res.final_cost / dofs == Approx(1.0).margin(0.1));

    // Trajectory recovered within noise: RMS trajectory error well below sigma, interior
    // control points within a few sigma.
    double se = 0;
    int cnt = 0;
    for (int s = 0; s + 3 < n; ++s)
      for (int k = 0; k < 10; ++k) {
        const double u = k / 10.0;
        se += (pos_at(p_fit, s, u) - pos_at(p_true, s, u)).squaredNorm();
        se += so3::boxminus(rot_at(R_fit, s, u), rot_at(R_true, s, u)).squaredNorm();
        cnt += 2;
      }
    CHECK(std::sqrt(se / cnt) < 0.5 * sigma);
    for (int i = 1; i + 1 < n; ++i) {
      CHECK((p_fit[i] - p_true[i]).norm() < 5 * sigma);
      CHECK(so3::boxminus(R_fit[i], R_true[i]).norm() < 5 * sigma);
    }
  }
}
