// Solver::solve allocates nothing in steady state: a second solve of a freshly built problem
// with the same structure makes no heap allocation. Asserted for the serial path with dense
// LDLT and with CHOLMOD (simplicial, as at this size); two threads reported (TBB takes its
// task memory from libtbbmalloc, which the counter cannot see). CHOLMOD's supernodal path
// (large, dense-ish problems) still allocates inside BLAS/LAPACK and OpenMP: see the
// "[.digest]" large-problem case, which prints the count. What the counter sees:
// tests/support/alloc_hooks.hpp.
//
// TRAIL_ALLOC_TRACE=1 prints the call stack of every allocation counted inside a test
// (addresses as module(+offset): resolve with addr2line -f -C -e <module> <offset>).
#include <catch2/catch.hpp>

#include <execinfo.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <random>

#include "solver/marginalization.hpp"
#include "solver/solver.hpp"
#include "spline/so3.hpp"
#include "support/alloc_hooks.hpp"
#include "test_residuals.hpp"

using namespace trail::solver;
using trail::so3::Exp;
using trail::so3::hat;

namespace {

struct AllocCount {
  long mallocs = 0;  ///< every allocation, operator new included
  long news = 0;     ///< of which through operator new
};

void print_allocation(std::size_t size) {
  void* frames[24];
  const int n = backtrace(frames, 24);
  char line[64];
  const int len = std::snprintf(line, sizeof line, "--- allocation of %zu bytes\n", size);
  if (len > 0) (void)!fwrite(line, 1, static_cast<std::size_t>(len), stderr);
  backtrace_symbols_fd(frames, n, 2);
}

// Read before any counting, with the unwinder loaded (its first use allocates).
const bool g_trace = [] {
  const char* e = std::getenv("TRAIL_ALLOC_TRACE");
  trail::alloc_hooks::warm_up_backtrace();
  return e && *e && *e != '0';
}();

/// Counts the allocations of f() on every thread.
template <class F>
AllocCount count_allocations(F&& f) {
  namespace ah = trail::alloc_hooks;
  const ah::Totals before = ah::totals();
  if (g_trace) ah::set_tracer(print_allocation);
  f();
  ah::set_tracer(nullptr);
  const ah::Totals after = ah::totals();
  return {long(after.all() - before.all()), long(after.news - before.news)};
}

// A spline-window-like problem: rotation and position knots, three bias-like vectors.
constexpr int kKnots = 11;
constexpr int kSegments = kKnots - 3;

struct State {
  Eigen::Matrix3d R[kKnots];
  Eigen::Vector3d p[kKnots];
  Eigen::Vector3d bg, ba, grav;
};

/// Point-to-plane-like, dim 1, blocks (R_s..R_s+3, p_s..p_s+3):
/// r = n^T sum_j b_j (R_j q + p_j) - d.
struct PlaneResidual final : ResidualBlock {
  const Eigen::Matrix3d* R[4];
  const Eigen::Vector3d* p[4];
  double b[4];
  Eigen::Vector3d q, n;
  double d = 0;
  int dim() const override { return 1; }
  double value() const {
    Eigen::Vector3d x = Eigen::Vector3d::Zero();
    for (int j = 0; j < 4; ++j) x += b[j] * (*R[j] * q + *p[j]);
    return n.dot(x) - d;
  }
  bool evaluate(double* r, double* J) const override {
    r[0] = value();
    if (J) {
      for (int j = 0; j < 4; ++j) {
        Eigen::Map<Eigen::RowVector3d>{J + 3 * j} = -b[j] * n.transpose() * *R[j] * hat(q);
        Eigen::Map<Eigen::RowVector3d>{J + 12 + 3 * j} = b[j] * n.transpose();
      }
    }
    return true;
  }
};

/// Doppler-like, dim 1, blocks (R_s, p_s, p_s+1, ba): r = l^T (R^T (p1 - p0) + ba) - y.
struct DopplerResidual final : ResidualBlock {
  const Eigen::Matrix3d* R;
  const Eigen::Vector3d *p0, *p1, *ba;
  Eigen::Vector3d l;
  double y = 0;
  int dim() const override { return 1; }
  double value() const { return l.dot(R->transpose() * (*p1 - *p0) + *ba) - y; }
  bool evaluate(double* r, double* J) const override {
    r[0] = value();
    if (J) {
      const Eigen::Vector3d w = R->transpose() * (*p1 - *p0);
      Eigen::Map<Eigen::RowVector3d>{J} = l.transpose() * hat(w);
      Eigen::Map<Eigen::RowVector3d>{J + 3} = -l.transpose() * R->transpose();
      Eigen::Map<Eigen::RowVector3d>{J + 6} = l.transpose() * R->transpose();
      Eigen::Map<Eigen::RowVector3d>{J + 9} = l.transpose();
    }
    return true;
  }
};

/// IMU-like, dim 3, 9 blocks (R_s..R_s+3, p_s..p_s+2, bg, ba):
/// r = sum_j R_j c_j + sum_k m_k v_k - y.
struct ImuResidual final : ResidualBlock {
  const Eigen::Matrix3d* R[4];
  const Eigen::Vector3d* v[5];
  Eigen::Vector3d c[4];
  double m[5];
  Eigen::Vector3d y;
  int dim() const override { return 3; }
  Eigen::Vector3d value() const {
    Eigen::Vector3d x = -y;
    for (int j = 0; j < 4; ++j) x += *R[j] * c[j];
    for (int k = 0; k < 5; ++k) x += m[k] * *v[k];
    return x;
  }
  bool evaluate(double* r, double* J) const override {
    Eigen::Map<Eigen::Vector3d>{r} = value();
    if (J) {
      Eigen::Map<Eigen::Matrix<double, 3, 27, Eigen::RowMajor>> Jm(J);
      for (int j = 0; j < 4; ++j) Jm.middleCols<3>(3 * j) = -(*R[j]) * hat(c[j]);
      for (int k = 0; k < 5; ++k) Jm.middleCols<3>(12 + 3 * k) = m[k] * Eigen::Matrix3d::Identity();
    }
    return true;
  }
};

/// r = x - x0, dim 3, one vector block.
struct PriorResidual final : ResidualBlock {
  const Eigen::Vector3d* x;
  Eigen::Vector3d x0;
  int dim() const override { return 3; }
  bool evaluate(double* r, double* J) const override {
    Eigen::Map<Eigen::Vector3d>{r} = *x - x0;
    if (J) Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>{J}.setIdentity();
    return true;
  }
};

struct Scenario {
  State truth, initial;
  std::vector<PlaneResidual> planes;  // measurement constants (pointers set per problem)
  std::vector<DopplerResidual> dopplers;
  std::vector<ImuResidual> imus;
  std::vector<int> plane_seg, doppler_seg, imu_seg;
};

Scenario make_scenario(unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> N(0.0, 1.0);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  auto vec = [&] { return Eigen::Vector3d(N(rng), N(rng), N(rng)); };
  Scenario s;
  for (int k = 0; k < kKnots; ++k) {
    s.truth.R[k] = Exp(Eigen::Vector3d(0.02 * k, 0.01 * k, 0.1 * k) + 0.01 * vec());
    s.truth.p[k] = Eigen::Vector3d(0.5 * k, 0.1 * k, 0.0) + 0.05 * vec();
    s.initial.R[k] = s.truth.R[k] * Exp(0.02 * vec());
    s.initial.p[k] = s.truth.p[k] + 0.05 * vec();
  }
  s.truth.bg = 0.01 * vec();
  s.truth.ba = 0.1 * vec();
  s.truth.grav = Eigen::Vector3d(0, 0, -9.81);
  s.initial.bg = Eigen::Vector3d::Zero();
  s.initial.ba = Eigen::Vector3d::Zero();
  s.initial.grav = s.truth.grav + 0.05 * vec();
  s.initial.R[0] = s.truth.R[0];  // gauge: knot 0 fixed at the truth
  s.initial.p[0] = s.truth.p[0];

  const State& T = s.truth;
  for (int seg = 0; seg < kSegments; ++seg) {
    for (int i = 0; i < 250; ++i) {  // one run per segment: a LiDAR scan slice
      PlaneResidual r;
      const double u = U(rng);
      const double w[4] = {(1 - u) * (1 - u) * (1 - u) / 6, (3 * u * u * u - 6 * u * u + 4) / 6,
                           (-3 * u * u * u + 3 * u * u + 3 * u + 1) / 6, u * u * u / 6};
      for (int j = 0; j < 4; ++j) {
        r.R[j] = &T.R[seg + j];
        r.p[j] = &T.p[seg + j];
        r.b[j] = w[j];
      }
      r.q = 5.0 * vec();
      r.n = vec().normalized();
      r.d = 0;
      r.d = r.value() + 0.01 * N(rng) + (i % 23 == 0 ? 0.5 : 0.0);  // a few outliers
      s.planes.push_back(r);
      s.plane_seg.push_back(seg);
    }
    for (int i = 0; i < 12; ++i) {
      DopplerResidual r;
      r.R = &T.R[seg];
      r.p0 = &T.p[seg];
      r.p1 = &T.p[seg + 1];
      r.ba = &T.ba;
      r.l = vec().normalized();
      r.y = 0;
      r.y = r.value() + 0.02 * N(rng);
      s.dopplers.push_back(r);
      s.doppler_seg.push_back(seg);
    }
    for (int i = 0; i < 3; ++i) {
      ImuResidual r;
      for (int j = 0; j < 4; ++j) {
        r.R[j] = &T.R[seg + j];
        r.c[j] = vec();
      }
      const Eigen::Vector3d* v[5] = {&T.p[seg], &T.p[seg + 1], &T.p[seg + 2], &T.bg, &T.ba};
      for (int k = 0; k < 5; ++k) {
        r.v[k] = v[k];
        r.m[k] = 1.0 + N(rng);
      }
      r.y = Eigen::Vector3d::Zero();
      r.y = r.value() + 0.01 * vec();
      s.imus.push_back(r);
      s.imu_seg.push_back(seg);
    }
  }
  return s;
}

/// Builds the problem over state x (reset to the scenario's initial values). fix_second
/// also holds knot 1: 6 fewer free dimensions, as a window covering one knot fewer.
/// A residual of type T for P: from P's arena (in_arena) or the heap.
template <class T, class... Args>
std::pair<T*, ResidualPtr> make_residual(Problem* P, bool in_arena, Args&&... args) {
  ResidualPtr r = in_arena ? P->arena().make<T>(std::forward<Args>(args)...)
                           : ResidualPtr(std::make_unique<T>(std::forward<Args>(args)...));
  T* t = static_cast<T*>(r.get());
  return {t, std::move(r)};
}

/// max_planes: only the scenario's first max_planes plane residuals (a window with fewer
/// LiDAR points).
void build_problem(const Scenario& s, State* x, Problem* P, bool fix_second = false, bool in_arena = false,
                   std::size_t max_planes = std::size_t(-1)) {
  *x = s.initial;
  BlockId R[kKnots], p[kKnots];
  for (int k = 0; k < kKnots; ++k) {
    R[k] = P->add_rotation_block(&x->R[k]);
    p[k] = P->add_vector_block(&x->p[k]);
  }
  const BlockId bg = P->add_vector_block(&x->bg), ba = P->add_vector_block(&x->ba),
                grav = P->add_vector_block(&x->grav);
  P->set_fixed(R[0]);
  P->set_fixed(p[0]);
  if (fix_second) {
    P->set_fixed(R[1]);
    P->set_fixed(p[1]);
  }
  const double w_plane = 1.0 / (0.01 * 0.01), w_dop = 1.0 / (0.02 * 0.02), w_imu = 1.0 / (0.01 * 0.01);
  std::size_t ip = 0, id = 0, ii = 0;
  for (int seg = 0; seg < kSegments; ++seg) {
    for (; ip < std::min(s.planes.size(), max_planes) && s.plane_seg[ip] == seg; ++ip) {
      auto [r, owner] = make_residual<PlaneResidual>(P, in_arena, s.planes[ip]);
      for (int j = 0; j < 4; ++j) {
        r->R[j] = &x->R[seg + j];
        r->p[j] = &x->p[seg + j];
      }
      P->add_residual(std::move(owner), {R[seg], R[seg + 1], R[seg + 2], R[seg + 3], p[seg], p[seg + 1], p[seg + 2], p[seg + 3]},
                      ResidualWeight(w_plane, 0.8, Loss::huber(2.0)));
    }
    for (; id < s.dopplers.size() && s.doppler_seg[id] == seg; ++id) {
      auto [r, owner] = make_residual<DopplerResidual>(P, in_arena, s.dopplers[id]);
      r->R = &x->R[seg];
      r->p0 = &x->p[seg];
      r->p1 = &x->p[seg + 1];
      r->ba = &x->ba;
      P->add_residual(std::move(owner), {R[seg], p[seg], p[seg + 1], ba}, ResidualWeight(w_dop, 1.0, Loss::cauchy(3.0)));
    }
    for (; ii < s.imus.size() && s.imu_seg[ii] == seg; ++ii) {
      auto [r, owner] = make_residual<ImuResidual>(P, in_arena, s.imus[ii]);
      const Eigen::Vector3d* v[5] = {&x->p[seg], &x->p[seg + 1], &x->p[seg + 2], &x->bg, &x->ba};
      for (int j = 0; j < 4; ++j) r->R[j] = &x->R[seg + j];
      for (int k = 0; k < 5; ++k) r->v[k] = v[k];
      P->add_residual(std::move(owner), {R[seg], R[seg + 1], R[seg + 2], R[seg + 3], p[seg], p[seg + 1], p[seg + 2], bg, ba},
                      ResidualWeight(w_imu, 1.0, seg % 2 ? Loss::huber(3.0) : Loss::none()));
    }
  }
  auto prior = [&](const Eigen::Vector3d* v, const Eigen::Vector3d& x0, BlockId b, double w) {
    auto [r, owner] = make_residual<PriorResidual>(P, in_arena);
    r->x = v;
    r->x0 = x0;
    P->add_residual(std::move(owner), {b}, ResidualWeight(w));
  };
  prior(&x->bg, Eigen::Vector3d::Zero(), bg, 1e2);
  prior(&x->ba, Eigen::Vector3d::Zero(), ba, 1e2);
  prior(&x->grav, s.truth.grav, grav, 1e4);
}

bool same_state(const State& a, const State& b) {
  bool same = std::memcmp(a.bg.data(), b.bg.data(), 3 * sizeof(double)) == 0 &&
              std::memcmp(a.ba.data(), b.ba.data(), 3 * sizeof(double)) == 0 &&
              std::memcmp(a.grav.data(), b.grav.data(), 3 * sizeof(double)) == 0;
  for (int k = 0; k < kKnots; ++k)
    same &= std::memcmp(a.R[k].data(), b.R[k].data(), 9 * sizeof(double)) == 0 &&
            std::memcmp(a.p[k].data(), b.p[k].data(), 3 * sizeof(double)) == 0;
  return same;
}

/// FNV-1a over the bytes of the state: a bit-exact fingerprint of a solve's result.
std::uint64_t digest(const State& x, double cost) {
  std::uint64_t h = 1469598103934665603ull;
  auto add = [&](const double* v, int n) {
    const auto* c = reinterpret_cast<const unsigned char*>(v);
    for (std::size_t i = 0; i < n * sizeof(double); ++i) h = (h ^ c[i]) * 1099511628211ull;
  };
  for (int k = 0; k < kKnots; ++k) {
    add(x.R[k].data(), 9);
    add(x.p[k].data(), 3);
  }
  add(x.bg.data(), 3);
  add(x.ba.data(), 3);
  add(x.grav.data(), 3);
  add(&cost, 1);
  return h;
}

struct SteadyState {
  AllocCount warm, steady;  // allocations of the first and the second solve
  SolverResult first, second;
  State x1, x2;
};

/// Solves a fresh problem twice with one Solver (second problem built anew, same values):
/// counts the allocations of each solve() alone.
SteadyState solve_twice(const Scenario& s, const SolverOptions& o) {
  SteadyState out;
  Solver solver(o);
  {
    Problem P;
    build_problem(s, &out.x1, &P);
    out.warm = count_allocations([&] { out.first = solver.solve(P); });
  }
  Problem P;
  build_problem(s, &out.x2, &P);
  out.steady = count_allocations([&] { out.second = solver.solve(P); });
  return out;
}

SolverOptions options(int threads, LinearSolverType ls = LinearSolverType::Auto) {
  SolverOptions o;
  o.max_iterations = 8;
  o.function_tolerance = 1e-10;
  o.num_threads = threads;
  o.linear_solver = ls;
  o.state_changed = [] {};
  return o;
}

}  // namespace

