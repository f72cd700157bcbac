// The window's LiDAR side (DESIGN.md section 5): preprocessing, the point-to-plane residual
// candidates and their residuals, the map update (step 9), and the notes on a scan whose
// points the preprocessing could not use.
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "estimator/estimator_impl.hpp"
#include "estimator/factors.hpp"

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
  // assembly sums as one run.
  std::stable_sort(L->points.begin(), L->points.end(),
                   [](const PlanePoint& a, const PlanePoint& b) { return a.t < b.t; });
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
  if (int(c.turn_L.size()) >= kTiltScans || c.scans >= kTiltMaxScans) conclude_lidar_tilt();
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
    std::nth_element(a.begin(), a.begin() + std::ptrdiff_t(a.size() / 2), a.end());
    turn(k) = a[a.size() / 2];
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
                  "LiDAR tilt check: the level surfaces lie %.2f deg off the IMU's vertical (per-axis median "
                  "over %zu scans): T_I_L's roll and pitch fit",
                  tilt * kDeg, c.turn_L.size());
  }
  notes.push_back(buf);
}

}  // namespace trail::estimator
