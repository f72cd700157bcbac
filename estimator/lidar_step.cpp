// The window's LiDAR side (DESIGN.md section 5): preprocessing, the point-to-plane residual
// candidates and their residuals, the map update (step 9), and the notes on a scan whose
// points the preprocessing could not use.
#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "estimator/estimator_impl.hpp"
#include "estimator/factors.hpp"
#include "spline/so3.hpp"

namespace trail::estimator {

using namespace detail;

const std::vector<sensors::LidarPoint>& Estimator::Impl::preprocess(const sensors::LidarScan& scan, double t_a,
                                                                    double t_b, ScanDiagnostics* diag) {
  const auto t_pp = Clock::now();
  frontend::PreprocessOptions po;
  po.min_range_m = opt.min_range_m;
  po.max_range_m = opt.max_range_m;
  po.voxel_m = opt.map_voxel_m;
  po.t_min = t_a;  // the window's half-open span
  po.t_max = t_b;
  const std::vector<sensors::LidarPoint>& base = preprocessor.run(scan.points, po);
  diag->ms_preprocess = ms_since(t_pp);
  return base;
}

void Estimator::Impl::select_residual_points(const std::vector<sensors::LidarPoint>& base, WindowLidar* L,
                                             ScanDiagnostics* diag) {
  const auto t_rs = Clock::now();
  // One point per residual voxel, then capPoints' uniform stride.
  const std::vector<std::size_t>& sel = residual_selector.select(base, opt.residual_voxel_m);
  const std::size_t n_sel = sel.size();
  const std::size_t n_res = frontend::capCount(n_sel, std::size_t(opt.max_plane_residuals));
  L->points.reserve(n_res);
  for (std::size_t i = 0; i < n_res; ++i) {
    const auto& pt = base[sel[frontend::capIndex(i, n_sel, n_res)]];
    L->points.push_back({pt.t, pt.p_L.cast<double>()});
  }
  // Time order: the residuals of one spline segment become consecutive, which the solver's
  // assembly sums as one run. Sorted on (time, selection index), the order std::stable_sort
  // gives, without the buffer it allocates on every call.
  auto& order = L->time_order;
  order.clear();
  for (std::size_t i = 0; i < L->points.size(); ++i) order.emplace_back(L->points[i].t, i);
  std::sort(order.begin(), order.end());
  auto& sorted = L->points_sorted;
  sorted.clear();
  for (const auto& o : order) sorted.push_back(L->points[o.second]);
  L->points.swap(sorted);
  diag->ms_preprocess += ms_since(t_rs);
}

void Estimator::Impl::insert_scan_into_map(const std::vector<sensors::LidarPoint>& base, double t_a, double t_b) {
  std::vector<Eigen::Vector3d>& pts_W = map_update_W;
  pts_W.clear();
  pts_W.reserve(base.size());
  PoseTable& poses = map_poses;
  poses.reset(*traj, t_a, t_b);
  for (const auto& pt : base) pts_W.push_back(poses.world(pt.t, T_I_L, pt.p_L.cast<double>()));
  map.insert(pts_W, lidar_viewpoint(t_b));
}

Vector3d Estimator::Impl::lidar_viewpoint(double t_b) const {
  return traj->pos.position(t_b) + traj->rot.rotation(t_b) * T_I_L.t;
}

void Estimator::Impl::place_residual_points(double t_a, double t_b, WindowLidar* L) {
  PoseTable& poses = residual_poses;
  poses.reset(*traj, t_a, t_b);
  L->x_W.resize(L->points.size());
  for (std::size_t i = 0; i < L->points.size(); ++i) L->x_W[i] = poses.world(L->points[i].t, T_I_L, L->points[i].p_L);
}

void Estimator::Impl::add_plane_residuals(solver::Problem& P, const std::vector<PlanePoint>& points,
                                           const std::vector<std::optional<frontend::PlaneMatch>>& matches,
                                           const std::vector<std::size_t>& which) {
  int seg_prev = -1;
  BlockList seg_blocks;
  for (std::size_t i : which) {
    const int s = traj->rot.segment(points[i].t).s;
    if (s != seg_prev) {
      spline_blocks(P, *traj, s, true, &seg_blocks);
      seg_prev = s;
    }
    P.add_residual(make_point_plane_factor(*traj, points[i].t, T_I_L, points[i].p_L, matches[i]->n_W,
                                           matches[i]->q_W, &P.arena()),
                   seg_blocks.data(), seg_blocks.size(),
                   solver::ResidualWeight(weights.lidar, 1.0, solver::Loss::huber(opt.lidar_huber_scale)));
  }
}

// A scan whose points mostly carry times outside the window cannot be deskewed or used: the
// usual cause is point times relative to the scan start (a driver's per-point offset) where
// absolute times on the IMU's clock are expected. Said in the window's message, and once in
// the run's notes, instead of only "fewer than N plane matches".
void Estimator::Impl::note_lidar_point_times(const sensors::LidarScan& scan, double t_a, double t_b,
                                             ScanDiagnostics* diag) {
  const std::size_t outside = preprocessor.stats().outside_time;
  if (scan.points.empty() || 2 * outside <= scan.points.size()) return;
  char buf[256];
  std::snprintf(buf, sizeof buf,
                "%zu of %zu LiDAR points have times outside the window [%.3f, %.3f) s and were not used", outside,
                scan.points.size(), t_a, t_b);
  prepend_message(&diag->message, buf);
  if (lidar_time_warned) return;
  lidar_time_warned = true;
  const auto [lo, hi] = std::minmax_element(scan.points.begin(), scan.points.end(),
                                            [](const sensors::LidarPoint& a, const sensors::LidarPoint& b) {
                                              return a.t < b.t;
                                            });
  char note[384];
  std::snprintf(note, sizeof note,
                "warning: scan %lld spans [%.3f, %.3f] s but its point times run from %.6g to %.6g s: point "
                "times must be absolute, on the IMU's clock (relative to the scan start?); the LiDAR goes "
                "unused while this lasts",
                static_cast<long long>(scan.id), scan.t_start, scan.t_end, lo->t, hi->t);
  notes.push_back(note);
}

// Most in-window points outside [min_range_m, max_range_m]: the LiDAR goes unused. Points
// in millimetres (every return "beyond" max_range_m) or a crop that does not fit the sensor
// are the usual causes; said like the point times above.
void Estimator::Impl::note_lidar_point_ranges(const sensors::LidarScan& scan, ScanDiagnostics* diag) {
  const frontend::PreprocessStats& st = preprocessor.stats();
  const std::size_t in_window = scan.points.size() - std::min(scan.points.size(), st.outside_time + st.non_finite);
  if (in_window == 0 || 2 * st.outside_range <= in_window) return;
  char buf[256];
  std::snprintf(buf, sizeof buf, "%zu of %zu LiDAR points lie outside the range crop [%.2f, %.1f] m and were not used",
                st.outside_range, in_window, opt.min_range_m, opt.max_range_m);
  prepend_message(&diag->message, buf);
  if (lidar_range_warned) return;
  lidar_range_warned = true;
  double r_sum = 0.0;
  std::size_t n = 0;
  for (const auto& p : scan.points)
    if (p.p_L.allFinite()) {
      r_sum += double(p.p_L.norm());
      ++n;
    }
  char note[384];
  std::snprintf(note, sizeof note,
                "warning: scan %lld: %zu of %zu LiDAR points lie outside the range crop [%.2f, %.1f] m (mean "
                "range %.4g m): %s",
                static_cast<long long>(scan.id), st.outside_range, in_window, opt.min_range_m, opt.max_range_m,
                n ? r_sum / double(n) : 0.0,
                n && r_sum / double(n) > 10.0 * opt.max_range_m ? "points in millimetres, not metres?"
                                                                   : "check min_range_m / max_range_m for this LiDAR");
  notes.push_back(note);
}

// A wrong roll or pitch in T_I_L passes every other check: the scans register to a map
// built through the same wrong rotation, so the map lies tilted against gravity and each
// window settles a compromise between the LiDAR and the accelerometer (measured, 20 s,
// full: 2 deg costs 1.4-2.2x the ATE, 5 deg 4-6x; building, park). The first scans,
// taken at the standstill or just after it, have their roll and pitch from gravity: there
// the normal of level surfaces, brought to the IMU frame through T_I_L, should be the
// vertical. Per scan those normals are found by a mean shift about the vertical in narrowing
// cones (floors and ceilings alike: the LiDAR may see little floor nearby); the per-axis
// median of the turns that would bring them to the vertical, over kTiltScans scans, is the
// verdict. Measured: right calibration 0.2-0.4 deg on the six scenes (the accelerometer
// bias tilts the still gravity), 2 deg shows as 2.1-2.2; a round tunnel's ceiling is level
// in any roll, so there roll shows at ~60 %. Yaw about the vertical is invisible to it.
void Estimator::Impl::check_lidar_tilt(const std::vector<Vector3d>& normals_L, const Matrix3d& R_b) {
  LidarTiltCheck& c = tilt_check;
  if (c.done) return;
  ++c.scans;
  const Vector3d up_L = T_I_L.R.transpose() * (R_b.transpose() * Vector3d::UnitZ());
  // Level surfaces: at least a twentieth of the scan's normals, and no fewer than kMinLevel.
  constexpr std::size_t kMinLevel = 10;
  const std::size_t min_count = std::max(kMinLevel, normals_L.size() / 20);
  Vector3d g = up_L;
  std::size_t count = 0;
  for (const double cone_deg : {20.0, 10.0, 5.0}) {
    const double cos_cone = std::cos(cone_deg * M_PI / 180.0);
    Vector3d sum = Vector3d::Zero();
    count = 0;
    for (const Vector3d& n : normals_L) {
      const double c_n = n.dot(g);  // floors face up, ceilings down: either is level
      if (std::abs(c_n) >= cos_cone) {
        sum += c_n > 0.0 ? n : Vector3d(-n);
        ++count;
      }
    }
    if (count < min_count) break;
    g = sum.normalized();
  }
  if (count >= min_count) {
    const Vector3d axis = g.cross(up_L);
    const double angle = std::atan2(axis.norm(), g.dot(up_L));
    c.turn_L.push_back(axis.norm() > 0.0 ? Vector3d(axis.normalized() * angle) : Vector3d::Zero());
  }
}

void Estimator::Impl::conclude_lidar_tilt() {
  LidarTiltCheck& c = tilt_check;
  if (c.done) return;
  c.done = true;
  if (c.scans == 0) return;  // no scan diagnosed: nothing to say
  constexpr std::size_t kMinScans = 10;
  char buf[512];
  if (c.turn_L.size() < kMinScans) {
    std::snprintf(buf, sizeof buf,
                  "LiDAR tilt check: no level surfaces in the first %d scans (%zu with them: a twentieth of a "
                  "scan's normals within 20 deg of the IMU's vertical): T_I_L's roll and pitch not checked",
                  c.scans, c.turn_L.size());
    notes.push_back(buf);
    return;
  }
  // Per axis, the median of the scans' turns: a scan's own angle carries its normals' noise
  // in a random direction (on the tunnel's curved ceiling ~2 deg), the median turn does not.
  Vector3d turn;
  std::vector<double> a(c.turn_L.size());
  for (int k = 0; k < 3; ++k) {
    for (std::size_t i = 0; i < a.size(); ++i) a[i] = c.turn_L[i](k);
    turn(k) = upper_median(a);
  }
  const double tilt = turn.norm();
  constexpr double kDeg = 180.0 / M_PI;
  if (tilt >= kTiltWarn) {
    // The rotation that would level them: T_I_L's R times the turn (LiDAR frame).
    const Eigen::Quaterniond q(Matrix3d(T_I_L.R * Eigen::AngleAxisd(turn.norm(), turn.normalized())));
    std::snprintf(buf, sizeof buf,
                  "warning: the level surfaces of the first %zu scans lie %.1f deg off the IMU's vertical (levelled "
                  "by turning the LiDAR %+.1f deg about its x, %+.1f about its y, %+.1f about its z): T_I_L's roll or "
                  "pitch looks wrong by that much, or the robot started on a slope; on level ground T_I_L's "
                  "rotation q_xyzw [%.6f, %.6f, %.6f, %.6f] fits (its yaw unchanged: not observable here)",
                  c.turn_L.size(), tilt * kDeg, turn.x() * kDeg, turn.y() * kDeg, turn.z() * kDeg, q.x(), q.y(),
                  q.z(), q.w());
  } else {
    std::snprintf(buf, sizeof buf,
                  "ok: LiDAR tilt check: the level surfaces lie %.2f deg off the IMU's vertical (per-axis median "
                  "over %zu scans): T_I_L's roll and pitch fit",
                  tilt * kDeg, c.turn_L.size());
  }
  notes.push_back(buf);
}

// A LiDAR whose stamps run late or early against the IMU (a driver stamping on arrival, an
// unsynchronised clock) passes every other check, and the solved spline splits the
// difference between the two clocks. The gyro alone does not: a scan deskewed with the
// gyro's rotation (relative to the scan end, so the spline's own timing drops out) fits its
// planes best when its point times are shifted by the offset. Per scan and lag: the kept
// points deskewed that way on the spline's positions, registered to their planes again (a
// linearised 6-dof step about the scan end: a constant pose error is no timing error), and
// the mean capped residual^2 after it. Summed over kLidarTimeScans scans with motion.
// Measured (20 s, seed 2, full / lio alike): right stamps read -0.1..+0.2 ms on the six
// scenes (seeds 1-3: -0.4..+0.2), the simulator's miscal rig -2.3..-2.9; 10 ms late reads 9,
// 20 reads 17-18, 50 reads 44-49 (seeds 1-3: 34-49: the map, built on the way, carries part
// of the offset), 100 reads 91-98, 50 early reads 48-49 early. Cost: ~0.07 ms per scan for
// the first ~20 s of scans.
void Estimator::Impl::check_lidar_time_offset(const WindowLidar& L,
                                              const std::vector<const sensors::ImuSample*>& imu_w, double t_a,
                                              double t_b) {
  LidarTimeCheck& c = lidar_time_check;
  if (c.done) return;
  const int lags = int(std::lround(2.0 * kLidarLagRange / kLidarLagStep)) + 1;
  if (c.cost.empty()) c.cost.assign(std::size_t(lags), 0.0);
  for (const sensors::ImuSample* s : imu_w) c.gyro.emplace_back(s->t, s->gyro);
  const std::size_t n_good = L.good_solved.size();
  if (n_good >= kLidarTimePoints) {
    LidarTimeCheck::Scan scan{t_a, t_b, {}};
    if (!c.spare.empty()) {
      scan.points = std::move(c.spare.back());
      c.spare.pop_back();
    }
    scan.points.clear();
    // A uniform stride over the matches, which are in time order.
    for (std::size_t k = 0; k < kLidarTimePoints; ++k) {
      const std::size_t i = L.good_solved[frontend::capIndex(k, n_good, kLidarTimePoints)];
      const frontend::PlaneMatch& m = *L.assoc[i];
      scan.points.push_back({L.points[i].t, T_I_L.R * L.points[i].p_L + T_I_L.t, m.n_W, m.q_W});
    }
    c.pending.push_back(std::move(scan));
  }
  // A scan is evaluated once the gyro reaches kLidarLagRange past its end (and its spline
  // has had two more windows to settle).
  while (!c.pending.empty() && c.pending.front().t_b + kLidarLagRange + 0.05 <= t_b) {
    if (lidar_time_costs(c.pending.front())) ++c.scans;
    c.spare.push_back(std::move(c.pending.front().points));
    c.pending.erase(c.pending.begin());
    if (c.scans >= kLidarTimeScans) {
      conclude_lidar_time_offset();
      return;
    }
  }
  // Gyro samples no queued scan can need any more.
  const double t_need = (c.pending.empty() ? t_b : c.pending.front().t_a) - kLidarLagRange - 0.05;
  std::size_t drop = 0;
  while (drop < c.gyro.size() && c.gyro[drop].first < t_need) ++drop;
  c.gyro.erase(c.gyro.begin(), c.gyro.begin() + std::ptrdiff_t(drop));
}

bool Estimator::Impl::lidar_time_costs(const LidarTimeCheck::Scan& scan) {
  LidarTimeCheck& c = lidar_time_check;
  const double t_lo = scan.t_a - kLidarLagRange, t_hi = scan.t_b + kLidarLagRange;
  if (!traj->contains(scan.t_a) || !traj->contains(scan.t_b)) return false;
  // The gyro's rotation over [t_lo, t_hi] relative to its first sample: knots at the sample
  // times; each sample averages the interval centred on it, so the rate between two samples
  // is their mean.
  c.tab_t.clear();
  c.tab_R.clear();
  c.tab_w.clear();
  double max_rate = 0.0;
  for (std::size_t i = 0; i + 1 < c.gyro.size(); ++i) {
    const double t0 = c.gyro[i].first, t1 = c.gyro[i + 1].first;
    if (t1 < t_lo) continue;
    if (t0 > t_hi) break;
    const Vector3d w = 0.5 * (c.gyro[i].second + c.gyro[i + 1].second) - bg;
    if (c.tab_t.empty()) c.tab_R.push_back(Matrix3d::Identity());
    else c.tab_R.push_back(c.tab_R.back() * trail::so3::Exp(c.tab_w.back() * (t0 - c.tab_t.back())));
    c.tab_t.push_back(t0);
    c.tab_w.push_back(w);
    max_rate = std::max(max_rate, w.norm());
  }
  // The table must span the shifted scan, gap-free (a gap would read as a rotation pause).
  if (c.tab_t.empty() || c.tab_t.front() > t_lo || c.gyro.back().first < t_hi) return false;
  for (std::size_t i = 1; i < c.tab_t.size(); ++i)
    if (c.tab_t[i] - c.tab_t[i - 1] > opt.imu_gap_s) return false;
  // Without rotation every lag fits alike: such a scan tells nothing of timing (and would
  // only flatten the sum). Before the first motion it is the standstill's reference fit:
  // there any extrinsic and any timing fit, the map being seen from the same pose.
  constexpr double kMinRate = 0.05;  // [rad/s]
  const bool still = max_rate < kMinRate;
  if (!still) c.moved = true;
  if (still && c.moved) return false;
  auto rot_at = [&](double t, std::size_t* i) {
    while (*i + 1 < c.tab_t.size() && c.tab_t[*i + 1] <= t) ++*i;
    return Matrix3d(c.tab_R[*i] * trail::so3::Exp(c.tab_w[*i] * (t - c.tab_t[*i])));
  };
  // The rotation on the lag grid's spacing from t_lo - one step (one Exp per entry): a time
  // t + lag_k falls between entries i + k and i + k + 1 at the same fraction for every k, and
  // over one 5 ms step the rotation is linear to ~1e-6 rad.
  const int lags = int(c.cost.size());
  const double t_grid = t_lo - kLidarLagStep;
  const int n_grid = int(std::ceil((t_hi - t_grid) / kLidarLagStep)) + 2;
  c.grid_R.resize(std::size_t(n_grid));
  std::size_t i_tab = 0;
  for (int m = 0; m < n_grid; ++m)
    c.grid_R[std::size_t(m)] = rot_at(std::clamp(t_grid + kLidarLagStep * m, c.tab_t.front(), t_hi), &i_tab);
  auto grid_at = [&](double t, int* i, double* f) {  // t - kLidarLagRange on the grid
    const double u = std::clamp((t - kLidarLagRange - t_grid) / kLidarLagStep, 0.0, double(n_grid - lags - 1));
    *i = std::min(int(u), n_grid - lags - 2);
    *f = u - *i;
  };
  const Matrix3d R_b = traj->rot.rotation(scan.t_b);
  const Vector3d p_b = traj->pos.position(scan.t_b);
  // Per lag: M_k = R_b R_g(t_b + lag_k)^T takes the gyro's rotation to the scan end's.
  c.lag_M.resize(std::size_t(lags));
  {
    int i;
    double f;
    grid_at(scan.t_b, &i, &f);
    for (int k = 0; k < lags; ++k) {
      const Matrix3d R = (1.0 - f) * c.grid_R[std::size_t(i + k)] + f * c.grid_R[std::size_t(i + k + 1)];
      c.lag_M[std::size_t(k)] = R_b * R.transpose();
    }
  }
  // Per lag the normal equations of the re-registration (H, b) and the
  // cost, accumulated point by point.
  constexpr double kCap = 0.1;  // [m] a point farther off its plane counts as this far
  c.lag_H.assign(std::size_t(lags), Eigen::Matrix<double, 6, 6>::Zero());
  c.lag_b.assign(std::size_t(lags), Eigen::Matrix<double, 6, 1>::Zero());
  c.lag_cost.assign(std::size_t(lags), 0.0);
  const std::size_t n = scan.points.size();
  const int k_lo = still ? lags / 2 : 0, k_hi = still ? lags / 2 : lags - 1;  // a still scan: as stamped
  for (const auto& q : scan.points) {
    const Vector3d p_q = traj->pos.position(q.t);
    int i;
    double f;
    grid_at(q.t, &i, &f);
    Vector3d y_prev = c.grid_R[std::size_t(i + k_lo)] * q.x_I;
    for (int k = k_lo; k <= k_hi; ++k) {
      const Vector3d y_next = c.grid_R[std::size_t(i + k + 1)] * q.x_I;
      const Vector3d x = c.lag_M[std::size_t(k)] * ((1.0 - f) * y_prev + f * y_next) + p_q;
      y_prev = y_next;
      const double r = q.n_W.dot(x - q.q_W);
      if (!(std::abs(r) <= kCap)) {
        c.lag_cost[std::size_t(k)] += kCap * kCap;
        continue;
      }
      Eigen::Matrix<double, 6, 1> J;
      J << (x - p_b).cross(q.n_W), q.n_W;
      c.lag_H[std::size_t(k)].noalias() += J * J.transpose();
      c.lag_b[std::size_t(k)] += J * r;
      c.lag_cost[std::size_t(k)] += r * r;
    }
  }
  for (int k = k_lo; k <= k_hi; ++k) {
    Eigen::Matrix<double, 6, 6>& H = c.lag_H[std::size_t(k)];
    const Eigen::Matrix<double, 6, 1>& b = c.lag_b[std::size_t(k)];
    // Directions the planes leave free (a tunnel's axis) get no step.
    H.diagonal().array() += 1e-6 * (1.0 + H.trace());
    const double reduction = b.dot(H.ldlt().solve(b));
    const double cost = std::max(0.0, c.lag_cost[std::size_t(k)] - reduction) / double(n);
    if (still) {
      c.still_cost += cost;
      ++c.still_scans;
      return false;
    }
    c.cost[std::size_t(k)] += cost;
  }
  return true;
}

void Estimator::Impl::conclude_lidar_time_offset() {
  LidarTimeCheck& c = lidar_time_check;
  if (c.done) return;
  c.done = true;
  c.pending = {};
  c.spare = {};
  c.gyro = {};
  if (c.cost.empty()) return;  // no scan solved with plane matches: nothing to say
  constexpr std::int64_t kMinScans = 30;
  constexpr double kNoteLag = 0.008;  // [s] smaller offsets are not noted
  char buf[768];
  if (c.scans < kMinScans) {
    std::snprintf(buf, sizeof buf,
                  "LiDAR time offset check: too few scans with motion and plane matches to tell (%lld)",
                  static_cast<long long>(c.scans));
    notes.push_back(buf);
    return;
  }
  const LagMinimum m = lag_minimum(c.cost, -kLidarLagRange, kLidarLagStep);
  const double lag = m.lag;
  const double n = double(c.scans);
  const double rms_best = std::sqrt(m.best_cost / n), rms_zero = std::sqrt(m.zero_cost / n);
  const LagMinimum::Verdict verdict = m.verdict(kNoteLag);
  if (verdict == LagMinimum::Verdict::kUndecided) {
    std::snprintf(buf, sizeof buf,
                  "LiDAR time offset check undecided: the scans fit every shift within +-%.0f ms about equally "
                  "(too little rotation?)",
                  1e3 * kLidarLagRange);
  } else if (verdict == LagMinimum::Verdict::kOffset) {
    // The points want earlier times (lag < 0): their stamps are late.
    const bool edge = m.at_edge;
    std::snprintf(buf, sizeof buf,
                  "warning: LiDAR point times look %.0f ms %s against the IMU%s: the scans' motion distortion "
                  "fits the gyro best with their times shifted by that much (residual RMS %.3f m, %.3f as "
                  "stamped; %lld scans; the map built on the way carries part of an offset, so it may be up to "
                  "a third more); check the LiDAR's time stamping (driver stamping on arrival, clock sync, the "
                  "point time field), or set the calibration's lidar_time_offset_s to %.3f and run again to "
                  "see what is left",
                  1e3 * std::abs(lag), lag < 0 ? "late" : "early", edge ? " or more (the search ends there)" : "",
                  rms_best, rms_zero, static_cast<long long>(c.scans), calib.lidar_time_offset_s - lag);
  } else {
    std::snprintf(buf, sizeof buf,
                  "ok: LiDAR time offset check: the scans fit the stamps (best shift %+.1f ms, residual RMS %.4f m, "
                  "%.4f as stamped; %lld scans)",
                  1e3 * lag, rms_best, rms_zero, static_cast<long long>(c.scans));
  }
  notes.push_back(buf);
  // Moving scans that fit far worse than the standstill's, even at their best shift, and
  // worse than the range noise: the LiDAR is turned or placed otherwise than T_I_L says (a
  // turn of 90 deg or more, which the tilt check takes for level surfaces, or a large yaw), or
  // its times are off beyond the search. Measured (20 s, 20k-point scans): right calibration
  // 0.7-1.2x the standstill's RMS (open_field 1.7x at 0.0055 m, under the noise); T_I_L turned
  // 90 or 180 deg about x or z 2.1-6.1x at 0.044-0.072 m; LiDAR 100 ms late 2.4-3.9x. Sparse
  // scans fit the standstill coarsely too: at 2000 points a LiDAR upside down shows 1.8x
  // (park, building; not noted). A heuristic: it names the symptom, not the cause.
  constexpr std::int64_t kMinStill = 5;
  constexpr double kFitRatioWarn = 2.0, kFitNoiseWarn = 1.5;
  if (c.still_scans >= kMinStill) {
    const double rms_still = std::sqrt(c.still_cost / double(c.still_scans));
    if (rms_best > kFitRatioWarn * rms_still && rms_best > kFitNoiseWarn * calib.lidar_range_sigma) {
      std::snprintf(buf, sizeof buf,
                    "warning: moving, the scans fit their map %.1fx worse than at the standstill (residual RMS "
                    "%.3f m at the best time shift, %.3f m still over %lld scans; the range noise is %.3f m): "
                    "check T_I_L (a turn of 90 deg or more, a wrong yaw or lever arm) and the LiDAR's point "
                    "times",
                    rms_best / rms_still, rms_best, rms_still, static_cast<long long>(c.still_scans),
                    calib.lidar_range_sigma);
      notes.push_back(buf);
    }
  }
}

}  // namespace trail::estimator
