// Schur marginalisation: exact in the linear case; prior == dense Schur complement.
#include <catch2/catch.hpp>

#include <Eigen/Cholesky>
#include <random>

#include "solver/marginalization.hpp"
#include "solver/solver.hpp"
#include "spline/so3.hpp"

using namespace trail::solver;

namespace {

/// Linear residual r = sum_a A_a x_a - y over vector blocks.
struct LinearResidual final : ResidualBlock {
  std::vector<const Eigen::Vector3d*> x;
  Eigen::MatrixXd A;  // dim x 3k
  Eigen::VectorXd y;
  int dim() const override { return static_cast<int>(y.size()); }
  bool evaluate(double* r, double* J) const override {
    Eigen::VectorXd v = -y;
    for (std::size_t a = 0; a < x.size(); ++a) v += A.middleCols<3>(3 * a) * *x[a];
    Eigen::Map<Eigen::VectorXd>(r, dim()) = v;
    if (J) Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(J, dim(), A.cols()) = A;
    return true;
  }
};

struct LinearWorld {
  std::vector<Eigen::Vector3d> x;
  struct Res {
    std::vector<int> blocks;
    Eigen::MatrixXd A;
    Eigen::VectorXd y;
    ResidualWeight w;
  };
  std::vector<Res> res;
};

LinearWorld make_linear(int n, int m, std::mt19937& rng) {
  std::normal_distribution<double> N(0.0, 1.0);
  std::uniform_int_distribution<int> B(0, n - 1), D(1, 3);
  LinearWorld w;
  for (int i = 0; i < n; ++i) w.x.push_back(Eigen::Vector3d(N(rng), N(rng), N(rng)));
  // A chain (every block connected) plus random residuals.
  for (int k = 0; k < m; ++k) {
    LinearWorld::Res r;
    if (k < n) {
      r.blocks = {k, (k + 1) % n};
    } else {
      r.blocks = {B(rng), B(rng), B(rng)};
      std::sort(r.blocks.begin(), r.blocks.end());
      r.blocks.erase(std::unique(r.blocks.begin(), r.blocks.end()), r.blocks.end());
    }
    const int dim = k < n ? 3 : D(rng);
    r.A = Eigen::MatrixXd::Random(dim, 3 * r.blocks.size());
    r.y = Eigen::VectorXd::Random(dim);
    r.w = ResidualWeight(0.5 + (k % 5));
    w.res.push_back(r);
  }
  return w;
}

/// The world's residuals (the first max_residuals of them) on its blocks, skipping those
/// that touch a block flagged in skip_touching.
void add_residuals(LinearWorld& w, Problem* P, const std::vector<char>* skip_touching = nullptr,
                   std::size_t max_residuals = std::size_t(-1)) {
  std::vector<BlockId> id;
  for (auto& x : w.x) id.push_back(P->add_vector_block(&x));
  for (std::size_t i = 0; i < w.res.size() && i < max_residuals; ++i) {
    const LinearWorld::Res& r = w.res[i];
    bool skip = false;
    if (skip_touching)
      for (int b : r.blocks) skip |= (*skip_touching)[b] != 0;
    if (skip) continue;
    auto lr = std::make_unique<LinearResidual>();
    std::vector<BlockId> ids;
    for (int b : r.blocks) {
      lr->x.push_back(&w.x[b]);
      ids.push_back(id[b]);
    }
    lr->A = r.A;
    lr->y = r.y;
    P->add_residual(std::move(lr), ids, r.w);
  }
}

/// r = Log(Ra^T Rb) - (0.1, 0.1, 0.1) on two rotation blocks.
void add_relative_rotation(Problem* P, const Eigen::Matrix3d* Ra, const Eigen::Matrix3d* Rb, BlockId a, BlockId b) {
  P->add_residual(3, {a, b}, [Ra, Rb](double* r, double* J) {
    const Eigen::Vector3d d = trail::so3::Log(Ra->transpose() * *Rb);
    Eigen::Map<Eigen::Vector3d>{r} = d - Eigen::Vector3d(0.1, 0.1, 0.1);
    if (J) {
      Eigen::Map<Eigen::Matrix<double, 3, 6, Eigen::RowMajor>> Jm(J);
      Jm.leftCols<3>() = -trail::so3::JlInv(d);
      Jm.rightCols<3>() = trail::so3::JrInv(d);
    }
    return true;
  });
}

}  // namespace

