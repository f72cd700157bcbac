// Dense LDLT vs CHOLMOD on random block-sparse SPD systems; failure on non-PD input.
#include <catch2/catch.hpp>

#include <random>

#include "solver/linear_solver.hpp"

using namespace trail::solver;

namespace {

/// Random block-sparse, diagonally dominant (hence SPD) matrix: a band plus random fill-in.
BlockSparseSymmetric random_spd(int nb, int band, int extra, std::mt19937& rng) {
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  std::uniform_int_distribution<int> B(0, nb - 1);
  std::vector<std::pair<int, int>> pairs;
  for (int j = 0; j < nb; ++j)
    for (int i = std::max(0, j - band); i < j; ++i) pairs.emplace_back(i, j);
  for (int e = 0; e < extra; ++e) pairs.emplace_back(B(rng), B(rng));
  BlockSparseSymmetric H;
  H.set_pattern(nb, pairs);
  std::vector<double> rowsum(3 * nb, 0.0);
  for (int j = 0; j < nb; ++j)
    for (int k = H.col_start[j]; k < H.col_start[j + 1]; ++k) {
      if (H.row_block[k] == j) continue;
      for (int e = 0; e < 9; ++e) {
        const double v = U(rng);
        H.values[9 * k + e] = v;
        rowsum[3 * H.row_block[k] + e % 3] += std::abs(v);
        rowsum[3 * j + e / 3] += std::abs(v);
      }
    }
  for (int j = 0; j < nb; ++j) {
    const int k = H.col_start[j + 1] - 1;
    Eigen::Map<Eigen::Matrix3d> D(&H.values[9 * k]);
    Eigen::Matrix3d S;
    for (int e = 0; e < 9; ++e) S(e % 3, e / 3) = 0.1 * U(rng);
    D = S + S.transpose();
    for (int p = 0; p < 3; ++p) D(p, p) = rowsum[3 * j + p] + 1.0 + 0.5 * (U(rng) + 1.0);
  }
  return H;
}

}  // namespace

TEST_CASE("CHOLMOD and dense LDLT agree on random block-sparse SPD systems", "[solver][linear]") {
  std::mt19937 rng(7);
  auto dense = LinearSolver::create(LinearSolverType::Dense);
  auto chol = LinearSolver::create(LinearSolverType::Cholmod);
  for (int nb : {1, 5, 30, 120, 400}) {
    const BlockSparseSymmetric H = random_spd(nb, 3, nb / 2, rng);
    const Eigen::VectorXd rhs = Eigen::VectorXd::Random(H.dim());
    Eigen::VectorXd xd, xc;
    std::string msg;
    REQUIRE(dense->factorize(H, &msg));
    REQUIRE(dense->solve(rhs, &xd, &msg));
    REQUIRE(chol->factorize(H, &msg));
    REQUIRE(chol->solve(rhs, &xc, &msg));
    INFO("blocks " << nb);
    CHECK((xd - xc).norm() <= 1e-9 * xd.norm());
    CHECK((H.to_dense() * xc - rhs).norm() <= 1e-9 * rhs.norm());
  }
}

TEST_CASE("CHOLMOD reuses the symbolic analysis only while the pattern is unchanged", "[solver][linear]") {
  std::mt19937 rng(11);
  auto dense = LinearSolver::create(LinearSolverType::Dense);
  auto chol = LinearSolver::create(LinearSolverType::Cholmod);
  BlockSparseSymmetric A = random_spd(50, 2, 10, rng);
  const BlockSparseSymmetric B = random_spd(60, 4, 30, rng);
  std::string msg;
  auto check = [&](const BlockSparseSymmetric& H) {
    const Eigen::VectorXd rhs = Eigen::VectorXd::Random(H.dim());
    Eigen::VectorXd xd, xc;
    REQUIRE(dense->factorize(H, &msg));
    REQUIRE(dense->solve(rhs, &xd, &msg));
    REQUIRE(chol->factorize(H, &msg));
    REQUIRE(chol->solve(rhs, &xc, &msg));
    CHECK((xd - xc).norm() <= 1e-9 * xd.norm());
  };
  check(A);
  CHECK(chol->num_symbolic_analyses() == 1);
  for (double& v : A.values) v *= 1.5;  // new values, same pattern
  check(A);
  CHECK(chol->num_symbolic_analyses() == 1);
  check(B);
  CHECK(chol->num_symbolic_analyses() == 2);
  check(A);
  CHECK(chol->num_symbolic_analyses() == 3);
  CHECK(dense->num_symbolic_analyses() == 0);
}

TEST_CASE("A non positive definite matrix is a failure with a message, not a crash", "[solver][linear]") {
  BlockSparseSymmetric H;
  H.set_pattern(2, {{0, 1}});
  // diag(1, 1, 1, 1, 1, -1): indefinite.
  for (int j = 0; j < 2; ++j) {
    const int k = H.col_start[j + 1] - 1;
    for (int p = 0; p < 3; ++p) H.values[9 * k + 4 * p] = 1.0;
  }
  H.values[9 * H.find(1, 1) + 8] = -1.0;
  for (auto type : {LinearSolverType::Dense, LinearSolverType::Cholmod}) {
    auto ls = LinearSolver::create(type);
    std::string msg;
    CHECK_FALSE(ls->factorize(H, &msg));
    CHECK(msg.find("positive definite") != std::string::npos);
    Eigen::VectorXd x;
    CHECK_FALSE(ls->solve(Eigen::VectorXd::Ones(6), &x, &msg));
  }
}
