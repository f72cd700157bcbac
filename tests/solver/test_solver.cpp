// Assembly (serial vs TBB bit for bit), weights and losses, GN/LM terminations.
#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <random>
#include <stdexcept>
#include <vector>

#include <tbb/task_arena.h>

#include "solver/solver.hpp"
#include "spline/so3.hpp"
#include "test_residuals.hpp"

using namespace trail::solver;
using trail::so3::Exp;
using trail::so3::hat;

namespace {

using testing::RelResidual;

struct World {
  std::vector<Eigen::Matrix3d> R, R_true;
  std::vector<Eigen::Vector3d> v, v_true;
};

/// Builds a random nonlinear problem with known solution (noise-free measurements).
World make_world(int n, std::mt19937& rng) {
  std::normal_distribution<double> N(0.0, 1.0);
  World w;
  for (int i = 0; i < n; ++i) {
    w.R_true.push_back(Exp(Eigen::Vector3d(N(rng), N(rng), N(rng))));
    w.v_true.push_back(Eigen::Vector3d(N(rng), N(rng), N(rng)) * 3.0);
    w.R.push_back(w.R_true.back() * Exp(0.05 * Eigen::Vector3d(N(rng), N(rng), N(rng))));
    w.v.push_back(w.v_true.back() + 0.1 * Eigen::Vector3d(N(rng), N(rng), N(rng)));
  }
  // Block 0 is the fixed gauge: it sits at the truth.
  w.R[0] = w.R_true[0];
  w.v[0] = w.v_true[0];
  return w;
}

void fill_problem(World& w, int num_res, std::mt19937 rng, Problem* P, bool in_arena = false) {
  const int n = static_cast<int>(w.R.size());
  std::uniform_int_distribution<int> B(0, n - 1);
  std::vector<BlockId> rid(n), vid(n);
  for (int i = 0; i < n; ++i) {
    rid[i] = P->add_rotation_block(&w.R[i]);
    vid[i] = P->add_vector_block(&w.v[i]);
  }
  // Gauge: r is invariant to v -> Q v + t, R -> R Q^T; fix one position and one rotation.
  P->set_fixed(vid[0]);
  P->set_fixed(rid[0]);
  for (int k = 0; k < num_res; ++k) {
    const int a = B(rng), b = B(rng);
    int c = B(rng);
    if (c == b) c = (b + 1) % n;
    const Eigen::Vector3d y = w.R_true[a] * (w.v_true[b] - w.v_true[c]);
    ResidualPtr res = in_arena ? P->arena().make<RelResidual>(&w.R[a], &w.v[b], &w.v[c], y)
                               : ResidualPtr(std::make_unique<RelResidual>(&w.R[a], &w.v[b], &w.v[c], y));
    P->add_residual(std::move(res), {rid[a], vid[b], vid[c]},
                    ResidualWeight(4.0, 1.0 + 0.01 * (k % 7), k % 3 == 0 ? Loss::huber(2.0) : Loss::none()));
  }
}

}  // namespace

TEST_CASE("Serial and TBB assembly agree bit for bit", "[solver][assembly]") {
  std::mt19937 rng(3);
  World w = make_world(120, rng);
  Problem P;
  fill_problem(w, 5000, rng, &P);
  NormalEquations e1, e2;
  SolverOptions o1, o2;
  o2.num_threads = 2;
  Solver s1(o1), s2(o2);
  REQUIRE(s1.linearize(P, &e1));
  REQUIRE(s2.linearize(P, &e2));
  REQUIRE(e1.H.same_pattern(e2.H));
  REQUIRE(e1.H.values.size() == e2.H.values.size());
  CHECK(std::memcmp(e1.H.values.data(), e2.H.values.data(), e1.H.values.size() * sizeof(double)) == 0);
  CHECK(std::memcmp(e1.g.data(), e2.g.data(), e1.g.size() * sizeof(double)) == 0);
  CHECK(std::memcmp(&e1.cost, &e2.cost, sizeof(double)) == 0);

  // A whole solve too: identical states and costs after several LM iterations.
  World wa = w, wb = w;
  Problem Pa, Pb;
  fill_problem(wa, 5000, rng, &Pa);
  fill_problem(wb, 5000, rng, &Pb);
  o1.max_iterations = o2.max_iterations = 5;
  s1.set_options(o1);
  s2.set_options(o2);
  const SolverResult ra = s1.solve(Pa), rb = s2.solve(Pb);
  CHECK(std::memcmp(&ra.final_cost, &rb.final_cost, sizeof(double)) == 0);
  bool same = true;
  for (std::size_t i = 0; i < wa.R.size(); ++i)
    same &= std::memcmp(wa.R[i].data(), wb.R[i].data(), 9 * sizeof(double)) == 0 &&
            std::memcmp(wa.v[i].data(), wb.v[i].data(), 3 * sizeof(double)) == 0;
  CHECK(same);
}

