// trail_bench_profile: the profile half of the evaluation suite (issue: scaling, memory,
// allocations, latency). Writes profile.json and profile.md into --out; `trail_odom
// bench-suite --out DIR` includes DIR/profile/profile.{md,json} when they exist.
//
//   scaling     ms per scan (full mode, tunnel) against LiDAR points per scan and against
//               knot spacing / window length (LiDAR rate)
//   memory      peak RSS over a long sequence (default 10 min on bench/profile/long_tunnel.yaml,
//               a 320 m tunnel walked out and back), RSS and local-map size over time
//   allocations heap allocations per steady-state window, counted by a replacement global
//               operator new and by interposing malloc/calloc/realloc (Eigen allocates with
//               malloc), and the share made inside trail::solver::Solver::solve (found by
//               walking the call stack of each allocation against that function's address
//               range; needs ENABLE_EXPORTS)
//   latency     time from a scan's last point to its pose when measurements are fed one by one
//               in time order as a live system would: data wait (until the IMU covers t_end)
//               + compute (the add/process call that produced the pose)
#include <CLI/CLI.hpp>
#include <dlfcn.h>
#include <execinfo.h>
#include <link.h>
#include <sys/resource.h>
#include <unistd.h>

#include <cxxabi.h>

#include <algorithm>
#include <cstring>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <new>
#include <sstream>
#include <thread>

#include "estimator/pipeline.hpp"
#include "frontend/local_map.hpp"
#include "sensors/simulator.hpp"

#ifndef TRAIL_PROFILE_DIR
#define TRAIL_PROFILE_DIR "."
#endif

// ------------------------------------------------------------------------------------
// Allocation counting. Counters are global (relaxed atomics); tracing (the call-stack test)
// only runs while g_trace is set, and never re-enters itself.

extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
}

namespace {

struct Range {
  std::uintptr_t lo = 0, hi = 0;
};

// A group of functions (all overloads of a name); an allocation counts for the group when a
// return address on its call stack lies inside one of them.
struct Group {
  const char* label;
  const char* prefix;  // demangled name prefix, e.g. "trail::solver::Solver::solve("
  Range ranges[8] = {};
  int n = 0;
  std::atomic<std::uint64_t> count{0};
};

Group g_groups[] = {
    {"inside Solver::solve (evaluation, assembly, factorisation, solve)", "trail::solver::Solver::solve("},
    {"inside solver::marginalize", "trail::solver::marginalize("},
    {"inside LocalMap::associate", "trail::frontend::LocalMap::associate("},
    {"inside LocalMap::insert", "trail::frontend::LocalMap::insert("},
    {"inside frontend::preprocess", "trail::frontend::preprocess("},
    {"inside frontend::estimateScanNormals", "trail::frontend::estimateScanNormals("},
    {"inside estimator::make_*_factor (residual construction)", "trail::estimator::make_"},
};
constexpr int kSolveGroup = 0;

std::atomic<std::uint64_t> g_new{0}, g_malloc{0}, g_bytes{0};
std::atomic<bool> g_trace{false};
thread_local bool t_in_hook = false;

void trace_one() {
  if (!g_trace.load(std::memory_order_relaxed) || t_in_hook) return;
  t_in_hook = true;
  void* frames[64];
  const int n = backtrace(frames, 64);
  for (auto& g : g_groups) {
    bool hit = false;
    for (int i = 0; i < n && !hit; ++i) {
      const auto a = reinterpret_cast<std::uintptr_t>(frames[i]);
      for (int r = 0; r < g.n && !hit; ++r) hit = a > g.ranges[r].lo && a <= g.ranges[r].hi;
    }
    if (hit) g.count.fetch_add(1, std::memory_order_relaxed);
  }
  t_in_hook = false;
}

void* counted_new(std::size_t n) {
  g_new.fetch_add(1, std::memory_order_relaxed);
  g_bytes.fetch_add(n, std::memory_order_relaxed);
  trace_one();
  void* p = __libc_malloc(n ? n : 1);
  if (!p) throw std::bad_alloc();
  return p;
}

void* counted_new_aligned(std::size_t n, std::size_t al) {
  g_new.fetch_add(1, std::memory_order_relaxed);
  g_bytes.fetch_add(n, std::memory_order_relaxed);
  trace_one();
  void* p = nullptr;
  if (posix_memalign(&p, std::max(al, sizeof(void*)), n ? n : 1) != 0) throw std::bad_alloc();
  return p;
}

// Finds the address ranges of every group's functions: names from `nm -D` of this executable
// (its symbols are in the dynamic table: ENABLE_EXPORTS), addresses and sizes from dlsym +
// dladdr1 (so the load address of a PIE is accounted for).
void resolve_groups() {
  char exe[4096] = {0};
  const ssize_t len = readlink("/proc/self/exe", exe, sizeof exe - 1);
  if (len <= 0) return;
  exe[len] = 0;
  const std::string cmd = std::string("nm -D --defined-only '") + exe + "' 2>/dev/null";
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return;
  char line[4096];
  while (std::fgets(line, sizeof line, p)) {
    char type = 0;
    char name[4000];
    unsigned long long addr = 0;
    if (std::sscanf(line, "%llx %c %3999s", &addr, &type, name) != 3 || (type != 'T' && type != 't'))
      continue;
    int st = 0;
    char* dem = abi::__cxa_demangle(name, nullptr, nullptr, &st);
    if (st != 0 || !dem) continue;
    for (auto& g : g_groups) {
      if (std::strncmp(dem, g.prefix, std::strlen(g.prefix)) != 0 || g.n >= 8) continue;
      void* f = dlsym(RTLD_DEFAULT, name);
      Dl_info info;
      void* extra = nullptr;
      if (f && dladdr1(f, &info, &extra, RTLD_DL_SYMENT) && extra) {
        const auto* sym = static_cast<const ElfW(Sym)*>(extra);
        g.ranges[g.n].lo = reinterpret_cast<std::uintptr_t>(f);
        g.ranges[g.n].hi = g.ranges[g.n].lo + sym->st_size;
        ++g.n;
      }
    }
    std::free(dem);
  }
  pclose(p);
}

}  // namespace

