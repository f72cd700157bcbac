#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <random>
#include <set>
#include <tuple>

#include "frontend/preprocess.hpp"
#include "frontend/voxel_key.hpp"

using namespace trail::frontend;
using trail::sensors::LidarPoint;

namespace {
std::tuple<long, long, long> voxelOf(const Eigen::Vector3f& p, double v) {
  return {static_cast<long>(std::floor(p.x() / v)), static_cast<long>(std::floor(p.y() / v)),
          static_cast<long>(std::floor(p.z() / v))};
}
std::vector<LidarPoint> randomScan(int n, std::mt19937_64& rng) {
  std::uniform_real_distribution<float> U(-10.0f, 10.0f);
  std::vector<LidarPoint> s(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    s[i].p_L = Eigen::Vector3f(U(rng), U(rng), U(rng) * 0.2f);
    s[i].t = 100.0 + 1e-5 * i;
    s[i].intensity = float(i);
  }
  return s;
}
}  // namespace

TEST_CASE("cropRange keeps points within [min, max] range and drops non-finite ones", "[frontend][preprocess]") {
  std::vector<LidarPoint> s(5);
  s[0].p_L = {0.2f, 0, 0};
  s[1].p_L = {1.0f, 0, 0};
  s[2].p_L = {0, 50.0f, 0};
  s[3].p_L = {0, 0, 150.0f};
  s[4].p_L = {std::numeric_limits<float>::quiet_NaN(), 0, 0};
  const auto out = cropRange(s, 0.5, 100.0);
  REQUIRE(out.size() == 2);
  CHECK(out[0].p_L.x() == 1.0f);
  CHECK(out[1].p_L.y() == 50.0f);
}

TEST_CASE("voxelDownsample: one input point per occupied voxel, nearest the centroid", "[frontend][preprocess]") {
  std::mt19937_64 rng(7);
  const auto scan = randomScan(20000, rng);
  const double v = 0.5;
  const auto out = voxelDownsample(scan, v);

  std::set<std::tuple<long, long, long>> in_vox, out_vox;
  for (const auto& p : scan) in_vox.insert(voxelOf(p.p_L, v));
  for (const auto& p : out) out_vox.insert(voxelOf(p.p_L, v));
  CHECK(out.size() == in_vox.size());   // every occupied voxel represented ...
  CHECK(out_vox.size() == out.size());  // ... exactly once
  // Every output point is an input point with its own timestamp / intensity.
  for (const auto& p : out) {
    const auto& src = scan[static_cast<std::size_t>(p.intensity)];
    CHECK(src.p_L == p.p_L);
    CHECK(src.t == p.t);
  }
  // Downsampling again at the same voxel size changes nothing.
  CHECK(voxelDownsample(out, v).size() == out.size());

  // The representative is the member nearest to the voxel centroid.
  std::vector<Eigen::Vector3d> cell = {{0.1, 0.1, 0.1}, {0.4, 0.4, 0.4}, {0.3, 0.3, 0.3}, {0.2, 0.2, 0.2}};
  const auto sel = voxelSelect(cell, 0.5);  // centroid (0.25, 0.25, 0.25): tie 0.2 vs 0.3 -> first
  REQUIRE(sel.size() == 1);
  CHECK((sel[0] == 2 || sel[0] == 3));
}

TEST_CASE("capPoints and preprocess bound the point count deterministically", "[frontend][preprocess]") {
  std::mt19937_64 rng(3);
  const auto scan = randomScan(5000, rng);
  CHECK(capPoints(scan, 0).size() == scan.size());
  const auto c = capPoints(scan, 1000);
  REQUIRE(c.size() == 1000);
  CHECK(c.front().t == scan.front().t);
  PreprocessOptions o;
  o.voxel_m = 0.3;
  o.max_points = 700;
  REQUIRE(o.isValid());
  const auto p = preprocess(scan, o);
  CHECK(p.size() == 700);
  CHECK(preprocess(scan, o).front().t == p.front().t);
  PreprocessOptions bad;
  bad.max_range_m = 0.1;
  std::string why;
  CHECK_FALSE(bad.isValid(&why));
  CHECK_FALSE(why.empty());
}

TEST_CASE("ScanPreprocessor and VoxelSelector reused across scans match fresh calls", "[frontend][preprocess]") {
  std::mt19937_64 rng(11);
  PreprocessOptions o;
  o.min_range_m = 1.0;
  o.max_range_m = 9.0;
  o.voxel_m = 0.4;
  o.max_points = 500;
  ScanPreprocessor pre;
  VoxelSelector sel;
  // Sizes that grow, shrink and grow again: stale scratch from a larger scan must not leak.
  for (int n : {3000, 200, 5000, 0, 1200}) {
    auto scan = randomScan(n, rng);
    if (n > 10) scan[5].p_L.x() = std::numeric_limits<float>::quiet_NaN();
    const auto expected = capPoints(voxelDownsample(cropRange(scan, o.min_range_m, o.max_range_m), o.voxel_m),
                                    o.max_points);
    const auto& got = pre.run(scan, o);
    REQUIRE(got.size() == expected.size());
    for (std::size_t i = 0; i < got.size(); ++i) {
      CHECK(got[i].t == expected[i].t);
      CHECK(got[i].p_L == expected[i].p_L);
    }
    std::vector<Eigen::Vector3f> p(scan.size());
    for (std::size_t i = 0; i < scan.size(); ++i) p[i] = scan[i].p_L;
    CHECK(sel.select(p, 0.7) == voxelSelect(p, 0.7));
    CHECK(sel.select(scan, 0.3) == voxelSelect(p, 0.3));
  }
}