TEST_CASE("Marginalisation is exact in the linear case", "[solver][marginalization]") {
  const int n = 12;
  std::mt19937 rng(17);
  LinearWorld w = make_linear(n, 60, rng);
  const std::vector<Eigen::Vector3d> x_start = w.x;

  // Full solve: one GN step is exact for a linear problem.
  SolverOptions o;
  o.algorithm = Algorithm::GaussNewton;
  o.max_iterations = 3;
  o.parameter_tolerance = 1e-13;
  Solver solver(o);
  std::vector<Eigen::Vector3d> x_full;
  NormalEquations ne;
  {
    Problem P;
    add_residuals(w, &P);
    REQUIRE(solver.linearize(P, &ne));
    const SolverResult r = solver.solve(P);
    REQUIRE(r.usable());
    x_full = w.x;
  }

  for (bool all : {true, false}) {
    w.x = x_start;  // marginalise at a point that is not the optimum
    std::vector<BlockId> remove = {0, 1, 2, 3, 4};
    std::vector<char> removed(n, 0);
    for (BlockId b : remove) removed[b] = 1;
    MarginalizationOptions mo;
    mo.use_all_residuals = all;
    MarginalizationResult mr;
    PriorFactor prior;
    {
      Problem P;
      add_residuals(w, &P);
      prior = marginalize(P, remove, mo, &mr);
    }
    INFO("use_all_residuals " << all << ": " << mr.message);
    REQUIRE(mr.ok);
    REQUIRE(mr.num_removed_dof == 15);
    REQUIRE(prior.blocks().size() == static_cast<std::size_t>(n - 5));

    if (all) {
      // Prior == dense Schur complement of the full system at the same point (blocks are
      // added in index order, so ne's free-block order is 0..n-1).
      const Eigen::MatrixXd H = ne.H.to_dense();
      const Eigen::VectorXd g = ne.g;  // same point: x_start
      const Eigen::MatrixXd Hmm = H.topLeftCorner(15, 15), Hkm = H.bottomLeftCorner(21, 15);
      const Eigen::MatrixXd Hs = H.bottomRightCorner(21, 21) - Hkm * Hmm.ldlt().solve(Hkm.transpose());
      const Eigen::VectorXd bs = g.tail(21) - Hkm * Hmm.ldlt().solve(g.head(15));
      CHECK((prior.information() - Hs).norm() <= 1e-9 * Hs.norm());
      CHECK((prior.gradient() - bs).norm() <= 1e-9 * bs.norm());
      CHECK(prior.information_trace(0) == Approx(Hs.block<3, 3>(0, 0).trace()).epsilon(1e-9));
      CHECK(prior.index_of(w.x[5].data()) == 0);
    }

    // Reduced problem: kept blocks, prior, and (when only touching residuals were
    // marginalised) the residuals that do not touch removed blocks.
    Problem R;
    for (int i = 5; i < n; ++i) R.add_vector_block(&w.x[i]);
    REQUIRE(prior.add_to(R) >= 0);
    if (!all) {
      std::vector<BlockId> id;
      for (auto& x : w.x) id.push_back(R.add_vector_block(&x));
      for (const auto& r : w.res) {
        bool touch = false;
        for (int b : r.blocks) touch |= removed[b] != 0;
        if (touch) continue;
        auto lr = std::make_unique<LinearResidual>();
        std::vector<BlockId> ids;
        for (int b : r.blocks) {
          lr->x.push_back(&w.x[b]);
          ids.push_back(id[b]);
        }
        lr->A = r.A;
        lr->y = r.y;
        R.add_residual(std::move(lr), ids, r.w);
      }
    }
    const SolverResult rr = solver.solve(R);
    REQUIRE(rr.usable());
    double err = 0;
    for (int i = 5; i < n; ++i) err = std::max(err, (w.x[i] - x_full[i]).norm());
    CHECK(err <= 1e-9);
  }
}

