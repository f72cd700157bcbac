#include "frontend/kdtree.hpp"

#include <nanoflann.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "frontend/rank_select_impl.hpp"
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
  static constexpr std::uint32_t kNone = detail::FlatKeyIndex::kNone;
  /// Largest cell bounding box indexed densely (4 MiB of table); a wider spread falls back
  /// to the hash index.
  static constexpr std::int64_t kMaxDenseCells = std::int64_t{1} << 20;

  std::vector<Eigen::Vector3f> pts;  // sorted by cell
  std::vector<std::uint32_t> original;  // position in the caller's order
  std::vector<std::uint32_t> start;  // per cell: [start[c], start[c + 1]) in pts
  std::vector<std::array<std::int64_t, 3>> coord;  // per caller's point: its cell
  std::vector<std::uint32_t> cell_of, next;
  std::vector<Eigen::Vector3f> in_order;  // the caller's points, for points()
  // Cell lookup. Dense: a table over the points' cell bounding box (one load per lookup, no
  // hashing: the neighbour cells a query visits are mostly empty, and hashing them was most
  // of a query's cost). Otherwise a hash index of packed keys.
  bool dense = false;
  std::array<std::int64_t, 3> lo{}, dim{};
  std::vector<std::uint32_t> table;       // kNone where empty
  std::vector<std::uint32_t> table_used;  // slots the last rebuild set, cleared by the next
  detail::FlatKeyIndex index;
  // Sub-cell sampling (rebuild with subcells > 0): per point its sub-cell in its cell, per
  // cell the sub-cells already claimed, and the claimed points.
  std::vector<std::uint8_t> sub_of;
  std::vector<std::uint64_t> claimed;
  std::vector<std::size_t> samples;
  double radius = 1.0, cell = 1.0, inv = 1.0;  // cell: radius or twice it (rebuild)
  /// Points per occupied wide cell at the last rebuild (the layout's choice; -1: none yet).
  double wide_occupancy = -1.0;
  static constexpr double kMaxWideOccupancy = 16.0;
  static constexpr std::size_t kMaxWideFirstPoints = 4000;
  static constexpr double kWideOverNarrow = 2.5;  // measured 1.9-3.1 on the six scenes
  float max_d2 = 1.0f;

  /// The slot of cell c in `table`, or -1 outside the bounding box (dense mode).
  std::int64_t slot(const std::array<std::int64_t, 3>& c) const {
    std::int64_t s = 0;
    for (int a = 0; a < 3; ++a) {
      const std::int64_t u = c[static_cast<std::size_t>(a)] - lo[static_cast<std::size_t>(a)];
      if (u < 0 || u >= dim[static_cast<std::size_t>(a)]) return -1;
      s = s * dim[static_cast<std::size_t>(a)] + u;
    }
    return s;
  }
  std::uint32_t find(const std::array<std::int64_t, 3>& c) const {
    if (dense) {
      const std::int64_t s = slot(c);
      return s < 0 ? kNone : table[static_cast<std::size_t>(s)];
    }
    return index.find(detail::packVoxel(c[0], c[1], c[2]));
  }
};

GridKnn3f::GridKnn3f() : impl_(std::make_unique<Impl>()) {}
GridKnn3f::~GridKnn3f() = default;

