#include "frontend/local_map.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "frontend/rank_select_impl.hpp"
#include "frontend/sym3_impl.hpp"
#include "frontend/voxel_key.hpp"

namespace trail::frontend {

namespace {
constexpr std::size_t kMaxK = 64;

/// The k nearest candidates seen so far. Candidates are appended without a data-dependent
/// branch (each is written, and kept when within thr) and cut back to the best k by
/// select(), which ranks them by counting: (distance, arrival) order, so of equal distances
/// the first seen wins. After select() the k are sorted and thr is the k-th distance.
struct TopK {
  static constexpr std::size_t kChunk = 64;            // points appended between selects
  static constexpr std::size_t kBuf = kMaxK + kChunk;  // room for k plus one chunk
  std::size_t k = 0, n = 0;
  float thr = 0.0f;  // keep d2 <= thr
  std::array<float, kBuf> d2;
  std::array<const Eigen::Vector3f*, kBuf> p;
  std::array<float, kMaxK + 1> rd;
  std::array<const Eigen::Vector3f*, kMaxK + 1> rp;

  void reset(float max_d2) {
    n = 0;
    thr = max_d2;
  }
  bool full() const { return n >= k; }
  void append(float dist2, const Eigen::Vector3f* pt) {
    d2[n] = dist2;
    p[n] = pt;
    n += dist2 <= thr ? 1 : 0;
  }
  void select() {
    n = detail::rankSelectByArrival(d2.data(), p.data(), n, k, rd.data(), rp.data());
    if (n == k) thr = d2[k - 1];
  }
};
}  // namespace

bool LocalMapOptions::isValid(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (!(cell_m > 0.0)) return fail("cell_m must be > 0");
  if (max_points_per_cell == 0) return fail("max_points_per_cell must be > 0");
  if (!(min_point_spacing_m >= 0.0 && min_point_spacing_m < cell_m)) return fail("min_point_spacing_m in [0, cell_m)");
  if (!(radius_m > 0.0)) return fail("radius_m must be > 0");
  if (knn < 3 || knn > kMaxK) return fail("knn must be in [3, 64]");
  if (!(max_knn_dist_m > 0.0)) return fail("max_knn_dist_m must be > 0");
  if (!(max_plane_dist_m > 0.0)) return fail("max_plane_dist_m must be > 0");
  if (!(visibility_min_cos >= 0.0 && visibility_min_cos < 1.0)) return fail("visibility_min_cos in [0, 1)");
  if (!(max_plane_curvature >= 0.0 && max_plane_curvature <= 1.0 / 3.0)) return fail("max_plane_curvature in [0, 1/3]");
  return true;
}

LocalMap::LocalMap(const LocalMapOptions& options) : options_(options) {}

void LocalMap::clear() {
  cells_.clear();
  cell_keys_.clear();
  index_.clear();
  pool_.clear();
  pool_view_.clear();
  free_slots_.clear();
  num_points_ = 0;
}

Eigen::Vector3i LocalMap::cellIndex(const Eigen::Vector3d& p) const {
  const double c = options_.cell_m;
  return {static_cast<int>(detail::floorToInt(p.x() / c)), static_cast<int>(detail::floorToInt(p.y() / c)),
          static_cast<int>(detail::floorToInt(p.z() / c))};
}
LocalMap::Key LocalMap::pack(const Eigen::Vector3i& c) { return detail::packVoxel(c.x(), c.y(), c.z()); }

std::size_t LocalMap::insert(const std::vector<Eigen::Vector3d>& p_W, const Eigen::Vector3d& position_W) {
  std::size_t added = 0;
  const float min_d2 = static_cast<float>(options_.min_point_spacing_m * options_.min_point_spacing_m);
  for (const auto& p : p_W) {
    if (!p.allFinite()) continue;
    const Eigen::Vector3i ci = cellIndex(p);
    const std::size_t cap = options_.max_points_per_cell;
    const Key key = pack(ci);
    std::uint32_t id = index_.find(key);
    if (id == detail::FlatKeyIndex::kNone) {
      id = static_cast<std::uint32_t>(cells_.size());
      cells_.emplace_back();
      cell_keys_.push_back(key);
      index_.insert(key, id);
      Cell& cell = cells_.back();
      cell.index = ci;
      if (!free_slots_.empty()) {
        cell.slot = free_slots_.back();
        free_slots_.pop_back();
      } else {
        cell.slot = static_cast<std::uint32_t>(pool_.size() / cap);
        pool_.resize(pool_.size() + cap);
        pool_view_.resize(pool_.size());
      }
    }
    Cell& cell = cells_[id];
    if (cell.count >= cap) continue;
    const Eigen::Vector3f pf = p.cast<float>();
    const Eigen::Vector3f* base = pool_.data() + std::size_t{cell.slot} * cap;
    // Any point of the cell closer than the spacing? A branch-free count the compiler
    // vectorises.
    std::uint32_t close = 0;
    for (std::uint32_t i = 0; i < cell.count; ++i) close += (base[i] - pf).squaredNorm() < min_d2 ? 1u : 0u;
    if (close > 0) continue;
    const std::size_t at = std::size_t{cell.slot} * cap + cell.count++;
    pool_[at] = pf;
    const Eigen::Vector3d view = position_W - p;
    const double len = view.norm();
    pool_view_[at] = len > 0.0 ? Eigen::Vector3f((view / len).cast<float>()) : Eigen::Vector3f::Zero();
    ++added;
  }
  num_points_ += added;
  cropAround(position_W);
  return added;
}

void LocalMap::cropAround(const Eigen::Vector3d& position_W) {
  const double r2 = options_.radius_m * options_.radius_m;
  std::size_t w = 0;
  for (std::size_t i = 0; i < cells_.size(); ++i) {
    const Cell& c = cells_[i];
    const Eigen::Vector3d centre = (c.index.cast<double>().array() + 0.5).matrix() * options_.cell_m;
    if (c.count == 0 || (centre - position_W).squaredNorm() > r2) {
      num_points_ -= c.count;
      free_slots_.push_back(c.slot);
    } else {
      cells_[w] = c;
      cell_keys_[w] = cell_keys_[i];
      ++w;
    }
  }
  if (w == cells_.size()) return;
  cells_.resize(w);
  cell_keys_.resize(w);
  index_.rebuild(cell_keys_);
}

namespace {

template <typename Cells>
void searchCells(const detail::FlatKeyIndex& index, const Cells& cells, const std::vector<Eigen::Vector3f>& pool, std::size_t cap, double cell_m,
                 const Eigen::Vector3d& q, double max_dist_m, TopK* top) {
  const Eigen::Vector3f qf = q.cast<float>();
  const float max_d2 = static_cast<float>(max_dist_m * max_dist_m);
  const Eigen::Vector3i c0(static_cast<int>(detail::floorToInt(q.x() / cell_m)),
                           static_cast<int>(detail::floorToInt(q.y() / cell_m)),
                           static_cast<int>(detail::floorToInt(q.z() / cell_m)));
  const int r = std::max(1, static_cast<int>(std::ceil(max_dist_m / cell_m)));
  const Eigen::Vector3d lo = q - c0.cast<double>() * cell_m;  // offset of q in its cell, [0, cell_m)
  // Squared gap between q and a neighbouring cell along one axis.
  auto axisGap2 = [&](int d, int axis) {
    if (d == 0) return 0.0;
    const double g = d > 0 ? (d * cell_m - lo(axis)) : (lo(axis) - (d + 1) * cell_m);
    return g * g;
  };
  // Cells intersecting the query ball, nearest first: once k points are found, the k-th
  // distance prunes the remaining cells (usually all but a few).
  struct Cand {
    float gap2;
    int dx, dy, dz;
  };
  constexpr int kMaxCand = 125;  // r <= 2
  std::array<Cand, kMaxCand> cand;
  std::vector<Cand> big;
  Cand* buf = cand.data();
  const int side = 2 * r + 1;
  if (side * side * side > kMaxCand) {
    big.resize(static_cast<std::size_t>(side * side * side));
    buf = big.data();
  }
  int n = 0;
  for (int dx = -r; dx <= r; ++dx) {
    const double gx2 = axisGap2(dx, 0);
    if (gx2 > max_d2) continue;
    for (int dy = -r; dy <= r; ++dy) {
      const double gxy2 = gx2 + axisGap2(dy, 1);
      if (gxy2 > max_d2) continue;
      for (int dz = -r; dz <= r; ++dz) {
        const double g2 = gxy2 + axisGap2(dz, 2);
        if (g2 <= max_d2) buf[n++] = Cand{static_cast<float>(g2), dx, dy, dz};
      }
    }
  }
  std::sort(buf, buf + n, [](const Cand& a, const Cand& b) { return a.gap2 < b.gap2; });
  top->reset(max_d2);
  for (int i = 0; i < n; ++i) {
    if (buf[i].gap2 > top->thr) break;
    const std::uint32_t id = index.find(detail::packVoxel(c0.x() + buf[i].dx, c0.y() + buf[i].dy, c0.z() + buf[i].dz));
    if (id == detail::FlatKeyIndex::kNone) continue;
    const auto& cell = cells[id];
    const Eigen::Vector3f* base = pool.data() + std::size_t{cell.slot} * cap;
    // Distances of a chunk first (a branch-free loop the compiler vectorises), appended,
    // then cut to the best k, whose k-th distance prunes the cells after.
    constexpr std::uint32_t kChunk = TopK::kChunk;
    std::array<float, kChunk> d2;
    for (std::uint32_t j0 = 0; j0 < cell.count; j0 += kChunk) {
      const std::uint32_t m = std::min(kChunk, cell.count - j0);
      const Eigen::Vector3f* pts = base + j0;
      for (std::uint32_t j = 0; j < m; ++j) d2[j] = (pts[j] - qf).squaredNorm();
      for (std::uint32_t j = 0; j < m; ++j) top->append(d2[j], pts + j);
      if (top->full()) top->select();
    }
  }
  top->select();  // sorted, also when fewer than k were found
}

/// Exact k nearest within max_dist_m. Tries a ball of half a cell first (at most 8 cells):
/// if k points lie inside it, no point outside can be nearer, so the answer is final.
template <typename Cells>
void searchTwoStage(const detail::FlatKeyIndex& index, const Cells& cells, const std::vector<Eigen::Vector3f>& pool,
                    std::size_t cap, double cell_m, const Eigen::Vector3d& q, double max_dist_m, TopK* top) {
  const double first = 0.5 * cell_m;
  if (max_dist_m > first) {
    searchCells(index, cells, pool, cap, cell_m, q, first, top);
    if (top->full()) return;
  }
  searchCells(index, cells, pool, cap, cell_m, q, max_dist_m, top);
}

}  // namespace

std::size_t LocalMap::knn(const Eigen::Vector3d& query_W, std::size_t k, double max_dist_m,
                          std::vector<Eigen::Vector3d>* neighbors, std::vector<double>* sq_dists) const {
  TopK top;
  top.k = std::min(k, kMaxK);
  if (neighbors) neighbors->clear();
  if (sq_dists) sq_dists->clear();
  if (top.k == 0 || !query_W.allFinite()) return 0;
  searchTwoStage(index_, cells_, pool_, options_.max_points_per_cell, options_.cell_m, query_W, max_dist_m, &top);
  for (std::size_t i = 0; i < top.n; ++i) {
    if (neighbors) neighbors->push_back(top.p[i]->cast<double>());
    if (sq_dists) sq_dists->push_back(top.d2[i]);
  }
  return top.n;
}

std::optional<PlaneMatch> LocalMap::associate(const Eigen::Vector3d& x_W,
                                              const std::optional<Eigen::Vector3d>& viewpoint_W) const {
  if (!x_W.allFinite()) return std::nullopt;
  TopK top;
  top.k = options_.knn;
  searchTwoStage(index_, cells_, pool_, options_.max_points_per_cell, options_.cell_m, x_W, options_.max_knn_dist_m, &top);
  if (top.n < top.k) return std::nullopt;  // fewer than k points within max_knn_dist_m
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < top.n; ++i) c += top.p[i]->cast<double>();
  c /= double(top.n);
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < top.n; ++i) {
    const Eigen::Vector3d e = top.p[i]->cast<double>() - c;
    C.noalias() += e * e.transpose();
  }
  // Eigenvalues first (no trigonometry), the normal only for a neighbourhood that passes the
  // planarity checks (sym3_impl.hpp; the same decomposition as the scan normals').
  const Eigen::Vector3d ev = detail::eigenvaluesSym3(C);
  if (!(ev(2) > 0.0) || ev(1) < options_.min_in_plane_ratio * ev(2)) return std::nullopt;
  if (options_.max_plane_curvature > 0.0 && ev(0) > options_.max_plane_curvature * ev.sum()) return std::nullopt;
  const Eigen::Vector3d n = detail::smallestEigenvectorSym3(C, ev);
  for (std::size_t i = 0; i < top.n; ++i)
    if (std::abs(n.dot(top.p[i]->cast<double>() - c)) > options_.max_plane_dist_m) return std::nullopt;
  if (viewpoint_W && options_.visibility_check) {
    // The side of the plane its points were seen from: +1 (n's side), -1, or 0 (grazing).
    const float min_cos = static_cast<float>(options_.visibility_min_cos);
    const Eigen::Vector3f nf = n.cast<float>();
    int front = 0, back = 0;
    for (std::size_t i = 0; i < top.n; ++i) {
      const float cv = nf.dot(pool_view_[static_cast<std::size_t>(top.p[i] - pool_.data())]);
      front += cv > min_cos;
      back += cv < -min_cos;
    }
    if (front > 0 && back > 0) return std::nullopt;  // both faces of a thin surface
    if (front + back > 0) {
      const Eigen::Vector3d to_view = *viewpoint_W - c;
      const double len = to_view.norm();
      const double side = (front > 0 ? 1.0 : -1.0) * n.dot(to_view);
      if (len > 0.0 && side < -options_.visibility_min_cos * len) return std::nullopt;  // seen from behind
    }
  }
  return PlaneMatch{n, c};
}

