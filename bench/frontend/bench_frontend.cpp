// Frontend hot paths (DESIGN.md section 10): scan normals + diagnosis, reweighting,
// map insert and plane association, and the kd-tree alternatives the map design avoids.
#include <benchmark/benchmark.h>

#include <memory>
#include <random>
#include <string>

#include "frontend/frontend.hpp"
#include "frontend/synthetic.hpp"
#include "sensors/scene.hpp"
#include "sensors/simulator.hpp"

using namespace trail::frontend;
namespace syn = trail::frontend::testing;

namespace {

/// ~20k raw points of a corridor-like room seen from the origin (floor, walls, ceiling,
/// a few boxes), with 2 cm noise. Other seeds give other rooms (width, height, boxes).
std::vector<trail::sensors::LidarPoint> rawScan(unsigned seed = 99) {
  std::mt19937_64 rng(seed);
  std::vector<Eigen::Vector3d> p;
  const double w = seed == 99 ? 3.0 : std::uniform_real_distribution<double>(2.0, 5.0)(rng);
  const double h = seed == 99 ? 2.0 : std::uniform_real_distribution<double>(1.5, 4.0)(rng);
  syn::addPatch(&p, {-15, -w, -1}, {30, 0, 0}, {0, 2 * w, 0}, 7000, 0.02, rng);  // floor
  syn::addPatch(&p, {-15, -w, h}, {30, 0, 0}, {0, 2 * w, 0}, 3000, 0.02, rng);   // ceiling
  syn::addPatch(&p, {-15, -w, -1}, {30, 0, 0}, {0, 0, h + 1}, 4500, 0.02, rng);  // walls
  syn::addPatch(&p, {-15, w, -1}, {30, 0, 0}, {0, 0, h + 1}, 4500, 0.02, rng);
  std::uniform_real_distribution<double> bx(-12.0, 12.0);
  syn::addPatch(&p, {seed == 99 ? 4.0 : bx(rng), -w, -1}, {0, 1, 0}, {0, 0, 1}, 500, 0.02, rng);  // a box
  syn::addPatch(&p, {seed == 99 ? -6.0 : bx(rng), w - 1, -1}, {1, 0, 0}, {0, 0, 1}, 500, 0.02, rng);
  std::vector<trail::sensors::LidarPoint> s(p.size());
  for (std::size_t i = 0; i < p.size(); ++i) {
    s[i].p_L = p[i].cast<float>();
    s[i].t = 1e-5 * double(i);
  }
  return s;
}

std::vector<Eigen::Vector3d> toVec(const std::vector<trail::sensors::LidarPoint>& s) {
  std::vector<Eigen::Vector3d> v(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) v[i] = s[i].p_L.cast<double>();
  return v;
}

/// A ~100k-point local map: a 70 m x 70 m ground with walls every 10 m.
std::vector<Eigen::Vector3d> mapWorld(std::mt19937_64& rng) {
  std::vector<Eigen::Vector3d> p;
  syn::addPatch(&p, {-35, -35, -1}, {70, 0, 0}, {0, 70, 0}, 200000, 0.01, rng);
  for (int k = -3; k <= 3; ++k) {
    syn::addPatch(&p, {10.0 * k, -35, -1}, {0, 70, 0}, {0, 0, 3}, 12000, 0.01, rng);
    syn::addPatch(&p, {-35, 10.0 * k + 5, -1}, {70, 0, 0}, {0, 0, 3}, 12000, 0.01, rng);
  }
  return p;
}

std::vector<Eigen::Vector3d> nearSurfaceQueries(const std::vector<Eigen::Vector3d>& world, std::size_t n,
                                                std::mt19937_64& rng) {
  std::uniform_int_distribution<std::size_t> pick(0, world.size() - 1);
  std::normal_distribution<double> g(0.0, 0.05);
  std::vector<Eigen::Vector3d> q(n);
  for (auto& x : q) x = world[pick(rng)] + Eigen::Vector3d(g(rng), g(rng), g(rng));
  return q;
}

// Voxel selection as the estimator runs it per scan: /0 the preprocessing grid (0.2 m) on a
// cropped 20k-point scan, /1 the residual grid (0.4 m) on the preprocessed points. Cycles 8
// scans (a repeated one lets the branch predictor learn it).
void BM_VoxelSelect(benchmark::State& state) {
  const bool residual = state.range(0) != 0;
  std::vector<std::vector<trail::sensors::LidarPoint>> scans;
  for (unsigned s = 0; s < 8; ++s) {
    auto raw = rawScan(2000 + s);
    scans.push_back(residual ? preprocess(raw, PreprocessOptions{}) : cropRange(raw, 0.5, 100.0));
  }
  VoxelSelector sel;
  std::size_t i = 0, kept = 0, calls = 0;
  for (auto _ : state) {
    kept += sel.select(scans[i], residual ? 0.4 : 0.2).size();
    ++calls;
    i = (i + 1) % scans.size();
  }
  state.counters["points"] = double(scans[0].size());
  state.counters["kept"] = double(kept) / double(std::max<std::size_t>(calls, 1));
}
BENCHMARK(BM_VoxelSelect)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

void BM_PreprocessNormalsDiagnosis(benchmark::State& state) {
  const auto raw = rawScan();
  PreprocessOptions po;
  std::size_t n_normals = 0, n_pre = 0;
  for (auto _ : state) {
    const auto pre = preprocess(raw, po);
    const auto sn = estimateScanNormals(toVec(pre));
    const auto dg = diagnoseDegeneracy(sn.normals);
    benchmark::DoNotOptimize(dg.gamma_raw);
    n_normals = sn.normals.size();
    n_pre = pre.size();
  }
  state.counters["raw_pts"] = double(raw.size());
  state.counters["pre_pts"] = double(n_pre);
  state.counters["normals"] = double(n_normals);
}
BENCHMARK(BM_PreprocessNormalsDiagnosis)->Unit(benchmark::kMillisecond);

void BM_NormalsDiagnosis(benchmark::State& state) {
  const auto pre = toVec(preprocess(rawScan(), PreprocessOptions{}));
  for (auto _ : state) {
    const auto sn = estimateScanNormals(pre);
    benchmark::DoNotOptimize(diagnoseDegeneracy(sn.normals).d);
  }
  state.counters["pre_pts"] = double(pre.size());
}
BENCHMARK(BM_NormalsDiagnosis)->Unit(benchmark::kMillisecond);

/// A preprocessed scan strided to the estimator's 2500 normal-support points.
std::vector<Eigen::Vector3f> normalSupport(const std::vector<trail::sensors::LidarPoint>& pre) {
  const std::size_t m = capCount(pre.size(), 2500);
  std::vector<Eigen::Vector3f> f;
  for (std::size_t i = 0; i < m; ++i) f.push_back(pre[capIndex(i, pre.size(), m)].p_L);
  return f;
}

/// The estimator's scan normals (NormalOptions as it sets them: <= 300 samples, <= 2500
/// support points, one thread) on the scans in turn; counter: normals per scan.
void runScanNormals(benchmark::State& state, const std::vector<std::vector<Eigen::Vector3f>>& scans) {
  NormalOptions no;
  no.max_samples = 300;
  no.max_support_points = 2500;
  ScanNormalEstimator est;
  std::size_t i = 0, normals = 0, calls = 0;
  for (auto _ : state) {
    const ScanNormals& sn = est.run(scans[i], no, 1);
    benchmark::DoNotOptimize(diagnoseDegeneracy(sn.normals).d);
    normals += sn.normals.size();
    ++calls;
    i = (i + 1) % scans.size();
  }
  state.counters["normals"] = double(normals) / double(std::max<std::size_t>(calls, 1));
}

/// Scan normals over 32 different rooms in turn (arg 1), or one room repeated (arg 0).
/// Repeating one input lets the branch predictor learn the kNN's comparisons; the estimator
/// never sees a scan twice, so the cycled figure is the one to quote.
void BM_ScanNormals(benchmark::State& state) {
  const bool cycle = state.range(0) != 0;
  std::vector<std::vector<Eigen::Vector3f>> scans;
  for (unsigned s = 0; s < (cycle ? 32u : 1u); ++s)
    scans.push_back(normalSupport(preprocess(rawScan(1000 + s), PreprocessOptions{})));
  runScanNormals(state, scans);
}
BENCHMARK(BM_ScanNormals)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

/// Scan normals on the simulator's scans (tunnel, arg 0; open_field, arg 1): 32 consecutive
/// walking scans, cropped and voxel-filtered as the estimator does (0.5-60 m, 0.2 m). A
/// scan-frame stand-in for the estimator's deskewed support (the gait moves points by
/// millimetres within a scan).
void BM_ScanNormalsSim(benchmark::State& state) {
  const char* scene_name = state.range(0) == 0 ? "tunnel" : "open_field";
  trail::sensors::Scene scene;
  std::string error;
  if (!trail::sensors::load_scene_preset(scene_name, &scene, &error)) {
    state.SkipWithError(error.c_str());
    return;
  }
  trail::sensors::SimOptions so;
  so.seed = 1;
  trail::sensors::Simulator sim(scene, so);
  PreprocessOptions po;
  po.min_range_m = 0.5;
  po.max_range_m = 60.0;
  po.voxel_m = 0.2;
  std::vector<std::vector<Eigen::Vector3f>> scans;
  trail::sensors::SimChunk chunk;
  while (scans.size() < 32 && sim.next(&chunk))
    if (chunk.t_begin >= 6.0) scans.push_back(normalSupport(preprocess(chunk.scan.points, po)));  // walking
  runScanNormals(state, scans);
}
BENCHMARK(BM_ScanNormalsSim)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

void BM_Reweight(benchmark::State& state) {
  Degeneracy dg;
  dg.valid = true;
  dg.d = 1;
  dg.U_d = Eigen::Vector3d::UnitX();
  dg.sphericity = 0.2;
  dg.gamma_raw = 5.0;
  std::mt19937_64 rng(3);
  std::normal_distribution<double> g;
  std::vector<Eigen::Vector3d> los(static_cast<std::size_t>(state.range(0)));
  for (auto& l : los) l = Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
  for (auto _ : state) benchmark::DoNotOptimize(computeRadarWeights(dg, Eigen::Matrix3d::Identity(), los).alpha_mean);
}
BENCHMARK(BM_Reweight)->Arg(100)->Arg(1000)->Unit(benchmark::kMicrosecond);

void BM_RadarFilterRansac(benchmark::State& state) {
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  std::vector<trail::sensors::RadarDetection> d(100);
  const Eigen::Vector3d v(1, 0.2, 0);
  for (std::size_t i = 0; i < d.size(); ++i) {
    d[i].p_R = Eigen::Vector3d(10, 8 * U(rng), 2 * U(rng));
    d[i].doppler = i % 4 == 0 ? 3 * U(rng) : -d[i].p_R.normalized().dot(v);
  }
  for (auto _ : state) {
    std::mt19937_64 r(1);
    benchmark::DoNotOptimize(ransacEgoVelocity(d, r).v_R);
  }
}
BENCHMARK(BM_RadarFilterRansac)->Unit(benchmark::kMicrosecond);

struct MapFixture {
  std::vector<Eigen::Vector3d> world, scan, queries;
  LocalMap map;
  MapFixture() {
    std::mt19937_64 rng(5);
    world = mapWorld(rng);
    map.insert(world, Eigen::Vector3d::Zero());
    // A new scan: 2000 points near surfaces (as after the 0.2 m voxel filter, deskewed).
    scan = nearSurfaceQueries(world, 2000, rng);
    queries = nearSurfaceQueries(world, 2000, rng);
  }
};
MapFixture& fixture() {
  static MapFixture f;
  return f;
}

void BM_MapInsertScan(benchmark::State& state) {
  auto& f = fixture();
  // Outside the timing: a fresh copy of the map, which then takes the scan 500 m away once
  // (cropped at once, leaving its cell slots free). A copy has no spare capacity, and its
  // first new cell would regrow the whole point pool (page faults, 20 ms here); a long-lived
  // map such as the estimator's reuses the slots of cells it dropped, as the timed insert does.
  std::vector<Eigen::Vector3d> far = f.scan;
  for (auto& p : far) p.x() += 500.0;
  std::unique_ptr<LocalMap> m;
  for (auto _ : state) {
    state.PauseTiming();
    m.reset();
    m = std::make_unique<LocalMap>(f.map);
    m->insert(far, Eigen::Vector3d::Zero());
    state.ResumeTiming();
    benchmark::DoNotOptimize(m->insert(f.scan, Eigen::Vector3d::Zero()));
  }
  state.counters["map_pts"] = double(f.map.size());
}
BENCHMARK(BM_MapInsertScan)->Unit(benchmark::kMillisecond);

void BM_MapAssociate2000(benchmark::State& state) {
  auto& f = fixture();
  std::size_t ok = 0;
  for (auto _ : state) {
    const auto m = f.map.associate(f.queries, static_cast<int>(state.range(0)));
    ok = 0;
    for (const auto& x : m) ok += x.has_value();
  }
  state.counters["map_pts"] = double(f.map.size());
  state.counters["matched"] = double(ok);
}
BENCHMARK(BM_MapAssociate2000)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

// The alternatives the design avoids: a static kd-tree over the whole map, rebuilt per scan.
void BM_KdTreeRebuildMap(benchmark::State& state) {
  auto& f = fixture();
  std::vector<Eigen::Vector3f> pts;
  for (const auto& p : f.map.points()) pts.push_back(p.cast<float>());
  for (auto _ : state) {
    KdTree3f t(pts);
    benchmark::DoNotOptimize(t.size());
  }
  state.counters["map_pts"] = double(pts.size());
}
BENCHMARK(BM_KdTreeRebuildMap)->Unit(benchmark::kMillisecond);

void BM_KdTreeKnn5x2000(benchmark::State& state) {
  auto& f = fixture();
  std::vector<Eigen::Vector3f> pts;
  for (const auto& p : f.map.points()) pts.push_back(p.cast<float>());
  const KdTree3f t(pts);
  std::vector<std::size_t> idx;
  std::vector<float> d2;
  for (auto _ : state)
    for (const auto& q : f.queries) benchmark::DoNotOptimize(t.knn(q.cast<float>(), 5, &idx, &d2));
}
BENCHMARK(BM_KdTreeKnn5x2000)->Unit(benchmark::kMillisecond);

}  // namespace

namespace {
void BM_MapKnn5x2000(benchmark::State& state) {
  auto& f = fixture();
  std::vector<Eigen::Vector3d> nb;
  std::vector<double> d2;
  for (auto _ : state)
    for (const auto& q : f.queries) benchmark::DoNotOptimize(f.map.knn(q, 5, 1.0, &nb, &d2));
}
BENCHMARK(BM_MapKnn5x2000)->Unit(benchmark::kMillisecond);
}  // namespace