TEST_CASE("Assembled H, g match a dense reference J^T W J", "[solver][assembly]") {
  std::mt19937 rng(5);
  World w = make_world(10, rng);
  Problem P;
  fill_problem(w, 60, rng, &P);
  // Scalar residuals with blocks in descending id order exercise the dim-1 fast path and the
  // transposed off-diagonal blocks.
  for (int k = 0; k < 30; ++k) {
    const int a = 1 + k % 9, b = k % a;
    const Eigen::Vector3d* va = &w.v[a];
    const Eigen::Matrix3d* Rb = &w.R[b];
    const Eigen::Vector3d c(0.3 * k, -0.1, 0.2);
    P.add_residual(1, {P.find_block(va->data()), P.find_block(Rb->data())}, [va, Rb, c](double* r, double* J) {
      const Eigen::Vector3d y = Rb->transpose() * *va;
      r[0] = c.dot(y) - 1.0;
      if (J) {
        Eigen::Map<Eigen::Matrix<double, 1, 6>> Jm(J);
        Jm.leftCols<3>() = c.transpose() * Rb->transpose();
        Jm.rightCols<3>() = c.transpose() * hat(y);
      }
      return true;
    }, ResidualWeight(2.0, 1.5, Loss::cauchy(1.0)));
  }
  // Runs: consecutive scalar residuals on one block list (as the LiDAR points of one spline
  // segment) are summed densely and scattered once; one run includes the fixed block 0.
  for (int run = 0; run < 2; ++run) {
    const int a = run == 0 ? 7 : 0, b = 3;
    const Eigen::Vector3d* va = &w.v[a];
    const Eigen::Matrix3d* Rb = &w.R[b];
    for (int k = 0; k < 25; ++k) {
      const Eigen::Vector3d c(0.1 * k - 1.0, 0.05 * k, 1.0 - 0.02 * k);
      P.add_residual(1, {P.find_block(va->data()), P.find_block(Rb->data())},
                     [va, Rb, c](double* r, double* J) {
                       const Eigen::Vector3d y = Rb->transpose() * *va;
                       r[0] = c.dot(y) - 0.5;
                       if (J) {
                         Eigen::Map<Eigen::Matrix<double, 1, 6>> Jm(J);
                         Jm.leftCols<3>() = c.transpose() * Rb->transpose();
                         Jm.rightCols<3>() = c.transpose() * hat(y);
                       }
                       return true;
                     },
                     ResidualWeight(3.0, 0.5 + 0.1 * k, Loss::huber(0.5)));
    }
  }
  NormalEquations ne;
  Solver s;
  REQUIRE(s.linearize(P, &ne));
  std::vector<int> col(P.num_blocks(), -1);
  for (std::size_t f = 0; f < ne.free_blocks.size(); ++f) col[ne.free_blocks[f]] = 3 * static_cast<int>(f);
  const int n = ne.H.dim();
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd g = Eigen::VectorXd::Zero(n);
  for (std::size_t i = 0; i < P.num_residuals(); ++i) {
    const int dim = P.residual_dim(i), nb = static_cast<int>(P.residual_blocks(i).size());
    Eigen::VectorXd r(dim);
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> J(dim, 3 * nb);
    REQUIRE(P.residual(i).evaluate(r.data(), J.data()));
    double cost, W;
    apply_weight(P.weight(i), r.squaredNorm(), &cost, &W);
    Eigen::MatrixXd Jf = Eigen::MatrixXd::Zero(dim, n);
    for (int a = 0; a < nb; ++a) {
      const int c = col[P.residual_blocks(i)[a]];
      if (c >= 0) Jf.middleCols(c, 3) += J.middleCols(3 * a, 3);
    }
    H += W * Jf.transpose() * Jf;
    g += W * Jf.transpose() * r;
  }
  CHECK((ne.H.to_dense() - H).norm() <= 1e-12 * H.norm());
  CHECK((ne.g - g).norm() <= 1e-12 * g.norm());
}

