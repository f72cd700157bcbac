// trail_bench_sim: ray-casting throughput of the scene caster (goal >= 2 M rays/s/core)
// and the cost of one simulated 20k-point LiDAR period.
#include <benchmark/benchmark.h>

#include <cmath>
#include <string>
#include <vector>

#include "sensors/scene.hpp"
#include "sensors/simulator.hpp"

using namespace trail::sensors;

namespace {
void BM_Cast(benchmark::State& state, const std::string& name) {
  Scene scene;
  std::string err;
  if (!load_scene_preset(name, &scene, &err)) {
    state.SkipWithError(err.c_str());
    return;
  }
  // Mid-360-like rays from a pose on the path.
  const Eigen::Vector3d o = scene.path().waypoints[0] + Eigen::Vector3d(0, 0, 0.1);
  const int n = 20000;
  std::vector<Eigen::Vector3d> dirs(n);
  for (int i = 0; i < n; ++i) {
    const double az = 2 * M_PI * std::fmod(0.5 + 0.7548776662466927 * i, 1.0);
    const double se = std::sin(-7 * M_PI / 180) +
                      (std::sin(52 * M_PI / 180) - std::sin(-7 * M_PI / 180)) * std::fmod(0.5 + 0.5698402909980532 * i, 1.0);
    const double ce = std::sqrt(1 - se * se);
    dirs[i] = Eigen::Vector3d(ce * std::cos(az), ce * std::sin(az), se);
  }
  std::int64_t hits = 0;
  for (auto _ : state) {
    for (const auto& d : dirs) {
      Hit h;
      hits += scene.cast(o, d, 0.1, 40.0, 0.0, true, &h);
    }
  }
  benchmark::DoNotOptimize(hits);
  state.SetItemsProcessed(state.iterations() * n);
  state.counters["rays/s"] = benchmark::Counter(static_cast<double>(state.iterations() * n), benchmark::Counter::kIsRate);
  state.counters["primitives"] = static_cast<double>(scene.primitives().size());
}

void BM_SimulateChunk(benchmark::State& state, const std::string& name) {
  Scene scene;
  std::string err;
  load_scene_preset(name, &scene, &err);
  SimOptions o;
  o.duration_s = 3600;
  Simulator sim(scene, o);
  SimChunk c;
  for (int i = 0; i < 40; ++i) sim.next(&c);  // past the standstill
  for (auto _ : state) {
    sim.next(&c);
    benchmark::DoNotOptimize(c.scan.points.data());
  }
  state.counters["points"] = static_cast<double>(c.scan.points.size());
}
}  // namespace

BENCHMARK_CAPTURE(BM_Cast, tunnel, std::string("tunnel"))->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Cast, corridor_loop, std::string("corridor_loop"))->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Cast, open_field, std::string("open_field"))->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Cast, park, std::string("park"))->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Cast, building, std::string("building"))->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_SimulateChunk, tunnel, std::string("tunnel"))->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_SimulateChunk, building, std::string("building"))->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();
