// trail_odom bench-suite [--out DIR] [--quick] [--seeds ...] [--scenes ...] [--duration S]
//                        [--jobs N] [--no-plots]
//
// The evaluation suite (DESIGN.md section 10): every scene x seed is simulated once and the
// same stream is fed to every variant (modes, fixed x k, eta values) in one pass, so the cost
// is the estimators'. Writes suite.json (every number), suite.md (the tables; the README's
// results section is generated from it) and PNG plots (tools/plot_suite.py).
//
// Tables: 1 accuracy (lio, fixed, fixed-best, full), 2 radar effect (full / lio), 3 ablation
// on the degenerate set (fixed, alpha, gamma, full), gamma histograms, 4 eta sensitivity on
// the tunnel, 5 runtime per stage. Goals are reported, never asserted; the exit code is
// non-zero only when a run did not complete.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <memory>
#include <mutex>
#include <initializer_list>
#include <sstream>
#include <thread>

#include "estimator/pipeline.hpp"
#include "sensors/simulator.hpp"
#include "tools/bench_suite.hpp"
#include "tools/commands.hpp"

#ifndef TRAIL_TOOLS_DIR
#define TRAIL_TOOLS_DIR "."
#endif

namespace trail::tools {

namespace {

using namespace suite;

std::vector<Variant> variants_for(const std::string& scene, const SuiteArgs& a) {
  using estimator::Mode;
  std::vector<Variant> v{{"lio", Mode::kLio}, {"fixed", Mode::kFixed}, {"full", Mode::kFull}};
  for (double k : a.ks) v.push_back({"fixed_k" + k_label(k), Mode::kFixed, k});
  if (contains(kDegenerate, scene)) {
    v.push_back({"alpha", Mode::kAlpha});
    v.push_back({"gamma", Mode::kGamma});
  }
  if (a.gamma_max > 0.0)
    v.push_back({"full_gmax" + k_label(a.gamma_max), Mode::kFull, 1.0, kDefaultEta, a.gamma_max});
  if (a.los_sigma_el_deg > 0.0 || a.los_sigma_az_deg > 0.0) {
    const double el = a.los_sigma_el_deg * M_PI / 180.0, az = a.los_sigma_az_deg * M_PI / 180.0;
    v.push_back({"fixed_eiv", Mode::kFixed, 1.0, kDefaultEta, 0.0, el, az});
    v.push_back({"full_eiv", Mode::kFull, 1.0, kDefaultEta, 0.0, el, az});
  }
  if (a.plane_curvature > 0.0) {
    for (auto [label, mode] : {std::pair{"lio_curv", Mode::kLio}, std::pair{"fixed_curv", Mode::kFixed},
                               std::pair{"full_curv", Mode::kFull}})
      v.push_back({label, mode, 1.0, kDefaultEta, 0.0, 0.0, 0.0, a.plane_curvature});
  }
  if (a.doppler_frame_sigma > 0.0) {
    v.push_back({"fixed_floor", Mode::kFixed, 1.0, kDefaultEta, 0.0, 0.0, 0.0, 0.0, a.doppler_frame_sigma});
    v.push_back({"full_floor", Mode::kFull, 1.0, kDefaultEta, 0.0, 0.0, 0.0, 0.0, a.doppler_frame_sigma});
  }
  if (a.marginalize_nominal)  // fixed's Doppler scale is 1: only the adapted modes differ
    v.push_back({"full_margnom", Mode::kFull, 1.0, kDefaultEta, 0.0, 0.0, 0.0, 0.0, 0.0, true});
  if (scene == a.eta_scene) {
    for (double e : a.etas)
      if (e != kDefaultEta) v.push_back({"full_eta" + k_label(e), Mode::kFull, 1.0, e});
  }
  return v;
}

RunStats summarise(const Variant& v, const std::vector<estimator::ScanResult>& results,
                   const estimator::RunCounters& counters, long expected,
                   const std::vector<sensors::StampedPose>& gt) {
  RunStats s;
  s.variant = v;
  s.scans_expected = expected;
  for (const auto& r : results) {
    if (r.has_pose) ++s.scans_with_pose;
    if (r.diag.status == "failed" || r.diag.status == "skipped" ||
        (!r.has_pose && r.diag.status != "startup"))
      ++s.scans_lost;
    if (r.diag.status != "ok" && r.diag.status != "startup") ++s.scans_degraded;
  }
  const long missing = expected - long(results.size());
  if (missing > 0) s.scans_lost += missing;
  s.scans_failed = long(counters.scans_failed);
  s.m = estimator::evaluate_trajectory(gt, estimator::result_poses(results));
  s.med = estimator::median_stage_times(results);
  s.p99 = estimator::percentile_stage_times(results, 0.99);
  s.completed = s.m.ok && missing <= 0;
  if (!s.m.ok) s.error = "metrics: " + s.m.message;
  else if (missing > 0) s.error = std::to_string(missing) + " scans without a result";
  if (!s.completed) {
    s.fail_reason = "did not complete";
  } else if (!(s.m.ate_rmse_m <= 0.1 * s.m.path_length_m)) {
    s.fail_reason = "ATE > 10 % of path";
  } else if (s.scans_lost > 0) {
    s.fail_reason = std::to_string(s.scans_lost) + " scans lost";
  }
  s.success = s.fail_reason.empty();
  return s;
}

TaskResult run_task(const std::string& scene_name, std::uint64_t seed, const SuiteArgs& a,
                    bool show_bar) {
  TaskResult t;
  t.scene = scene_name;
  t.seed = seed;
  const auto t0 = Clock::now();
  sensors::Scene scene;
  std::string err;
  if (!sensors::load_scene(scene_name, &scene, &err)) {
    t.error = err;
    return t;
  }
  sensors::SimOptions so;
  so.seed = seed;
  so.duration_s = a.duration;
  std::unique_ptr<sensors::Simulator> sim;
  try {
    sim = std::make_unique<sensors::Simulator>(scene, so);
  } catch (const std::exception& e) {
    t.error = e.what();
    return t;
  }
  t.duration_s = sim->duration();
  t.scans = long(sim->num_chunks());
  const auto vars = variants_for(scene_name, a);
  std::vector<std::unique_ptr<estimator::Estimator>> ests;
  std::vector<estimator::Estimator*> ptrs;
  for (const auto& v : vars) {
    estimator::Options o;
    o.mode = v.mode;
    o.radar_weight_scale = v.k;
    o.eta = v.eta;
    o.gamma_max = v.gamma_max;
    o.doppler_los_sigma_el_rad = v.los_el;
    o.doppler_los_sigma_az_rad = v.los_az;
    o.map_max_plane_curvature = v.plane_curvature;
    o.doppler_frame_sigma_mps = v.frame_sigma;
    o.marginalize_doppler_nominal = v.marginalize_nominal;
    o.num_threads = 1;
    ests.push_back(std::make_unique<estimator::Estimator>(o, sim->calibration()));
    ptrs.push_back(ests.back().get());
  }
  std::vector<std::vector<estimator::ScanResult>> res(ptrs.size());
  estimator::Progress bar(scene_name + " seed " + std::to_string(seed), t.scans, show_bar);
  sensors::SimChunk ch;
  long done = 0;
  double sim_s = 0;
  for (;;) {
    const auto ts = Clock::now();
    const bool more = sim->next(&ch);
    sim_s += std::chrono::duration<double>(Clock::now() - ts).count();
    if (!more) break;
    estimator::InputChunk in;
    in.imu = std::move(ch.imu);
    in.radar = std::move(ch.radar);
    in.has_scan = true;
    in.scan = std::move(ch.scan);
    estimator::feed_chunk(in, ptrs, &res);
    bar.update(++done);
  }
  bar.finish();
  t.sim_s = sim_s;
  const auto gt = sim->ground_truth(200.0);
  for (std::size_t i = 0; i < ptrs.size(); ++i) {
    for (auto& r : ptrs[i]->finish()) res[i].push_back(std::move(r));
    t.runs.push_back(summarise(vars[i], res[i], ptrs[i]->counters(), t.scans, gt));
    if (vars[i].label == "full") {
      for (const auto& r : res[i]) {
        if (!r.has_pose || r.diag.status == "startup") continue;
        t.stages.ri_init.push_back(r.diag.ms_ri_init);
        t.stages.reweight.push_back(r.diag.ms_reweight);
        t.stages.optimisation.push_back(r.diag.ms_optimisation);
        t.stages.mapping.push_back(r.diag.ms_mapping);
        t.stages.total.push_back(r.diag.ms_total);
        t.gamma.applied.push_back(r.diag.gamma_applied);
        t.gamma.raw.push_back(r.diag.gamma_raw);
        if (r.diag.d == 0) ++t.gamma.d0;
        else if (r.diag.d == 1) ++t.gamma.d1;
        else ++t.gamma.d2;
        if (r.diag.d > 0 && r.diag.coverage_ok) ++t.gamma.gate_on;
      }
    }
    res[i].clear();
    res[i].shrink_to_fit();
  }
  t.wall_s = std::chrono::duration<double>(Clock::now() - t0).count();
  return t;
}

int bench_suite(SuiteArgs a) {
  // The source revision is read before the runs: the tree may move on while the suite runs.
  const std::string rev =
      !a.commit.empty()
          ? a.commit
          : shell_line("git -C '" + std::string(TRAIL_TOOLS_DIR) +
                       "' describe --always --dirty --abbrev=7 2>/dev/null");
  if (a.quick) {
    // One seed, short sequences, a subset of k and eta: a smoke test for CI (< 3 min).
    // Values given explicitly on the command line win.
    const SuiteArgs d;
    a.seeds = {a.seeds.front()};
    if (a.duration <= 0) a.duration = 8.0;
    if (a.ks == d.ks) a.ks = {10, 1000};
    if (a.etas == d.etas) a.etas = {0, 2, 4};
  }
  if (a.jobs < 1) a.jobs = 1;
  for (const auto& s : a.scenes) {
    sensors::Scene sc;
    std::string err;
    if (!sensors::load_scene(s, &sc, &err)) {
      std::cerr << "trail_odom bench-suite: " << err << "\n";
      return 1;
    }
  }
  std::error_code ec;
  std::filesystem::create_directories(a.out, ec);
  if (ec) {
    std::cerr << "trail_odom bench-suite: cannot create " << a.out << ": " << ec.message() << "\n";
    return 1;
  }
  struct Job {
    std::string scene;
    std::uint64_t seed;
  };
  std::vector<Job> jobs;
  for (const auto& s : a.scenes)
    for (auto seed : a.seeds) jobs.push_back({s, seed});
  std::size_t runs = 0;
  for (const auto& j : jobs) runs += variants_for(j.scene, a).size();
  const double load_start = load_average();
  std::cerr << "bench-suite: " << jobs.size() << " sequences, " << runs << " estimator runs, "
            << a.jobs << " in parallel" << (a.quick ? " (quick)" : "") << "; outputs in " << a.out
            << "\n";
  std::vector<TaskResult> tasks(jobs.size());
  std::atomic<std::size_t> next{0};
  std::mutex io;
  std::size_t finished = 0;
  const auto t0 = Clock::now();
  auto worker = [&] {
    for (;;) {
      const std::size_t i = next++;
      if (i >= jobs.size()) return;
      tasks[i] = run_task(jobs[i].scene, jobs[i].seed, a, a.jobs == 1 && !a.quiet);
      std::lock_guard<std::mutex> lock(io);
      ++finished;
      const auto& t = tasks[i];
      const double el = std::chrono::duration<double>(Clock::now() - t0).count();
      std::cerr << "bench-suite: [" << finished << "/" << jobs.size() << "] " << t.scene << " seed "
                << t.seed;
      if (!t.error.empty()) {
        std::cerr << ": FAILED: " << t.error << "\n";
        continue;
      }
      int ok = 0;
      for (const auto& r : t.runs) ok += r.completed;
      const RunStats* full = nullptr;
      for (const auto& r : t.runs)
        if (r.variant.label == "full") full = &r;
      std::cerr << ": " << t.scans << " scans x " << t.runs.size() << " variants (" << ok
                << " completed) in " << fixed(t.wall_s, 0) << " s";
      if (full) std::cerr << ", full ATE " << sig3(full->m.ate_rmse_m) << " m";
      std::cerr << "; elapsed " << fixed(el / 60.0, 1) << " min";
      if (finished < jobs.size())
        std::cerr << ", ~" << fixed(el / double(finished) * double(jobs.size() - finished) / 60.0, 1)
                  << " min left";
      std::cerr << "\n";
    }
  };
  std::vector<std::thread> pool;
  for (int j = 0; j < std::min<int>(a.jobs, int(jobs.size())); ++j) pool.emplace_back(worker);
  for (auto& th : pool) th.join();
  const double wall = std::chrono::duration<double>(Clock::now() - t0).count();

  bool all_completed = true;
  for (const auto& t : tasks) {
    if (!t.error.empty()) all_completed = false;
    for (const auto& r : t.runs)
      if (!r.completed) {
        all_completed = false;
        std::cerr << "bench-suite: " << t.scene << " seed " << t.seed << " " << r.variant.label
                  << " did not complete: " << r.error << "\n";
      }
  }
  write_reports(a, tasks, wall, load_start, rev, all_completed);
  std::cerr << "bench-suite: done in " << fixed(wall / 60.0, 1) << " min; wrote " << a.out
            << "/suite.json and " << a.out << "/suite.md\n";
  if (!a.no_plots) {
    const std::string py = "/usr/bin/python3";
    const std::string script = std::string(TRAIL_TOOLS_DIR) + "/plot_suite.py";
    if (std::filesystem::exists(py) && std::filesystem::exists(script)) {
      const std::string cmd = py + " " + script + " " + a.out;
      if (std::system(cmd.c_str()) != 0)
        std::cerr << "bench-suite: plotting failed (needs python3-matplotlib): " << cmd << "\n";
    } else {
      std::cerr << "bench-suite: plots skipped (" << py << " or " << script << " missing)\n";
    }
  }
  return all_completed ? 0 : 2;
}

}  // namespace

void add_bench_suite_command(CLI::App& app) {
  auto a = std::make_shared<SuiteArgs>();
  auto* cmd = app.add_subcommand(
      "bench-suite", "Evaluation suite: every scene x seed, accuracy / radar effect / ablation / "
                     "gamma / eta / runtime tables (suite.json, suite.md, plots)");
  cmd->add_option("--out", a->out, "output directory")->capture_default_str();
  cmd->add_flag("--quick", a->quick,
                "smoke variant: one seed, 8 s sequences, k in {10, 1000}, eta in {0, 2, 4}");
  cmd->add_option("--seeds", a->seeds, "simulation seeds")->capture_default_str();
  cmd->add_option("--scenes", a->scenes, "scenes (presets or YAML files)")->capture_default_str();
  cmd->add_option("--duration", a->duration, "sequence length [s] (0 = scene default)");
  cmd->add_option("--jobs", a->jobs, "sequences simulated and run in parallel")->capture_default_str();
  cmd->add_option("--ks", a->ks, "fixed-best radar weight multipliers k")->capture_default_str();
  cmd->add_option("--etas", a->etas, "eta values of the sensitivity table")->capture_default_str();
  cmd->add_option("--gamma-max", a->gamma_max,
                  "also run full with gamma_applied capped at this (option beyond the paper; 0 = skip)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--los-sigma-el-deg", a->los_sigma_el_deg,
                  "also run fixed and full with the LOS-noise Doppler correction (elevation sigma; "
                  "beyond the paper; 0 and --los-sigma-az-deg 0 = skip)")
      ->check(CLI::Range(0.0, 20.0))
      ->capture_default_str();
  cmd->add_option("--los-sigma-az-deg", a->los_sigma_az_deg, "azimuth sigma of that correction")
      ->check(CLI::Range(0.0, 20.0))
      ->capture_default_str();
  cmd->add_option("--plane-curvature", a->plane_curvature,
                  "also run lio, fixed and full with the plane association's curvature gate at this "
                  "(beyond DESIGN.md 5.7; 0 = skip)")
      ->check(CLI::Range(0.0, 1.0 / 3.0))
      ->capture_default_str();
  cmd->add_option("--doppler-frame-sigma", a->doppler_frame_sigma,
                  "also run fixed and full with this per-frame Doppler floor [m/s] (beyond DESIGN.md "
                  "section 4; 0 = skip)")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  cmd->add_flag("!--no-marginalize-nominal", a->marginalize_nominal,
                "skip the run of full with its Doppler terms marginalised at the nominal w_R");
  cmd->add_option("--eta-scene", a->eta_scene, "scene of the eta table")->capture_default_str();
  cmd->add_option("--commit", a->commit,
                  "source revision printed in the outputs (default: git describe --dirty of the "
                  "source tree the binary was built from)");
  cmd->add_flag("--no-plots", a->no_plots, "skip the PNG plots");
  cmd->add_flag("--quiet", a->quiet, "no progress bar (per-sequence lines are still printed)");
  cmd->callback([a] {
    const int rc = bench_suite(*a);
    if (rc != 0) std::exit(rc);
  });
}

}  // namespace trail::tools
