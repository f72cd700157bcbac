// Window steps 5-7 (DESIGN.md section 5): the Doppler weights from the diagnosis, and the
// joint solve with plane re-association. The LiDAR helpers are in lidar_step.cpp.
#include <algorithm>
#include <bitset>
#include <cmath>
#include <cstdio>

#include "estimator/estimator_impl.hpp"

namespace trail::estimator {

using namespace detail;

const std::vector<double>& Estimator::Impl::doppler_scales(const frontend::Degeneracy& deg,
                                                           const std::vector<DopplerObs>& dop, frontend::Mode wmode,
                                                           ScanDiagnostics* diag) {
  std::vector<Eigen::Vector3d>& los = weights_scratch.los;
  los.clear();
  for (const auto& o : dop) los.push_back(o.l_R);
  frontend::WeightOptions wo;
  wo.eta = opt.eta;
  wo.max_cond_M = opt.cond_max;
  wo.gamma_max = opt.gamma_max;
  frontend::RadarWeights& rw = weights_scratch.weights;
  frontend::computeRadarWeights(deg, R_L_R, los, wo, &rw);
  std::vector<double>& dscale = weights_scratch.scale;
  dscale.assign(dop.size(), 1.0);
  for (std::size_t j = 0; j < dop.size(); ++j) dscale[j] = rw.scale(wmode, j);
  diag->gamma_raw = deg.valid ? rw.gamma_raw : 1.0;
  diag->gamma_applied = (wmode == frontend::Mode::gamma || wmode == frontend::Mode::full) ? rw.gamma_applied : 1.0;
  diag->coverage_ok = rw.coverage_ok;
  diag->cond_M = rw.cond_M;
  if (wmode == frontend::Mode::alpha || wmode == frontend::Mode::full) {
    diag->alpha_min = rw.alpha_min;
    diag->alpha_mean = rw.alpha_mean;
    diag->alpha_max = rw.alpha_max;
  }
  return dscale;
}

void Estimator::Impl::warn_gamma_ceiling(const ScanDiagnostics& diag) {
  // Near the ceiling: S within 2x of its floor (a flat ground's S wanders just above it).
  const double ceiling = 1.0 / opt.sphericity_floor;
  gamma_ceiling_windows = diag.gamma_applied >= 0.5 * ceiling ? gamma_ceiling_windows + 1 : 0;
  if (gamma_ceiling_warned || gamma_ceiling_windows < kGammaCeilingWindows) return;
  gamma_ceiling_warned = true;
  char buf[512];  // the text is ~330 characters
  std::snprintf(buf, sizeof buf,
                "window %lld: gamma applied near its ceiling %.0f (sphericity below 2 x %g) for %d windows: the "
                "scan's plane normals are nearly parallel (flat ground alone?); at this gain a Doppler "
                "term's effective sigma is below 1/%.0f of the nominal one, far finer than radar noise, and "
                "the fitted noise can drift the yaw-rate bias and the yaw (README, airfield); gamma_max "
                "(e.g. 10) caps it",
                static_cast<long long>(diag.scan_id), ceiling, opt.sphericity_floor, gamma_ceiling_windows,
                std::sqrt(0.5 * ceiling));
  notes.push_back(buf);
}

void Estimator::Impl::track_fit(bool first, bool lidar_possible, const ScanDiagnostics& diag) {
  if (first) return;
  const bool lidar_unfit = opt.mode != Mode::kRio && lidar_possible &&
                           diag.lidar_points >= 10 * opt.min_plane_matches && diag.plane_matches < opt.min_plane_matches;
  const bool radar_unfit = opt.mode != Mode::kLio && diag.radar_points >= 4 * opt.min_radar_inliers &&
                           diag.radar_inliers < opt.min_radar_inliers;
  const bool unfit = lidar_unfit || radar_unfit;
  if (unfit) ++counters.scans_unfit;
  unfit_mask = ((unfit_mask << 1) | (unfit ? 1u : 0u)) & ((1u << kUnfitSpan) - 1u);
  unfit_t[std::size_t(unfit_pos)] = diag.t;
  unfit_pos = (unfit_pos + 1) % kUnfitSpan;
  const int unfit_count = int(std::bitset<kUnfitSpan>(unfit_mask).count());
  if (unfit_warned) {
    // A whole span fit again (after velocity resets, say): said once, and a later divergence
    // is warned again.
    if (unfit_mask != 0) return;
    unfit_warned = false;
    char buf[240];
    std::snprintf(buf, sizeof buf,
                  "ok: the estimate fits the measurements again: the %d windows from t = %.2f s kept their data "
                  "(%lld velocity reset(s) so far)",
                  kUnfitSpan, unfit_t[std::size_t(unfit_pos)], static_cast<long long>(counters.velocity_resets));
    notes.push_back(buf);
    return;
  }
  if (unfit_count < kUnfitWindows) return;
  unfit_warned = true;
  // The oldest unfit window of the span: bit i is i windows back.
  int back = kUnfitSpan - 1;
  while (back > 0 && !(unfit_mask & (1u << back))) --back;
  const double t0 = unfit_t[std::size_t((unfit_pos - 1 - back + 2 * kUnfitSpan) % kUnfitSpan)];
  char buf[600];
  std::snprintf(buf, sizeof buf,
                "warning: the estimate no longer fits the measurements: %d of the last %d windows (from t = %.2f "
                "s) kept (nearly) none of the data they had (now: LiDAR %d points, %d plane matches; radar %d "
                "detections, %d inliers): it has most likely diverged (an IMU fault, a wrong calibration or "
                "option), and its poses from there on, and the input checks' verdicts, are not to be trusted",
                unfit_count, kUnfitSpan, t0, diag.lidar_points, diag.plane_matches,
                diag.radar_points, diag.radar_inliers);
  notes.push_back(buf);
}

// 7. Joint solve: IMU + Doppler + point-to-plane + bias + prior. Re-association after a
// round moves only the points whose world position moved more than reassociation_move_m
// since they were last associated: the others keep their plane. A round whose matches all
// stay the same would solve the previous round's problem again, so the loop ends there.
Estimator::Impl::JointSolve Estimator::Impl::joint_solve(const WindowInputs& in, const std::vector<double>& dscale,
                                                         WindowLidar* L, ScanDiagnostics* diag) {
  JointSolve out;
  // Working lists kept in *L across windows (their memory is reused).
  std::vector<std::size_t>& good = L->good;
  std::vector<std::size_t>& good_prev = L->good_prev;
  std::vector<std::size_t>& moved = L->moved;
  std::vector<Eigen::Vector3d>& x_moved = L->x_moved;
  std::vector<std::optional<frontend::PlaneMatch>>& re = L->reassoc;
  good.clear();
  good_prev.clear();
  L->good_solved.clear();
  const double move2 = opt.reassociation_move_m * opt.reassociation_move_m;
  for (int round = 0; round < (L->possible ? opt.association_rounds : 1); ++round) {
    bool changed = round == 0;
    const auto t_as = Clock::now();
    if (L->possible) {
      // Round 0's association ran beside the normals (select_and_associate).
      if (round > 0) {
        place_residual_points(in.t_a, in.t_b, L);
        moved.clear();
        x_moved.clear();
        for (std::size_t i = 0; i < L->x_W.size(); ++i)
          if ((L->x_W[i] - L->x_assoc[i]).squaredNorm() > move2) {
            moved.push_back(i);
            x_moved.push_back(L->x_W[i]);
          }
        const Vector3d view = lidar_viewpoint(in.t_b);
        workers.execute([&] { map.associate(x_moved, &re, &L->assoc_scratch, workers.threads(), view); });
        for (std::size_t k = 0; k < moved.size(); ++k) {
          auto& old = L->assoc[moved[k]];
          const bool same = old.has_value() == re[k].has_value() &&
                            (!old || (old->n_W == re[k]->n_W && old->q_W == re[k]->q_W));
          if (!same) changed = true;
          old = re[k];
          L->x_assoc[moved[k]] = L->x_W[moved[k]];
        }
      }
      good.clear();
      for (std::size_t i = 0; i < L->assoc.size(); ++i) {
        if (!L->assoc[i]) continue;
        const double r = L->assoc[i]->n_W.dot(L->x_W[i] - L->assoc[i]->q_W);
        if (std::abs(r) <= 0.5) good.push_back(i);
      }
      if (good != good_prev) changed = true;
      good_prev = good;
    }
    diag->ms_association += ms_since(t_as);
    if (!changed) break;  // the previous round's problem, already solved
    const int round_matches =
        L->possible && int(good.size()) >= opt.min_plane_matches ? int(good.size()) : 0;
    const bool has_work = round_matches > 0 || in.radar_on || round == 0;
    if (!has_work) break;  // out.last and out.matches stay those of the previous round
    const auto t_js = Clock::now();
    solver::Problem& P = problems[kWindowProblem];
    P.clear();
    add_base_residuals(P, in, &dscale);
    if (round_matches > 0) add_plane_residuals(P, L->points, L->assoc, good);
    const auto r = solve(P, in.first ? 4 : opt.lm_iterations_per_round, diag->scan_id,
                         "joint/" + std::to_string(round));
    diag->ms_joint_solve += ms_since(t_js);
    diag->iterations += r.iterations;
    diag->final_cost = r.final_cost;
    if (!r.usable()) {
      out.ok = false;
      diag->message = std::string("joint solve: ") + r.message;
    }
    out.last = &P;
    out.matches = round_matches;
    if (round_matches > 0)
      L->good_solved = good;
    else
      L->good_solved.clear();
    ++diag->association_rounds;
    if (out.matches == 0) break;  // nothing to re-associate
    if (r.converged() && r.iterations <= 1) break;
  }
  return out;
}

}  // namespace trail::estimator