TEST_CASE("Prior residual: r(x0) = r0, J^T J = H*, rotation difference is boxminus", "[solver][marginalization]") {
  std::mt19937 rng(2);
  std::normal_distribution<double> N(0.0, 1.0);
  Eigen::Matrix3d Ra = trail::so3::Exp(Eigen::Vector3d(0.3, -0.2, 0.1));
  Eigen::Matrix3d Rb = trail::so3::Exp(Eigen::Vector3d(-0.1, 0.4, 0.2));
  Eigen::Vector3d v(1, 2, 3);
  Problem P;
  const BlockId a = P.add_rotation_block(&Ra), b = P.add_rotation_block(&Rb), c = P.add_vector_block(&v);
  // Residuals coupling all three: r = Log(Ra^T Rb) - m, r = Ra^T v - y, prior-ish on Ra.
  add_relative_rotation(&P, &Ra, &Rb, a, b);
  P.add_residual(3, {a, c}, [&](double* r, double* J) {
    Eigen::Map<Eigen::Vector3d>{r} = Ra.transpose() * v - Eigen::Vector3d(1, 1, 1);
    if (J) {
      Eigen::Map<Eigen::Matrix<double, 3, 6, Eigen::RowMajor>> Jm(J);
      Jm.leftCols<3>() = trail::so3::hat(Ra.transpose() * v);
      Jm.rightCols<3>() = Ra.transpose();
    }
    return true;
  });
  P.add_residual(3, {a}, [&](double* r, double* J) {
    Eigen::Map<Eigen::Vector3d>{r} = trail::so3::Log(Ra);
    if (J) Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>{J} = trail::so3::JrInv(trail::so3::Log(Ra));
    return true;
  }, ResidualWeight(10.0));
  MarginalizationResult mr;
  const PriorFactor prior = marginalize(P, {a}, {}, &mr);
  REQUIRE(mr.ok);
  REQUIRE(prior.blocks().size() == 2);
  CHECK((prior.jacobian().transpose() * prior.jacobian() - prior.information()).norm() <= 1e-12);
  Eigen::VectorXd r(prior.dim());
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> J(prior.dim(), 6);
  REQUIRE(prior.evaluate(r.data(), J.data()));
  CHECK((r - prior.r0()).norm() <= 1e-14);
  CHECK((Eigen::MatrixXd(J) - prior.jacobian()).norm() <= 1e-14);
  // Away from x0 the residual uses boxminus and its Jacobian is consistent with it.
  const Eigen::Vector3d d(0.05, -0.02, 0.03);
  Rb = trail::so3::boxplus(Rb, d);
  REQUIRE(prior.evaluate(r.data(), J.data()));
  Eigen::VectorXd dx(6);
  dx << d, Eigen::Vector3d::Zero();
  CHECK((r - (prior.r0() + prior.jacobian() * dx)).norm() <= 1e-12);
  // Numeric check of the Jacobian w.r.t. the local update at the new point.
  const Eigen::Matrix3d Rb1 = Rb;
  for (int k = 0; k < 3; ++k) {
    Eigen::Vector3d e = Eigen::Vector3d::Zero();
    e(k) = 1e-6;
    Eigen::VectorXd rp(prior.dim()), rm(prior.dim());
    Rb = trail::so3::boxplus(Rb1, e);
    prior.evaluate(rp.data(), nullptr);
    Rb = trail::so3::boxplus(Rb1, -e);
    prior.evaluate(rm.data(), nullptr);
    CHECK(((rp - rm) / 2e-6 - Eigen::VectorXd(J.col(k))).norm() <= 1e-6);
  }
  Rb = Rb1;
  (void)rng;
  (void)N;
}