TEST_CASE("ScanPreprocessor keeps the half-open time span and counts what it dropped", "[frontend][preprocess]") {
  std::mt19937_64 rng(12);
  auto scan = randomScan(2000, rng);  // t = 100 + 1e-5 i
  scan[10].p_L.y() = std::numeric_limits<float>::infinity();
  scan[20].p_L = {0.1f, 0.0f, 0.0f};  // inside min_range
  PreprocessOptions o;
  o.voxel_m = 0.0;  // keep every point that survives the span and the crop
  o.t_min = scan[5].t;
  o.t_max = scan[1500].t;  // excluded
  ScanPreprocessor pre;
  const auto& out = pre.run(scan, o);
  CHECK(pre.stats().outside_time == 5 + 500);
  CHECK(pre.stats().non_finite == 1);
  CHECK(pre.stats().outside_range == 1 + std::size_t(std::count_if(scan.begin() + 5, scan.begin() + 1500, [&](const LidarPoint& p) {
                                          return p.p_L.allFinite() && p.p_L.norm() > o.max_range_m;
                                        })));
  REQUIRE(!out.empty());
  CHECK(out.front().t == scan[5].t);
  CHECK(out.back().t < o.t_max);
  CHECK(out.size() == 1495 - pre.stats().non_finite - pre.stats().outside_range);
  PreprocessOptions bad = o;
  bad.t_max = bad.t_min;
  CHECK_FALSE(bad.isValid());
}

TEST_CASE("voxel keys: floorToInt equals std::floor; FlatKeyIndex finds what it holds after growing",
          "[frontend][preprocess]") {
  using namespace trail::frontend::detail;
  for (double x : {0.0, -0.0, 0.5, -0.5, 1.0, -1.0, 2.999999999, -2.999999999, 1e-300, -1e-300, 123456.75,
                   -123456.75, std::nextafter(-3.0, 0.0), std::nextafter(-3.0, -4.0), 1e12 + 0.5, -1e12 - 0.5})
    CHECK(floorToInt(x) == static_cast<std::int64_t>(std::floor(x)));
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> U(-1e5, 1e5);
  for (int i = 0; i < 10000; ++i) {
    const double x = U(rng);
    REQUIRE(floorToInt(x) == static_cast<std::int64_t>(std::floor(x)));
  }
  FlatKeyIndex index;
  index.reset(4);  // grows several times below
  std::vector<std::uint64_t> keys;
  for (int i = 0; i < 3000; ++i) {
    const std::uint64_t k = packVoxel(i % 17 - 8, i / 17 - 80, (i * 7) % 13 - 6);
    if (index.find(k) != FlatKeyIndex::kNone) continue;
    index.insert(k, static_cast<std::uint32_t>(keys.size()));
    keys.push_back(k);
  }
  REQUIRE(index.size() == keys.size());
  for (std::size_t i = 0; i < keys.size(); ++i) REQUIRE(index.find(keys[i]) == i);
  CHECK(index.find(packVoxel(1000, 1000, 1000)) == FlatKeyIndex::kNone);
  index.rebuild({keys.begin() + 10, keys.end()});
  CHECK(index.find(keys[5]) == FlatKeyIndex::kNone);
  CHECK(index.find(keys[10]) == 0);
}

TEST_CASE("voxelSelect: sorted path (compact clouds) and hash path (wide ones) both match a plain reference",
          "[frontend][preprocess]") {
  // Reference: group by voxel coordinates, centroid in index order, first nearest point.
  auto reference = [](const std::vector<Eigen::Vector3f>& pts, double v) {
    std::map<std::tuple<long, long, long>, std::vector<std::size_t>> groups;
    const double inv = 1.0 / v;  // the selector's arithmetic: p * (1 / v)
    for (std::size_t i = 0; i < pts.size(); ++i)
      if (pts[i].allFinite())
        groups[{static_cast<long>(std::floor(double(pts[i].x()) * inv)), static_cast<long>(std::floor(double(pts[i].y()) * inv)),
                static_cast<long>(std::floor(double(pts[i].z()) * inv))}]
            .push_back(i);
    std::vector<std::size_t> out;
    for (const auto& [key, idx] : groups) {
      Eigen::Vector3d c = Eigen::Vector3d::Zero();
      for (std::size_t i : idx) c += pts[i].cast<double>();
      c /= double(idx.size());
      std::size_t best = idx[0];
      double best_d2 = std::numeric_limits<double>::infinity();
      for (std::size_t i : idx) {
        const double d2 = (pts[i].cast<double>() - c).squaredNorm();
        if (d2 < best_d2) {
          best_d2 = d2;
          best = i;
        }
      }
      out.push_back(best);
    }
    std::sort(out.begin(), out.end());
    return out;
  };
  std::mt19937_64 rng(31);
  VoxelSelector sel;
  for (double half : {0.05, 3.0, 40.0, 1e5}) {  // one voxel ... 1e5 m: > 31 key bits (hash path)
    std::uniform_real_distribution<float> U(static_cast<float>(-half), static_cast<float>(half));
    std::vector<Eigen::Vector3f> pts(3000);
    for (auto& p : pts) p = Eigen::Vector3f(U(rng), U(rng), U(rng));
    for (std::size_t i = 0; i < pts.size(); i += 97) pts[i] = pts[i / 2];  // duplicates: ties
    pts[5] = Eigen::Vector3f(NAN, 0.0f, 0.0f);
    for (double v : {0.2, 0.5}) {
      INFO("half extent " << half << " m, voxel " << v << " m");
      const auto ref = reference(pts, v);
      CHECK(sel.select(pts, v) == ref);
      CHECK(voxelSelect(pts, v) == ref);
    }
  }
}
