#include "frontend/preprocess.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <unordered_map>

#include "frontend/voxel_key.hpp"

namespace trail::frontend {

bool PreprocessOptions::isValid(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (!(min_range_m >= 0.0)) return fail("min_range_m must be >= 0");
  if (!(max_range_m > min_range_m)) return fail("max_range_m must exceed min_range_m");
  if (!std::isfinite(voxel_m)) return fail("voxel_m must be finite");
  if (!(t_max > t_min)) return fail("t_max must exceed t_min");
  return true;
}

namespace {

/// Points with finite coordinates, a range in [min, max] and (span given) t in [t_min, t_max),
/// in order; *stats counts the others.
struct TimeSpan {
  double t_min, t_max;
};
void cropInto(const std::vector<sensors::LidarPoint>& points, double min_range_m, double max_range_m,
              const TimeSpan* span, std::vector<sensors::LidarPoint>* out, PreprocessStats* stats) {
  *stats = {};
  out->resize(points.size() + 1);
  const double lo2 = min_range_m * min_range_m, hi2 = max_range_m * max_range_m;
  const double t_min = span ? span->t_min : -std::numeric_limits<double>::infinity();
  const double t_max = span ? span->t_max : std::numeric_limits<double>::infinity();
  // Every point is written and kept by its flags (no branch per point: most are kept, the
  // rest fall anywhere in the scan).
  std::size_t m = 0;
  for (const auto& pt : points) {
    const bool in_time = (pt.t >= t_min && pt.t < t_max) || !span;
    const bool finite = pt.p_L.allFinite();
    const double r2 = pt.p_L.cast<double>().squaredNorm();
    const bool in_range = r2 >= lo2 && r2 <= hi2;
    (*out)[m] = pt;
    m += in_time && finite && in_range ? 1 : 0;
    stats->outside_time += in_time ? 0 : 1;
    stats->non_finite += in_time && !finite ? 1 : 0;
    stats->outside_range += in_time && finite && !in_range ? 1 : 0;
  }
  out->resize(m);
}

inline const Eigen::Vector3f& position(const Eigen::Vector3f& p) { return p; }
inline const Eigen::Vector3d& position(const Eigen::Vector3d& p) { return p; }
inline const Eigen::Vector3f& position(const sensors::LidarPoint& p) { return p.p_L; }

}  // namespace

std::vector<sensors::LidarPoint> cropRange(const std::vector<sensors::LidarPoint>& points,
                                           double min_range_m, double max_range_m) {
  std::vector<sensors::LidarPoint> out;
  PreprocessStats stats;
  cropInto(points, min_range_m, max_range_m, nullptr, &out, &stats);
  return out;
}

struct VoxelSelector::Impl {
  struct Acc {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    std::size_t n = 0;
    std::size_t best = 0;
    double best_d2 = std::numeric_limits<double>::infinity();
  };
  detail::FlatKeyIndex index;
  std::vector<Acc> acc;
  std::vector<std::uint32_t> voxel;
  std::vector<char> chosen;
  std::vector<std::size_t> out;

  // Sort path: packed voxel fields, their compact key, (key << 32 | index) pairs.
  std::vector<std::uint32_t> fields;
  std::vector<std::uint64_t> pairs, pairs_tmp;
  std::vector<std::uint32_t> histogram;

  template <typename Point>
  const std::vector<std::size_t>& run(const std::vector<Point>& points, double voxel_m) {
    out.clear();
    if (!(voxel_m > 0.0)) {
      out.reserve(points.size());
      for (std::size_t i = 0; i < points.size(); ++i)
        if (position(points[i]).allFinite()) out.push_back(i);
      return out;
    }
    if (runSorted(points, voxel_m)) return out;
    return runHash(points, voxel_m);
  }