std::vector<std::optional<PlaneMatch>> LocalMap::associate(const std::vector<Eigen::Vector3d>& x_W, int num_threads,
                                                           const std::optional<Eigen::Vector3d>& viewpoint_W) const {
  std::vector<std::optional<PlaneMatch>> out;
  AssociateScratch scratch;
  associate(x_W, &out, &scratch, num_threads, viewpoint_W);
  return out;
}

void LocalMap::associate(const std::vector<Eigen::Vector3d>& x_W, std::vector<std::optional<PlaneMatch>>* out_ptr,
                         AssociateScratch* scratch, int num_threads,
                         const std::optional<Eigen::Vector3d>& viewpoint_W) const {
  std::vector<std::optional<PlaneMatch>>& out = *out_ptr;
  out.assign(x_W.size(), std::nullopt);
  // Visit the queries in cell-key order (z, y, x major to minor) so consecutive searches
  // touch the same cells.
  std::vector<std::pair<Key, std::size_t>>& order = scratch->order;
  order.resize(x_W.size());
  for (std::size_t i = 0; i < x_W.size(); ++i)
    order[i] = {x_W[i].allFinite() ? pack(cellIndex(x_W[i])) : Key{0}, i};
  std::sort(order.begin(), order.end());
  auto run = [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) out[order[i].second] = associate(x_W[order[i].second], viewpoint_W);
  };
  if (num_threads <= 1 || order.size() < 128) {
    run(0, order.size());
    return;
  }
  // TBB workers of the caller's arena (the estimator's: num_threads); contiguous chunks of
  // the key-ordered queries keep each thread on neighbouring cells.
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, order.size(), 64),
                    [&](const tbb::blocked_range<std::size_t>& r) { run(r.begin(), r.end()); });
}

std::vector<Eigen::Vector3d> LocalMap::points() const {
  std::vector<Eigen::Vector3d> out;
  out.reserve(num_points_);
  const std::size_t cap = options_.max_points_per_cell;
  for (const auto& c : cells_)
    for (std::uint32_t j = 0; j < c.count; ++j) out.push_back(pool_[std::size_t{c.slot} * cap + j].cast<double>());
  return out;
}

}  // namespace trail::frontend
