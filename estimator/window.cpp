// One odometry window (DESIGN.md section 5, "Per window k"), steps 1-9 in order; steps 2 and
// 5-7 are in radar_step.cpp and joint_solve.cpp, the LiDAR helpers in lidar_step.cpp.
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "estimator/estimator_impl.hpp"
#include "estimator/factors.hpp"
#include "spline/so3.hpp"

namespace trail::estimator {

using namespace detail;

namespace {

/// Fills *out (ImuWindow, estimator_impl.hpp) for [t_a, t_b), keeping its memory.
void collect_imu_window(const std::deque<sensors::ImuSample>& imu, double t_a, double t_b, double imu_gap_s,
                        ImuWindow* out) {
  ImuWindow& w = *out;
  w.samples.clear();
  w.gaps.clear();
  w.gap_total_s = 0.0;
  for (const auto& m : imu)
    if (in_span(m.t, t_a, t_b)) w.samples.push_back(&m);
  const sensors::ImuSample* before = nullptr;
  const sensors::ImuSample* after = nullptr;
  for (const auto& m : imu) {
    if (m.t < t_a) before = &m;
    if (m.t >= t_b) {
      after = &m;
      break;
    }
  }
  std::vector<const sensors::ImuSample*>& seq = w.sequence;
  seq.clear();
  if (before) seq.push_back(before);
  seq.insert(seq.end(), w.samples.begin(), w.samples.end());
  auto add_gap = [&](double g0, double g1, const Vector3d& gyro) {
    const double lo = std::max(g0, t_a), hi = std::min(g1, t_b);
    if (hi <= lo) return;
    w.gap_total_s += hi - lo;
    constexpr double kStep = 0.01;
    for (double t = g0 + kStep; t < g1 - 1e-6; t += kStep)
      if (in_span(t, t_a, t_b)) w.gaps.push_back({t, gyro});
  };
  // The rate across a gap: the mean over the kGapMeanSpan_s before it (see propagate_imu).
  auto rate_before = [&](const sensors::ImuSample* m) {
    // The deque is in time order: m's index is the last sample at or before its time.
    const auto it = std::upper_bound(imu.begin(), imu.end(), m->t,
                                     [](double t, const sensors::ImuSample& s) { return t < s.t; });
    const std::size_t j = std::size_t(it - imu.begin());
    return j > 0 ? imu_mean_before(imu, j - 1, kGapMeanSpan_s).gyro : m->gyro;
  };
  for (std::size_t i = 1; i < seq.size(); ++i)
    if (seq[i]->t - seq[i - 1]->t > imu_gap_s) add_gap(seq[i - 1]->t, seq[i]->t, rate_before(seq[i - 1]));
  const double t_next = after ? after->t : t_b;
  if (!seq.empty() && t_next - seq.back()->t > imu_gap_s) add_gap(seq.back()->t, t_next, rate_before(seq.back()));
}

/// DESIGN.md 5 "Degraded input": the mode the window ran in and, when degraded, its status
/// and reason (before any text the window's steps left).
void classify_window(const Options& opt, bool first, bool lidar_on, bool radar_on, ScanDiagnostics* diag) {
  if (first) {
    diag->window_mode = "startup";
  } else if (lidar_on && radar_on) {
    diag->window_mode = to_string(opt.mode);
  } else if (lidar_on) {
    diag->window_mode = "lio";
    if (opt.mode != Mode::kLio) {
      diag->status = "degraded_lio";
      prepend_message(&diag->message, "fewer than " + std::to_string(opt.min_radar_inliers) + " radar inliers");
    }
  } else if (radar_on) {
    diag->window_mode = "rio";
    if (opt.mode != Mode::kRio) {
      diag->status = "degraded_rio";
      prepend_message(&diag->message, "fewer than " + std::to_string(opt.min_plane_matches) + " plane matches");
    }
  } else {
    diag->window_mode = "imu";
    diag->status = "imu_only";
    prepend_message(&diag->message, "no radar inliers and no plane matches: IMU + prior only");
  }
}

}  // namespace

solver::SolverResult Estimator::Impl::solve(solver::Problem& P, int iterations,
                                            std::int64_t scan_id, const std::string& stage) {
  solver::SolverOptions so = solver_options(opt, iterations);
  so.log_iterations = profile;
  // The joint solve's final evaluation serves the marginalisation (no second evaluation).
  so.final_jacobians = stage != "ri_init";
  // Only the window's control points move: keep their relative-rotation cache current.
  const std::size_t cache_lo = std::size_t(std::max(0, traj->rot.segment(traj_window_t_a).s - 4));
  so.state_changed = [this, cache_lo] { traj->rot.update_cache(cache_lo, traj->size()); };
  so.use_caller_arena = true;  // the window runs its solves inside `workers`
  solver.set_options(so);
  solver::SolverResult r;
  workers.execute([&] { r = solver.solve(P); });
  if (profile) {
    for (const auto& it : r.iterations_log) {
      IterationRecord rec;
      rec.scan_id = scan_id;
      rec.stage = stage;
      rec.iteration = it.iteration;
      rec.cost = it.cost;
      rec.step_norm = it.step_norm;
      rec.damping = it.damping;
      rec.residuals = int(P.num_residuals());
      rec.ms_evaluate = it.evaluate_ms;
      rec.ms_assemble = it.assemble_ms;
      rec.ms_factorise = it.factorize_ms;
      rec.ms_solve = it.solve_ms;
      rec.ms_update = it.update_ms;
      iteration_log.push_back(rec);
    }
  }
  return r;
}

void Estimator::Impl::rebind_prior() {
  if (prior.empty()) return;
  std::vector<double*>& data = extend_scratch.prior_data;
  data.clear();
  for (const auto& tag : prior_tags) {
    switch (tag.kind) {
      case BlockTag::kRot: data.push_back(traj->rot.cp(tag.index).data()); break;
      case BlockTag::kPos: data.push_back(traj->pos.cp(tag.index).data()); break;
      case BlockTag::kBg: data.push_back(bg_prev.data()); break;
      case BlockTag::kBa: data.push_back(ba_prev.data()); break;
    }
  }
  prior.rebind(data);
}

void Estimator::Impl::extend_spline(double t_a, double t_b) {
  // New control points from the IMU integrated from the previous window's end state
  // (DESIGN.md 5, time), control point i sitting at t_{i-1}. Control points that no residual
  // of earlier windows touched (those beyond the last data segment + 3, e.g. c_{s+3} when
  // t_a falls on a knot) still hold an old extrapolation: they are re-initialised too,
  // otherwise the first segments of the window mix two inconsistent propagations.
  NavState x0;
  x0.R = traj->rot.rotation(t_a);
  x0.p = traj->pos.position(t_a);
  x0.v = traj->pos.velocity(t_a);
  const double t_last_data = std::max(traj->t_min(), t_a - 1e-9);
  std::size_t first_free = std::size_t(traj->rot.segment(t_last_data).s + 4);
  // Never move a control point the prior holds (its linearisation point would no longer
  // match): with t_b a hair past a knot, a sample at t_b - 0 touches one more point.
  for (const auto& tag : prior_tags)
    if (tag.kind == BlockTag::kRot || tag.kind == BlockTag::kPos)
      first_free = std::max(first_free, std::size_t(tag.index) + 1);
  std::size_t n_needed = traj->size();
  while (traj->t0() + (double(n_needed) - 3.0) * traj->dt() <= t_b) ++n_needed;
  std::vector<double>& times = extend_scratch.times;
  times.clear();
  for (std::size_t i = first_free; i < n_needed; ++i)
    times.push_back(std::max(t_a, traj->t0() + (double(i) - 1.0) * traj->dt()));
  std::vector<NavState>& xs = extend_scratch.states;
  propagate_imu(imu, t_a, x0, bg, ba, g_W, times, opt.imu_gap_s, &xs);
  new_cp_lo = first_free;
  new_cp_R.clear();
  new_cp_p.clear();
  for (std::size_t k = 0; k < xs.size(); ++k) {
    const std::size_t i = first_free + k;
    const Matrix3d R = so3::orthonormalize(xs[k].R);
    new_cp_R.push_back(R);
    new_cp_p.push_back(xs[k].p);
    if (i < traj->size()) {
      traj->rot.cp(i) = R;
      traj->pos.cp(i) = xs[k].p;
    } else {
      traj->push_back(R, xs[k].p);
    }
  }
}

// The residuals every solve of a window shares (DESIGN.md 5 steps 3 and 7): IMU, the IMU
// gaps' motion prior, Doppler (scaled per detection by doppler_scale, or nominal), the weak
// priors of new control points, the start-up anchors and the marginalisation prior with the
// bias random walk. The window's biases are b_k; the previous window's are b_{k-1}.
void Estimator::Impl::add_base_residuals(solver::Problem& P, const WindowInputs& w,
                                         const std::vector<double>* doppler_scale) {
  const solver::BlockId id_bg = P.add_vector_block(&bg);
  const solver::BlockId id_ba = P.add_vector_block(&ba);
  BlockList rot, all;  // block lists, refilled per residual
  // Held readings (screen_imu) count as an IMU gap's: the gyro's held rate at the gap's
  // sigma, the motion prior in place of the accelerometer, and the bridge's vertical velocity
  // prior (update_bridge) from kBridgeVelocityDelay_s into the bridge on.
  const double w_gap_gyro = 1.0 / (opt.imu_gap_gyro_sigma * opt.imu_gap_gyro_sigma);
  const double w_gap_acc = 1.0 / (opt.imu_gap_accel_sigma * opt.imu_gap_accel_sigma);
  const double w_gap_vz =
      opt.imu_gap_velocity_sigma > 0.0 ? 1.0 / (opt.imu_gap_velocity_sigma * opt.imu_gap_velocity_sigma) : 0.0;
  auto add_vertical_prior = [&](double t) {
    if (!bridge_open || t < bridge_t0 + kBridgeVelocityDelay_s) return;
    P.add_residual(make_vertical_velocity_prior_factor(*traj, t, bridge_vz, &P.arena()), all.data(), all.size(),
                   solver::ResidualWeight(w_gap_vz));
  };
  const bool any_held = w.held.size() == w.imu.size();
  for (std::size_t i = 0; i < w.imu.size(); ++i) {
    const sensors::ImuSample* m = w.imu[i];
    const std::uint8_t h = any_held ? w.held[i] : 0;
    const int s = traj->rot.segment(m->t).s;
    spline_blocks(P, *traj, s, false, &rot);
    rot.push_back(id_bg);
    P.add_residual(make_gyro_factor(*traj, m->t, m->gyro, &bg, &P.arena()), rot.data(), rot.size(),
                   solver::ResidualWeight((h & kGyroHeld) ? w_gap_gyro : weights.gyro));
    spline_blocks(P, *traj, s, true, &all);
    if (h & kAccelHeld) {
      P.add_residual(make_accel_smoothness_factor(*traj, m->t, &P.arena()), all.data(), all.size(),
                     solver::ResidualWeight(w_gap_acc));
      add_vertical_prior(m->t);
      continue;
    }
    all.push_back(id_ba);
    P.add_residual(make_accel_factor(*traj, m->t, m->acc, g_W, &ba, &P.arena()), all.data(), all.size(),
                   solver::ResidualWeight(weights.accel));
  }
  for (const GapSample& gs : w.gaps) {
    const int s = traj->rot.segment(gs.t).s;
    spline_blocks(P, *traj, s, false, &rot);
    rot.push_back(id_bg);
    P.add_residual(make_gyro_factor(*traj, gs.t, gs.gyro, &bg, &P.arena()), rot.data(), rot.size(),
                   solver::ResidualWeight(w_gap_gyro));
    spline_blocks(P, *traj, s, true, &all);
    P.add_residual(make_accel_smoothness_factor(*traj, gs.t, &P.arena()), all.data(), all.size(),
                   solver::ResidualWeight(w_gap_acc));
    add_vertical_prior(gs.t);
  }
  if (w.radar_on) {
    const bool eiv = opt.doppler_los_sigma_el_rad > 0.0 || opt.doppler_los_sigma_az_rad > 0.0;
    // Detections of one frame are consecutive in w.dop (same time): one run per frame.
    for (std::size_t f0 = 0, f1 = 0; f0 < w.dop.size(); f0 = f1) {
      while (f1 < w.dop.size() && w.dop[f1].t == w.dop[f0].t) ++f1;
      const double w_d = doppler_detection_weight(weights, opt, int(f1 - f0));
      // Errors in variables: each detection's noise directions (u_begin[j - f0] .. [j - f0 + 1]
      // in u), the frame's information A and what the correction would remove, C.
      double eiv_share = 1.0;
      std::vector<Vector3d>& u = eiv_scratch.u;
      std::vector<std::size_t>& u_begin = eiv_scratch.u_begin;
      if (eiv) {
        u.clear();
        u_begin.assign(1, 0);
        Matrix3d A = Matrix3d::Zero(), C = Matrix3d::Zero();
        for (std::size_t j = f0; j < f1; ++j) {
          const Vector3d& l = w.dop[j].l_R;
          const double wj = w_d * (doppler_scale ? (*doppler_scale)[j] : 1.0);
          A.noalias() += wj * l * l.transpose();
          for (const Vector3d& uj : los_noise_directions(l, opt.doppler_los_sigma_el_rad, opt.doppler_los_sigma_az_rad)) {
            C.noalias() += wj * uj * uj.transpose();
            u.push_back(uj);
          }
          u_begin.push_back(u.size());
        }
        // At most half of the frame's information in any direction may go (see
        // los_correction_share): beyond that the correction would turn the cost indefinite.
        constexpr double kMaxLosCorrection = 0.5;
        eiv_share = los_correction_share(A, C, kMaxLosCorrection);
        if (w.dop[f0].t > eiv_last_frame_t) {  // each frame counted once (the window builds several problems)
          eiv_last_frame_t = w.dop[f0].t;
          ++eiv_frames;
          if (eiv_share < 1.0) ++eiv_frames_capped;
        }
      }
      for (std::size_t j = f0; j < f1; ++j) {
        const int s = traj->rot.segment(w.dop[j].t).s;
        const double sc = doppler_scale ? (*doppler_scale)[j] : 1.0;
        spline_blocks(P, *traj, s, true, &all);
        P.add_residual(make_doppler_factor(*traj, w.dop[j].t, T_I_R, w.dop[j].l_R, w.dop[j].doppler,
                                           &P.arena()),
                       all.data(), all.size(),
                       solver::ResidualWeight(w_d, sc,
                                              solver::Loss::cauchy(opt.doppler_cauchy_scale)));
        if (!eiv) continue;
        // Errors in variables: with l = l_true + delta, E[r^2] = sigma_d^2 + v_R^T Sigma_l v_R
        // at the true state, so sum w (r^2 - v_R^T Sigma_l v_R) is unbiased where sum w r^2
        // shrinks v_R along directions the LOS barely spans (the radar's narrow elevation).
        // Sigma_l = s_el^2 e_el e_el^T + s_az^2 cos^2(el) e_az e_az^T; each term enters as a
        // Doppler factor with LOS s e and zero Doppler (its residual is -s e^T v_R) at a
        // negative weight, so no new Jacobian is needed.
        if (!(eiv_share > 0.0)) continue;
        for (std::size_t k = u_begin[j - f0]; k < u_begin[j - f0 + 1]; ++k)
          P.add_residual(make_doppler_factor(*traj, w.dop[j].t, T_I_R, u[k], 0.0, &P.arena()), all.data(), all.size(),
                         solver::ResidualWeight(w_d, -sc * eiv_share));
      }
    }
  }
  // A control point touched only near the end of its support (e.g. c_{s+3} by a sample a
  // hair after a knot, basis weight ~u^3) is nearly unconstrained; the weak prior to its
  // IMU-propagated value keeps it where the propagation put it instead of letting the solve
  // move it freely along the near-null direction. It enters the prior once, when the point
  // is marginalised or handed on.
  {
    const double w_r = 1.0 / (opt.new_cp_sigma_rot_rad * opt.new_cp_sigma_rot_rad);
    const double w_p = 1.0 / (opt.new_cp_sigma_pos_m * opt.new_cp_sigma_pos_m);
    for (std::size_t k = 0; k < new_cp_R.size(); ++k) {
      const std::size_t i = new_cp_lo + k;
      const solver::BlockId id_r = P.find_block(traj->rot.cp(i).data());
      const solver::BlockId id_p = P.find_block(traj->pos.cp(i).data());
      if (id_r >= 0)
        P.add_residual(make_rotation_prior_factor(&traj->rot.cp(i), new_cp_R[k], &P.arena()), {id_r},
                       solver::ResidualWeight(w_r));
      if (id_p >= 0)
        P.add_residual(make_bias_prior_factor(&traj->pos.cp(i), new_cp_p[k], &P.arena()), {id_p},
                       solver::ResidualWeight(w_p));
    }
  }
  const double T_k = std::max(w.t_b - w.t_a, 1e-3);
  if (w.first || need_reanchor || reanchor_position) {
    const int s0 = traj->rot.segment(w.t_a).s;
    const double w_anchor = 1.0 / (opt.anchor_sigma * opt.anchor_sigma);
    const Vector3d p0 = w.first ? Vector3d::Zero() : traj->pos.position(w.t_a);
    const Matrix3d R_ref = w.first ? anchor_R0_ : traj->rot.rotation(w.t_a);
    P.add_residual(make_anchor_factor(*traj, w.t_a, p0, R_ref, &P.arena()), spline_blocks(P, *traj, s0, true),
                   solver::ResidualWeight(w.first ? w_anchor : 1e6));
  }
  if (reanchor_position && !w.first && !need_reanchor) {
    // After a velocity reset the prior keeps the rotation and b_g only (reset_velocity_to_radar).
    P.add_residual(make_bias_prior_factor(&ba, ba, &P.arena()), {id_ba},
                   solver::ResidualWeight(1.0 / std::pow(opt.accel_bias_prior_sigma, 2)));
  }
  if (w.first || need_reanchor) {
    const Vector3d bg0 = w.first ? bias_init_g_ : bg;
    const Vector3d ba0 = w.first ? Vector3d::Zero() : ba;
    const double sigma_bg0 = w.first ? bias_init_g_sigma_ : opt.gyro_bias_prior_sigma;
    P.add_residual(make_bias_prior_factor(&bg, bg0, &P.arena()), {id_bg},
                   solver::ResidualWeight(1.0 / (sigma_bg0 * sigma_bg0)));
    P.add_residual(make_bias_prior_factor(&ba, ba0, &P.arena()), {id_ba},
                   solver::ResidualWeight(1.0 / std::pow(opt.accel_bias_prior_sigma, 2)));
  }
  if (!w.first && !prior.empty()) {
    prior.add_view_to(P);
    const solver::BlockId id_bgp = P.add_vector_block(&bg_prev);
    const solver::BlockId id_bap = P.add_vector_block(&ba_prev);
    P.add_residual(make_bias_walk_factor(&bg, &bg_prev, &P.arena()), {id_bg, id_bgp},
                   solver::ResidualWeight(1.0 / (weights.gyro_bias_rw_density2 * T_k)));
    P.add_residual(make_bias_walk_factor(&ba, &ba_prev, &P.arena()), {id_ba, id_bap},
                   solver::ResidualWeight(1.0 / (weights.accel_bias_rw_density2 * T_k)));
  }
}

// DESIGN.md 5 step 4: the scan deskewed with the current (RI) spline and expressed at t_b in
// the LiDAR frame, scan-only normals on a voxel subsample, N = sum n n^T and its weak
// subspace. Only the normals' support points are deskewed.
frontend::Degeneracy Estimator::Impl::diagnose_scan(const std::vector<sensors::LidarPoint>& base, double t_a,
                                                    double t_b, double* ms_normals) {
  const Matrix3d R_b = traj->rot.rotation(t_b);
  const Vector3d p_b = traj->pos.position(t_b);
  // Only the normals' support points are deskewed: the uniform stride estimateScanNormals
  // would take of the whole set (an identity stride on this subset).
  const std::size_t n_base = base.size();
  const std::size_t n_sup = frontend::capCount(n_base, std::size_t(opt.max_normal_support));
  std::vector<Eigen::Vector3f>& p_Lb = normal_support_L;
  p_Lb.clear();
  p_Lb.reserve(n_sup);
  PoseTable& ri_poses = deskew_poses;
  ri_poses.reset(*traj, t_a, t_b);
  for (std::size_t i = 0; i < n_sup; ++i) {
    const auto& pt = base[frontend::capIndex(i, n_base, n_sup)];
    const Vector3d x_W = ri_poses.world(pt.t, T_I_L, pt.p_L.cast<double>());
    p_Lb.push_back((T_I_L.R.transpose() * (R_b.transpose() * (x_W - p_b) - T_I_L.t)).cast<float>());
  }
  const auto t_n = Clock::now();
  frontend::NormalOptions no;
  no.sample_voxel_m = opt.normal_voxel_m;
  no.max_samples = std::size_t(opt.max_normal_samples);
  no.max_support_points = std::size_t(opt.max_normal_support);
  const frontend::ScanNormals* normals_ptr = nullptr;
  workers.execute([&] { normals_ptr = &normal_estimator.run(p_Lb, no, workers.threads()); });
  const frontend::ScanNormals& normals = *normals_ptr;
  frontend::DegeneracyOptions dopt;
  dopt.tau = opt.tau;
  dopt.sphericity_floor = opt.sphericity_floor;
  dopt.min_normals = std::size_t(opt.min_normals);
  const frontend::Degeneracy deg = frontend::diagnoseDegeneracy(normals.normals, dopt);
  *ms_normals = ms_since(t_n);
  check_lidar_tilt(normals.normals, R_b);  // an input check, not reweighting time
  return deg;
}

// 8. Marginalisation: every c_i with i < s_b and b_{k-1}, over every residual of the window.
// The kept set is stated positively (c_i, i >= s_b, and b_k); every other block of the
// problem is marginalised, so no block can linger in the prior unidentified.
void Estimator::Impl::marginalise_window(const solver::Problem& last, const solver::Linearization* lin, int s_a,
                                         int s_b, ScanDiagnostics* diag) {
  const auto t_marg = Clock::now();
  const int i_lo = std::max(0, s_a - 4);
  auto classify = [&](const double* d, BlockTag* tag) {
    for (int c = i_lo; c < int(traj->size()); ++c) {
      if (d == traj->rot.cp(c).data()) { *tag = {BlockTag::kRot, c}; return true; }
      if (d == traj->pos.cp(c).data()) { *tag = {BlockTag::kPos, c}; return true; }
    }
    if (d == bg.data()) { *tag = {BlockTag::kBg, 0}; return true; }
    if (d == ba.data()) { *tag = {BlockTag::kBa, 0}; return true; }
    return false;
  };
  std::vector<solver::BlockId>& remove = marginalise_remove;
  remove.clear();
  for (std::size_t id = 0; id < last.num_blocks(); ++id) {
    BlockTag tag{BlockTag::kRot, 0};
    const bool known = classify(last.block_data(solver::BlockId(id)), &tag);
    const bool keep = known && (((tag.kind == BlockTag::kRot || tag.kind == BlockTag::kPos) &&
                                 tag.index >= s_b) ||
                                tag.kind == BlockTag::kBg || tag.kind == BlockTag::kBa);
    if (!keep) remove.push_back(solver::BlockId(id));
  }
  solver::MarginalizationResult mr;
  // `last` holds `prior` by reference: run() reads the problem before it writes the prior.
  marginalizer.run(last, remove, {}, &mr, lin, &prior);
  prior_tags.clear();
  double pos_trace = 0.0;
  for (std::size_t i = 0; i < prior.blocks().size(); ++i) {
    BlockTag tag{BlockTag::kRot, 0};
    classify(prior.blocks()[i].data, &tag);  // kept blocks are known by construction
    if (tag.kind == BlockTag::kPos) pos_trace += prior.information_trace(int(i));
    prior_tags.push_back(tag);
  }
  diag->prior_pos_info_trace = pos_trace;
  need_reanchor = prior.empty();
  reanchor_position = false;
  if (!mr.ok) {
    notes.push_back("window " + std::to_string(diag->scan_id) + ": marginalisation failed: " +
                    mr.message);
  }
  diag->ms_marginalisation = ms_since(t_marg);
}

ScanResult Estimator::Impl::finish_window(double t_a, double t_b, bool first, bool ok, const std::string& gate_note,
                                          double imu_gap_total_s, Clock::time_point t_start,
                                          ScanDiagnostics* diag) {
  ScanResult res;
  res.has_pose = true;
  res.t = t_b;
  res.T_W_I.R = traj->rot.rotation(t_b);
  res.T_W_I.t = traj->pos.position(t_b);
  res.v_W = traj->pos.velocity(t_b);
  res.b_g = bg;
  res.b_a = ba;
  if (!ok || !res.T_W_I.t.allFinite()) {
    diag->status = "failed";
    ++counters.scans_failed;
    velocity_prior_ok = false;
  } else {
    velocity_prior_ok = true;
  }
  // A window much longer than the scan period bridges a sensor gap (a LiDAR dropout, say).
  if (!first && t_b - t_a > opt.gap_warn_s) {
    char buf[96];
    std::snprintf(buf, sizeof buf, "window spans %.2f s: input gap bridged", t_b - t_a);
    prepend_message(&diag->message, buf);
  }
  if (!gate_note.empty()) prepend_message(&diag->message, gate_note);
  if (imu_gap_total_s > 0.0) {
    char buf[112];
    std::snprintf(buf, sizeof buf, "IMU gap of %.3f s in this window: bridged by a motion prior",
                  imu_gap_total_s);
    prepend_message(&diag->message, buf);
  }
  ++counters.scans_processed;
  t_prev_end = t_b;
  prune(t_b - 0.5);
  diag->ms_total = ms_since(t_start);
  res.diag = *diag;
  return res;
}

ScanResult Estimator::Impl::run_window(double t_a, double t_b, const sensors::LidarScan* scan,
                                       bool first, ScanDiagnostics diag) {
  const auto t_start = Clock::now();
  diag.t = t_b;
  diag.radar_dropped_late = pending_dropped_late;
  pending_dropped_late = 0;
  const frontend::Mode wmode = weighting_mode(opt.mode);
  const bool use_radar_mode = opt.mode != Mode::kLio;

  // 1. Extend both splines to cover t_b.
  if (!first) {
    bg_prev = bg;
    ba_prev = ba;
  }
  imu_held.clear();
  if (!first) screen_imu(t_a, t_b, &diag);
  extend_spline(t_a, t_b);
  traj_window_t_a = t_a;
  traj->rot.update_cache(std::size_t(std::max(0, traj->rot.segment(t_a).s - 4)), traj->size());
  rebind_prior();
  const int s_b = traj->rot.segment(t_b).s;
  const int s_a = traj->rot.segment(t_a).s;

  // Window data, half-open [t_a, t_b).
  const ImuWindow& iw = imu_window;
  collect_imu_window(imu, t_a, t_b, opt.imu_gap_s, &imu_window);
  const std::vector<const sensors::ImuSample*>& imu_w = iw.samples;
  const std::vector<GapSample>& gap_samples = iw.gaps;

  std::vector<sensors::RadarFrame>& frames = radar_scratch.frames;
  frames.clear();
  while (!radar.empty() && radar.front().t < t_b) {
    if (radar.front().t >= t_a) frames.push_back(std::move(radar.front()));
    radar.pop_front();
  }
  diag.radar_frames = int(frames.size());

  // 2. Radar outlier filter.
  std::string gate_note;
  const std::vector<DopplerObs>& dop = filter_radar(frames, &diag, &gate_note);
  const bool radar_on = use_radar_mode && int(dop.size()) >= opt.min_radar_inliers;
  // The radar re-acquired far from the estimate's velocity: the window starts again from it.
  const bool velocity_reset = !first && radar_on && reset_velocity_to_radar(t_a, &diag);

  const WindowInputs inputs{t_a, t_b, first, imu_w, imu_held, gap_samples, dop, radar_on};
  update_bridge(inputs, first || velocity_reset);

  // LiDAR preprocessing (crop to the window's half-open span, voxel filter) needs no spline,
  // so it runs on a worker while RI initialisation solves.
  WindowLidar& L = window_lidar;
  L.clear();
  L.possible = scan && !first && !map.empty() && opt.mode != Mode::kRio;
  const std::vector<sensors::LidarPoint>* base_ptr = nullptr;
  auto preprocess_scan = [&] {
    if (scan) base_ptr = &preprocess(*scan, t_a, t_b, &diag);
  };

  // 3. RI initialisation: IMU + Doppler (nominal w_R) + prior.
  const auto t_ri = Clock::now();
  bool ok = true;
  solver::SolverResult ri_result;
  workers.run_pair(preprocess_scan, [&] {
    const auto t_solve = Clock::now();  // with one thread the preprocessing ran first
    solver::Problem& P = problems[kWindowProblem];
    P.clear();
    add_base_residuals(P, inputs, nullptr);
    ri_result = solve(P, first ? opt.ri_max_iterations + 4 : opt.ri_max_iterations, diag.scan_id, "ri_init");
    diag.ms_ri_init = ms_since(t_solve);
  });
  // Preprocessing time that RI initialisation did not hide is optimisation time below (the
  // paper's accounting puts LiDAR preprocessing there).
  const double ms_prep_extra = ms_since(t_ri) - diag.ms_ri_init;
  diag.iterations += ri_result.iterations;
  diag.final_cost = ri_result.final_cost;
  if (!ri_result.usable()) {
    ok = false;
    diag.message = std::string("RI initialisation: ") + ri_result.message;
  }

  // 4. Degeneracy diagnosis on the scan deskewed with the RI spline, at t_b, LiDAR frame.
  // LiDAR preprocessing is optimisation time (the paper's accounting); the normals, the
  // diagnosis and the weights are reweighting time.
  const auto t_pre = Clock::now();
  double ms_rw_normals = 0.0;
  frontend::Degeneracy deg;
  // The first association needs only the RI spline and the residual points: it follows the
  // residual selection on the worker, beside the normals (the thread done first helps with
  // its parallel loop).
  auto select_and_associate = [&] {
    // Residual selection needs only the preprocessed scan: it runs beside the normals.
    if (scan) select_residual_points(*base_ptr, &L, &diag);
    if (!L.possible) return;
    const auto t_as = Clock::now();
    place_residual_points(t_a, t_b, &L);
    map.associate(L.x_W, &L.assoc, &L.assoc_scratch, workers.threads(), lidar_viewpoint(t_b));
    L.x_assoc = L.x_W;
    diag.ms_association += ms_since(t_as);
  };
  workers.run_pair(select_and_associate, [&] {
    if (!scan) return;
    const std::vector<sensors::LidarPoint>& base = *base_ptr;
    diag.lidar_dropped_overlap +=
        int(preprocessor.stats().outside_time + preprocessor.stats().non_finite);
    diag.lidar_points = int(base.size());
    deg = diagnose_scan(base, t_a, t_b, &ms_rw_normals);
    diag.normals = int(deg.num_normals);
  });
  if (tilt_check.ready()) conclude_lidar_tilt();
  diag.d = deg.d;
  last_window_no_horizontal = deg.d == 2 || !deg.valid;
  for (int i = 0; i < 3; ++i) diag.lambda[i] = deg.lambda(i);
  diag.sphericity = deg.sphericity;

  // 5-6. LOS coverage and weights, computed once after RI initialisation.
  const auto t_w = Clock::now();
  const std::vector<double>& dscale = doppler_scales(deg, dop, wmode, &diag);
  const double ms_pre_all = ms_since(t_pre);
  diag.ms_reweight = ms_rw_normals + ms_since(t_w);
  warn_gamma_ceiling(diag);  // bookkeeping, not reweighting time

  // 7. Joint solve with plane re-association.
  const auto t_opt = Clock::now();
  JointSolve js = joint_solve(inputs, dscale, &L, &diag);
  if (!js.ok) ok = false;
  solver::Problem* last = js.last;
  const int matches = js.matches;
  diag.plane_matches = matches;
  const bool lidar_on = matches > 0;
  classify_window(opt, first, lidar_on, radar_on, &diag);
  track_fit(first, L.possible, diag);
  // A checkpoint for reset_velocity_to_radar: every sensor the window could use fitted, the
  // radar with at least 3 in 4 detections inside the gate (on the six scenes and the real
  // recording 99.5 % of windows keep more; an IMU fault's first window thins the gate), and
  // no reset (whose window still carries the fault's IMU samples).
  const bool fused = diag.status == "ok" || (!L.possible && radar_on);
  if (ok && fused && !velocity_reset && (!use_radar_mode || 4 * diag.radar_inliers >= 3 * diag.radar_points))
    checkpoint = {true, t_b, traj->pos.position(t_b), traj->pos.velocity(t_b)};

  if (scan) {
    note_lidar_point_times(*scan, t_a, t_b, &diag);
    note_lidar_point_ranges(*scan, &diag);
  }

  // With marginalize_doppler_nominal the prior sees the Doppler terms at the nominal w_R
  // (DESIGN.md 5.8's option): the same residuals at the solved state, scale 1. Only a
  // window whose weights were adapted needs the second problem.
  const solver::Linearization* lin = solver.final_linearization();
  if (opt.marginalize_doppler_nominal && radar_on &&
      std::any_of(dscale.begin(), dscale.end(), [](double v) { return v != 1.0; })) {
    solver::Problem& Pn = problems[kNominalProblem];
    Pn.clear();
    add_base_residuals(Pn, inputs, nullptr);
    add_plane_residuals(Pn, L.points, L.assoc, L.good_solved);
    last = &Pn;
    lin = nullptr;  // evaluated by the marginalisation itself
  }

  // 8. Marginalisation (marginalise_window). The map update (step 9) needs only the solved
  // spline: it runs beside the marginalisation.
  auto marginalise = [&] { marginalise_window(*last, lin, s_a, s_b, &diag); };

  // 9. Map update with the deskewed scan; then emit the pose at t_b.
  auto update_map = [&] {
    const auto t_map = Clock::now();
    if (scan && ok && (first || lidar_on || map.empty() || deg.valid)) insert_scan_into_map(*base_ptr, t_a, t_b);
    diag.ms_mapping = ms_since(t_map);
  };
  const double ms_before_marg = ms_since(t_opt);
  workers.run_pair(update_map, marginalise);
  diag.ms_optimisation = ms_before_marg + diag.ms_marginalisation + (ms_pre_all - diag.ms_reweight) + ms_prep_extra;

  if (!first && ok && !dop.empty()) check_time_offset(dop, t_b);
  if (!first && ok && opt.mode != Mode::kRio) check_lidar_time_offset(L, imu_w, t_a, t_b);
  return finish_window(t_a, t_b, first, ok, gate_note, iw.gap_total_s, t_start, &diag);
}

}  // namespace trail::estimator