TEST_CASE("Steady-state solve makes no heap allocation (serial, dense)", "[solver][alloc]") {
  const Scenario s = make_scenario(7);
  for (const Algorithm alg : {Algorithm::LevenbergMarquardt, Algorithm::GaussNewton})
    for (const bool final_jacobians : {false, true}) {
      SolverOptions o = options(1);
      o.algorithm = alg;
      o.final_jacobians = final_jacobians;
      const SteadyState r = solve_twice(s, o);
      INFO("algorithm " << (alg == Algorithm::GaussNewton ? "GN" : "LM") << ", final_jacobians "
                        << final_jacobians << ": warm-up " << r.warm.mallocs << " allocations ("
                        << r.warm.news << " operator new), second solve " << r.steady.mallocs << " ("
                        << r.steady.news << ")");
      REQUIRE(r.first.linear_solver_used == LinearSolverType::Dense);
      CHECK(r.first.num_free_dof == 3 * (2 * kKnots + 1));
      CHECK(r.first.usable());
      CHECK(r.first.accepted_steps >= 2);
      CHECK(r.steady.mallocs == 0);
      CHECK(r.steady.news == 0);
      // Identically built problems give identical solves.
      CHECK(r.second.iterations == r.first.iterations);
      CHECK(std::memcmp(&r.first.final_cost, &r.second.final_cost, sizeof(double)) == 0);
      CHECK(same_state(r.x1, r.x2));
    }
}

