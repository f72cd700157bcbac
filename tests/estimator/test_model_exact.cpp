// End-to-end check of the measurement models: on clean data from a gait-free path (a motion
// the 0.02 s spline can follow) the estimator must recover the truth to millimetres. Every
// residual's Jacobian is tested on its own; this catches what those tests cannot — a sign,
// frame, time or extrinsic convention the simulator and the estimator disagree on would
// show up here as drift, while the legged gait's unmodelled 2-20 Hz motion would hide it.
#include <catch2/catch.hpp>

#include "sim_run.hpp"

using namespace trail;
using estimator::Mode;

TEST_CASE("model-exact: clean gait-free data is tracked to a tenth of a millimetre by rio, millimetres by full",
          "[odometry][model]") {
  testing::SimSpec spec;
  spec.scene = "open_field";
  spec.duration_s = 14.0;
  spec.clean = true;
  spec.gait = false;
  const auto res = testing::run_modes(spec, {Mode::kRio, Mode::kFull});
  for (const auto& r : res.runs) {
    INFO("mode " << estimator::to_string(r.mode) << ": ATE " << r.metrics.ate_rmse_m << " m over "
                 << r.metrics.path_length_m << " m");
    testing::check_complete(r.run);
    REQUIRE(r.metrics.ok);
    CHECK(r.metrics.path_length_m > 8.0);
    // Measured: rio 4.4e-5 m; full 1.9e-3 m (the LiDAR's plane fits of a curved pole and of
    // box edges are not exact). Bounds: 10x and 2.5x what was measured.
    CHECK(r.metrics.ate_rmse_m < (r.mode == Mode::kRio ? 0.0005 : 0.005));
  }
}

TEST_CASE("model-exact: the gait is what a 0.02 s spline cannot follow", "[odometry][model]") {
  // The same clean sequence with the legged gait: radar Doppler sees the gait's velocity
  // content, which the spline smooths away, so rio drifts where it was exact without gait.
  // This is the simulator doing its job (DESIGN.md section 8), recorded so that a change
  // making the gait invisible to the estimator is noticed.
  testing::SimSpec spec;
  spec.scene = "open_field";
  spec.duration_s = 14.0;
  spec.clean = true;
  spec.gait = false;
  const double ate_still = testing::run_modes(spec, {Mode::kRio}).get(Mode::kRio).metrics.ate_rmse_m;
  spec.gait = true;
  const auto gait = testing::run_modes(spec, {Mode::kRio}).get(Mode::kRio);
  INFO("rio ATE without gait " << ate_still << " m, with gait " << gait.metrics.ate_rmse_m << " m");
  REQUIRE(gait.metrics.ok);
  CHECK(gait.metrics.ate_rmse_m > 3.0 * ate_still);
}
