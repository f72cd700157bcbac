#include <catch2/catch.hpp>

#include <algorithm>
#include <random>
#include <thread>

#include "frontend/kdtree.hpp"
#include "frontend/local_map.hpp"
#include "synthetic.hpp"

using namespace trail::frontend;
namespace syn = trail::frontend::testing;

namespace {
std::vector<double> bruteSqDists(const std::vector<Eigen::Vector3d>& pts, const Eigen::Vector3d& q, std::size_t k,
                                 double max_d) {
  std::vector<double> d;
  for (const auto& p : pts) {
    const double d2 = (p - q).squaredNorm();
    if (d2 <= max_d * max_d) d.push_back(d2);
  }
  std::sort(d.begin(), d.end());
  if (d.size() > k) d.resize(k);
  return d;
}
}  // namespace

TEST_CASE("KdTree3f kNN agrees with brute force", "[frontend][map]") {
  std::mt19937_64 rng(21);
  std::uniform_real_distribution<float> U(-5.0f, 5.0f);
  std::vector<Eigen::Vector3f> pts(3000);
  for (auto& p : pts) p = Eigen::Vector3f(U(rng), U(rng), U(rng));
  const KdTree3f tree(pts);
  REQUIRE(tree.size() == pts.size());
  std::vector<std::size_t> idx;
  std::vector<float> d2;
  for (int t = 0; t < 200; ++t) {
    const Eigen::Vector3f q(U(rng), U(rng), U(rng));
    REQUIRE(tree.knn(q, 8, &idx, &d2) == 8);
    std::vector<float> brute;
    for (const auto& p : pts) brute.push_back((p - q).squaredNorm());
    std::sort(brute.begin(), brute.end());
    for (int i = 0; i < 8; ++i) {
      CHECK(d2[i] == Approx(brute[i]).margin(1e-6));
      CHECK((pts[idx[i]] - q).squaredNorm() == Approx(d2[i]).margin(1e-6));
    }
  }
  CHECK(tree.knn(Eigen::Vector3f::Zero(), 5000, &idx, &d2) == pts.size());
}