TEST_CASE("Marginalisation from the solver's final linearization equals its own evaluation",
          "[solver][marginalization]") {
  Eigen::Matrix3d Ra = trail::so3::Exp(Eigen::Vector3d(0.3, -0.2, 0.1));
  Eigen::Matrix3d Rb = trail::so3::Exp(Eigen::Vector3d(-0.1, 0.4, 0.2));
  Eigen::Vector3d v(1, 2, 3);
  Problem P;
  const BlockId a = P.add_rotation_block(&Ra), b = P.add_rotation_block(&Rb), c = P.add_vector_block(&v);
  add_relative_rotation(&P, &Ra, &Rb, a, b);
  // A run of one-dimensional residuals under a robust loss, like the LiDAR points.
  for (int k = 0; k < 20; ++k) {
    const Eigen::Vector3d n = Eigen::Vector3d(std::cos(k), std::sin(0.7 * k), 0.5).normalized();
    P.add_residual(1, {a, c}, [&, n, k](double* r, double* J) {
      const Eigen::Vector3d y = Ra.transpose() * v;
      r[0] = n.dot(y) - 0.1 * k;
      if (J) {
        Eigen::Map<Eigen::Matrix<double, 1, 6, Eigen::RowMajor>> Jm(J);
        Jm.leftCols<3>() = n.transpose() * trail::so3::hat(y);
        Jm.rightCols<3>() = n.transpose() * Ra.transpose();
      }
      return true;
    }, ResidualWeight(4.0, 1.0, Loss::cauchy(0.5)));
  }
  SolverOptions so;
  so.max_iterations = 2;  // the last trial point would otherwise be evaluated without Jacobians
  Solver plain(so);
  REQUIRE(plain.solve(P).usable());
  CHECK(plain.final_linearization() == nullptr);
  so.final_jacobians = true;
  Solver s(so);
  REQUIRE(s.solve(P).usable());
  const Linearization* lin = s.final_linearization();
  REQUIRE(lin != nullptr);
  CHECK(lin->problem == &P);
  MarginalizationResult m1, m2;
  const PriorFactor own = marginalize(P, {a}, {}, &m1);
  const PriorFactor reused = marginalize(P, {a}, {}, &m2, lin);
  REQUIRE(m1.ok);
  REQUIRE(m2.ok);
  CHECK(m1.num_residuals_used == m2.num_residuals_used);
  REQUIRE(own.jacobian().rows() == reused.jacobian().rows());
  CHECK(own.jacobian() == reused.jacobian());
  CHECK(own.r0() == reused.r0());
  // A linearization of another problem is ignored, not misread.
  Problem other;
  other.add_vector_block(&v);
  CHECK(marginalize(P, {a}, {}, nullptr, lin).r0() == own.r0());
  std::string why;
  NormalEquations ne;
  REQUIRE(s.linearize(other, &ne, &why));
  CHECK(s.final_linearization() == nullptr);
}

TEST_CASE("A reused Marginalizer gives marginalize()'s prior bit for bit, whatever came before",
          "[solver][marginalization]") {
  std::mt19937 rng(23);
  Marginalizer reused;
  PriorFactor prior;  // overwritten by every call
  // Sizes that grow, shrink and repeat; the last call keeps nothing.
  const std::vector<std::pair<int, int>> worlds = {{12, 60}, {6, 20}, {12, 60}, {9, 40}, {9, 40}};
  for (std::size_t c = 0; c <= worlds.size(); ++c) {
    const bool keep_none = c == worlds.size();
    const auto [n, m] = keep_none ? std::pair<int, int>{5, 15} : worlds[c];
    LinearWorld w = make_linear(n, m, rng);
    Problem P;
    add_residuals(w, &P);
    std::vector<BlockId> remove;
    for (int b = 0; b < (keep_none ? n : n / 2); ++b) remove.push_back(b);
    MarginalizationResult fresh_r, reused_r;
    const PriorFactor fresh = marginalize(P, remove, {}, &fresh_r);
    reused.run(P, remove, {}, &reused_r, nullptr, &prior);
    INFO("call " << c << ", " << n << " blocks");
    REQUIRE(fresh_r.ok);
    REQUIRE(reused_r.ok);
    CHECK(reused_r.num_kept_dof == fresh_r.num_kept_dof);
    CHECK(reused_r.num_residuals_used == fresh_r.num_residuals_used);
    REQUIRE(prior.blocks().size() == fresh.blocks().size());
    for (std::size_t i = 0; i < prior.blocks().size(); ++i) CHECK(prior.blocks()[i].data == fresh.blocks()[i].data);
    CHECK(prior.jacobian() == fresh.jacobian());
    CHECK(prior.r0() == fresh.r0());
    CHECK(prior.information() == fresh.information());
    CHECK(prior.gradient() == fresh.gradient());
    CHECK(prior.num_clamped_eigenvalues() == fresh.num_clamped_eigenvalues());
    if (keep_none) {
      CHECK(prior.empty());
      CHECK(prior.dim() == 0);
      CHECK(prior.add_to(P) == -1);
    } else {
      CHECK(prior.dim() > 0);
      // clear() drops a prior as completely as a marginalisation that keeps nothing.
      PriorFactor dropped = fresh;
      dropped.clear();
      CHECK(dropped.empty());
      CHECK(dropped.dim() == 0);
      CHECK(dropped.information().size() == 0);
      CHECK(dropped.add_view_to(P) == -1);
    }
  }
}

