// The Doppler sign check: radar alone cannot tell the sign, the IMU-propagated velocity can.
#include <catch2/catch.hpp>

#include <string>

#include "sim_run.hpp"

using trail::estimator::Mode;

namespace {

bool has_note(const std::vector<std::string>& notes, const std::string& part) {
  for (const auto& n : notes)
    if (n.find(part) != std::string::npos) return true;
  return false;
}

}  // namespace

TEST_CASE("doppler sign: a flipped sign is detected once the platform moves and warned about",
          "[estimator][radar]") {
  trail::testing::SimSpec spec;
  spec.scene = "tunnel";
  spec.duration_s = 8.0;
  spec.seed = 5;
  spec.points = 3000;

  SECTION("configured sign right: the check agrees, no warning") {
    const auto res = trail::testing::run_modes(spec, {Mode::kFull});
    const auto& run = res.get(Mode::kFull).run;
    CHECK(run.counters.doppler_sign_agree >= 20);
    CHECK(run.counters.doppler_sign_flipped == 0);
    CHECK(has_note(run.notes, "Doppler sign agrees"));
    CHECK_FALSE(has_note(run.notes, "disagrees"));
  }
  SECTION("every Doppler negated: the check warns and the run still completes") {
    spec.tamper = [](trail::estimator::InputChunk& in, std::int64_t) {
      for (auto& f : in.radar)
        for (auto& d : f.detections) d.doppler = -d.doppler;
    };
    const auto res = trail::testing::run_modes(spec, {Mode::kFull});
    const auto& run = res.get(Mode::kFull).run;
    CHECK(run.counters.doppler_sign_flipped >= 15);
    CHECK(run.counters.doppler_sign_flipped > 3 * run.counters.doppler_sign_agree);
    CHECK(has_note(run.notes, "Doppler sign disagrees"));
    // No radar time offset named from wrongly signed Doppler (the tunnel, 20 s: "100 ms early").
    CHECK(has_note(run.notes, "radar time offset check not concluded: the Doppler sign disagrees"));
    CHECK_FALSE(has_note(run.notes, "radar stamps look"));
    CHECK(run.counters.scans_failed == 0);
    CHECK(run.counters.scans_processed > 50);
  }
}