  /// The same selection as runHash, by a stable radix sort of the points on their voxel:
  /// streaming passes instead of a hash probe per point (a cache miss on big scans). The
  /// voxel key is packVoxel's 21-bit fields, offset to their minimum and packed into <= 31
  /// bits; wider extents return false (runHash then). Points keep index order inside a
  /// voxel, so the centroid sums, the first-on-ties rule and the output are runHash's.
  template <typename Point>
  bool runSorted(const std::vector<Point>& points, double voxel_m) {
    const double inv = 1.0 / voxel_m;
    const std::size_t n = points.size();
    if (n >= (std::size_t{1} << 32)) return false;
    fields.resize(3 * n);
    std::uint32_t lo[3] = {~0u, ~0u, ~0u}, hi[3] = {0, 0, 0};
    std::size_t valid = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const auto& q = position(points[i]);
      if (!q.allFinite()) {
        fields[3 * i] = ~0u;  // marks a skipped point
        continue;
      }
      const Eigen::Vector3d p = q.template cast<double>();
      for (int a = 0; a < 3; ++a) {
        const std::uint32_t f = detail::voxelField(detail::floorToInt(p[a] * inv));
        fields[3 * i + std::size_t(a)] = f;
        lo[a] = std::min(lo[a], f);
        hi[a] = std::max(hi[a], f);
      }
      ++valid;
    }
    if (valid == 0) return true;  // out stays empty
    int bits[3], total = 0;
    for (int a = 0; a < 3; ++a) {
      bits[a] = 0;
      while ((std::uint64_t{hi[a] - lo[a]} >> bits[a]) != 0) ++bits[a];
      total += bits[a];
    }
    if (total > 31) return false;
    pairs.resize(valid + 1);
    std::size_t np = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const std::uint64_t key = std::uint64_t{fields[3 * i] - lo[0]} |
                                (std::uint64_t{fields[3 * i + 1] - lo[1]} << bits[0]) |
                                (std::uint64_t{fields[3 * i + 2] - lo[2]} << (bits[0] + bits[1]));
      pairs[np] = key << 32 | i;  // kept unless skipped (no branch)
      np += fields[3 * i] == ~0u ? 0 : 1;
    }
    pairs.resize(np);
    // LSD radix sort on the key bits (stable: indices stay ascending inside a voxel).
    const int passes = total <= 12 ? 1 : total <= 24 ? 2 : 3;
    const int digit = (total + passes - 1) / passes;
    const std::size_t buckets = std::size_t{1} << digit;
    pairs_tmp.resize(pairs.size());
    for (int pass = 0; pass < passes && total > 0; ++pass) {
      const int shift = 32 + pass * digit;
      histogram.assign(buckets + 1, 0);
      for (std::uint64_t v : pairs) ++histogram[((v >> shift) & (buckets - 1)) + 1];
      for (std::size_t b = 0; b < buckets; ++b) histogram[b + 1] += histogram[b];
      for (std::uint64_t v : pairs) pairs_tmp[histogram[(v >> shift) & (buckets - 1)]++] = v;
      pairs.swap(pairs_tmp);
    }
    // One run per voxel: centroid (sum in index order), then the first nearest point.
    chosen.assign(n, 0);
    for (std::size_t r0 = 0; r0 < np;) {
      const std::uint64_t key = pairs[r0] >> 32;
      std::size_t r1 = r0 + 1;
      while (r1 < np && (pairs[r1] >> 32) == key) ++r1;
      Eigen::Vector3d c = Eigen::Vector3d::Zero();
      for (std::size_t r = r0; r < r1; ++r) c += position(points[pairs[r] & 0xffffffffu]).template cast<double>();
      c /= double(r1 - r0);
      std::size_t best = 0;
      double best_d2 = std::numeric_limits<double>::infinity();
      for (std::size_t r = r0; r < r1; ++r) {
        const std::size_t i = pairs[r] & 0xffffffffu;
        const double d2 = (position(points[i]).template cast<double>() - c).squaredNorm();
        if (d2 < best_d2) {
          best_d2 = d2;
          best = i;
        }
      }
      chosen[best] = 1;
      r0 = r1;
    }
    collectChosen();
    return true;
  }

  template <typename Point>
  const std::vector<std::size_t>& runHash(const std::vector<Point>& points, double voxel_m) {
    // Pass 1: centroid per voxel. Pass 2: the point nearest to it (first on ties). The
    // voxels live in a flat open-addressing index sized once per call.
    constexpr std::uint32_t kNone = detail::FlatKeyIndex::kNone;
    const double inv = 1.0 / voxel_m;
    index.reset(points.size() / 2);  // grows (once) when the points fill more voxels
    acc.clear();
    std::uint64_t last_key = detail::FlatKeyIndex::kEmpty;
    std::uint32_t last_v = kNone;
    voxel.assign(points.size(), kNone);
    for (std::size_t i = 0; i < points.size(); ++i) {
      const auto& q = position(points[i]);
      if (!q.allFinite()) continue;
      const Eigen::Vector3d p = q.template cast<double>();
      const std::uint64_t k = detail::packVoxel(detail::floorToInt(p.x() * inv),
                                                detail::floorToInt(p.y() * inv),
                                                detail::floorToInt(p.z() * inv));
      // Scan order is spatially coherent: consecutive points often share a voxel.
      std::uint32_t v = k == last_key ? last_v : index.find(k);
      if (v == kNone) {
        v = static_cast<std::uint32_t>(acc.size());
        index.insert(k, v);
        acc.emplace_back();
      }
      last_key = k;
      last_v = v;
      acc[v].sum += p;
      ++acc[v].n;
      voxel[i] = v;
    }
    for (Acc& a : acc) a.sum /= double(a.n);  // the centroid from here on
    for (std::size_t i = 0; i < points.size(); ++i) {
      if (voxel[i] == kNone) continue;
      Acc& a = acc[voxel[i]];
      const double d2 = (position(points[i]).template cast<double>() - a.sum).squaredNorm();
      if (d2 < a.best_d2) {
        a.best_d2 = d2;
        a.best = i;
      }
    }
    chosen.assign(points.size(), 0);
    for (const Acc& a : acc) chosen[a.best] = 1;
    collectChosen();
    return out;
  }

  /// out = the indices marked in `chosen`, ascending (a scan, no sort).
  void collectChosen() {
    out.resize(chosen.size() + 1);
    std::size_t m = 0;
    for (std::size_t i = 0; i < chosen.size(); ++i) {
      out[m] = i;  // kept when chosen (no branch)
      m += chosen[i] ? 1 : 0;
    }
    out.resize(m);
  }
};

