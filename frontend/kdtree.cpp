#include "frontend/kdtree.hpp"

#include <nanoflann.hpp>

#include <algorithm>
#include <array>
#include <cmath>

#include "frontend/voxel_key.hpp"

namespace trail::frontend {

namespace {
struct Cloud {
  std::vector<Eigen::Vector3f> pts;
  std::size_t kdtree_get_point_count() const { return pts.size(); }
  float kdtree_get_pt(std::size_t i, std::size_t dim) const { return pts[i][static_cast<int>(dim)]; }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const {
    return false;
  }
};
using Index = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, Cloud>, Cloud, 3,
                                                  std::size_t>;
}  // namespace

struct KdTree3f::Impl {
  Cloud cloud;
  Index index;
  explicit Impl(std::vector<Eigen::Vector3f> p)
      : cloud{std::move(p)}, index(3, cloud, nanoflann::KDTreeSingleIndexAdaptorParams(24)) {
    index.buildIndex();
  }
};

KdTree3f::KdTree3f(std::vector<Eigen::Vector3f> points) : impl_(std::make_unique<Impl>(std::move(points))) {}
KdTree3f::~KdTree3f() = default;
KdTree3f::KdTree3f(KdTree3f&&) noexcept = default;
KdTree3f& KdTree3f::operator=(KdTree3f&&) noexcept = default;

std::size_t KdTree3f::size() const { return impl_->cloud.pts.size(); }
const std::vector<Eigen::Vector3f>& KdTree3f::points() const { return impl_->cloud.pts; }

std::size_t KdTree3f::knn(const Eigen::Vector3f& query, std::size_t k, std::vector<std::size_t>* indices,
                          std::vector<float>* sq_dists) const {
  const std::size_t kk = std::min(k, size());
  indices->resize(kk);
  sq_dists->resize(kk);
  if (kk == 0) return 0;
  const std::size_t found = impl_->index.knnSearch(query.data(), kk, indices->data(), sq_dists->data());
  indices->resize(found);
  sq_dists->resize(found);
  return found;
}

struct GridKnn3f::Impl {
  std::vector<Eigen::Vector3f> pts;  // sorted by cell
  std::vector<std::uint32_t> original;  // position in the caller's order
  std::vector<std::uint32_t> start;  // per cell: [start[c], start[c + 1]) in pts
  std::vector<std::uint64_t> cell_key;
  detail::FlatKeyIndex index;  // key -> cell
  std::vector<std::uint32_t> cell_of, next;
  std::vector<Eigen::Vector3f> in_order;  // the caller's points, for points()
  double cell = 1.0, inv = 1.0;
  float max_d2 = 1.0f;

  std::uint64_t key(const Eigen::Vector3f& p, int dx = 0, int dy = 0, int dz = 0) const {
    return detail::packVoxel(detail::floorToInt(p.x() * inv) + dx,
                             detail::floorToInt(p.y() * inv) + dy,
                             detail::floorToInt(p.z() * inv) + dz);
  }
};

GridKnn3f::GridKnn3f() : impl_(std::make_unique<Impl>()) {}
GridKnn3f::~GridKnn3f() = default;

void GridKnn3f::rebuild(const std::vector<Eigen::Vector3f>& points, double max_dist_m) {
  Impl& I = *impl_;
  I.cell = max_dist_m > 0.0 ? max_dist_m : 1.0;
  I.inv = 1.0 / I.cell;
  I.max_d2 = static_cast<float>(I.cell * I.cell);
  I.in_order = points;
  const std::size_t n = points.size();
  // Counting sort by cell: cell ids in first-seen order, counts, prefix sums, scatter.
  I.index.reset(n / 2 + 1);
  I.cell_key.clear();
  I.cell_of.resize(n);
  I.start.clear();
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint64_t k = I.key(points[i]);
    std::uint32_t c = I.index.find(k);
    if (c == detail::FlatKeyIndex::kNone) {
      c = static_cast<std::uint32_t>(I.cell_key.size());
      I.index.insert(k, c);
      I.cell_key.push_back(k);
      I.start.push_back(0);
    }
    ++I.start[c];
    I.cell_of[i] = c;
  }
  std::uint32_t acc = 0;
  for (auto& s : I.start) {
    const std::uint32_t cnt = s;
    s = acc;
    acc += cnt;
  }
  I.start.push_back(acc);
  I.pts.resize(n);
  I.original.resize(n);
  I.next.assign(I.start.begin(), I.start.end() - 1);  // next free slot per cell
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint32_t slot = I.next[I.cell_of[i]]++;
    I.pts[slot] = points[i];
    I.original[slot] = static_cast<std::uint32_t>(i);
  }
}