TEST_CASE("LM and GN converge on a nonlinear problem with known solution", "[solver][lm]") {
  for (auto alg : {Algorithm::LevenbergMarquardt, Algorithm::GaussNewton}) {
    for (auto ls : {LinearSolverType::Dense, LinearSolverType::Cholmod}) {
      std::mt19937 rng(9);
      World w = make_world(40, rng);
      Problem P;
      fill_problem(w, 600, rng, &P);
      SolverOptions o;
      o.algorithm = alg;
      o.linear_solver = ls;
      o.max_iterations = 30;
      o.function_tolerance = 1e-14;
      o.parameter_tolerance = 1e-10;
      o.log_iterations = true;
      Solver s(o);
      const SolverResult r = s.solve(P);
      INFO(r.message);
      CHECK(r.converged());
      CHECK(r.final_cost < 1e-12 * r.initial_cost);
      CHECK(r.linear_solver_used == ls);
      CHECK(!r.iterations_log.empty());
      double err = 0;
      for (std::size_t i = 0; i < w.R.size(); ++i) {
        err = std::max(err, trail::so3::boxminus(w.R[i], w.R_true[i]).norm());
        err = std::max(err, (w.v[i] - w.v_true[i]).norm());
      }
      CHECK(err < 1e-6);
    }
  }
}

TEST_CASE("state_changed fires after every write of the user's memory", "[solver][lm]") {
  std::mt19937 rng(5);
  World w = make_world(10, rng);
  Problem P;
  fill_problem(w, 100, rng, &P);
  SolverOptions o;
  o.max_iterations = 8;
  o.log_iterations = true;
  int calls = 0;
  o.state_changed = [&] { ++calls; };
  Solver s(o);
  const SolverResult r = s.solve(P);
  // One write per trial step, one more per rejected (undone) step.
  int expected = 0;
  for (const auto& it : r.iterations_log)
    if (it.step_norm > o.parameter_tolerance) expected += it.accepted ? 1 : 2;
  CHECK(calls > 0);
  CHECK(calls == expected);
}

TEST_CASE("Symbolic analysis is reused for a rebuilt problem with the same structure", "[solver][cholmod]") {
  SolverOptions o;
  o.linear_solver = LinearSolverType::Cholmod;
  o.max_iterations = 3;
  Solver s(o);
  for (int rep = 0; rep < 3; ++rep) {
    std::mt19937 rng(21);
    World w = make_world(30, rng);
    Problem P;
    fill_problem(w, 200, rng, &P);
    const SolverResult r = s.solve(P);
    CHECK(r.usable());
    CHECK(r.symbolic_reused == (rep > 0));
  }
}