TEST_CASE("A reused Marginalizer allocates only Eigen's workspace, from 48 dimensions, once the sizes repeat",
          "[solver][alloc]") {
  // The estimator marginalises every window with one Marginalizer into one PriorFactor; the
  // second marginalisation of an identically built problem reuses all of their memory. What
  // is left: the Schur complement keeps 57 dimensions here, and from 48 on its decomposition
  // is Eigen's SelfAdjointEigenSolver::compute, which allocates its Householder workspace
  // (1 allocation). Below 48, as H_mm's 12 here and both of a window's, the marginalisation
  // decomposes on kept buffers and allocates nothing (tests/estimator/test_estimator_alloc.cpp).
  const Scenario s = make_scenario(9);
  Marginalizer marginalizer;
  PriorFactor prior;
  AllocCount counts[3];
  for (int call = 0; call < 3; ++call) {
    State x;
    Problem P;
    build_problem(s, &x, &P);
    const std::vector<BlockId> remove = {2, 3, 4, 5};  // the oldest free knots (R1, p1, R2, p2)
    MarginalizationResult mr;
    counts[call] = count_allocations([&] { marginalizer.run(P, remove, {}, &mr, nullptr, &prior); });
    REQUIRE(mr.ok);
    REQUIRE(prior.dim() > 0);
  }
  INFO("allocations per call: " << counts[0].mallocs << ", " << counts[1].mallocs << ", " << counts[2].mallocs);
  CHECK(counts[0].mallocs > 2);  // the counter sees the first call's buffers
  CHECK(counts[1].mallocs <= 1);
  CHECK(counts[2].mallocs == counts[1].mallocs);
  CHECK(counts[1].news == 0);
}