extern "C" {
void* malloc(std::size_t n) {
  g_malloc.fetch_add(1, std::memory_order_relaxed);
  g_bytes.fetch_add(n, std::memory_order_relaxed);
  trace_one();
  return __libc_malloc(n);
}
void* calloc(std::size_t a, std::size_t b) {
  g_malloc.fetch_add(1, std::memory_order_relaxed);
  g_bytes.fetch_add(a * b, std::memory_order_relaxed);
  trace_one();
  return __libc_calloc(a, b);
}
void* realloc(void* p, std::size_t n) {
  g_malloc.fetch_add(1, std::memory_order_relaxed);
  g_bytes.fetch_add(n, std::memory_order_relaxed);
  trace_one();
  return __libc_realloc(p, n);
}
}

void* operator new(std::size_t n) { return counted_new(n); }
void* operator new[](std::size_t n) { return counted_new(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  try {
    return counted_new(n);
  } catch (...) {
    return nullptr;
  }
}
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept {
  try {
    return counted_new(n);
  } catch (...) {
    return nullptr;
  }
}
void* operator new(std::size_t n, std::align_val_t al) { return counted_new_aligned(n, std::size_t(al)); }
void* operator new[](std::size_t n, std::align_val_t al) { return counted_new_aligned(n, std::size_t(al)); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }

// ------------------------------------------------------------------------------------

namespace {

using namespace trail;
using Clock = std::chrono::steady_clock;

struct Args {
  std::string out = "out/suite/profile";
  std::string scene = "tunnel";
  std::string memory_scene = std::string(TRAIL_PROFILE_DIR) + "/long_tunnel.yaml";
  double scaling_duration = 15.0;  // [s]
  double memory_duration = 600.0;  // [s]
  double stream_duration = 20.0;   // [s] allocations and latency
  std::vector<int> points{1000, 2000, 5000, 10000, 20000};
  bool quick = false, skip_memory = false;
  std::uint64_t seed = 1;
  int threads = estimator::Options{}.num_threads;  // the estimator's default
};

std::string num(double v) {
  if (!std::isfinite(v)) return "null";
  std::ostringstream os;
  os << std::setprecision(6) << v;
  return os.str();
}
std::string fx(double v, int d) {
  if (!std::isfinite(v)) return "n/a";
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", d, v);
  return b;
}
double pctl(std::vector<double> v, double q) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const double pos = q * double(v.size() - 1);
  const std::size_t i = std::size_t(std::floor(pos)), j = std::min(v.size() - 1, i + 1);
  return v[i] + (pos - double(i)) * (v[j] - v[i]);
}
double rss_mb() {
  std::ifstream f("/proc/self/status");
  std::string k;
  while (f >> k) {
    if (k == "VmRSS:") {
      double kb = 0;
      f >> kb;
      return kb / 1024.0;
    }
    f.ignore(1 << 20, '\n');
  }
  return std::nan("");
}
double peak_rss_mb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return double(u.ru_maxrss) / 1024.0;
}
std::string cpu_model() {
  std::ifstream f("/proc/cpuinfo");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind("model name", 0) == 0) return line.substr(line.find(':') + 2);
  return "unknown";
}