TEST_CASE("A reused Solver gives identical results for identically rebuilt problems", "[solver][lm]") {
  // The solver keeps its buffers across solves (no allocation in steady state): whatever they
  // hold from the last solve must not change the next one. Dense (10 blocks) and CHOLMOD (60).
  for (const int n : {10, 60})
    for (const int threads : {1, 2}) {
      SolverOptions o;
      o.max_iterations = 6;
      o.num_threads = threads;
      Solver s(o);
      std::vector<World> worlds;
      std::vector<SolverResult> results;
      for (int rep = 0; rep < 3; ++rep) {
        std::mt19937 rng(29);
        worlds.push_back(make_world(n, rng));
        Problem P;
        fill_problem(worlds.back(), 12 * n, rng, &P);
        results.push_back(s.solve(P));
        if (rep == 0) {  // a different structure in between: the buffers change size
          std::mt19937 rng2(31);
          World other = make_world(n / 2 + 3, rng2);
          Problem Q;
          fill_problem(other, 8 * n, rng2, &Q);
          CHECK(s.solve(Q).usable());
        }
      }
      INFO("n " << n << " threads " << threads);
      CHECK(results[0].linear_solver_used == (n == 10 ? LinearSolverType::Dense : LinearSolverType::Cholmod));
      CHECK(results[0].accepted_steps >= 2);
      for (int rep = 1; rep < 3; ++rep) {
        CHECK(results[rep].iterations == results[0].iterations);
        CHECK(std::memcmp(&results[rep].final_cost, &results[0].final_cost, sizeof(double)) == 0);
        bool same = true;
        for (int i = 0; i < n; ++i)
          same &= std::memcmp(worlds[rep].R[i].data(), worlds[0].R[i].data(), 9 * sizeof(double)) == 0 &&
                  std::memcmp(worlds[rep].v[i].data(), worlds[0].v[i].data(), 3 * sizeof(double)) == 0;
        CHECK(same);
      }
    }
}

TEST_CASE("Robust losses and scales enter as IRLS weights, cost 0.5 scale rho(s)", "[solver][weights]") {
  const double w_nom = 4.0, scale = 2.5, c = 1.5;
  for (auto loss : {Loss::none(), Loss::huber(c), Loss::cauchy(c)}) {
    for (double mag : {0.1, 0.5, 3.0}) {
      Eigen::Vector3d v(0, 0, 0), target(mag, -mag, 0.5 * mag);
      Problem P;
      const BlockId b = P.add_vector_block(&v);
      const ResidualId id = P.add_residual(
          3, {b},
          [&v, target](double* r, double* J) {
            Eigen::Map<Eigen::Vector3d>{r} = v - target;
            if (J) Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(J).setIdentity();
            return true;
          },
          ResidualWeight(1.0));
      P.set_weight(id, ResidualWeight(w_nom, scale, loss));
      const double s = w_nom * target.squaredNorm();
      double rho = s, drho = 1.0;
      if (loss.type == Loss::Type::Huber && s > c * c) {
        rho = 2 * c * std::sqrt(s) - c * c;
        drho = c / std::sqrt(s);
      } else if (loss.type == Loss::Type::Cauchy) {
        rho = c * c * std::log(1 + s / (c * c));
        drho = 1 / (1 + s / (c * c));
      }
      const double W = w_nom * drho * scale;
      NormalEquations ne;
      Solver solver;
      REQUIRE(solver.linearize(P, &ne));
      CHECK(ne.cost == Approx(0.5 * scale * rho).epsilon(1e-14));
      CHECK(P.evaluate_cost() == Approx(0.5 * scale * rho).epsilon(1e-14));
      CHECK((ne.H.to_dense() - W * Eigen::Matrix3d::Identity()).norm() <= 1e-14 * W);
      CHECK((ne.g - W * (-target)).norm() <= 1e-14 * W * target.norm());
      // The loss threshold is in sigma units: inside c sigma Huber is quadratic.
      if (loss.type == Loss::Type::Huber && s <= c * c) CHECK(drho == 1.0);
    }
  }
}