TEST_CASE("GridKnn3f: exact kNN within its radius, the kd-tree's answer, after rebuilds", "[frontend][map]") {
  std::mt19937_64 rng(23);
  GridKnn3f grid;
  // Rounds: dense, denser, sparse; a cluster packed so tight that hundreds of candidates
  // fall in each query's cells (the candidate buffer is cut while scanning); and two
  // clusters 400 m apart along every axis (a cell box too wide for the dense table: the
  // hash index serves); and a lattice of duplicated points (equal distances everywhere: the
  // lower index wins) queried also from just outside its box. The grid's cells are twice the
  // radius unless the last rebuild was dense: rounds 0, 3, 5 and the second 4 run on wide
  // cells, 1, 2 and the first 4 on cells of the radius (round 4: the hash index on both).
  for (int round : {0, 1, 2, 3, 4, 5, 2, 4}) {
    const float half = round == 0 ? 3.0f : round == 1 ? 2.0f : round == 2 ? 6.0f : round == 3 ? 0.5f : 3.0f;
    std::uniform_real_distribution<float> U(-half, half);
    std::vector<Eigen::Vector3f> pts(round == 2 ? 500 : round == 3 ? 3000 : 2500);
    for (auto& p : pts) p = Eigen::Vector3f(U(rng), U(rng), U(rng));
    if (round == 4)
      for (std::size_t i = 0; i < pts.size(); i += 2) pts[i] += Eigen::Vector3f(400.0f, 400.0f, 400.0f);
    if (round == 5)
      for (std::size_t i = 0; i < pts.size(); ++i) {
        const std::size_t j = i % 1000;  // each lattice point two or three times
        pts[i] = 0.25f * Eigen::Vector3f(float(j % 10), float(j / 10 % 10), float(j / 100)) - Eigen::Vector3f::Constant(1.2f);
      }
    const double r = 0.8;
    grid.rebuild(pts, r);
    REQUIRE(grid.points() == pts);
    const KdTree3f tree(pts);
    std::vector<std::size_t> gi, ti;
    std::vector<float> gd, td;
    int full = 0, partial = 0;
    for (int t = 0; t < 300; ++t) {
      Eigen::Vector3f q = t % 2 ? pts[std::size_t(t) % pts.size()] : Eigen::Vector3f(U(rng), U(rng), U(rng));
      if (round == 4 && t % 4 == 2) q += Eigen::Vector3f(400.0f, 400.0f, 400.0f);
      if (round == 5 && t % 4 == 2) q = Eigen::Vector3f(U(rng), U(rng), U(rng)).normalized() * 2.2f;  // outside the box
      const std::size_t n = grid.knn(q, 10, &gi, &gd);
      // Brute force: every point within r, nearest first (index breaks ties).
      std::vector<std::pair<float, std::size_t>> brute;
      for (std::size_t i = 0; i < pts.size(); ++i) {
        const float d2 = (pts[i] - q).squaredNorm();
        if (d2 <= float(r * r)) brute.push_back({d2, i});
      }
      std::sort(brute.begin(), brute.end());
      REQUIRE(n == std::min<std::size_t>(10, brute.size()));
      for (std::size_t i = 0; i < n; ++i) {
        CHECK(gi[i] == brute[i].second);
        CHECK(gd[i] == brute[i].first);
      }
      // Where all k lie within r, the kd-tree returns the same neighbours.
      if (n == 10) {
        ++full;
        REQUIRE(tree.knn(q, 10, &ti, &td) == 10);
        for (std::size_t i = 0; i < n; ++i) CHECK(td[i] == Approx(gd[i]).margin(1e-6));
      } else {
        ++partial;
      }
    }
    if (round != 2) CHECK(full > 20);
    if (round == 2) CHECK(partial > 20);
  }
  std::vector<std::size_t> gi;
  std::vector<float> gd;
  CHECK(grid.knn(Eigen::Vector3f(1e6f, 0.0f, 0.0f), 5, &gi, &gd) == 0);
  CHECK(grid.knn(Eigen::Vector3f(NAN, 0.0f, 0.0f), 5, &gi, &gd) == 0);
}

TEST_CASE("GridKnn3f sub-cell samples: the lowest index of every occupied sub-cell, ascending", "[frontend][map]") {
  std::mt19937_64 rng(29);
  GridKnn3f grid;
  for (const int r : {1, 2, 3, 4}) {
    // A few thousand points on planes and in a blob, some far out (the hash path).
    std::uniform_real_distribution<float> U(-5.0f, 5.0f);
    std::vector<Eigen::Vector3f> pts(3000);
    for (std::size_t i = 0; i < pts.size(); ++i) {
      pts[i] = Eigen::Vector3f(U(rng), U(rng), i % 3 == 0 ? -1.5f : U(rng) * 0.3f);
      if (r >= 3 && i % 7 == 0) pts[i] += Eigen::Vector3f(500.0f, -500.0f, 500.0f);
    }
    const double cell = 0.9;
    grid.rebuild(pts, cell, r);
    const std::vector<std::size_t> got = grid.subcellSamples();
    // Brute force: sub-cell key per point (voxel edge cell / r), lowest index per key.
    std::vector<std::pair<std::array<long long, 3>, std::size_t>> first;
    for (std::size_t i = 0; i < pts.size(); ++i) {
      std::array<long long, 3> key{};
      for (int a = 0; a < 3; ++a) key[std::size_t(a)] = static_cast<long long>(std::floor(double(pts[i][a]) / cell * r));
      first.push_back({key, i});
    }
    std::sort(first.begin(), first.end());
    std::vector<std::size_t> want;
    for (std::size_t i = 0; i < first.size(); ++i)
      if (i == 0 || first[i].first != first[i - 1].first) want.push_back(first[i].second);
    std::sort(want.begin(), want.end());
    CHECK(got == want);
    CHECK(want.size() > 100);
    if (r == 1) CHECK(want.size() < pts.size() / 4);
  }
  grid.rebuild({}, 1.0, 2);
  CHECK(grid.subcellSamples().empty());
  grid.rebuild({Eigen::Vector3f(1.0f, 2.0f, 3.0f)}, 1.0);  // subcells 0: no sampling
  CHECK(grid.subcellSamples().empty());
}

