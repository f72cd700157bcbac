#include <catch2/catch.hpp>

#include <algorithm>
#include <cstdint>
#include <numeric>
#include <random>
#include <vector>

#include "frontend/rank_select_impl.hpp"

namespace det = trail::frontend::detail;

namespace {
/// Distances drawn from `levels` values when levels > 0 (ties certain for n > levels), or
/// continuous (distinct) otherwise.
std::vector<float> draw(std::mt19937& rng, std::size_t n, int levels) {
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::uniform_int_distribution<int> l(0, std::max(levels - 1, 0));
  std::vector<float> d(n);
  for (auto& x : d) x = levels > 0 ? 0.125f * float(l(rng)) : u(rng);
  return d;
}
}  // namespace

TEST_CASE("rank selection: the k nearest in order, ties by arrival or by id, distinct or tied", "[frontend][map]") {
  std::mt19937 rng(7);
  for (int levels : {0, 3, 12}) {
    for (std::size_t n : {0u, 1u, 2u, 9u, 10u, 11u, 33u, 64u, 200u, 256u}) {
      for (std::size_t k : {1u, 5u, 10u, 64u}) {
        CAPTURE(levels, n, k);
        const std::vector<float> d0 = draw(rng, n, levels);
        const std::size_t m = std::min(n, k);
        // By arrival: the stable order of the distances.
        std::vector<std::size_t> order(n);
        std::iota(order.begin(), order.end(), 0);
        std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return d0[a] < d0[b]; });
        std::vector<float> d = d0, rd(k + 1);
        std::vector<std::uint16_t> p(n), rp(k + 1);
        std::iota(p.begin(), p.end(), std::uint16_t{0});
        REQUIRE(det::rankSelectByArrival(d.data(), p.data(), n, k, rd.data(), rp.data()) == m);
        for (std::size_t i = 0; i < m; ++i) {
          CHECK(p[i] == order[i]);
          CHECK(d[i] == d0[order[i]]);
        }
        // By id: ids a permutation, so the arrival order and the id order differ.
        std::vector<std::int32_t> id0(n);
        std::iota(id0.begin(), id0.end(), 100);
        std::shuffle(id0.begin(), id0.end(), rng);
        std::vector<std::size_t> by_id(n);
        std::iota(by_id.begin(), by_id.end(), 0);
        std::sort(by_id.begin(), by_id.end(), [&](std::size_t a, std::size_t b) {
          return d0[a] < d0[b] || (d0[a] == d0[b] && id0[a] < id0[b]);
        });
        d = d0;
        std::vector<std::int32_t> id = id0, rid(k + 1);
        REQUIRE(det::rankSelectById(d.data(), id.data(), n, k, rd.data(), rid.data()) == m);
        for (std::size_t i = 0; i < m; ++i) {
          CHECK(id[i] == id0[by_id[i]]);
          CHECK(d[i] == d0[by_id[i]]);
        }
      }
    }
  }
}

TEST_CASE("rank selection: the distinct-distance ranks detect every tie", "[frontend][map]") {
  std::uint32_t rank[4];
  const float distinct[4] = {0.3f, 0.1f, 0.4f, 0.2f};
  REQUIRE(det::rankDistinct(distinct, 4, rank));
  CHECK(rank[0] == 2);
  CHECK(rank[1] == 0);
  CHECK(rank[2] == 3);
  CHECK(rank[3] == 1);
  const float one_tie[4] = {0.3f, 0.1f, 0.3f, 0.2f};
  CHECK_FALSE(det::rankDistinct(one_tie, 4, rank));
  const float all_equal[3] = {1.0f, 1.0f, 1.0f};
  CHECK_FALSE(det::rankDistinct(all_equal, 3, rank));
  CHECK(det::rankDistinct(distinct, 0, rank));
}