TEST_CASE("A cleared problem is rebuilt without heap allocation and solves as a fresh one", "[solver][alloc]") {
  // The estimator rebuilds its window problems in place (Problem::clear keeps the block,
  // residual and id lists, the block index and the arena's chunks). A smaller build in
  // between must not cost the larger one its memory.
  const Scenario big = make_scenario(13);
  Scenario small = big;  // the first half of its LiDAR residuals
  small.planes.resize(big.planes.size() / 2);
  small.plane_seg.resize(big.planes.size() / 2);
  Problem P;
  State x;
  AllocCount counts[4];
  const Scenario* order[4] = {&big, &small, &big, &big};
  for (int call = 0; call < 4; ++call) {
    counts[call] = count_allocations([&] {
      P.clear();
      build_problem(*order[call], &x, &P, false, true);
    });
  }
  INFO("allocations per build: " << counts[0].mallocs << ", " << counts[1].mallocs << ", " << counts[2].mallocs
                                 << ", " << counts[3].mallocs);
  CHECK(counts[0].mallocs > 0);
  CHECK(counts[1].mallocs == 0);
  CHECK(counts[2].mallocs == 0);
  CHECK(counts[3].mallocs == 0);
  CHECK(P.arena().chunks() >= 1);
  // The rebuilt problem (arena residuals) solves bit for bit as a fresh one (heap residuals).
  const SolverOptions o = options(1);
  State x_fresh;
  Problem fresh;
  build_problem(big, &x_fresh, &fresh);
  REQUIRE(fresh.num_residuals() == P.num_residuals());
  REQUIRE(fresh.num_blocks() == P.num_blocks());
  Solver s1(o), s2(o);
  const SolverResult r_fresh = s1.solve(fresh);
  const SolverResult r_reused = s2.solve(P);
  REQUIRE(r_fresh.usable());
  CHECK(r_reused.final_cost == r_fresh.final_cost);
  CHECK(same_state(x, x_fresh));
  // clear() leaves nothing behind.
  P.clear();
  CHECK(P.num_blocks() == 0);
  CHECK(P.num_residuals() == 0);
  CHECK(P.find_block(x.R[1].data()) == -1);
}