std::unique_ptr<sensors::Simulator> make_sim(const std::string& scene_name, std::uint64_t seed,
                                             double duration, int points, double lidar_hz) {
  sensors::Scene scene;
  std::string err;
  if (!sensors::load_scene(scene_name, &scene, &err)) throw std::runtime_error(err);
  sensors::SimOptions so;
  so.seed = seed;
  so.duration_s = duration;
  so.lidar_points_per_scan = points;
  if (lidar_hz <= 0) return std::make_unique<sensors::Simulator>(scene, so);
  sensors::SensorConfig cfg;
  {
    sensors::Simulator probe(scene, so);  // the scene's own sensor section, then the rate
    cfg = probe.sensors();
  }
  cfg.lidar_rate_hz = lidar_hz;
  return std::make_unique<sensors::Simulator>(scene, so, cfg);
}

estimator::InputChunk to_input(sensors::SimChunk& ch) {
  estimator::InputChunk in;
  in.imu = std::move(ch.imu);
  in.radar = std::move(ch.radar);
  in.has_scan = true;
  in.scan = std::move(ch.scan);
  return in;
}

// ---------------------------------------------------------------- scaling

struct ScalingRow {
  int points = 0;
  double knot_dt = 0.02, window = 0.1;
  long scans = 0;
  double med_total = 0, p99_total = 0, med_opt = 0, med_map = 0, med_ri = 0, med_rw = 0;
  double med_plane = 0, med_lidar_pts = 0, ate = 0;
};

ScalingRow run_scaling(const Args& a, int points, double knot_dt, double lidar_hz) {
  auto sim = make_sim(a.scene, a.seed, a.scaling_duration, points, lidar_hz);
  estimator::Options o;
  o.knot_dt_s = knot_dt;
  o.num_threads = a.threads;
  estimator::Estimator est(o, sim->calibration());
  std::vector<std::vector<estimator::ScanResult>> res;
  sensors::SimChunk ch;
  while (sim->next(&ch)) {
    auto in = to_input(ch);
    estimator::feed_chunk(in, {&est}, &res);
  }
  for (auto& r : est.finish()) res[0].push_back(std::move(r));
  ScalingRow row;
  row.points = points > 0 ? points : 20000;
  row.knot_dt = knot_dt;
  row.window = 1.0 / (lidar_hz > 0 ? lidar_hz : 10.0);
  std::vector<double> tot, opt, map, ri, rw, pl, lp;
  for (const auto& r : res[0]) {
    if (!r.has_pose || r.diag.status == "startup") continue;
    tot.push_back(r.diag.ms_total);
    opt.push_back(r.diag.ms_optimisation);
    map.push_back(r.diag.ms_mapping);
    ri.push_back(r.diag.ms_ri_init);
    rw.push_back(r.diag.ms_reweight);
    pl.push_back(r.diag.plane_matches);
    lp.push_back(r.diag.lidar_points);
  }
  row.scans = long(tot.size());
  row.med_total = pctl(tot, 0.5);
  row.p99_total = pctl(tot, 0.99);
  row.med_opt = pctl(opt, 0.5);
  row.med_map = pctl(map, 0.5);
  row.med_ri = pctl(ri, 0.5);
  row.med_rw = pctl(rw, 0.5);
  row.med_plane = pctl(pl, 0.5);
  row.med_lidar_pts = pctl(lp, 0.5);
  const auto m = estimator::evaluate_trajectory(sim->ground_truth(200.0), estimator::result_poses(res[0]));
  row.ate = m.ok ? m.ate_rmse_m : std::nan("");
  return row;
}

// ---------------------------------------------------------------- memory

struct MemSample {
  double t = 0, rss = 0, path = 0, dist = 0;
  std::size_t map_points = 0, map_cells = 0;
};

struct MemResult {
  double duration = 0, peak_rss = 0, rss_before = 0, ate = std::nan(""), path = 0, max_dist = 0;
  std::size_t max_map_points = 0, max_map_cells = 0;
  long scans = 0;
  std::vector<MemSample> samples;
};