TEST_CASE("Failures are results: non-PD GN system, invalid options, non-finite cost", "[solver][failure]") {
  for (auto ls : {LinearSolverType::Dense, LinearSolverType::Cholmod}) {
    Eigen::Vector3d v(1, 2, 3);
    Problem P;
    const BlockId b = P.add_vector_block(&v);
    // Only the x component is observed: H = diag(1, 0, 0) is singular.
    P.add_residual(1, {b}, [&v](double* r, double* J) {
      r[0] = v.x() - 5.0;
      if (J) J[0] = 1.0, J[1] = 0.0, J[2] = 0.0;
      return true;
    });
    SolverOptions o;
    o.algorithm = Algorithm::GaussNewton;
    o.linear_solver = ls;
    Solver s(o);
    const SolverResult r = s.solve(P);
    CHECK(r.termination == Termination::LinearSolverFailure);
    CHECK(!r.message.empty());
    CHECK(v == Eigen::Vector3d(1, 2, 3));  // untouched
    // LM regularises the same problem and solves it.
    o.algorithm = Algorithm::LevenbergMarquardt;
    s.set_options(o);
    const SolverResult r2 = s.solve(P);
    CHECK(r2.usable());
    CHECK(v.x() == Approx(5.0).epsilon(1e-6));
  }
  SolverOptions bad;
  bad.num_threads = 0;
  std::string why;
  CHECK_FALSE(bad.is_valid(&why));
  CHECK(!why.empty());
  Problem P;
  Solver s(bad);
  CHECK(s.solve(P).termination == Termination::InvalidInput);

  Eigen::Vector3d v(0, 0, 0);
  Problem Q;
  const BlockId b = Q.add_vector_block(&v);
  Q.add_residual(1, {b}, [](double* r, double* J) {
    r[0] = std::nan("");
    if (J) J[0] = J[1] = J[2] = 0;
    return true;
  });
  // A non-finite residual is treated like a failed evaluation: skipped and counted.
  Solver s2;
  const SolverResult r3 = s2.solve(Q);
  CHECK(r3.num_failed_residuals == 1);
}

TEST_CASE("Fixed blocks are never modified; unused blocks are not in the system", "[solver][blocks]") {
  std::mt19937 rng(4);
  World w = make_world(10, rng);
  Problem P;
  fill_problem(w, 100, rng, &P);
  const Eigen::Vector3d v0 = w.v[0];  // fixed by fill_problem
  Eigen::Vector3d unused(1, 1, 1);
  P.add_vector_block(&unused);
  CHECK(P.add_vector_block(&w.v[0]) == P.find_block(w.v[0].data()));
  Solver s;
  const SolverResult r = s.solve(P);
  CHECK(r.usable());
  CHECK(w.v[0] == v0);
  CHECK(unused == Eigen::Vector3d(1, 1, 1));
  CHECK(r.num_free_dof == 3 * (2 * 10 - 2));
}

TEST_CASE("use_caller_arena: a solve inside the caller's TBB arena equals the serial one bit for bit",
          "[solver][assembly]") {
  auto run = [](int threads, bool caller_arena, World* w) {
    std::mt19937 rng(41);
    *w = make_world(80, rng);
    Problem P;
    fill_problem(*w, 3000, rng, &P);
    SolverOptions o;
    o.max_iterations = 5;
    o.num_threads = threads;
    o.use_caller_arena = caller_arena;
    Solver s(o);
    SolverResult r;
    if (caller_arena) {
      tbb::task_arena arena(threads);
      arena.execute([&] { r = s.solve(P); });
    } else {
      r = s.solve(P);
    }
    return r;
  };
  World w1, w2, w3;
  const SolverResult r1 = run(1, false, &w1), r2 = run(2, false, &w2), r3 = run(2, true, &w3);
  REQUIRE(r1.usable());
  CHECK(r1.accepted_steps >= 2);
  for (const auto* r : {&r2, &r3}) {
    CHECK(r->iterations == r1.iterations);
    CHECK(std::memcmp(&r->final_cost, &r1.final_cost, sizeof(double)) == 0);
  }
  for (const World* w : {&w2, &w3}) {
    bool same = true;
    for (std::size_t i = 0; i < w1.R.size(); ++i)
      same &= std::memcmp(w->R[i].data(), w1.R[i].data(), 9 * sizeof(double)) == 0 &&
              std::memcmp(w->v[i].data(), w1.v[i].data(), 3 * sizeof(double)) == 0;
    CHECK(same);
  }
}

