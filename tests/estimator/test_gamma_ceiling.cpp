// gamma near its ceiling: on flat ground alone the scan's normals are parallel, S ~ 1e-3 and
// gamma ~ 1000; the run says so once (README, airfield), and summary.json lists the notes.
// Nothing changes in the estimate.
#include <catch2/catch.hpp>

#include <algorithm>
#include <string>

#include "sim_run.hpp"

using trail::estimator::Mode;

namespace {

int count_notes(const std::vector<std::string>& notes, const std::string& part) {
  return static_cast<int>(
      std::count_if(notes.begin(), notes.end(), [&](const std::string& n) { return n.find(part) != std::string::npos; }));
}

int ceiling_windows(const trail::estimator::RunRecord& run) {
  int n = 0;
  for (const auto& r : run.results) n += r.diag.gamma_applied >= 500.0 ? 1 : 0;  // half the ceiling 1 / 1e-3
  return n;
}

}  // namespace

TEST_CASE("gamma ceiling: flat ground alone is noted once, only where gamma is applied near 1000",
          "[estimator][weighting]") {
  trail::testing::SimSpec spec;
  spec.duration_s = 7.0;
  spec.seed = 2;
  spec.points = 20000;  // the Mid-360's: with a few thousand, flat ground gives < 50 normals (RIO)
  const std::string kNote = "gamma applied near its ceiling";

  SECTION("airfield: full notes it once, fixed (gamma not applied) never") {
    spec.scene = "airfield";
    const auto res = trail::testing::run_modes(spec, {Mode::kFull, Mode::kFixed});
    const auto& full = res.get(Mode::kFull).run;
    CHECK(ceiling_windows(full) >= 30);
    CHECK(count_notes(full.notes, kNote) == 1);
    CHECK(count_notes(res.get(Mode::kFixed).run.notes, kNote) == 0);
    CHECK(full.counters.scans_failed == 0);
    // summary.json carries it
    CHECK(trail::estimator::summary_json(full).find(kNote) != std::string::npos);
  }
  SECTION("airfield with gamma_max 10: capped, no note") {
    spec.scene = "airfield";
    trail::estimator::Options o;
    o.gamma_max = 10.0;
    const auto res = trail::testing::run_modes(spec, {Mode::kFull}, o);
    const auto& full = res.get(Mode::kFull).run;
    CHECK(ceiling_windows(full) == 0);
    CHECK(count_notes(full.notes, kNote) == 0);
  }
  SECTION("tunnel (d = 1, gamma ~6): no note") {
    spec.scene = "tunnel";
    const auto res = trail::testing::run_modes(spec, {Mode::kFull});
    CHECK(count_notes(res.get(Mode::kFull).run.notes, kNote) == 0);
  }
}

TEST_CASE("summary.json lists the run's notes as escaped JSON strings", "[estimator][pipeline]") {
  trail::estimator::RunRecord run;
  CHECK(trail::estimator::summary_json(run).find("\"notes\": [],") != std::string::npos);
  run.notes = {"plain", "a \"quoted\" back\\slash\nnew line"};
  const std::string js = trail::estimator::summary_json(run);
  CHECK(js.find("\"notes\": [\"plain\", \"a \\\"quoted\\\" back\\\\slash\\u000anew line\"],") !=
        std::string::npos);
}
