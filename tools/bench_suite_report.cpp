// The evaluation suite's report: the tables of suite.md and every number in suite.json,
// aggregated over seeds (trail_odom bench-suite; the runs are cmd_bench_suite.cpp's).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <map>
#include <sstream>
#include <thread>

#include "tools/bench_suite.hpp"

namespace trail::tools::suite {

namespace {

// ------------------------------------------------------------------------------------
// Aggregation over seeds

struct Agg {
  double ate = std::nan(""), rte = std::nan(""), rte_max = std::nan(""), path = std::nan("");
  int n = 0, failed = 0;  // seeds, seeds without success
  bool present = false;
};

class Results {
 public:
  explicit Results(const std::vector<TaskResult>& tasks) : tasks_(tasks) {}

  Agg agg(const std::string& scene, const std::string& label) const {
    Agg g;
    std::vector<double> ate, rte, rmax, path;
    for (const auto& t : tasks_) {
      if (t.scene != scene) continue;
      for (const auto& r : t.runs) {
        if (r.variant.label != label) continue;
        g.present = true;
        ++g.n;
        if (!r.success) ++g.failed;
        if (!r.completed) continue;
        ate.push_back(r.m.ate_rmse_m);
        rte.push_back(r.m.rte_rmse_m_per_m);
        rmax.push_back(r.m.rte_max_m_per_m);
        path.push_back(r.m.path_length_m);
      }
    }
    g.ate = mean(ate);
    g.rte = mean(rte);
    g.rte_max = mean(rmax);
    g.path = mean(path);
    return g;
  }

  // The k of the fixed x k run with the lowest mean ATE on the scene (NaN if none ran).
  double best_k(const std::string& scene, const std::vector<double>& ks) const {
    double best = std::nan(""), best_ate = INFINITY;
    for (double k : ks) {
      const Agg g = agg(scene, "fixed_k" + k_label(k));
      if (g.present && std::isfinite(g.ate) && g.ate < best_ate) {
        best_ate = g.ate;
        best = k;
      }
    }
    return best;
  }

  StageSamples stages(const std::string& scene) const {
    StageSamples s;
    for (const auto& t : tasks_)
      if (scene.empty() || t.scene == scene) s.append(t.stages);
    return s;
  }
  GammaSamples gamma(const std::string& scene) const {
    GammaSamples g;
    for (const auto& t : tasks_)
      if (t.scene == scene) g.append(t.gamma);
    return g;
  }

