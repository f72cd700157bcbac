// Heap allocations of a steady-state window: the estimator keeps its per-window working
// memory (problems, prior, deskew tables, radar and LiDAR lists) across windows, so a window
// makes only a few allocations (the profile reports the exact count, bench/README.md). This
// guards against a regression to one allocation per residual, point or detection, and, once
// the start-up checks have concluded, to any allocation in the median window beyond the
// vector process() returns (none with a vector kept across calls). Its own
// executable: it replaces the global allocator (tests/support/alloc_hooks.hpp), which the
// sanitizers' allocator forbids, so it is not built with TRAIL_SANITIZE.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cstdint>
#include <string>
#include <vector>

#include "estimator/estimator.hpp"
#include "sensors/scene.hpp"
#include "sensors/simulator.hpp"
#include "support/alloc_hooks.hpp"

using namespace trail;

namespace {

struct Counts {
  std::vector<double> per_window;  ///< allocations of each steady-state window's process() call
  std::vector<double> news;        ///< of which through operator new
  std::size_t windows = 0, failed = 0;
};

/// Streams a simulated tunnel event by event (time order) into one Estimator; counts the
/// allocations of every process() call that returns a post-start-up pose, after `skip`.
Counts stream(int threads, double duration_s, int skip, bool kept_results = false) {
  sensors::Scene scene;
  std::string err;
  REQUIRE(sensors::load_scene("tunnel", &scene, &err));
  sensors::SimOptions so;
  so.seed = 3;
  so.duration_s = duration_s;
  so.lidar_points_per_scan = 6000;
  sensors::Simulator sim(scene, so);
  estimator::Options o;
  o.num_threads = threads;
  estimator::Estimator est(o, sim.calibration());
  Counts c;
  int seen = 0;
  sensors::SimChunk ch;
  struct Ev {
    double t;
    int kind;
    std::size_t i;
  };
  std::vector<Ev> ev;
  std::vector<estimator::ScanResult> out;
  out.reserve(4);
  while (sim.next(&ch)) {
    ev.clear();
    for (std::size_t i = 0; i < ch.imu.size(); ++i) ev.push_back({ch.imu[i].t, 0, i});
    for (std::size_t i = 0; i < ch.radar.size(); ++i) ev.push_back({ch.radar[i].t, 1, i});
    ev.push_back({ch.scan.t_end, 2, 0});
    std::stable_sort(ev.begin(), ev.end(), [](const Ev& a, const Ev& b) { return a.t < b.t || (a.t == b.t && a.kind < b.kind); });
    for (const Ev& e : ev) {
      if (e.kind == 0) est.add_imu(ch.imu[e.i]);
      else if (e.kind == 1) est.add_radar(std::move(ch.radar[e.i]));
      else est.add_lidar(std::move(ch.scan));
      const alloc_hooks::Totals before = alloc_hooks::totals();
      if (kept_results)
        est.process(&out);  // the vector kept across calls
      else
        out = est.process();
      const alloc_hooks::Totals after = alloc_hooks::totals();
      for (const auto& r : out) {
        if (!r.has_pose || r.diag.status == "startup") continue;
        if (r.diag.status == "failed") ++c.failed;
        if (++seen <= skip) continue;
        ++c.windows;
        c.per_window.push_back(double(after.all() - before.all()));
        c.news.push_back(double(after.news - before.news));
      }
    }
  }
  return c;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

}  // namespace

TEST_CASE("A steady-state window allocates a few dozen times, not per residual", "[estimator][alloc]") {
  for (const int threads : {1, 2}) {
    const Counts c = stream(threads, 8.0, 20);
    REQUIRE(c.windows >= 30);
    CHECK(c.failed == 0);
    const double med = median(c.per_window);
    const double worst = *std::max_element(c.per_window.begin(), c.per_window.end());
    INFO(threads << " thread(s): " << c.windows << " windows, allocations per window median " << med << ", max "
                 << worst);
    // A window holds ~100 IMU, ~100 Doppler and ~1500 plane residuals: one allocation per
    // residual or per point would be hundreds to thousands.
    CHECK(med <= 45.0);
    CHECK(worst <= 150.0);
    WARN(threads << " thread(s): allocations per window median " << med << ", max " << worst);
  }
}

TEST_CASE("Once the start-up checks are done, a window with a kept result vector allocates nothing",
          "[estimator][alloc]") {
  // From 6 s on (the Doppler sign and radar alignment checks have concluded; the longer
  // checks, such as the radar time offset's 300 frames, only append to kept lists). With the
  // results returned by value, one operator new per window is that vector; with a kept one
  // (process(std::vector*)) none at all. Measured: median 1 / 0 (returned / kept), at most 7-8
  // (a grown map or spline). Before: the marginalisation's eigen-solvers allocated Eigen's
  // Householder workspace on every call (2 per window) and its matrices whenever the
  // window's (removed, kept) dimensions alternated (max 24-25); before the window's stage
  // callables, IMU propagation states, residual time order and weak-subspace matrix were kept
  // or held inline, the median was ~20.
  for (const int threads : {1, 2})
    for (const bool kept : {false, true}) {
      const Counts c = stream(threads, 14.0, 60, kept);
      REQUIRE(c.windows >= 60);
      CHECK(c.failed == 0);
      const double worst = *std::max_element(c.per_window.begin(), c.per_window.end());
      INFO(threads << " thread(s), results " << (kept ? "kept" : "returned") << ": " << c.windows
                   << " windows, allocations per window median " << median(c.per_window) << " (operator new "
                   << median(c.news) << "), max " << worst);
      CHECK(median(c.per_window) == (kept ? 0.0 : 1.0));
      CHECK(median(c.news) == (kept ? 0.0 : 1.0));
      CHECK(worst <= 20.0);
    }
}