TEST_CASE("A window chain holding its prior by reference equals one holding copies, bit for bit",
          "[solver][marginalization]") {
  // The estimator's sliding window: each problem holds the previous prior by reference
  // (add_view_to), is rebuilt in place (Problem::clear) and is marginalised by a reused
  // Marginalizer into that same prior. The reference chain copies the prior into fresh
  // problems (add_to) and marginalises into a fresh prior. Both evaluation paths: the
  // Marginalizer's own evaluation (it must read the prior before overwriting it) and the
  // solver's final linearization.
  for (const bool from_solver : {false, true}) {
    INFO((from_solver ? "solver's linearization" : "own evaluation"));
    std::mt19937 rng(31);
    const int n = 8;
    LinearWorld w_copy = make_linear(n, 40, rng);
    LinearWorld w_view = w_copy;  // same values, own memory
    PriorFactor prior_copy, prior_view;
    Marginalizer marginalizer;
    Problem reused;
    SolverOptions so;
    so.max_iterations = 3;
    so.final_jacobians = true;
    Solver solver_copy(so), solver_view(so);
    std::uniform_int_distribution<int> pick(0, 39);
    for (int window = 0; window < 6; ++window) {
      INFO("window " << window);
      // A different number of residuals each window (sizes change), the chain kept whole.
      const std::size_t count = w_copy.res.size() - std::size_t(pick(rng) % 8);
      Problem fresh;
      add_residuals(w_copy, &fresh, nullptr, count);
      reused.clear();
      add_residuals(w_view, &reused, nullptr, count);
      if (window > 0) {
        REQUIRE(prior_copy.add_to(fresh) >= 0);
        REQUIRE(prior_view.add_view_to(reused) >= 0);
      }
      const Linearization* lin_copy = nullptr;
      const Linearization* lin_view = nullptr;
      if (from_solver) {
        REQUIRE(solver_copy.solve(fresh).usable());
        REQUIRE(solver_view.solve(reused).usable());
        lin_copy = solver_copy.final_linearization();
        lin_view = solver_view.final_linearization();
        REQUIRE(lin_copy != nullptr);
        REQUIRE(lin_view != nullptr);
      }
      for (int b = 0; b < n; ++b) REQUIRE(w_copy.x[b] == w_view.x[b]);
      const std::vector<BlockId> remove = {0, 1, 2};
      MarginalizationResult r_copy, r_view;
      prior_copy = marginalize(fresh, remove, {}, &r_copy, lin_copy);
      marginalizer.run(reused, remove, {}, &r_view, lin_view, &prior_view);
      REQUIRE(r_copy.ok);
      REQUIRE(r_view.ok);
      CHECK(r_view.num_residuals_used == r_copy.num_residuals_used);
      REQUIRE(prior_view.blocks().size() == prior_copy.blocks().size());
      CHECK(prior_view.jacobian() == prior_copy.jacobian());
      CHECK(prior_view.r0() == prior_copy.r0());
      CHECK(prior_view.information() == prior_copy.information());
      // The next window's x: perturbed alike in both worlds.
      for (int b = 0; b < n; ++b) {
        const Eigen::Vector3d d = 0.01 * Eigen::Vector3d::Random();
        w_copy.x[b] += d;
        w_view.x[b] += d;
      }
    }
  }
}