TEST_CASE("Problem: registering memory is idempotent and found again, across index growth", "[solver][problem]") {
  // 3000 blocks: the memory -> id index rehashes many times on the way.
  std::vector<Eigen::Vector3d> v(2000);
  std::vector<Eigen::Matrix3d> R(1000, Eigen::Matrix3d::Identity());
  Problem P;
  std::vector<BlockId> ids;
  for (std::size_t i = 0; i < v.size(); ++i) {
    ids.push_back(P.add_vector_block(&v[i]));
    if (i < R.size()) ids.push_back(P.add_rotation_block(&R[i]));
  }
  REQUIRE(P.num_blocks() == 3000);
  std::vector<BlockId> sorted = ids;
  std::sort(sorted.begin(), sorted.end());
  CHECK(std::adjacent_find(sorted.begin(), sorted.end()) == sorted.end());  // all distinct
  std::size_t k = 0;
  for (std::size_t i = 0; i < v.size(); ++i) {
    CHECK(P.add_vector_block(&v[i]) == ids[k]);  // the same id again
    CHECK(P.find_block(v[i].data()) == ids[k]);
    CHECK(P.block_data(ids[k]) == v[i].data());
    ++k;
    if (i < R.size()) {
      CHECK(P.find_block(R[i].data()) == ids[k]);
      CHECK(P.block_kind(ids[k]) == BlockKind::Rotation);
      ++k;
    }
  }
  CHECK(P.num_blocks() == 3000);
  Eigen::Vector3d other;
  CHECK(P.find_block(other.data()) == -1);
  CHECK(Problem().find_block(other.data()) == -1);
  // Residual block lists come back in the order given.
  const std::vector<BlockId> blocks{ids[5], ids[2], ids[9]};
  const ResidualId r = P.add_residual(3, blocks, [](double* res, double*) {
    res[0] = res[1] = res[2] = 0.0;
    return true;
  });
  const BlockSpan got = P.residual_blocks(r);
  REQUIRE(got.size() == 3);
  CHECK(std::vector<BlockId>(got.begin(), got.end()) == blocks);
}

namespace {
/// Counts its destructions; `Pad` bytes of payload (a large one fills more than a chunk).
template <std::size_t Pad>
struct CountedResidual final : ResidualBlock {
  explicit CountedResidual(int* destroyed) : destroyed_(destroyed) {}
  ~CountedResidual() override { ++*destroyed_; }
  int dim() const override { return 1; }
  bool evaluate(double* r, double* J) const override {
    r[0] = pad_[0];
    if (J) J[0] = J[1] = J[2] = 0.0;
    return true;
  }
  int* destroyed_;
  std::array<double, Pad> pad_{};
};
}  // namespace

TEST_CASE("Problem: residuals built in its arena solve as heap ones, are destroyed with it, stay its own",
          "[solver][problem]") {
  // The same problem with heap and arena residuals: bit-identical solve.
  std::mt19937 rng(11);
  World w1 = make_world(12, rng);
  World w2 = w1;
  Problem P1, P2;
  fill_problem(w1, 400, std::mt19937(5), &P1, false);
  fill_problem(w2, 400, std::mt19937(5), &P2, true);
  CHECK(P2.arena().chunks() >= 1);
  CHECK(P1.arena().chunks() == 0);
  SolverOptions so;
  so.max_iterations = 20;
  Solver s1(so), s2(so);
  const SolverResult r1 = s1.solve(P1), r2 = s2.solve(P2);
  CHECK(r1.final_cost == r2.final_cost);
  CHECK(r1.iterations == r2.iterations);
  for (std::size_t i = 0; i < w1.R.size(); ++i) {
    CHECK(w1.R[i] == w2.R[i]);
    CHECK(w1.v[i] == w2.v[i]);
  }
  // A moved problem keeps its residuals (and their memory); one moved onto another problem
  // with arena residuals of its own destroys those first.
  Problem P3 = std::move(P2);
  CHECK(P3.evaluate_cost() == Approx(r2.final_cost).epsilon(1e-12));
  int gone = 0;
  {
    Eigen::Vector3d v = Eigen::Vector3d::Zero();
    Problem P4;
    const BlockId b = P4.add_vector_block(&v);
    for (int i = 0; i < 100; ++i) P4.add_residual(P4.arena().make<CountedResidual<8>>(&gone), {b});
    P4 = std::move(P3);
    CHECK(gone == 100);
    CHECK(P4.num_residuals() == 400);
    CHECK(P4.evaluate_cost() == Approx(r2.final_cost).epsilon(1e-12));
  }

  // Many small residuals over several chunks and one larger than a chunk: every destructor
  // runs once when the problem goes.
  int destroyed = 0;
  {
    Eigen::Vector3d v = Eigen::Vector3d::Zero();
    Problem P;
    const BlockId b = P.add_vector_block(&v);
    for (int i = 0; i < 3000; ++i) P.add_residual(P.arena().make<CountedResidual<8>>(&destroyed), {b});
    P.add_residual(P.arena().make<CountedResidual<20000>>(&destroyed), {b});
    P.add_residual(std::make_unique<CountedResidual<1>>(&destroyed), {b});  // heap, same problem
    CHECK(P.arena().chunks() >= 3);
    CHECK(P.num_residuals() == 3002);
    CHECK(destroyed == 0);
    // From another problem's arena: refused (that arena may be freed first).
    Problem other;
    CHECK_THROWS_AS(P.add_residual(other.arena().make<CountedResidual<1>>(&destroyed), {b}), std::invalid_argument);
    CHECK(destroyed == 1);  // the refused residual, destroyed on the way out
  }
  CHECK(destroyed == 3003);
}