void GridKnn3f::rebuild(const std::vector<Eigen::Vector3f>& points, double max_dist_m, int subcells) {
  Impl& I = *impl_;
  const int r_asked = std::clamp(subcells, 0, 4);
  I.radius = max_dist_m > 0.0 ? max_dist_m : 1.0;
  // Cells twice the radius where the sub-cell mask allows (r <= 2, split 2r per axis): the
  // 2 x 2 x 2 block of cells nearest a query then holds every point within the radius, and
  // no query visits more than those 8 cells. Otherwise cells of the radius, and up to 27 per
  // query. Wide cells pay where points are sparse (fewer lookups) and cost where they are
  // dense (more distances): they are used unless the last rebuild found over
  // kMaxWideOccupancy points per occupied wide cell (estimated as kWideOverNarrow times the
  // narrow cells' occupancy after a narrow rebuild). Measured (the estimator's 2500 support
  // points, normals time): wide occupancy 3.9 (open_field) -22 %, 4.6 (park) -15 %, 12.2
  // (building) -7 %, 11.0 (tunnel) -3 %, 33.5 (corridor_loop) +22 %. Either layout gives the
  // same neighbours.
  // With no rebuild before, the point count stands in: the scans' extent varies less than
  // their density (8000 support points of a 20k scan: +50 % on wide cells; 2500: -3 to -22 %).
  const bool sparse = I.wide_occupancy >= 0.0 ? I.wide_occupancy <= Impl::kMaxWideOccupancy
                                              : points.size() <= Impl::kMaxWideFirstPoints;
  const bool wide = r_asked <= 2 && sparse;
  const int r = wide ? 2 * r_asked : r_asked;
  I.cell = wide ? 2.0 * I.radius : I.radius;
  I.inv = 1.0 / I.cell;
  I.max_d2 = static_cast<float>(I.radius * I.radius);
  I.in_order = points;
  const std::size_t n = points.size();
  for (std::uint32_t s : I.table_used) I.table[s] = Impl::kNone;
  I.table_used.clear();
  // Cells and their bounding box.
  I.coord.resize(n);
  std::array<std::int64_t, 3> hi;
  I.lo.fill(std::numeric_limits<std::int64_t>::max());
  hi.fill(std::numeric_limits<std::int64_t>::min());
  I.sub_of.resize(r > 0 ? n : 0);
  const double sub_inv = I.inv * r;
  for (std::size_t i = 0; i < n; ++i) {
    unsigned sub = 0;
    for (int a = 0; a < 3; ++a) {
      const double x = double(points[i][a]);
      const std::int64_t c = detail::floorToInt(x * I.inv);
      I.coord[i][static_cast<std::size_t>(a)] = c;
      I.lo[static_cast<std::size_t>(a)] = std::min(I.lo[static_cast<std::size_t>(a)], c);
      hi[static_cast<std::size_t>(a)] = std::max(hi[static_cast<std::size_t>(a)], c);
      if (r > 0) {
        // The sub-cell from the offset inside the point's own cell, clamped against rounding.
        const std::int64_t u = std::clamp<std::int64_t>(detail::floorToInt(x * sub_inv) - r * c, 0, r - 1);
        sub = sub * static_cast<unsigned>(r) + static_cast<unsigned>(u);
      }
    }
    if (r > 0) I.sub_of[i] = static_cast<std::uint8_t>(sub);
  }
  std::int64_t cells = n > 0 ? 1 : 0;
  for (std::size_t a = 0; a < 3 && n > 0; ++a) {
    // One empty cell of padding on each side: the 27 cells around any point's cell are in
    // the table, so a query from inside the box looks them up without bounds checks.
    --I.lo[a];
    I.dim[a] = hi[a] - I.lo[a] + 2;
    cells = I.dim[a] > Impl::kMaxDenseCells ? Impl::kMaxDenseCells + 1 : std::min(cells * I.dim[a], Impl::kMaxDenseCells + 1);
  }
  I.dense = n > 0 && cells <= Impl::kMaxDenseCells;
  if (I.dense && I.table.size() < static_cast<std::size_t>(cells)) I.table.resize(static_cast<std::size_t>(cells), Impl::kNone);
  if (!I.dense) I.index.reset(n / 2 + 1);
  // Counting sort by cell: cell ids in first-seen order, counts, prefix sums, scatter. The
  // points come in index order, so the first to claim a sub-cell is its lowest index.
  I.cell_of.resize(n);
  I.start.clear();
  I.claimed.clear();
  I.samples.resize(r > 0 ? n : 0);
  std::size_t n_samples = 0;
  for (std::size_t i = 0; i < n; ++i) {
    std::uint32_t c;
    if (I.dense) {
      const auto s = static_cast<std::uint32_t>(I.slot(I.coord[i]));
      c = I.table[s];
      if (c == Impl::kNone) {
        c = static_cast<std::uint32_t>(I.start.size());
        I.table[s] = c;
        I.table_used.push_back(s);
        I.start.push_back(0);
      }
    } else {
      const std::uint64_t k = detail::packVoxel(I.coord[i][0], I.coord[i][1], I.coord[i][2]);
      c = I.index.find(k);
      if (c == Impl::kNone) {
        c = static_cast<std::uint32_t>(I.start.size());
        I.index.insert(k, c);
        I.start.push_back(0);
      }
    }
    ++I.start[c];
    I.cell_of[i] = c;
    if (r > 0) {
      if (c == I.claimed.size()) I.claimed.push_back(0);
      const std::uint64_t bit = std::uint64_t{1} << I.sub_of[i];
      I.samples[n_samples] = i;  // kept when the sub-cell was unclaimed (no branch)
      n_samples += (I.claimed[c] & bit) == 0 ? 1 : 0;
      I.claimed[c] |= bit;
    }
  }
  I.samples.resize(n_samples);
  std::uint32_t acc = 0;
  for (auto& s : I.start) {
    const std::uint32_t cnt = s;
    s = acc;
    acc += cnt;
  }
  I.start.push_back(acc);
  I.start.push_back(acc);  // cell start.size() - 2: the empty cell
  const double occupancy = n > 0 ? double(n) / double(I.start.size() - 2) : 0.0;
  I.wide_occupancy = wide ? occupancy : Impl::kWideOverNarrow * occupancy;
  I.pts.resize(n);
  I.original.resize(n);
  I.next.assign(I.start.begin(), I.start.end() - 2);  // next free slot per cell
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint32_t slot = I.next[I.cell_of[i]]++;
    I.pts[slot] = points[i];
    I.original[slot] = static_cast<std::uint32_t>(i);
  }
}