MemResult run_memory(const Args& a) {
  MemResult m;
  m.rss_before = rss_mb();
  auto sim = make_sim(a.memory_scene, a.seed, a.memory_duration, 0, 0);
  m.duration = sim->duration();
  estimator::Options o;
  o.num_threads = a.threads;
  estimator::Estimator est(o, sim->calibration());
  // A shadow of the estimator's local map with its options, fed the ground-truth-posed scans,
  // so that the map's own size is visible (the estimator does not expose its map).
  frontend::LocalMapOptions mo;
  mo.radius_m = o.map_radius_m;
  mo.min_point_spacing_m = o.map_voxel_m;
  frontend::LocalMap shadow(mo);
  const auto& T_I_L = sim->calibration().T_I_L;
  std::vector<sensors::StampedPose> poses;
  std::vector<std::vector<estimator::ScanResult>> res;
  sensors::SimChunk ch;
  const Eigen::Vector3d p0 = sim->ground_truth_pose(0.0).T_W_I.t;
  Eigen::Vector3d p_prev = p0;
  double path = 0, next_sample = 0;
  std::vector<Eigen::Vector3d> pts_W;
  estimator::Progress bar("memory", long(sim->num_chunks()), true);
  long k = 0;
  while (sim->next(&ch)) {
    const double tm = 0.5 * (ch.t_begin + ch.t_end);
    const auto T = sim->ground_truth_pose(tm).T_W_I;
    pts_W.clear();
    for (const auto& p : ch.scan.points) {
      const double r = double(p.p_L.norm());
      if (r < o.min_range_m || r > o.max_range_m) continue;
      pts_W.push_back(T.R * (T_I_L.R * p.p_L.cast<double>() + T_I_L.t) + T.t);
    }
    shadow.insert(pts_W, T.t);
    path += (T.t - p_prev).norm();
    p_prev = T.t;
    auto in = to_input(ch);
    res.clear();
    estimator::feed_chunk(in, {&est}, &res);
    for (const auto& p : estimator::result_poses(res[0])) poses.push_back(p);
    m.max_map_points = std::max(m.max_map_points, shadow.size());
    m.max_map_cells = std::max(m.max_map_cells, shadow.numCells());
    m.max_dist = std::max(m.max_dist, (T.t - p0).norm());
    if (tm >= next_sample) {
      m.samples.push_back({tm, rss_mb(), path, (T.t - p0).norm(), shadow.size(), shadow.numCells()});
      next_sample += 10.0;
    }
    bar.update(++k);
  }
  bar.finish();
  for (const auto& p : estimator::result_poses(est.finish())) poses.push_back(p);
  m.scans = k;
  m.path = path;
  m.peak_rss = peak_rss_mb();
  m.samples.push_back({m.duration, rss_mb(), path, (p_prev - p0).norm(), shadow.size(), shadow.numCells()});
  const auto met = estimator::evaluate_trajectory(sim->ground_truth(200.0), poses);
  if (met.ok) m.ate = met.ate_rmse_m;
  return m;
}

// ---------------------------------------------------------------- event-by-event stream

struct StreamResult {
  long windows = 0;
  // allocations per steady-state window
  std::vector<double> new_per_window, malloc_per_window, bytes_per_window, period_total;
  std::vector<std::vector<double>> group_per_window;  // per g_groups entry
  bool solve_found = false;
  // latency [ms]
  std::vector<double> compute_ms, e2e_ms;
  double imu_period_ms = 0;
};