TEST_CASE("Solves whose size alternates make no heap allocation once both sizes were seen", "[solver][alloc]") {
  // A sliding window's free dimension alternates between a few values; Eigen vectors and
  // matrices reallocate on every size change unless the solver keeps them per dimension.
  // Dense only: CHOLMOD analyses every new sparsity pattern afresh (its symbolic factor is
  // cached for one pattern; the same-pattern case is the test above).
  const Scenario s = make_scenario(11);
  for (const LinearSolverType ls : {LinearSolverType::Dense}) {
    Solver solver(options(1, ls));
    State x;
    SolverResult big, small;
    for (int round = 0; round < 3; ++round) {
      for (const bool fix_second : {false, true}) {
        Problem P;
        build_problem(s, &x, &P, fix_second);
        const AllocCount a = count_allocations([&] { (fix_second ? small : big) = solver.solve(P); });
        INFO("round " << round
                              << ", " << (fix_second ? "smaller" : "larger") << " problem: " << a.mallocs
                              << " allocations (" << a.news << " operator new)");
        if (round > 0) {
          CHECK(a.mallocs == 0);
          CHECK(a.news == 0);
        }
      }
    }
    CHECK(big.usable());
    CHECK(small.usable());
    CHECK(big.num_free_dof == small.num_free_dof + 6);
  }
}