TEST_CASE("LocalMap kNN is exact within the search radius (vs brute force)", "[frontend][map]") {
  LocalMapOptions o;
  o.min_point_spacing_m = 0.0;
  o.max_points_per_cell = 1000;
  o.radius_m = 1000.0;
  LocalMap map(o);
  std::mt19937_64 rng(22);
  std::uniform_real_distribution<double> U(-4.0, 4.0);
  std::vector<Eigen::Vector3d> pts(5000);
  for (auto& p : pts) p = Eigen::Vector3d(U(rng), U(rng), U(rng));
  REQUIRE(map.insert(pts, Eigen::Vector3d::Zero()) == pts.size());
  CHECK(map.size() == pts.size());
  std::vector<Eigen::Vector3d> nb;
  std::vector<double> d2;
  for (double max_d : {0.3, 1.0, 2.5}) {
    for (int t = 0; t < 100; ++t) {
      const Eigen::Vector3d q(U(rng), U(rng), U(rng));
      const auto brute = bruteSqDists(pts, q, 7, max_d);
      REQUIRE(map.knn(q, 7, max_d, &nb, &d2) == brute.size());
      for (std::size_t i = 0; i < brute.size(); ++i) {
        CHECK(d2[i] == Approx(brute[i]).margin(1e-5));
        CHECK((nb[i] - q).squaredNorm() == Approx(brute[i]).margin(1e-4));
      }
    }
  }
}

TEST_CASE("LocalMap downsamples on insert: spacing and per-cell bound", "[frontend][map]") {
  LocalMapOptions o;
  o.max_points_per_cell = 10;
  o.min_point_spacing_m = 0.2;
  LocalMap map(o);
  std::mt19937_64 rng(23);
  std::uniform_real_distribution<double> U(0.0, 0.999);
  std::vector<Eigen::Vector3d> pts(2000);
  for (auto& p : pts) p = Eigen::Vector3d(U(rng), U(rng), U(rng));  // all in one cell
  map.insert(pts, Eigen::Vector3d::Zero());
  CHECK(map.numCells() == 1);
  CHECK(map.size() == 10);
  const auto stored = map.points();
  for (std::size_t i = 0; i < stored.size(); ++i)
    for (std::size_t j = i + 1; j < stored.size(); ++j) CHECK((stored[i] - stored[j]).norm() >= 0.2 - 1e-6);
}