const std::vector<Eigen::Vector3f>& GridKnn3f::points() const { return impl_->in_order; }

std::size_t GridKnn3f::knn(const Eigen::Vector3f& query, std::size_t k, std::vector<std::size_t>* indices,
                           std::vector<float>* sq_dists) const {
  const Impl& I = *impl_;
  indices->clear();
  sq_dists->clear();
  if (k == 0 || !query.allFinite()) return 0;
  // Sorted (distance, original index) of the best k so far; up to kMax on the stack.
  constexpr std::size_t kMax = 64;
  std::array<std::pair<float, std::uint32_t>, kMax + 1> buf;
  k = std::min(k, kMax);
  std::size_t nb = 0;
  auto rank = [&](float d2, std::uint32_t original) {
    if (d2 > I.max_d2) return;
    const std::pair<float, std::uint32_t> cand{d2, original};
    if (nb == k && !(cand < buf[nb - 1])) return;
    std::size_t pos = nb;
    while (pos > 0 && cand < buf[pos - 1]) {
      buf[pos] = buf[pos - 1];
      --pos;
    }
    buf[pos] = cand;
    if (nb < k) ++nb;
  };
  auto scan = [&](std::uint32_t c) {
    for (std::uint32_t j = I.start[c]; j < I.start[c + 1]; ++j) rank((I.pts[j] - query).squaredNorm(), I.original[j]);
  };
  // Stage 1: the 2 x 2 x 2 block of cells nearest the query (its own cell and the neighbour
  // across each nearer face). Every point outside it is at least `bound` away, bound >= half
  // a cell, so when the k-th distance found is below bound the answer is final. Otherwise
  // stage 2 adds the other 19 of the 27 cells. The order of visits does not change the
  // result: candidates are ranked by (distance, index).
  std::array<std::int64_t, 3> cell0;
  std::array<int, 3> near;  // -1 or +1: the side of the nearer neighbour per axis
  double bound = I.cell;
  for (int a = 0; a < 3; ++a) {
    const double f = double(query[a]) * I.inv;
    cell0[a] = detail::floorToInt(f);
    const double frac = f - static_cast<double>(cell0[a]);
    near[a] = frac < 0.5 ? -1 : 1;
    bound = std::min(bound, std::max(frac, 1.0 - frac) * I.cell);
  }
  auto cellAt = [&](int dx, int dy, int dz) {
    return I.index.find(detail::packVoxel(cell0[0] + dx, cell0[1] + dy, cell0[2] + dz));
  };
  auto inBlock = [&](int d, int a) { return d == 0 || d == near[a]; };
  for (int dx : {0, near[0]})
    for (int dy : {0, near[1]})
      for (int dz : {0, near[2]})
        if (const std::uint32_t c = cellAt(dx, dy, dz); c != detail::FlatKeyIndex::kNone) scan(c);
  // Float distances carry rounding: demand a margin before calling stage 1 final.
  const float final_d2 = static_cast<float>(bound * bound * (1.0 - 1e-5));
  if (!(nb == k && buf[nb - 1].first < final_d2)) {
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          if (inBlock(dx, 0) && inBlock(dy, 1) && inBlock(dz, 2)) continue;  // done in stage 1
          if (const std::uint32_t c = cellAt(dx, dy, dz); c != detail::FlatKeyIndex::kNone) scan(c);
        }
  }
  for (std::size_t q = 0; q < nb; ++q) {
    indices->push_back(buf[q].second);
    sq_dists->push_back(buf[q].first);
  }
  return nb;
}

}  // namespace trail::frontend
