// The window's LiDAR side (DESIGN.md section 5): preprocessing, the point-to-plane residual
// candidates and their residuals, and the map update (step 9).
#include <algorithm>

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

}  // namespace trail::estimator