TEST_CASE("plane association on a synthetic plane", "[frontend][map]") {
  LocalMap map;
  std::mt19937_64 rng(24);
  const Eigen::Vector3d n_true = Eigen::Vector3d(0.3, -0.2, 1.0).normalized();
  const Eigen::Vector3d a = n_true.unitOrthogonal(), b = n_true.cross(a);
  std::vector<Eigen::Vector3d> plane;
  syn::addPatch(&plane, Eigen::Vector3d(0, 0, 2) - 10 * a - 10 * b, 20 * a, 20 * b, 40000, 0.005, rng);
  map.insert(plane, Eigen::Vector3d::Zero());
  REQUIRE(map.size() > 1000);

  std::vector<Eigen::Vector3d> queries;
  std::uniform_real_distribution<double> U(-8.0, 8.0);
  for (int i = 0; i < 200; ++i) queries.push_back(Eigen::Vector3d(0, 0, 2) + U(rng) * a + U(rng) * b + 0.05 * n_true);
  const auto matches = map.associate(queries);
  REQUIRE(matches.size() == queries.size());
  std::size_t ok = 0;
  for (std::size_t i = 0; i < queries.size(); ++i) {
    if (!matches[i]) continue;
    ++ok;
    CHECK(matches[i]->n_W.norm() == Approx(1.0));
    CHECK(std::abs(matches[i]->n_W.dot(n_true)) > 0.99);
    CHECK(std::abs(matches[i]->n_W.dot(queries[i] - matches[i]->q_W)) == Approx(0.05).margin(0.02));
  }
  CHECK(ok >= 195);

  // Far from the plane: the 5th neighbour is beyond 1 m.
  CHECK_FALSE(map.associate(Eigen::Vector3d(0, 0, 2) + 3.0 * n_true).has_value());

  // Concurrent const queries give the same answers as serial ones.
  std::vector<std::optional<PlaneMatch>> par(queries.size());
  std::thread t1([&] {
    for (std::size_t i = 0; i < queries.size(); i += 2) par[i] = map.associate(queries[i]);
  });
  std::thread t2([&] {
    for (std::size_t i = 1; i < queries.size(); i += 2) par[i] = map.associate(queries[i]);
  });
  t1.join();
  t2.join();
  const auto threaded = map.associate(queries, 2);  // the parallel batch path
  for (std::size_t i = 0; i < queries.size(); ++i) {
    REQUIRE(par[i].has_value() == matches[i].has_value());
    REQUIRE(threaded[i].has_value() == matches[i].has_value());
    if (par[i]) CHECK(par[i]->n_W == matches[i]->n_W);
    if (threaded[i]) CHECK(threaded[i]->q_W == matches[i]->q_W);
  }

  // The batch into a caller's vector and scratch, reused over a larger, a smaller and an
  // empty batch (stale entries must not survive): the same answers.
  std::vector<std::optional<PlaneMatch>> into(500, PlaneMatch{});
  LocalMap::AssociateScratch scratch;
  for (const std::size_t n : {queries.size(), std::size_t(37), std::size_t(0), queries.size()}) {
    const std::vector<Eigen::Vector3d> sub(queries.begin(), queries.begin() + std::ptrdiff_t(n));
    map.associate(sub, &into, &scratch, n == 37 ? 2 : 1);
    REQUIRE(into.size() == n);
    for (std::size_t i = 0; i < n; ++i) {
      REQUIRE(into[i].has_value() == matches[i].has_value());
      if (into[i]) CHECK(into[i]->q_W == matches[i]->q_W);
    }
  }
}

TEST_CASE("plane association rejects non-planar and line neighbourhoods", "[frontend][map]") {
  LocalMap map;
  map.insert({{0, 0, 0}, {0.5, 0, 0}, {0, 0.5, 0}, {0, 0, 0.5}, {0.5, 0.5, 0.5}, {0.5, 0, 0.5}},
             Eigen::Vector3d::Zero());
  CHECK_FALSE(map.associate(Eigen::Vector3d(0.25, 0.25, 0.25)).has_value());

  LocalMap line;
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < 20; ++i) pts.emplace_back(0.25 * i, 0, 0);
  line.insert(pts, Eigen::Vector3d::Zero());
  CHECK_FALSE(line.associate(Eigen::Vector3d(2.0, 0.05, 0)).has_value());

  LocalMap sparse;  // only 4 points: fewer than k = 5
  sparse.insert({{0, 0, 0}, {0.3, 0, 0}, {0, 0.3, 0}, {0.3, 0.3, 0}}, Eigen::Vector3d::Zero());
  CHECK_FALSE(sparse.associate(Eigen::Vector3d(0.15, 0.15, 0.01)).has_value());
}