TEST_CASE("A problem growing by a few residuals per solve allocates only when a buffer outgrows its reserve",
          "[solver][alloc]") {
  // A window a little bigger than every one before it (more LiDAR points) must not
  // reallocate every buffer sized by the residual count: they grow geometrically, as
  // push_back does, so a slow growth allocates on a few solves only.
  const Scenario s = make_scenario(12);
  Solver solver(options(1, LinearSolverType::Dense));
  int allocating = 0;
  const int solves = 40;
  for (int k = 0; k < solves; ++k) {
    State x;
    Problem P;
    build_problem(s, &x, &P, false, false, 1200 + 10 * k);
    SolverResult r;
    const AllocCount a = count_allocations([&] { r = solver.solve(P); });
    REQUIRE(r.usable());
    INFO("solve " << k << ": " << a.mallocs << " allocations");
    if (k > 0 && a.mallocs > 0) ++allocating;
  }
  // 1210 -> 1590 residuals: growth by 1.5x per reallocation leaves one or two per buffer.
  CHECK(allocating <= 6);
}

TEST_CASE("Steady-state solve with two threads matches serial; allocations reported", "[solver][alloc]") {
  const Scenario s = make_scenario(7);
  const SteadyState serial = solve_twice(s, options(1));
  const SteadyState tbb = solve_twice(s, options(2));
  WARN("num_threads = 2: warm-up " << tbb.warm.mallocs << " allocations, second solve " << tbb.steady.mallocs
                                   << " (" << tbb.steady.news << " operator new; TBB's own pool "
                                   << "allocations via libtbbmalloc are not seen)");
  CHECK(std::memcmp(&serial.second.final_cost, &tbb.second.final_cost, sizeof(double)) == 0);
  CHECK(same_state(serial.x2, tbb.x2));
  CHECK(same_state(tbb.x1, tbb.x2));
}