 private:
  const std::vector<TaskResult>& tasks_;
};

std::vector<long> histogram(const std::vector<double>& v) {
  std::vector<long> h(kGammaEdges.size(), 0);
  for (double x : v) {
    std::size_t b = 0;
    while (b + 1 < kGammaEdges.size() && x >= kGammaEdges[b + 1]) ++b;
    ++h[b];
  }
  return h;
}

std::string bin_label(std::size_t b) {
  if (b + 1 < kGammaEdges.size()) return "[" + k_label(kGammaEdges[b]) + ", " + k_label(kGammaEdges[b + 1]) + ")";
  return ">= " + k_label(kGammaEdges[b]);
}

struct Goal {
  std::string what, value, target;
  bool met = false;
};

std::string mark(const Agg& g) {
  if (!g.present) return "";
  if (g.failed == 0) return " ✓";
  if (g.n == 1) return " ✗";
  return " ✗ (" + std::to_string(g.failed) + "/" + std::to_string(g.n) + ")";
}

std::string met(bool ok) { return ok ? "met" : "**missed**"; }

/// A Markdown table cell with the mean ATE and its success mark.
std::string ate_cell(const Agg& g) { return sig3(g.ate) + mark(g); }

// ------------------------------------------------------------------------------------
// Output

std::string command_line(const SuiteArgs& a) {
  const SuiteArgs d;
  std::ostringstream os;
  os << "trail_odom bench-suite --out " << a.out;
  if (a.quick) os << " --quick";
  if (!a.quick && a.seeds != d.seeds) {
    os << " --seeds";
    for (auto s : a.seeds) os << ' ' << s;
  }
  if (a.scenes != d.scenes) {
    os << " --scenes";
    for (const auto& s : a.scenes) os << ' ' << s;
  }
  if (a.duration > 0 && !(a.quick && a.duration == 8.0)) os << " --duration " << a.duration;
  if (a.jobs != 1) os << " --jobs " << a.jobs;
  return os.str();
}

/// Rows of a table comparing runs with and without an option (Tables 4c-4f): per scene the
/// mean ATE of each column's run, then ATE ratios; in the JSON the columns with a key and the
/// RTE of one run.
struct OptionColumn {
  std::string header, label, json_key;  // json_key empty: Markdown only
};
struct OptionRatio {
  std::string header, numerator, denominator;  // run labels
};
void option_rows(std::ostream& md, std::ostream& js, const Results& R, const std::vector<std::string>& scenes,
                 const std::vector<OptionColumn>& cols, const std::vector<OptionRatio>& ratios,
                 const std::string& rte_label, const std::string& rte_key) {
  md << "| scene |";
  for (const auto& c : cols) md << " " << c.header << " |";
  for (const auto& q : ratios) md << " " << q.header << " |";
  md << "\n|---|";
  for (std::size_t i = 0; i < cols.size() + ratios.size(); ++i) md << "---|";
  md << "\n";
  for (std::size_t si = 0; si < scenes.size(); ++si) {
    const auto& sc = scenes[si];
    md << "| " << sc << " |";
    for (const auto& c : cols) md << " " << ate_cell(R.agg(sc, c.label)) << " |";
    for (const auto& q : ratios) md << " " << fixed(R.agg(sc, q.numerator).ate / R.agg(sc, q.denominator).ate, 3) << " |";
    md << "\n";
    js << "    {\"scene\": " << json_string(sc);
    for (const auto& c : cols)
      if (!c.json_key.empty()) js << ", \"" << c.json_key << "\": " << num(R.agg(sc, c.label).ate);
    js << ", \"" << rte_key << "\": " << num(R.agg(sc, rte_label).rte) << "}" << (si + 1 < scenes.size() ? ",\n" : "\n");
  }
}

}  // namespace

void write_reports(const SuiteArgs& a, const std::vector<TaskResult>& tasks, double wall_s,
                   double load_start, const std::string& rev, bool all_completed) {
  const Results R(tasks);
  std::vector<std::string> scenes;
  for (const auto& s : a.scenes)
    if (!contains(scenes, s)) scenes.push_back(s);
  std::vector<std::string> degen, constr;
  for (const auto& s : scenes) {
    if (contains(kDegenerate, s)) degen.push_back(s);
    if (contains(kConstrained, s)) constr.push_back(s);
  }
  std::vector<Goal> goals;
  std::ostringstream md, js;
  const std::string cpu = cpu_model();
  const unsigned hw = std::thread::hardware_concurrency();
  std::string seeds_s;
  for (auto s : a.seeds) seeds_s += (seeds_s.empty() ? "" : ", ") + std::to_string(s);
  std::string ks_s;
  for (double k : a.ks) ks_s += (ks_s.empty() ? "" : ", ") + k_label(k);

  // ---- header
  md << "_Generated by `" << command_line(a) << "`" << (a.quick ? " (the **quick** smoke variant: one seed, short sequences, a subset of k and eta; not the reported results)" : "")
     << (rev.empty() ? "" : " at commit " + rev) << "; " << tasks.size()
     << " simulated sequences, seeds {" << seeds_s << "}, "
     << (a.duration > 0 ? fixed(a.duration, 0) + " s each" : std::string("scene-default lengths"))
     << ", wall time " << fixed(wall_s / 60.0, 1) << " min. Do not edit by hand._\n\n";
  md << "Machine: " << cpu << ", " << hw << " hardware threads; solver threads 1, " << a.jobs
     << " sequence(s) in parallel; load average " << fixed(load_start, 2)
     << " at the start (the machine is shared, so times vary by up to ~50 %).\n\n";

  // ---- Table 1
  md << "### Table 1 — accuracy (ATE [m] / RTE [m/m], mean over seeds)\n\n";
  md << "✓ success, ✗ failure: ATE above 10 % of the path length or scans lost (failing seeds "
        "in brackets). fixed-best = fixed with w_R x k, k in {"
     << ks_s << "}, best k per scene by mean ATE.\n\n";
  md << "| scene | path [m] | lio ATE | lio RTE | fixed ATE | fixed RTE | fixed-best ATE | fixed-best "
        "RTE | k | full ATE | full RTE | full ATE % path |\n";
  md << "|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  js << "{\n  \"suite\": \"trail-odom evaluation suite\",\n";
  js << "  \"command\": " << json_string(command_line(a)) << ",\n";
  js << "  \"quick\": " << (a.quick ? "true" : "false") << ",\n";
  js << "  \"commit\": " << json_string(rev) << ",\n";
  js << "  \"all_completed\": " << (all_completed ? "true" : "false") << ",\n";
  js << "  \"wall_s\": " << num(wall_s) << ",\n";
  js << "  \"machine\": {\"cpu\": " << json_string(cpu) << ", \"hardware_threads\": " << hw
     << ", \"solver_threads\": 1, \"jobs\": " << a.jobs << ", \"load_average_start\": "
     << num(load_start) << "},\n";
  js << "  \"config\": {\"seeds\": [" << seeds_s << "], \"scenes\": [";
  for (std::size_t i = 0; i < scenes.size(); ++i) js << (i ? ", " : "") << json_string(scenes[i]);
  js << "], \"duration_s\": " << num(a.duration) << ", \"ks\": [" << ks_s << "], \"etas\": [";
  for (std::size_t i = 0; i < a.etas.size(); ++i) js << (i ? ", " : "") << num(a.etas[i]);
  js << "], \"eta_scene\": " << json_string(a.eta_scene) << "},\n";

  js << "  \"accuracy\": [\n";
  for (std::size_t si = 0; si < scenes.size(); ++si) {
    const auto& s = scenes[si];
    const Agg lio = R.agg(s, "lio"), fx = R.agg(s, "fixed"), full = R.agg(s, "full");
    const double k = R.best_k(s, a.ks);
    const Agg best = std::isfinite(k) ? R.agg(s, "fixed_k" + k_label(k)) : Agg{};
    md << "| " << s << " | " << fixed(full.path, 1) << " | " << sig3(lio.ate) << mark(lio) << " | "
       << sig3(lio.rte) << " | " << sig3(fx.ate) << mark(fx) << " | " << sig3(fx.rte) << " | "
       << sig3(best.ate) << mark(best) << " | " << sig3(best.rte) << " | "
       << (std::isfinite(k) ? k_label(k) : "—") << " | " << sig3(full.ate) << mark(full)
       << " | " << sig3(full.rte) << " | " << fixed(100.0 * full.ate / full.path, 2) << " |\n";
    auto agg_js = [&](const char* name, const Agg& g) {
      js << "\"" << name << "\": {\"ate_m\": " << num(g.ate) << ", \"rte_m_per_m\": " << num(g.rte)
         << ", \"rte_max_m_per_m\": " << num(g.rte_max) << ", \"seeds\": " << g.n
         << ", \"seeds_failed\": " << g.failed << "}";
    };
    js << "    {\"scene\": " << json_string(s) << ", \"path_length_m\": " << num(full.path) << ", ";
    agg_js("lio", lio);
    js << ", ";
    agg_js("fixed", fx);
    js << ", ";
    agg_js("fixed_best", best);
    js << ", \"fixed_best_k\": " << num(k) << ", ";
    agg_js("full", full);
    js << "}" << (si + 1 < scenes.size() ? ",\n" : "\n");
    goals.push_back({s + ": full ATE <= 0.5 % of path", fixed(100.0 * full.ate / full.path, 2) + " %",
                     "<= 0.5 %", full.ate <= 0.005 * full.path});
    if (contains(kDegenerate, s) && std::isfinite(k)) {
      goals.push_back({s + ": full ATE within 1.1x fixed-best", fixed(full.ate / best.ate, 2) + "x",
                       "<= 1.1x", full.ate <= 1.1 * best.ate});
      goals.push_back({s + ": full ATE below fixed", fixed(full.ate / fx.ate, 2) + "x", "< 1x",
                       full.ate < fx.ate});
    }
  }
  js << "  ],\n";

  // ---- Table 2
  md << "\n### Table 2 — radar effect (RLIO = full; ratios of the seed means, RLIO / LIO)\n\n";
  md << "| scene | set | ATE ratio | RTE ratio |\n|---|---|---|---|\n";
  js << "  \"radar_effect\": {\"scenes\": [\n";
  std::vector<double> ra_all, rr_all, ra_c, rr_c, ra_d, rr_d;
  for (std::size_t si = 0; si < scenes.size(); ++si) {
    const auto& s = scenes[si];
    const Agg lio = R.agg(s, "lio"), full = R.agg(s, "full");
    const double ra = full.ate / lio.ate, rr = full.rte / lio.rte;
    const bool c = contains(kConstrained, s), d = contains(kDegenerate, s);
    md << "| " << s << " | " << (c ? "constrained" : d ? "degenerate" : "—") << " | " << fixed(ra, 3)
       << " | " << fixed(rr, 3) << " |\n";
    js << "    {\"scene\": " << json_string(s) << ", \"ate_ratio\": " << num(ra)
       << ", \"rte_ratio\": " << num(rr) << "}" << (si + 1 < scenes.size() ? ",\n" : "\n");
    if (std::isfinite(ra)) ra_all.push_back(ra);
    if (std::isfinite(rr)) rr_all.push_back(rr);
    if (c && std::isfinite(ra)) ra_c.push_back(ra), rr_c.push_back(rr);
    if (d && std::isfinite(ra)) ra_d.push_back(ra), rr_d.push_back(rr);
    if (c)
      goals.push_back({s + ": RLIO/LIO ATE ratio (radar must not hurt)", fixed(ra, 3), "<= 1.05",
                       ra <= 1.05});
  }
  md << "| **mean, all** | | " << fixed(mean(ra_all), 3) << " | " << fixed(mean(rr_all), 3) << " |\n";
  if (!ra_d.empty())
    md << "| **mean, degenerate set** | | " << fixed(mean(ra_d), 3) << " | " << fixed(mean(rr_d), 3) << " |\n";
  if (!ra_c.empty())
    md << "| **mean, constrained set** | | " << fixed(mean(ra_c), 3) << " | " << fixed(mean(rr_c), 3)
       << " |\n| paper, constrained sequences | | 1.054 | 1.086 |\n";
  md << "\nGoal on the constrained set: ATE ratio <= 1.05 per scene.\n";
  js << "  ], \"mean_ate_ratio\": " << num(mean(ra_all)) << ", \"mean_rte_ratio\": " << num(mean(rr_all))
     << ", \"mean_ate_ratio_degenerate\": " << num(mean(ra_d)) << ", \"mean_rte_ratio_degenerate\": "
     << num(mean(rr_d)) << ", \"mean_ate_ratio_constrained\": " << num(mean(ra_c))
     << ", \"mean_rte_ratio_constrained\": " << num(mean(rr_c))
     << ", \"paper_constrained\": {\"ate_ratio\": 1.054, \"rte_ratio\": 1.086}},\n";

  // ---- Table 3
  md << "\n### Table 3 — ablation on the degenerate set (ATE [m] / RTE [m/m], mean over seeds)\n\n";
  md << "| scene | fixed ATE | fixed RTE | alpha ATE | alpha RTE | gamma ATE | gamma RTE | full ATE | full RTE |\n";
  md << "|---|---|---|---|---|---|---|---|---|\n";
  const std::vector<std::string> abl{"fixed", "alpha", "gamma", "full"};
  std::map<std::string, std::vector<double>> abl_ate, abl_rte;
  js << "  \"ablation\": {\"scenes\": [\n";
  for (std::size_t si = 0; si < degen.size(); ++si) {
    const auto& s = degen[si];
    md << "| " << s;
    js << "    {\"scene\": " << json_string(s);
    for (const auto& l : abl) {
      const Agg g = R.agg(s, l);
      md << " | " << sig3(g.ate) << mark(g) << " | " << sig3(g.rte);
      js << ", \"" << l << "\": {\"ate_m\": " << num(g.ate) << ", \"rte_m_per_m\": " << num(g.rte) << "}";
      abl_ate[l].push_back(g.ate);
      abl_rte[l].push_back(g.rte);
    }
    md << " |\n";
    js << "}" << (si + 1 < degen.size() ? ",\n" : "\n");
  }
  js << "  ], \"mean\": {";
  md << "| **mean**";
  for (std::size_t li = 0; li < abl.size(); ++li) {
    md << " | " << sig3(mean(abl_ate[abl[li]])) << " | " << sig3(mean(abl_rte[abl[li]]));
    js << (li ? ", " : "") << "\"" << abl[li] << "\": {\"ate_m\": " << num(mean(abl_ate[abl[li]]))
       << ", \"rte_m_per_m\": " << num(mean(abl_rte[abl[li]])) << "}";
  }
  md << " |\n";
  md << "| **reduction vs fixed** | | ";
  js << "}, \"reduction_vs_fixed\": {";
  for (std::size_t li = 1; li < abl.size(); ++li) {
    const double ra = 1.0 - mean(abl_ate[abl[li]]) / mean(abl_ate["fixed"]);
    const double rr = 1.0 - mean(abl_rte[abl[li]]) / mean(abl_rte["fixed"]);
    md << " | " << pct(ra) << " | " << pct(rr);
    js << (li > 1 ? ", " : "") << "\"" << abl[li] << "\": {\"ate\": " << num(ra) << ", \"rte\": " << num(rr) << "}";
  }
  md << " |\n| paper, full vs fixed | | | | | | | 86.0 % | 78.5 % |\n";
  js << "}, \"paper_full_reduction\": {\"ate\": 0.860, \"rte\": 0.785}},\n";
  md << "\nReductions are ratios of means: 1 - mean(mode) / mean(fixed) over the degenerate scenes.\n";

  // ---- gamma histograms
  md << "\n### Gamma histograms (`full`, post-start-up scans, all seeds)\n\n";
  md << "Share of scans per gamma_applied bin (gamma = 1 / sphericity under the gate, 1 when the "
        "gate is off); d = weak-subspace dimension.\n\n| scene | scans | d=0 | d=1 | d=2 | gate on | median gamma_raw |";
  for (std::size_t b = 0; b < kGammaEdges.size(); ++b) md << " " << bin_label(b) << " |";
  md << "\n|---|---|---|---|---|---|---|";
  for (std::size_t b = 0; b < kGammaEdges.size(); ++b) md << "---|";
  md << "\n";
  js << "  \"gamma_histogram\": {\"edges\": [";
  for (std::size_t b = 0; b < kGammaEdges.size(); ++b) js << (b ? ", " : "") << num(kGammaEdges[b]);
  js << "], \"scenes\": [\n";
  for (std::size_t si = 0; si < scenes.size(); ++si) {
    const auto& s = scenes[si];
    const GammaSamples g = R.gamma(s);
    const auto ha = histogram(g.applied), hr = histogram(g.raw);
    const double n = std::max<double>(1.0, double(g.applied.size()));
    md << "| " << s << " | " << g.applied.size() << " | " << pct(g.d0 / n) << " | " << pct(g.d1 / n)
       << " | " << pct(g.d2 / n) << " | " << pct(g.gate_on / n) << " | " << sig3(percentile(g.raw, 0.5))
       << " |";
    for (long c : ha) md << " " << pct(c / n) << " |";
    md << "\n";
    js << "    {\"scene\": " << json_string(s) << ", \"scans\": " << g.applied.size() << ", \"d0\": " << g.d0
       << ", \"d1\": " << g.d1 << ", \"d2\": " << g.d2 << ", \"gate_on\": " << g.gate_on
       << ", \"gamma_applied_counts\": [";
    for (std::size_t b = 0; b < ha.size(); ++b) js << (b ? ", " : "") << ha[b];
    js << "], \"gamma_raw_counts\": [";
    for (std::size_t b = 0; b < hr.size(); ++b) js << (b ? ", " : "") << hr[b];
    js << "], \"gamma_raw_median\": " << num(percentile(g.raw, 0.5)) << "}"
       << (si + 1 < scenes.size() ? ",\n" : "\n");
  }
  js << "  ]},\n";

  // ---- Table 4
  const bool have_eta = contains(scenes, a.eta_scene);
  md << "\n### Table 4 — eta sensitivity (`full` on " << a.eta_scene << ", mean over seeds)\n\n";
  js << "  \"eta\": {\"scene\": " << json_string(a.eta_scene) << ", \"rows\": [\n";
  if (have_eta) {
    md << "| eta | ATE [m] | RTE [m/m] | RTE max [m/m] |\n|---|---|---|---|\n";
    for (std::size_t i = 0; i < a.etas.size(); ++i) {
      const double e = a.etas[i];
      const Agg g = R.agg(a.eta_scene, e == kDefaultEta ? "full" : "full_eta" + k_label(e));
      md << "| " << k_label(e) << (e == kDefaultEta ? " (default)" : "") << " | " << sig3(g.ate)
         << mark(g) << " | " << sig3(g.rte) << " | " << sig3(g.rte_max) << " |\n";
      js << "    {\"eta\": " << num(e) << ", \"ate_m\": " << num(g.ate) << ", \"rte_m_per_m\": "
         << num(g.rte) << ", \"rte_max_m_per_m\": " << num(g.rte_max) << "}"
         << (i + 1 < a.etas.size() ? ",\n" : "\n");
    }
  } else {
    md << "(scene " << a.eta_scene << " not in this run)\n";
  }
  js << "  ]},\n";

  // ---- Table 4b: an option beyond the paper
  js << "  \"gamma_cap\": {\"gamma_max\": " << num(a.gamma_max) << ", \"rows\": [\n";
  if (a.gamma_max > 0.0) {
    const std::string gl = "full_gmax" + k_label(a.gamma_max);
    md << "\n### Table 4b — `full` with gamma_applied capped at " << k_label(a.gamma_max)
       << " (option `gamma_max`, beyond the paper; default off), ATE [m], mean over seeds\n\n";
    md << "| scene | fixed | full | full, gamma <= " << k_label(a.gamma_max) << " |\n|---|---|---|---|\n";
    for (std::size_t si = 0; si < scenes.size(); ++si) {
      const auto& sc = scenes[si];
      const Agg fx = R.agg(sc, "fixed"), full = R.agg(sc, "full"), cap = R.agg(sc, gl);
      md << "| " << sc << " | " << sig3(fx.ate) << mark(fx) << " | " << sig3(full.ate) << mark(full)
         << " | " << sig3(cap.ate) << mark(cap) << " |\n";
      js << "    {\"scene\": " << json_string(sc) << ", \"fixed_ate_m\": " << num(fx.ate)
         << ", \"full_ate_m\": " << num(full.ate) << ", \"capped_ate_m\": " << num(cap.ate)
         << ", \"capped_rte_m_per_m\": " << num(cap.rte) << "}" << (si + 1 < scenes.size() ? ",\n" : "\n");
    }
  }
  js << "  ]},\n";

  // ---- Table 4c: the LOS-noise correction, beyond the paper
  js << "  \"los_correction\": {\"sigma_el_deg\": " << num(a.los_sigma_el_deg) << ", \"sigma_az_deg\": "
     << num(a.los_sigma_az_deg) << ", \"rows\": [\n";
  if (a.los_sigma_el_deg > 0.0 || a.los_sigma_az_deg > 0.0) {
    md << "\n### Table 4c — errors-in-variables Doppler correction for LOS angle noise (options "
          "`doppler_los_sigma_el_rad` / `_az_rad` = "
       << k_label(a.los_sigma_el_deg) << " / " << k_label(a.los_sigma_az_deg)
       << " deg, beyond the paper; default off), ATE [m], mean over seeds\n\n";
    option_rows(md, js, R, scenes,
                {{"lio", "lio", ""}, {"fixed", "fixed", "fixed_ate_m"}, {"fixed, corrected", "fixed_eiv", "fixed_corrected_ate_m"},
                 {"full", "full", "full_ate_m"}, {"full, corrected", "full_eiv", "full_corrected_ate_m"}},
                {{"corrected full / lio", "full_eiv", "lio"}}, "full_eiv", "full_corrected_rte_m_per_m");
  }
  js << "  ]},\n";

  // ---- Table 4d: the plane association's curvature gate, beyond DESIGN.md 5.7
  js << "  \"plane_curvature_gate\": {\"max_plane_curvature\": " << num(a.plane_curvature) << ", \"rows\": [\n";
  if (a.plane_curvature > 0.0) {
    md << "\n### Table 4d — plane association with the curvature gate (option `map_max_plane_curvature` = "
       << k_label(a.plane_curvature)
       << ", beyond DESIGN.md 5.7; default off), ATE [m], mean over seeds\n\n";
    option_rows(md, js, R, scenes,
                {{"lio", "lio", "lio_ate_m"}, {"lio, gated", "lio_curv", "lio_gated_ate_m"}, {"fixed", "fixed", "fixed_ate_m"},
                 {"fixed, gated", "fixed_curv", "fixed_gated_ate_m"}, {"full", "full", "full_ate_m"},
                 {"full, gated", "full_curv", "full_gated_ate_m"}},
                {{"gated full / fixed", "full_curv", "fixed_curv"}, {"gated full / lio", "full_curv", "lio_curv"}},
                "full_curv", "full_gated_rte_m_per_m");
  }
  js << "  ]},\n";

  // ---- Table 4e: the per-frame Doppler floor, beyond DESIGN.md section 4
  js << "  \"doppler_frame_floor\": {\"sigma_mps\": " << num(a.doppler_frame_sigma) << ", \"rows\": [\n";
  if (a.doppler_frame_sigma > 0.0) {
    md << "\n### Table 4e — Doppler weights with a per-frame error floor (option `doppler_frame_sigma_mps` = "
       << k_label(a.doppler_frame_sigma)
       << ", beyond DESIGN.md section 4; default off), ATE [m], mean over seeds\n\n";
    option_rows(md, js, R, scenes,
                {{"lio", "lio", ""}, {"fixed", "fixed", ""}, {"fixed, floored", "fixed_floor", "fixed_floored_ate_m"},
                 {"full", "full", ""}, {"full, floored", "full_floor", "full_floored_ate_m"}},
                {{"floored full / floored fixed", "full_floor", "fixed_floor"}, {"floored full / lio", "full_floor", "lio"}},
                "full_floor", "full_floored_rte_m_per_m");
  }
  js << "  ]},\n";

  // ---- Table 4f: Doppler terms marginalised at the nominal w_R, DESIGN.md 5.8's option
  js << "  \"marginalize_doppler_nominal\": {\"rows\": [\n";
  if (a.marginalize_nominal) {
    md << "\n### Table 4f — `full` with its Doppler terms marginalised at the nominal w_R (option "
          "`marginalize_doppler_nominal`, DESIGN.md 5.8; default: at the weights they were solved with), "
          "ATE [m], mean over seeds\n\n";
    option_rows(md, js, R, scenes,
                {{"lio", "lio", ""}, {"fixed", "fixed", "fixed_ate_m"}, {"full", "full", "full_ate_m"},
                 {"full, nominal prior", "full_margnom", "full_nominal_prior_ate_m"}},
                {{"nominal-prior full / fixed", "full_margnom", "fixed"}}, "full_margnom",
                "full_nominal_prior_rte_m_per_m");
  }
  js << "  ]},\n";

  // ---- Table 5
  md << "\n### Table 5 — runtime per stage (`full`, ms per scan, median / p99 over post-start-up scans)\n\n";
  md << "CPU: " << cpu << ", " << hw << " hardware threads; one estimator thread (num_threads 1); 20k raw LiDAR "
        "points per scan; " << a.jobs << " sequence(s) in parallel, each feeding "
        "all its variants from one thread.\n\n";
  md << "| scene | scans | RI-init | reweight | optimisation | mapping | total |\n|---|---|---|---|---|---|---|\n";
  js << "  \"runtime_ms\": {\"cpu\": " << json_string(cpu) << ", \"hardware_threads\": " << hw
     << ", \"solver_threads\": 1, \"scenes\": [\n";
  std::vector<std::string> rt_rows = scenes;
  rt_rows.push_back("");
  for (std::size_t si = 0; si < rt_rows.size(); ++si) {
    const auto& s = rt_rows[si];
    const StageSamples st = R.stages(s);
    auto cell = [&](const std::vector<double>& v) {
      return fixed(percentile(v, 0.5), 2) + " / " + fixed(percentile(v, 0.99), 2);
    };
    md << "| " << (s.empty() ? "**all**" : s) << " | " << st.total.size() << " | " << cell(st.ri_init)
       << " | " << cell(st.reweight) << " | " << cell(st.optimisation) << " | " << cell(st.mapping)
       << " | " << cell(st.total) << " |\n";
    js << "    {\"scene\": " << json_string(s.empty() ? "all" : s) << ", \"scans\": " << st.total.size();
    auto stage_js = [&](const char* name, const std::vector<double>& v) {
      js << ", \"" << name << "\": {\"median\": " << num(percentile(v, 0.5)) << ", \"p99\": "
         << num(percentile(v, 0.99)) << "}";
    };
    stage_js("ri_init", st.ri_init);
    stage_js("reweight", st.reweight);
    stage_js("optimisation", st.optimisation);
    stage_js("mapping", st.mapping);
    stage_js("total", st.total);
    js << "}" << (si + 1 < rt_rows.size() ? ",\n" : "\n");
    if (s.empty()) {
      const double m = percentile(st.total, 0.5), rw = percentile(st.reweight, 0.5);
      // This suite's setting (one thread per estimator, several runs at once); the target's
      // setting (an idle machine, 2 estimator threads) is the Profile section's.
      goals.push_back({"median total per scan, 20k raw points (Table 5's setting; idle 2-thread figure under Profile)",
                       fixed(m, 2) + " ms", "<= 5 ms", m <= 5.0});
      goals.push_back({"median reweighting per scan (Table 5's setting)", fixed(rw, 3) + " ms", "<= 0.2 ms", rw <= 0.2});
    }
  }
  js << "  ]},\n";
  md << "\nThe paper: 47–58 ms total, 41–51 ms optimisation, 0.9–3.0 ms reweighting per scan "
        "(i9-14900HX, Ceres autodiff).\n";

  // ---- Goals
  {
    const double full_red = 1.0 - mean(abl_ate["full"]) / mean(abl_ate["fixed"]);
    const double full_red_r = 1.0 - mean(abl_rte["full"]) / mean(abl_rte["fixed"]);
    if (!degen.empty())
      goals.push_back({"degenerate set: full reduction vs fixed (ATE / RTE)",
                       pct(full_red) + " / " + pct(full_red_r), "paper 86.0 % / 78.5 % (reported, not a goal)",
                       true});
  }
  md << "\n### Goals (reported, not asserted)\n\n| goal | value | target | |\n|---|---|---|---|\n";
  js << "  \"goals\": [\n";
  for (std::size_t i = 0; i < goals.size(); ++i) {
    const auto& g = goals[i];
    const bool info = g.target.find("not a goal") != std::string::npos;
    md << "| " << g.what << " | " << g.value << " | " << g.target << " | "
       << (info ? "—" : met(g.met)) << " |\n";
    js << "    {\"goal\": " << json_string(g.what) << ", \"value\": " << json_string(g.value)
       << ", \"target\": " << json_string(g.target) << ", \"met\": "
       << (info ? "null" : g.met ? "true" : "false") << "}" << (i + 1 < goals.size() ? ",\n" : "\n");
  }
  js << "  ],\n";

  // ---- every run
  js << "  \"runs\": [\n";
  bool first = true;
  for (const auto& t : tasks) {
    if (!t.error.empty()) {
      js << (first ? "" : ",\n") << "    {\"scene\": " << json_string(t.scene) << ", \"seed\": " << t.seed
         << ", \"label\": \"simulation\", \"completed\": false, \"error\": " << json_string(t.error) << "}";
      first = false;
      continue;
    }
    for (const auto& r : t.runs) {
      js << (first ? "" : ",\n");
      first = false;
      js << "    {\"scene\": " << json_string(t.scene) << ", \"seed\": " << t.seed << ", \"label\": "
         << json_string(r.variant.label) << ", \"mode\": " << json_string(estimator::to_string(r.variant.mode))
         << ", \"radar_weight_scale\": " << num(r.variant.k) << ", \"eta\": " << num(r.variant.eta)
         << ", \"completed\": " << (r.completed ? "true" : "false") << ", \"success\": "
         << (r.success ? "true" : "false") << ", \"fail_reason\": " << json_string(r.fail_reason)
         << ", \"error\": " << json_string(r.error) << ", \"scans_expected\": " << r.scans_expected
         << ", \"scans_with_pose\": " << r.scans_with_pose << ", \"scans_lost\": " << r.scans_lost
         << ", \"scans_failed\": " << r.scans_failed << ", \"scans_degraded\": " << r.scans_degraded
         << ", \"path_length_m\": " << num(r.m.path_length_m) << ", \"ate_rmse_m\": "
         << num(r.m.ate_rmse_m) << ", \"ate_max_m\": " << num(r.m.ate_max_m)
         << ", \"rte_rmse_m_per_m\": " << num(r.m.rte_rmse_m_per_m) << ", \"rte_max_m_per_m\": "
         << num(r.m.rte_max_m_per_m) << ", \"return_drift_m\": " << num(r.m.return_drift_m)
         << ", \"ms_total_median\": " << num(r.med.total) << ", \"ms_total_p99\": " << num(r.p99.total)
         << "}";
    }
  }
  js << "\n  ],\n  \"sequences\": [\n";
  for (std::size_t i = 0; i < tasks.size(); ++i) {
    const auto& t = tasks[i];
    js << "    {\"scene\": " << json_string(t.scene) << ", \"seed\": " << t.seed << ", \"duration_s\": "
       << num(t.duration_s) << ", \"scans\": " << t.scans << ", \"variants\": " << t.runs.size()
       << ", \"wall_s\": " << num(t.wall_s) << ", \"simulation_s\": " << num(t.sim_s) << "}"
       << (i + 1 < tasks.size() ? ",\n" : "\n");
  }
  js << "  ]";

  // ---- profile (bench/profile output), if present
  const std::string prof_md = a.out + "/profile/profile.md";
  const std::string prof_js = a.out + "/profile/profile.json";
  if (std::filesystem::exists(prof_md)) {
    std::ifstream f(prof_md);
    md << "\n" << f.rdbuf();
  } else {
    md << "\n### Profile\n\nNot in this run: build with `-DTRAIL_BUILD_BENCH=ON` and run "
          "`trail_bench_profile --out "
       << a.out << "/profile` before the suite to include scaling, memory, allocation and latency "
                   "tables here.\n";
  }
  if (std::filesystem::exists(prof_js)) {
    std::ifstream f(prof_js);
    std::stringstream ss;
    ss << f.rdbuf();
    js << ",\n  \"profile\": " << ss.str();
  }
  js << "\n}\n";

  std::ofstream(a.out + "/suite.md") << md.str();
  std::ofstream(a.out + "/suite.json") << js.str();
}

}  // namespace trail::tools::suite