TEST_CASE("bounded map radius removes far cells", "[frontend][map]") {
  LocalMapOptions o;
  o.radius_m = 50.0;
  LocalMap map(o);
  std::mt19937_64 rng(25);
  map.insert(syn::groundPlane(5000, 5.0, rng), Eigen::Vector3d::Zero());
  const std::size_t near_origin = map.size();
  REQUIRE(near_origin > 0);
  std::vector<Eigen::Vector3d> far = syn::groundPlane(5000, 5.0, rng);
  for (auto& p : far) p.x() += 100.0;
  map.insert(far, Eigen::Vector3d(100.0, 0.0, 0.0));  // robot moved 100 m: origin cells out of range
  for (const auto& p : map.points()) CHECK(p.x() > 40.0);
  std::vector<Eigen::Vector3d> nb;
  std::vector<double> d2;
  CHECK(map.knn(Eigen::Vector3d(0, 0, -1), 5, 1.0, &nb, &d2) == 0);
  CHECK(map.knn(Eigen::Vector3d(100, 0, -1), 5, 1.0, &nb, &d2) == 5);
  map.cropAround(Eigen::Vector3d(1000, 0, 0));
  CHECK(map.empty());
  CHECK(map.numCells() == 0);
}

#include "frontend/normals.hpp"
#include "frontend/radar_filter.hpp"
#include "frontend/weighting.hpp"

TEST_CASE("default options of every frontend stage are valid; bad ones say why", "[frontend]") {
  CHECK(LocalMapOptions{}.isValid());
  CHECK(NormalOptions{}.isValid());
  CHECK(DegeneracyOptions{}.isValid());
  CHECK(WeightOptions{}.isValid());
  CHECK(RadarFilterOptions{}.isValid());
  CHECK(EgoVelocityOptions{}.isValid());
  std::string why;
  LocalMapOptions m;
  m.knn = 100;
  CHECK_FALSE(m.isValid(&why));
  CHECK(why.find("knn") != std::string::npos);
  DegeneracyOptions d;
  d.tau = 1.5;
  CHECK_FALSE(d.isValid(&why));
  WeightOptions w;
  w.eta = -1.0;
  CHECK_FALSE(w.isValid(&why));
  RadarFilterOptions r;
  r.delta_v_mps = 0.0;
  CHECK_FALSE(r.isValid(&why));
}