TEST_CASE("Problem::clear destroys its residuals, keeps the arena's chunks, and a cleared problem moves whole",
          "[solver][problem]") {
  // A payload that identifies each residual: pad_[0] = its index, so a residual written over
  // by a later one shows in the cost.
  struct Tagged final : ResidualBlock {
    Tagged(int* destroyed, double tag) : destroyed_(destroyed), tag_(tag) {}
    ~Tagged() override { ++*destroyed_; }
    int dim() const override { return 1; }
    bool evaluate(double* r, double* J) const override {
      r[0] = tag_;
      if (J) J[0] = J[1] = J[2] = 0.0;
      return true;
    }
    int* destroyed_;
    double tag_;
    std::array<double, 60> pad_{};  // ~0.5 KiB: a 64 KiB chunk holds ~130
  };
  auto cost_of = [](int first, int n) {  // 0.5 sum tag^2 over tags first..first+n-1
    double c = 0.0;
    for (int i = first; i < first + n; ++i) c += 0.5 * double(i) * double(i);
    return c;
  };
  int destroyed = 0;
  Eigen::Vector3d v = Eigen::Vector3d::Zero();
  Problem P;
  BlockId b = P.add_vector_block(&v);
  for (int i = 0; i < 400; ++i) P.add_residual(P.arena().make<Tagged>(&destroyed, double(i)), {b});
  const std::size_t chunks = P.arena().chunks();
  REQUIRE(chunks >= 3);
  P.clear();
  CHECK(destroyed == 400);
  CHECK(P.num_residuals() == 0);
  CHECK(P.num_blocks() == 0);
  CHECK(P.find_block(v.data()) == -1);
  CHECK(P.arena().chunks() == chunks);  // kept for the next residuals
  // Rebuilt into the second chunk, then moved: the moved problem's new residuals must go
  // after the live ones, not over the first chunk's.
  b = P.add_vector_block(&v);
  for (int i = 0; i < 200; ++i) P.add_residual(P.arena().make<Tagged>(&destroyed, double(i)), {b});
  CHECK(P.arena().chunks() == chunks);
  Problem Q = std::move(P);
  for (int i = 200; i < 250; ++i) Q.add_residual(Q.arena().make<Tagged>(&destroyed, double(i)), {b});
  CHECK(Q.num_residuals() == 250);
  CHECK(Q.evaluate_cost() == Approx(cost_of(0, 250)).epsilon(1e-12));
  // A rebuild larger than all kept chunks appends new ones.
  Q.clear();
  b = Q.add_vector_block(&v);
  for (int i = 0; i < 600; ++i) Q.add_residual(Q.arena().make<Tagged>(&destroyed, double(i)), {b});
  CHECK(Q.arena().chunks() > chunks);
  CHECK(Q.evaluate_cost() == Approx(cost_of(0, 600)).epsilon(1e-12));
}