// Feeds every measurement separately in time order (scans at t_end) and calls process() after
// each, as a live system would. With count set, counts allocations instead of timing.
StreamResult run_stream(const Args& a, bool count) {
  StreamResult s;
  auto sim = make_sim(a.scene, a.seed, a.stream_duration, 0, 0);
  estimator::Options o;
  o.num_threads = a.threads;
  estimator::Estimator est(o, sim->calibration());
  s.imu_period_ms = 1000.0 / sim->calibration().imu_rate_hz;
  if (count) {
    resolve_groups();
    s.solve_found = g_groups[kSolveGroup].n > 0;
    s.group_per_window.resize(std::size(g_groups));
    void* warm[4];
    backtrace(warm, 4);  // loads the unwinder before counting starts
  }
  struct Ev {
    double t;
    int kind;
    std::size_t i;
  };
  sensors::SimChunk ch;
  long windows_seen = 0;
  std::uint64_t period_start = g_new + g_malloc;
  const long skip = 30;  // windows after the first pose before "steady state"
  while (sim->next(&ch)) {
    std::vector<Ev> ev;
    for (std::size_t i = 0; i < ch.imu.size(); ++i) ev.push_back({ch.imu[i].t, 0, i});
    for (std::size_t i = 0; i < ch.radar.size(); ++i) ev.push_back({ch.radar[i].t, 1, i});
    ev.push_back({ch.scan.t_end, 2, 0});
    std::stable_sort(ev.begin(), ev.end(), [](const Ev& x, const Ev& y) {
      return x.t < y.t || (x.t == y.t && x.kind < y.kind);
    });
    for (const auto& e : ev) {
      const std::uint64_t n0 = g_new, m0 = g_malloc, b0 = g_bytes;
      std::uint64_t c0[std::size(g_groups)];
      for (std::size_t g = 0; g < std::size(g_groups); ++g) c0[g] = g_groups[g].count;
      if (count && windows_seen >= skip) g_trace = true;
      const auto t0 = Clock::now();
      if (e.kind == 0) est.add_imu(ch.imu[e.i]);
      else if (e.kind == 1) est.add_radar(std::move(ch.radar[e.i]));
      else est.add_lidar(std::move(ch.scan));
      auto out = est.process();
      const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
      g_trace = false;
      const std::uint64_t n1 = g_new, m1 = g_malloc, b1 = g_bytes;
      for (const auto& r : out) {
        if (!r.has_pose || r.diag.status == "startup") continue;
        ++windows_seen;
        if (windows_seen <= skip) continue;
        ++s.windows;
        if (count) {
          s.new_per_window.push_back(double(n1 - n0));
          s.malloc_per_window.push_back(double(m1 - m0));
          s.bytes_per_window.push_back(double(b1 - b0));
          for (std::size_t g = 0; g < std::size(g_groups); ++g)
            s.group_per_window[g].push_back(double(g_groups[g].count - c0[g]));
          const std::uint64_t now = g_new + g_malloc;
          s.period_total.push_back(double(now - period_start));
          period_start = now;
        } else {
          s.compute_ms.push_back(ms);
          s.e2e_ms.push_back(ms + 1000.0 * std::max(0.0, e.t - r.t));
        }
      }
      if (count && out.empty() && windows_seen < skip) period_start = g_new + g_malloc;
    }
  }
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  Args a;
  CLI::App app{"trail_bench_profile - scaling, memory, allocations and latency of the estimator"};
  app.add_option("--out", a.out, "output directory")->capture_default_str();
  app.add_option("--scene", a.scene, "scene of the scaling, allocation and latency parts")->capture_default_str();
  app.add_option("--memory-scene", a.memory_scene, "scene of the memory part")->capture_default_str();
  app.add_option("--scaling-duration", a.scaling_duration, "[s] per scaling run")->capture_default_str();
  app.add_option("--memory-duration", a.memory_duration, "[s] the long sequence")->capture_default_str();
  app.add_option("--stream-duration", a.stream_duration, "[s] allocation and latency runs")->capture_default_str();
  app.add_option("--points", a.points, "LiDAR points per scan of the scaling table")->capture_default_str();
  app.add_flag("--quick", a.quick, "short runs (6 s scaling, 60 s memory, 12 s streams)");
  app.add_flag("--skip-memory", a.skip_memory, "skip the long sequence");
  app.add_option("--threads", a.threads, "estimator threads (solver evaluation/assembly, association)")
      ->check(CLI::PositiveNumber);
  CLI11_PARSE(app, argc, argv);
  if (a.quick) {  // explicit durations win
    if (!app.count("--scaling-duration")) a.scaling_duration = 6.0;
    if (!app.count("--memory-duration")) a.memory_duration = 60.0;
    if (!app.count("--stream-duration")) a.stream_duration = 12.0;
  }
  std::filesystem::create_directories(a.out);
  const std::string cpu = cpu_model();
  const unsigned hw = std::thread::hardware_concurrency();
  double load[1] = {0};
  getloadavg(load, 1);
  const auto t_start = Clock::now();

  std::vector<ScalingRow> pts_rows, knot_rows;
  for (int p : a.points) {
    std::cerr << "profile: scaling, " << p << " points per scan\n";
    pts_rows.push_back(run_scaling(a, p, 0.02, 0));
  }
  const std::vector<std::pair<double, double>> knot_cfg{{0.01, 10}, {0.02, 10}, {0.04, 10}, {0.02, 5}, {0.02, 20}};
  for (const auto& [dt, hz] : knot_cfg) {
    std::cerr << "profile: scaling, knot dt " << dt << " s, LiDAR " << hz << " Hz\n";
    knot_rows.push_back(run_scaling(a, 0, dt, hz));
  }
  std::cerr << "profile: latency\n";
  const StreamResult lat = run_stream(a, false);
  std::cerr << "profile: allocations\n";
  const StreamResult al = run_stream(a, true);
  MemResult mem;
  if (!a.skip_memory) {
    std::cerr << "profile: memory over " << a.memory_duration << " s\n";
    mem = run_memory(a);
  }
  const double wall = std::chrono::duration<double>(Clock::now() - t_start).count();

  // ---------------------------------------------------------------- outputs
  std::ostringstream md, js;
  const std::string label = std::string(a.quick ? "quick, " : "") + a.scene + ", seed " + std::to_string(a.seed);
  md << "### Profile (`trail_bench_profile --out " << a.out << (a.quick ? " --quick" : "") << "`)\n\n";
  md << "CPU: " << cpu << ", " << hw << " hardware threads, " << a.threads << " estimator thread" << (a.threads == 1 ? "" : "s") << ", load average "
     << fx(load[0], 2) << " at the start; " << fx(wall / 60.0, 1) << " min. `full` mode, scene "
     << a.scene << ", seed " << a.seed << ", medians over post-start-up scans.\n\n";
  md << "#### Scaling with LiDAR points per scan (" << fx(a.scaling_duration, 0) << " s runs)\n\n";
  md << "| raw points | points after crop | plane matches | RI-init | reweight | optimisation | mapping | total median | total p99 | ATE [m] |\n";
  md << "|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& r : pts_rows)
    md << "| " << r.points << " | " << fx(r.med_lidar_pts, 0) << " | " << fx(r.med_plane, 0) << " | "
       << fx(r.med_ri, 2) << " | " << fx(r.med_rw, 3) << " | " << fx(r.med_opt, 2) << " | "
       << fx(r.med_map, 2) << " | " << fx(r.med_total, 2) << " | " << fx(r.p99_total, 2) << " | "
       << fx(r.ate, 3) << " |\n";
  const ScalingRow* r20 = nullptr;
  for (const auto& r : pts_rows)
    if (r.points == 20000) r20 = &r;
  if (r20)
    md << "\nGoal: median total <= 5 ms per scan with 20k raw points and >= 1500 plane matches: "
       << fx(r20->med_total, 2) << " ms with " << fx(r20->med_plane, 0) << " matches, "
       << (r20->med_total <= 5.0 && r20->med_plane >= 1500 ? "met" : "**missed**")
       << "; reweighting <= 0.2 ms: " << fx(r20->med_rw, 3) << " ms, " << (r20->med_rw <= 0.2 ? "met" : "**missed**")
       << ".\n";
  md << "\n#### Scaling with knot spacing and window length (20k points; window = LiDAR period)\n\n";
  md << "| knot dt [s] | window [s] | plane matches | optimisation | total median | total p99 | ATE [m] |\n|---|---|---|---|---|---|---|\n";
  for (const auto& r : knot_rows)
    md << "| " << r.knot_dt << " | " << r.window << " | " << fx(r.med_plane, 0) << " | " << fx(r.med_opt, 2)
       << " | " << fx(r.med_total, 2) << " | " << fx(r.p99_total, 2) << " | " << fx(r.ate, 3) << " |\n";
  md << "\nAt 5 and 20 Hz each scan still holds 20k points, so the per-second cost scales with "
        "the rate.\n";

  md << "\n#### Latency (measurements fed one by one in time order, " << lat.windows << " steady-state scans)\n\n";
  md << "| | median [ms] | p99 [ms] |\n|---|---|---|\n";
  md << "| compute: the add + process() call that returned the pose | " << fx(pctl(lat.compute_ms, 0.5), 2)
     << " | " << fx(pctl(lat.compute_ms, 0.99), 2) << " |\n";
  md << "| scan's last point -> pose (waiting for the IMU to cover t_end + compute) | "
     << fx(pctl(lat.e2e_ms, 0.5), 2) << " | " << fx(pctl(lat.e2e_ms, 0.99), 2) << " |\n";
  md << "\nGoal p99 <= 10 ms (last point -> pose): " << fx(pctl(lat.e2e_ms, 0.99), 2) << " ms, "
     << (pctl(lat.e2e_ms, 0.99) <= 10.0 ? "met" : "**missed**") << ". The IMU period is "
     << fx(lat.imu_period_ms, 1) << " ms, so the data wait is at most that.\n";

  md << "\n#### Heap allocations per steady-state window (" << al.windows << " windows)\n\n";
  md << "Counted by a replacement global operator new and by interposed malloc/calloc/realloc "
        "(Eigen allocates through malloc); `inside Solver::solve` = allocations whose call stack "
        "passes through `trail::solver::Solver::solve`"
     << (al.solve_found ? "" : " (**symbol not found: not isolated**)")
     << ", likewise for the other functions (nested calls count in each enclosing row).\n\n";
  md << "| per window | median | p99 | max |\n|---|---|---|---|\n";
  auto arow = [&](const char* n, const std::vector<double>& v, int d = 0) {
    md << "| " << n << " | " << fx(pctl(v, 0.5), d) << " | " << fx(pctl(v, 0.99), d) << " | "
       << fx(v.empty() ? std::nan("") : *std::max_element(v.begin(), v.end()), d) << " |\n";
  };
  arow("operator new (the window's process() call)", al.new_per_window);
  arow("malloc / calloc / realloc (same call)", al.malloc_per_window);
  arow("bytes requested (same call)", al.bytes_per_window);
  for (std::size_t g = 0; g < al.group_per_window.size(); ++g)
    arow(g_groups[g].label, al.group_per_window[g]);
  arow("all allocations per scan period (input buffering included)", al.period_total);
  const std::vector<double> none;
  const auto& in_solve = al.group_per_window.empty() ? none : al.group_per_window[kSolveGroup];
  md << "\nGoal: no allocation in solver assembly and solve: median " << fx(pctl(in_solve, 0.5), 0)
     << " per window inside Solver::solve, "
     << (al.solve_found && pctl(in_solve, 0.99) == 0 ? "met" : "**missed**")
     << ".\n";

  if (!a.skip_memory) {
    const estimator::Options o;
    md << "\n#### Memory over a long sequence (`" << std::filesystem::path(a.memory_scene).filename().string()
       << "`, " << fx(mem.duration, 0) << " s, " << mem.scans << " scans, path " << fx(mem.path, 0)
       << " m, up to " << fx(mem.max_dist, 0) << " m from the start)\n\n";
    md << "Peak RSS " << fx(mem.peak_rss, 1) << " MB (goal <= 500 MB: "
       << (mem.peak_rss <= 500 ? "met" : "**missed**") << "; " << fx(mem.rss_before, 1)
       << " MB before the run); `full` ATE " << fx(mem.ate, 3)
       << " m. `map points` is a shadow `frontend::LocalMap` with the estimator's options (radius "
       << o.map_radius_m << " m, spacing " << o.map_voxel_m
       << " m) fed the ground-truth-posed scans (the estimator does not expose its own map); "
          "RSS includes it.\n\n";
    md << "| t [s] | path [m] | from start [m] | RSS [MB] | map points | map cells |\n|---|---|---|---|---|---|\n";
    const std::size_t n = mem.samples.size();
    const std::size_t step = std::max<std::size_t>(1, n / 12);
    for (std::size_t i = 0; i < n; i += step) {
      const auto& x = mem.samples[i];
      md << "| " << fx(x.t, 0) << " | " << fx(x.path, 0) << " | " << fx(x.dist, 0) << " | " << fx(x.rss, 1)
         << " | " << x.map_points << " | " << x.map_cells << " |\n";
      if (i + step >= n && i + 1 != n) i = n - 1 - step;  // always show the last sample
    }
    // Bounded: the map's size at the farthest point against its size one map radius out.
    std::size_t at_radius = 0;
    double rss_radius = 0;
    for (const auto& x : mem.samples)
      if (x.dist >= o.map_radius_m && at_radius == 0) at_radius = x.map_points, rss_radius = x.rss;
    const auto& last = mem.samples.back();
    md << "\nMap: at most " << mem.max_map_points << " points / " << mem.max_map_cells
       << " cells over the whole run";
    if (at_radius > 0)
      md << "; " << at_radius << " points when the robot was first " << o.map_radius_m
         << " m from the start, at most " << mem.max_map_points << " after " << fx(mem.path, 0)
         << " m of path (" << fx(double(mem.max_map_points) / double(at_radius), 2)
         << "x); RSS " << fx(rss_radius, 1) << " MB then, " << fx(last.rss, 1) << " MB at the end";
    md << ".\n";
  }
  md << "\nRerun: `cmake -B build -DTRAIL_BUILD_BENCH=ON && cmake --build build --target "
        "trail_bench_profile && build/bench/profile/trail_bench_profile --out "
     << a.out << (a.quick ? " --quick" : "") << "`, then `trail_odom bench-suite --out "
     << std::filesystem::path(a.out).parent_path().string() << "` to include it in suite.md.\n";

  auto vec_stats = [&](const std::vector<double>& v) {
    return "{\"median\": " + num(pctl(v, 0.5)) + ", \"p99\": " + num(pctl(v, 0.99)) + ", \"max\": " +
           num(v.empty() ? std::nan("") : *std::max_element(v.begin(), v.end())) + "}";
  };
  auto scaling_js = [&](const std::vector<ScalingRow>& rows) {
    std::ostringstream o;
    o << "[";
    for (std::size_t i = 0; i < rows.size(); ++i) {
      const auto& r = rows[i];
      o << (i ? ", " : "") << "{\"points\": " << r.points << ", \"knot_dt_s\": " << num(r.knot_dt)
        << ", \"window_s\": " << num(r.window) << ", \"scans\": " << r.scans
        << ", \"lidar_points_median\": " << num(r.med_lidar_pts) << ", \"plane_matches_median\": "
        << num(r.med_plane) << ", \"ri_init_median_ms\": " << num(r.med_ri)
        << ", \"reweight_median_ms\": " << num(r.med_rw) << ", \"optimisation_median_ms\": "
        << num(r.med_opt) << ", \"mapping_median_ms\": " << num(r.med_map)
        << ", \"total_median_ms\": " << num(r.med_total) << ", \"total_p99_ms\": " << num(r.p99_total)
        << ", \"ate_m\": " << num(r.ate) << "}";
    }
    o << "]";
    return o.str();
  };
  js << "{\"label\": " << trail::estimator::json_string(label) << ", \"quick\": " << (a.quick ? "true" : "false")
     << ", \"cpu\": " << trail::estimator::json_string(cpu) << ", \"hardware_threads\": " << hw
     << ", \"estimator_threads\": " << a.threads << ", \"load_average_start\": "
     << num(load[0]) << ", \"wall_s\": " << num(wall) << ",\n  \"scaling\": {\"duration_s\": "
     << num(a.scaling_duration) << ", \"points\": " << scaling_js(pts_rows)
     << ",\n    \"knots\": " << scaling_js(knot_rows) << "},\n";
  js << "  \"latency_ms\": {\"scans\": " << lat.windows << ", \"compute\": " << vec_stats(lat.compute_ms)
     << ", \"last_point_to_pose\": " << vec_stats(lat.e2e_ms) << ", \"imu_period_ms\": "
     << num(lat.imu_period_ms) << "},\n";
  js << "  \"allocations_per_window\": {\"windows\": " << al.windows << ", \"solve_isolated\": "
     << (al.solve_found ? "true" : "false") << ", \"operator_new\": " << vec_stats(al.new_per_window)
     << ", \"malloc\": " << vec_stats(al.malloc_per_window) << ", \"bytes\": "
     << vec_stats(al.bytes_per_window) << ", \"per_scan_period\": " << vec_stats(al.period_total)
     << ", \"inside\": [";
  for (std::size_t g = 0; g < al.group_per_window.size(); ++g)
    js << (g ? ", " : "") << "{\"function\": \"" << g_groups[g].prefix << "\", \"resolved\": "
       << g_groups[g].n << ", \"per_window\": " << vec_stats(al.group_per_window[g]) << "}";
  js << "]}";
  if (!a.skip_memory) {
    js << ",\n  \"memory\": {\"scene\": "
       << trail::estimator::json_string(std::filesystem::path(a.memory_scene).filename().string())
       << ", \"duration_s\": " << num(mem.duration) << ", \"scans\": " << mem.scans
       << ", \"path_m\": " << num(mem.path) << ", \"max_distance_from_start_m\": " << num(mem.max_dist)
       << ", \"peak_rss_mb\": " << num(mem.peak_rss) << ", \"rss_before_mb\": " << num(mem.rss_before)
       << ", \"ate_m\": " << num(mem.ate) << ", \"max_map_points\": " << mem.max_map_points
       << ", \"max_map_cells\": " << mem.max_map_cells << ", \"samples\": [";
    for (std::size_t i = 0; i < mem.samples.size(); ++i) {
      const auto& x = mem.samples[i];
      js << (i ? ", " : "") << "{\"t_s\": " << num(x.t) << ", \"path_m\": " << num(x.path)
         << ", \"distance_m\": " << num(x.dist) << ", \"rss_mb\": " << num(x.rss)
         << ", \"map_points\": " << x.map_points << ", \"map_cells\": " << x.map_cells << "}";
    }
    js << "]}";
  }
  js << "\n}\n";
  std::ofstream(a.out + "/profile.md") << md.str();
  std::ofstream(a.out + "/profile.json") << js.str();
  std::cerr << "profile: done in " << fx(wall / 60.0, 1) << " min; wrote " << a.out << "/profile.{md,json}\n";
  return 0;
}