TEST_CASE("Steady-state solve through CHOLMOD makes no heap allocation (serial)", "[solver][alloc][cholmod]") {
  const Scenario s = make_scenario(7);
  const SteadyState r = solve_twice(s, options(1, LinearSolverType::Cholmod));
  REQUIRE(r.first.linear_solver_used == LinearSolverType::Cholmod);
  WARN("CHOLMOD, serial: warm-up " << r.warm.mallocs << " allocations, second solve " << r.steady.mallocs
                                   << " (" << r.steady.news << " operator new)");
  CHECK(r.second.symbolic_reused);
  CHECK(r.steady.mallocs == 0);
  CHECK(same_state(r.x1, r.x2));
}

// Bit-exact fingerprints of several configurations, for comparing builds by hand:
//   test_solver_alloc "[.digest]"
TEST_CASE("Solve fingerprints", "[.digest]") {
  const Scenario s = make_scenario(7);
  for (const Algorithm alg : {Algorithm::LevenbergMarquardt, Algorithm::GaussNewton})
    for (const LinearSolverType ls : {LinearSolverType::Dense, LinearSolverType::Cholmod})
      for (const int threads : {1, 2})
        for (const bool fj : {false, true}) {
          SolverOptions o = options(threads, ls);
          o.algorithm = alg;
          o.final_jacobians = fj;
          const SteadyState r = solve_twice(s, o);
          std::printf("alg %d ls %d threads %d fj %d: iterations %d cost %.17g digest %016llx %016llx\n",
                      static_cast<int>(alg), static_cast<int>(ls), threads, fj, r.second.iterations,
                      r.second.final_cost, static_cast<unsigned long long>(digest(r.x1, r.first.final_cost)),
                      static_cast<unsigned long long>(digest(r.x2, r.second.final_cost)));
        }
}

// The same over a larger, randomly connected problem (CHOLMOD's supernodal path).
TEST_CASE("Solve fingerprints, large random problem", "[.digest]") {

  for (const int threads : {1, 2}) {
    Solver solver(options(threads, LinearSolverType::Cholmod));
    for (int rep = 0; rep < 2; ++rep) {
    const int n = 150;
    std::mt19937 rng(11);
    std::normal_distribution<double> N(0.0, 1.0);
    std::uniform_int_distribution<int> B(0, n - 1);
    std::vector<Eigen::Matrix3d> R(n);
    std::vector<Eigen::Vector3d> v(n);
    for (int i = 0; i < n; ++i) {
      R[i] = Exp(Eigen::Vector3d(N(rng), N(rng), N(rng)));
      v[i] = 3.0 * Eigen::Vector3d(N(rng), N(rng), N(rng));
    }
    Problem P;
    std::vector<BlockId> rid(n), vid(n);
    for (int i = 0; i < n; ++i) {
      rid[i] = P.add_rotation_block(&R[i]);
      vid[i] = P.add_vector_block(&v[i]);
    }
    P.set_fixed(rid[0]);
    P.set_fixed(vid[0]);
    for (int k = 0; k < 6000; ++k) {
      const int a = B(rng), b = B(rng);
      int c = B(rng);
      if (c == b) c = (b + 1) % n;
      const Eigen::Vector3d y(N(rng), N(rng), N(rng));
      P.add_residual(std::make_unique<testing::RelResidual>(&R[a], &v[b], &v[c], y), {rid[a], vid[b], vid[c]}, ResidualWeight(1.0, 1.0, Loss::huber(2.0)));
    }
    SolverResult res;
    const AllocCount count = count_allocations([&] { res = solver.solve(P); });
    std::uint64_t h = 1469598103934665603ull;
    auto add = [&](const double* x, int m) {
      const auto* c = reinterpret_cast<const unsigned char*>(x);
      for (std::size_t i = 0; i < m * sizeof(double); ++i) h = (h ^ c[i]) * 1099511628211ull;
    };
    for (int i = 0; i < n; ++i) {
      add(R[i].data(), 9);
      add(v[i].data(), 3);
    }
    std::printf("large threads %d solve %d: iterations %d accepted %d cost %.17g digest %016llx, %ld allocations\n",
                threads, rep, res.iterations, res.accepted_steps, res.final_cost, static_cast<unsigned long long>(h),
                count.mallocs);
    }
  }
}