TEST_CASE("plane association: the visibility gate keeps a thin wall's faces apart", "[frontend][map]") {
  // A 0.2 m thick wall in the plane y = 0: the south face (y = -0.1) seen from the south
  // room, later the north face (y = +0.1) from the north room.
  std::mt19937_64 rng(31);
  std::vector<Eigen::Vector3d> south, north;
  syn::addPatch(&south, {-3, -0.1, 0}, {6, 0, 0}, {0, 0, 3}, 3000, 0.002, rng);
  syn::addPatch(&north, {-3, 0.1, 0}, {6, 0, 0}, {0, 0, 3}, 3000, 0.002, rng);
  const Eigen::Vector3d view_s(0, -3, 1.5), view_n(0, 3, 1.5);
  LocalMap map;
  map.insert(south, view_s);
  const Eigen::Vector3d q_north(0.3, 0.1, 1.2);  // a point on the north face

  // Without a viewpoint the north point matches the south face: planar, 0.2 m away.
  const auto blind = map.associate(q_north);
  REQUIRE(blind.has_value());
  CHECK(std::abs(blind->n_W.dot(q_north - blind->q_W)) == Approx(0.2).margin(0.01));
  // Seen from the north room it is behind the south face: rejected.
  CHECK_FALSE(map.associate(q_north, view_n).has_value());
  // A point in front of the south face seen from the south still matches.
  const Eigen::Vector3d q_south(0.3, -0.12, 1.2);
  const auto front = map.associate(q_south, view_s);
  REQUIRE(front.has_value());
  CHECK(std::abs(front->n_W.y()) > 0.99);
  // The batch path applies the same gate.
  const auto batch = map.associate(std::vector<Eigen::Vector3d>{q_north, q_south}, 1, view_n);
  CHECK_FALSE(batch[0].has_value());
  CHECK_FALSE(batch[1].has_value());  // the south face seen from the north: also behind it

  // After the north face is inserted (cells the south face filled to max_points_per_cell
  // keep only a few of its points), the north point matches the north face or nothing,
  // never the south face.
  map.insert(north, view_n);
  const auto found = map.associate(q_north, view_n);
  if (found) CHECK(std::abs(found->n_W.dot(q_north - found->q_W)) < 0.02);
  // With room for both faces and a wall thicker than the map spacing, the north face is
  // found from the north; from the south the same point is behind the south face.
  LocalMapOptions roomy;
  roomy.max_points_per_cell = 64;
  std::vector<Eigen::Vector3d> north_far;
  syn::addPatch(&north_far, {-3, 0.4, 0}, {6, 0, 0}, {0, 0, 3}, 3000, 0.002, rng);
  LocalMap both(roomy);
  both.insert(south, view_s);
  both.insert(north_far, view_n);
  const Eigen::Vector3d q_far(0.3, 0.41, 1.2);
  const auto found2 = both.associate(q_far, view_n);
  REQUIRE(found2.has_value());
  CHECK(std::abs(found2->n_W.dot(q_far - found2->q_W)) < 0.03);
  CHECK_FALSE(both.associate(Eigen::Vector3d(0.3, -0.09, 1.2), view_n).has_value());
  // Grazing views decide nothing: a floor seen edge-on is still usable.
  LocalMap floor;
  std::vector<Eigen::Vector3d> f;
  syn::addPatch(&f, {-3, -3, 0}, {6, 0, 0}, {0, 6, 0}, 4000, 0.002, rng);
  floor.insert(f, Eigen::Vector3d(0, 0, 1.0));
  CHECK(floor.associate(Eigen::Vector3d(0.5, 0.5, 0.01), Eigen::Vector3d(0, 0, 1.0)).has_value());
  CHECK(floor.associate(Eigen::Vector3d(2.5, 0.5, 0.01), Eigen::Vector3d(-60, 0, 0.05)).has_value());
  // Switched off, the gate lets the far-face match through again.
  LocalMapOptions off;
  off.visibility_check = false;
  LocalMap ungated(off);
  ungated.insert(south, view_s);
  CHECK(ungated.associate(q_north, view_n).has_value());
}

TEST_CASE("plane association: the optional curvature gate rejects fits across an edge", "[frontend][map]") {
  // A floor (z = 0, x < 0) meeting a wall (x = 0): a query at the edge draws neighbours
  // from both. The fit is tilted but within the 0.1 m distance gate (max 0.022 m here, its
  // curvature 0.029); max_plane_curvature 0.01 rejects it.
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 11; ++j) pts.emplace_back(-0.1 * i - 0.05, 0.1 * j, 0.0);
  for (int k = 0; k < 3; ++k)
    for (int j = 0; j < 11; ++j) pts.emplace_back(0.0, 0.1 * j + 0.05, 0.05 + 0.1 * k);
  LocalMapOptions o;
  o.min_point_spacing_m = 0.05;
  o.max_points_per_cell = 200;  // keep every point of this small scene
  const Eigen::Vector3d view(-2, 0.5, 1);
  LocalMap plain(o);
  plain.insert(pts, view);
  const Eigen::Vector3d q(-0.06, 0.52, 0.06);
  REQUIRE(plain.associate(q).has_value());
  o.max_plane_curvature = 0.01;
  LocalMap gated(o);
  gated.insert(pts, view);
  CHECK_FALSE(gated.associate(q).has_value());
  // Flat patches of the floor and of the wall still pass the same gate.
  CHECK(gated.associate(Eigen::Vector3d(-0.4, 0.5, 0.0)).has_value());
  CHECK(gated.associate(Eigen::Vector3d(0.0, 0.5, 0.2)).has_value());
  LocalMapOptions bad;
  bad.max_plane_curvature = 0.5;
  std::string why;
  CHECK_FALSE(bad.isValid(&why));
  CHECK(why.find("max_plane_curvature") != std::string::npos);
}
