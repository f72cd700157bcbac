// Every estimator factor (the adaptors from spline residuals to solver blocks, the anchors
// and the bias terms) against central differences through the shared helper, perturbing the
// solver's own local update of each block.
#include <catch2/catch.hpp>
#include <random>

#include "estimator/factors.hpp"
#include "solver/problem.hpp"
#include "spline/numeric_diff.hpp"
#include "spline/so3.hpp"

using namespace trail;

namespace {

spline::SplitSpline random_spline(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  spline::SplitSpline traj(0.0, 0.02);
  Eigen::Matrix3d R = so3::Exp(Eigen::Vector3d(n(rng), n(rng), n(rng)));
  for (int i = 0; i < 10; ++i) {
    R = R * so3::Exp(0.3 * Eigen::Vector3d(n(rng), n(rng), n(rng)));
    traj.push_back(R, Eigen::Vector3d(n(rng), n(rng), n(rng)));
  }
  return traj;
}

/// Analytic vs numeric Jacobian of one residual over its blocks (solver local updates).
double check_factor(const solver::Problem& P, solver::ResidualId id) {
  const auto& res = P.residual(id);
  const auto& blocks = P.residual_blocks(id);
  const int m = res.dim();
  const int n = 3 * int(blocks.size());
  Eigen::VectorXd r(m);
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> J(m, n);
  REQUIRE(res.evaluate(r.data(), J.data()));
  auto f = [&](const Eigen::VectorXd& d) {
    // Save, perturb every block by its slice of d, evaluate, restore.
    std::vector<std::vector<double>> saved;
    for (std::size_t b = 0; b < blocks.size(); ++b) {
      const int sz = P.block_kind(blocks[b]) == solver::BlockKind::Rotation ? 9 : 3;
      const double* data = P.block_data(blocks[b]);
      saved.emplace_back(data, data + sz);
      P.plus(blocks[b], d.data() + 3 * b);
    }
    Eigen::VectorXd out(m);
    res.evaluate(out.data(), nullptr);
    for (std::size_t b = 0; b < blocks.size(); ++b)
      std::copy(saved[b].begin(), saved[b].end(), P.block_data(blocks[b]));
    return out;
  };
  const Eigen::MatrixXd Jn = numdiff::numeric_jacobian(f, n);
  return numdiff::jacobian_rel_error(J, Jn);
}

}  // namespace

TEST_CASE("factors: every estimator factor matches central differences", "[factors]") {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    spline::SplitSpline traj = random_spline(rng);
    Eigen::Vector3d bg(n(rng), n(rng), n(rng)), ba(n(rng), n(rng), n(rng)),
        bprev(n(rng), n(rng), n(rng));
    spline::Extrinsic T;
    T.R = so3::Exp(Eigen::Vector3d(n(rng), n(rng), n(rng)));
    T.t = Eigen::Vector3d(n(rng), n(rng), n(rng)) * 0.2;
    const double t = traj.t_min() + u(rng) * (traj.t_max() - traj.t_min()) * 0.999;
    const int s = traj.rot.segment(t).s;
    solver::Problem P;
    const auto id_bg = P.add_vector_block(&bg);
    const auto id_ba = P.add_vector_block(&ba);
    const auto id_bp = P.add_vector_block(&bprev);
    auto rot = estimator::spline_blocks(P, traj, s, false);
    auto all = estimator::spline_blocks(P, traj, s, true);
    auto rot_bg = rot;
    rot_bg.push_back(id_bg);
    auto all_ba = all;
    all_ba.push_back(id_ba);
    const Eigen::Vector3d v(n(rng), n(rng), n(rng));
    const Eigen::Vector3d l = v.normalized();
    std::vector<std::pair<std::string, solver::ResidualId>> ids = {
        {"gyro", P.add_residual(estimator::make_gyro_factor(traj, t, v, &bg), rot_bg)},
        {"accel", P.add_residual(estimator::make_accel_factor(traj, t, v, Eigen::Vector3d(0, 0, -9.81), &ba), all_ba)},
        {"accel_smoothness", P.add_residual(estimator::make_accel_smoothness_factor(traj, t), all)},
        {"vertical_velocity_prior", P.add_residual(estimator::make_vertical_velocity_prior_factor(traj, t, 0.4), all)},
        {"doppler", P.add_residual(estimator::make_doppler_factor(traj, t, T, l, 0.3), all)},
        {"point_plane", P.add_residual(estimator::make_point_plane_factor(traj, t, T, v, l, -v), all)},
        {"bias_walk", P.add_residual(estimator::make_bias_walk_factor(&bg, &bprev), {id_bg, id_bp})},
        {"bias_prior", P.add_residual(estimator::make_bias_prior_factor(&ba, v), {id_ba})},
        {"rotation_prior",
         P.add_residual(estimator::make_rotation_prior_factor(&traj.rot.cp(s + 1),
                                                              so3::Exp(0.7 * l) * traj.rot.cp(s + 1)),
                        {rot[1]})},
        {"anchor", P.add_residual(estimator::make_anchor_factor(traj, t, v,
                                                                so3::Exp(0.5 * l) * traj.rot.rotation(t)),
                                  all)},
    };
    for (const auto& [name, id] : ids) {
      INFO(name << " trial " << trial);
      CHECK(check_factor(P, id) <= 1e-6);
    }
  }
}

TEST_CASE("factors: a factor outside the spline's range reports failure, not UB", "[factors]") {
  std::mt19937_64 rng(3);
  spline::SplitSpline traj = random_spline(rng);
  Eigen::Vector3d bg = Eigen::Vector3d::Zero();
  auto f = estimator::make_gyro_factor(traj, traj.t_max() + 1.0, Eigen::Vector3d::Zero(), &bg);
  double r[3];
  CHECK_FALSE(f->evaluate(r, nullptr));
}