VoxelSelector::VoxelSelector() : impl_(std::make_unique<Impl>()) {}
VoxelSelector::~VoxelSelector() = default;
VoxelSelector::VoxelSelector(VoxelSelector&&) noexcept = default;
VoxelSelector& VoxelSelector::operator=(VoxelSelector&&) noexcept = default;

const std::vector<std::size_t>& VoxelSelector::select(const std::vector<Eigen::Vector3f>& points, double voxel_m) {
  return impl_->run(points, voxel_m);
}
const std::vector<std::size_t>& VoxelSelector::select(const std::vector<Eigen::Vector3d>& points, double voxel_m) {
  return impl_->run(points, voxel_m);
}
const std::vector<std::size_t>& VoxelSelector::select(const std::vector<sensors::LidarPoint>& points,
                                                      double voxel_m) {
  return impl_->run(points, voxel_m);
}

std::vector<std::size_t> voxelSelect(const std::vector<Eigen::Vector3f>& points, double voxel_m) {
  return VoxelSelector().select(points, voxel_m);
}
std::vector<std::size_t> voxelSelect(const std::vector<Eigen::Vector3d>& points, double voxel_m) {
  return VoxelSelector().select(points, voxel_m);
}

std::vector<sensors::LidarPoint> voxelDownsample(const std::vector<sensors::LidarPoint>& points,
                                                 double voxel_m) {
  VoxelSelector sel;
  const auto& idx = sel.select(points, voxel_m);
  std::vector<sensors::LidarPoint> out;
  out.reserve(idx.size());
  for (std::size_t i : idx) out.push_back(points[i]);
  return out;
}

std::vector<Eigen::Vector3d> voxelDownsample(const std::vector<Eigen::Vector3d>& points,
                                             double voxel_m) {
  std::vector<Eigen::Vector3d> out;
  const auto idx = voxelSelect(points, voxel_m);
  out.reserve(idx.size());
  for (std::size_t i : idx) out.push_back(points[i]);
  return out;
}

std::vector<sensors::LidarPoint> capPoints(const std::vector<sensors::LidarPoint>& points,
                                           std::size_t max_points) {
  const std::size_t n = points.size(), m = capCount(n, max_points);
  if (m == n) return points;
  std::vector<sensors::LidarPoint> out;
  out.reserve(m);
  for (std::size_t i = 0; i < m; ++i) out.push_back(points[capIndex(i, n, m)]);
  return out;
}

std::vector<sensors::LidarPoint> preprocess(const std::vector<sensors::LidarPoint>& points,
                                            const PreprocessOptions& options) {
  return ScanPreprocessor().run(points, options);
}

const std::vector<sensors::LidarPoint>& ScanPreprocessor::run(const std::vector<sensors::LidarPoint>& points,
                                                              const PreprocessOptions& options) {
  const TimeSpan span{options.t_min, options.t_max};
  cropInto(points, options.min_range_m, options.max_range_m, &span, &cropped_, &stats_);
  const auto& idx = voxel_.select(cropped_, options.voxel_m);
  const std::size_t n = idx.size(), m = capCount(n, options.max_points);
  out_.clear();
  out_.reserve(m);
  for (std::size_t i = 0; i < m; ++i) out_.push_back(cropped_[idx[capIndex(i, n, m)]]);
  return out_;
}

}  // namespace trail::frontend
