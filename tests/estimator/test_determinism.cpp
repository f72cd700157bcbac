// Determinism (issue 7): the same input and thread count give a bit-identical trajectory.
// Compared bit for bit (memcmp of the doubles), never approximately.
#include <catch2/catch.hpp>

#include <cstring>

#include "sim_run.hpp"

using namespace trail;
using estimator::Mode;
using testing::run_modes;
using testing::SimSpec;

namespace {

SimSpec short_spec() {
  SimSpec spec;
  spec.scene = "tunnel";
  spec.duration_s = 6.0;
  spec.seed = 5;
  spec.points = 2000;
  return spec;
}

estimator::Options with_threads(int n) {
  estimator::Options o;
  o.num_threads = n;
  return o;
}

template <class M>
bool same_bits(const M& a, const M& b) {
  return std::memcmp(a.data(), b.data(), sizeof(double) * std::size_t(a.size())) == 0;
}

/// Every result's time, pose, velocity and biases agree bit for bit; reports the first
/// difference.
void check_identical(const estimator::RunRecord& a, const estimator::RunRecord& b) {
  REQUIRE(a.results.size() == b.results.size());
  std::size_t poses = 0;
  for (std::size_t i = 0; i < a.results.size(); ++i) {
    const auto& x = a.results[i];
    const auto& y = b.results[i];
    INFO("result " << i << " t " << x.t);
    REQUIRE(x.has_pose == y.has_pose);
    REQUIRE(std::memcmp(&x.t, &y.t, sizeof x.t) == 0);
    if (!x.has_pose) continue;
    ++poses;
    REQUIRE(same_bits(x.T_W_I.R, y.T_W_I.R));
    REQUIRE(same_bits(x.T_W_I.t, y.T_W_I.t));
    REQUIRE(same_bits(x.v_W, y.v_W));
    REQUIRE(same_bits(x.b_g, y.b_g));
    REQUIRE(same_bits(x.b_a, y.b_a));
    REQUIRE(x.diag.iterations == y.diag.iterations);
    REQUIRE(std::memcmp(&x.diag.final_cost, &y.diag.final_cost, sizeof(double)) == 0);
  }
  CHECK(poses >= 45);  // 6 s at 10 Hz less the 1 s start-up
}

}  // namespace

TEST_CASE("determinism: same input and thread count give a bit-identical trajectory",
          "[odometry][determinism]") {
  for (int threads : {1, 2}) {
    INFO("num_threads " << threads);
    // Two estimators fed the same chunks, interleaved (no shared state between them) ...
    const auto both = run_modes(short_spec(), {Mode::kFull, Mode::kFull}, with_threads(threads));
    REQUIRE(both.runs.size() == 2);
    testing::check_complete(both.runs[0].run);
    check_identical(both.runs[0].run, both.runs[1].run);
    // ... and a fresh simulation and estimator later in the same process.
    const auto again = run_modes(short_spec(), {Mode::kFull}, with_threads(threads));
    check_identical(both.runs[0].run, again.runs[0].run);
  }
}

// README and STYLE.md: the TBB assembly agrees with the serial path bit for bit, so the
// thread count does not change the trajectory either.
TEST_CASE("determinism: 1 and 2 solver threads give the same trajectory",
          "[odometry][determinism]") {
  const auto serial = run_modes(short_spec(), {Mode::kFull}, with_threads(1));
  const auto parallel = run_modes(short_spec(), {Mode::kFull}, with_threads(2));
  check_identical(serial.runs[0].run, parallel.runs[0].run);
}

// A later association round re-associates only points that moved more than
// reassociation_move_m; when no match changes, the round would solve the same problem again
// and is skipped. With the threshold out of reach, two rounds must equal one round exactly.
TEST_CASE("association: a round with unchanged matches is skipped", "[odometry][determinism]") {
  estimator::Options one;
  one.association_rounds = 1;
  estimator::Options two;
  two.association_rounds = 2;
  two.reassociation_move_m = 1e9;
  const auto a = run_modes(short_spec(), {Mode::kFull}, one);
  const auto b = run_modes(short_spec(), {Mode::kFull}, two);
  check_identical(a.runs[0].run, b.runs[0].run);
  int lidar_windows = 0;
  for (const auto& r : b.runs[0].run.results) {
    if (!r.has_pose) continue;
    CHECK(r.diag.association_rounds <= 1);
    lidar_windows += r.diag.plane_matches > 0;
  }
  CHECK(lidar_windows >= 40);
}

// DESIGN.md 5.8: Doppler terms are marginalised with the weights they were solved with; the
// option marginalize_doppler_nominal uses the nominal w_R instead. In `fixed` mode the two
// are the same problem; in `full` mode, once a window adapts its weights, the priors differ.
TEST_CASE("marginalize_doppler_nominal: same as default in fixed mode, different in full mode",
          "[odometry][determinism]") {
  estimator::Options nominal;
  nominal.marginalize_doppler_nominal = true;
  const auto fixed_default = run_modes(short_spec(), {Mode::kFixed}, estimator::Options{});
  const auto fixed_nominal = run_modes(short_spec(), {Mode::kFixed}, nominal);
  check_identical(fixed_default.runs[0].run, fixed_nominal.runs[0].run);

  const auto full_default = run_modes(short_spec(), {Mode::kFull}, estimator::Options{});
  const auto full_nominal = run_modes(short_spec(), {Mode::kFull}, nominal);
  testing::check_complete(full_nominal.runs[0].run);
  const auto& a = full_default.runs[0].run.results;
  const auto& b = full_nominal.runs[0].run.results;
  REQUIRE(a.size() == b.size());
  int adapted = 0;
  bool differ = false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (!a[i].has_pose) continue;
    adapted += a[i].diag.gamma_applied != 1.0 || a[i].diag.alpha_min != a[i].diag.alpha_max;
    if (adapted > 0 && i + 1 < a.size()) differ |= !(a[i + 1].T_W_I.t == b[i + 1].T_W_I.t);
  }
  REQUIRE(adapted > 0);
  CHECK(differ);
}