const std::vector<Eigen::Vector3f>& GridKnn3f::points() const { return impl_->in_order; }

const std::vector<std::size_t>& GridKnn3f::subcellSamples() const { return impl_->samples; }

std::size_t GridKnn3f::knn(const Eigen::Vector3f& query, std::size_t k, std::vector<std::size_t>* indices,
                           std::vector<float>* sq_dists) const {
  const Impl& I = *impl_;
  indices->clear();
  sq_dists->clear();
  if (k == 0 || !query.allFinite()) return 0;
  // Candidates within the radius, (squared distance, original index) in two arrays. Every
  // point is written and kept only when close enough, so the scan has no data-dependent
  // branch; the buffer (on the stack) is cut to the best k when it fills.
  constexpr std::size_t kMax = 64, kBuf = 256;
  k = std::min(k, kMax);
  std::array<float, kBuf + 1> cd;
  std::array<std::int32_t, kBuf + 1> ci;
  std::size_t n = 0;
  float thr = I.max_d2;  // keep d2 <= thr
  // Leaves the best min(k, n) candidates, nearest first (ties: lower index first), in
  // cd/ci[0, n). A few dozen are ranked by counting the candidates ahead of each (no
  // data-dependent branch); more by a partial sort.
  std::array<float, kMax + 1> rd;
  std::array<std::int32_t, kMax + 1> ri;
  auto select = [&] {
    const std::size_t m = std::min(n, k);
    if (n <= 64) {
      detail::rankSelectById(cd.data(), ci.data(), n, k, rd.data(), ri.data());
    } else {
      std::array<std::pair<float, std::int32_t>, kBuf + 1> pairs;
      for (std::size_t i = 0; i < n; ++i) pairs[i] = {cd[i], ci[i]};
      std::partial_sort(pairs.begin(), pairs.begin() + static_cast<std::ptrdiff_t>(m),
                        pairs.begin() + static_cast<std::ptrdiff_t>(n));
      for (std::size_t i = 0; i < m; ++i) {
        cd[i] = pairs[i].first;
        ci[i] = pairs[i].second;
      }
    }
    n = m;
    if (n == k) thr = cd[k - 1];
  };
  auto scan = [&](std::uint32_t c) {
    for (std::uint32_t j = I.start[c]; j < I.start[c + 1]; ++j) {
      const float d2 = (I.pts[j] - query).squaredNorm();
      cd[n] = d2;
      ci[n] = static_cast<std::int32_t>(I.original[j]);
      n += d2 <= thr ? 1 : 0;
      if (n == kBuf) select();
    }
  };
  // Stage 1: the 2 x 2 x 2 block of cells nearest the query (its own cell and the neighbour
  // across each nearer face). Every point outside it is at least `bound` away, bound >= half
  // a cell, so when the k-th distance found is below bound the answer is final. Otherwise
  // stage 2 adds the other 19 of the 27 cells. The order of visits does not change the
  // result: candidates are ranked by (distance, index).
  std::array<std::int64_t, 3> cell0;
  std::array<double, 3> frac;  // the query's offset inside its cell, in cell units
  std::array<int, 3> near;     // -1 or +1: the side of the nearer neighbour per axis
  double bound = I.cell;
  bool inner = I.dense;  // the query's cell is inside the unpadded box
  for (int a = 0; a < 3; ++a) {
    const double f = double(query[a]) * I.inv;
    cell0[a] = detail::floorToInt(f);
    frac[a] = f - static_cast<double>(cell0[a]);
    near[a] = frac[a] < 0.5 ? -1 : 1;
    bound = std::min(bound, std::max(frac[a], 1.0 - frac[a]) * I.cell);
    const std::int64_t u = cell0[a] - I.lo[a];
    inner = inner && u >= 1 && u <= I.dim[a] - 2;
  }
  // Dense table and an inner cell: neighbour slots are offsets from its slot (the padding
  // holds them all). An empty slot reads as the empty cell (no branch on occupancy).
  const std::uint32_t empty = static_cast<std::uint32_t>(I.start.size() - 2);
  const std::int64_t s0 = inner ? I.slot(cell0) : -1;
  const std::int64_t sy = I.dim[2], sx = I.dim[1] * I.dim[2];
  auto cellAt = [&](int dx, int dy, int dz) -> std::uint32_t {
    const std::uint32_t c = s0 >= 0 ? I.table[static_cast<std::size_t>(s0 + dx * sx + dy * sy + dz)]
                                    : I.find({cell0[0] + dx, cell0[1] + dy, cell0[2] + dz});
    return c == Impl::kNone ? empty : c;
  };
  for (int dx : {0, near[0]})
    for (int dy : {0, near[1]})
      for (int dz : {0, near[2]})
        scan(cellAt(dx, dy, dz));
  // Stage 1 is final when k candidates lie within bound: counted, so a query that goes on
  // to stage 2 ranks its candidates once. Float distances carry rounding: demand a margin.
  const float final_d2 = static_cast<float>(bound * bound * (1.0 - 1e-5));
  std::size_t inside = 0;
  for (std::size_t q = 0; q < n; ++q) inside += cd[q] < final_d2 ? 1 : 0;
  // With cells twice the radius the block reaches at least the radius on every side (bound
  // >= half a cell): nothing within it lies outside, found or not (bar a query within
  // rounding of a cell's middle plane, which takes stage 2).
  const bool block_holds_radius = bound >= I.radius * (1.0 + 1e-6);
  if (inside < k && !block_holds_radius) {
    // The other 19 cells: per axis the offset 0, the near side or the far side (-near), at
    // least one far. A cell whose box lies beyond the current threshold holds no point the
    // search keeps (the threshold only falls): skipped without a lookup. Per axis and choice
    // the offset and the squared box distance (with a margin for the float distances'
    // rounding).
    const double cell2 = I.cell * I.cell * (1.0 - 1e-4);
    std::array<std::array<double, 3>, 3> box;
    std::array<std::array<int, 3>, 3> off;
    for (int a = 0; a < 3; ++a) {
      const double lo2 = frac[a] * frac[a], hi2 = (1.0 - frac[a]) * (1.0 - frac[a]);
      box[a] = {0.0, std::min(lo2, hi2) * cell2, std::max(lo2, hi2) * cell2};
      off[a] = {0, near[a], -near[a]};
    }
    static constexpr std::uint8_t kStage2[19][3] = {
        {2, 0, 0}, {0, 2, 0}, {0, 0, 2},                                                  // faces
        {2, 1, 0}, {2, 0, 1}, {1, 2, 0}, {0, 2, 1}, {1, 0, 2}, {0, 1, 2},                  // edges
        {2, 2, 0}, {2, 0, 2}, {0, 2, 2},                                                  // edges
        {2, 1, 1}, {1, 2, 1}, {1, 1, 2}, {2, 2, 1}, {2, 1, 2}, {1, 2, 2}, {2, 2, 2}};     // corners
    for (const auto& c : kStage2) {
      const double b2 = box[0][c[0]] + box[1][c[1]] + box[2][c[2]];
      if (b2 > double(thr)) continue;
      scan(cellAt(off[0][c[0]], off[1][c[1]], off[2][c[2]]));
    }
  }
  select();
  for (std::size_t q = 0; q < n; ++q) {
    indices->push_back(static_cast<std::size_t>(ci[q]));
    sq_dists->push_back(cd[q]);
  }
  return n;
}

}  // namespace trail::frontend
