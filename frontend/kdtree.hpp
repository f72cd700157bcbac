#pragma once
// A small k-nearest-neighbour adaptor over nanoflann (kept out of public headers).
// Build once over a fixed point set; const queries are thread-safe.
#include <Eigen/Core>
#include <cstddef>
#include <memory>
#include <vector>

namespace trail::frontend {

class KdTree3f {
 public:
  /// Builds a static kd-tree over `points` (copied). Cost ~0.2 us per point.
  explicit KdTree3f(std::vector<Eigen::Vector3f> points);
  ~KdTree3f();
  KdTree3f(KdTree3f&&) noexcept;
  KdTree3f& operator=(KdTree3f&&) noexcept;
  KdTree3f(const KdTree3f&) = delete;
  KdTree3f& operator=(const KdTree3f&) = delete;

  std::size_t size() const;
  const std::vector<Eigen::Vector3f>& points() const;

  /// The min(k, size()) nearest points to `query`, nearest first: indices into points()
  /// and squared distances [m^2]. Returns the number found. Thread-safe.
  std::size_t knn(const Eigen::Vector3f& query, std::size_t k, std::vector<std::size_t>* indices,
                  std::vector<float>* sq_dists) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Exact k nearest neighbours within a fixed radius, on a uniform grid of cells of that
/// radius (a query visits the 8 cells nearest to it, and the other 19 of the 27 around it
/// only when the k found are not provably the nearest). For a small scan subsample with a
/// neighbour-distance bound this beats building a kd-tree; the scan normals use it, the
/// kd-tree above is the reference it is tested against. Cells are found through a table over
/// the points' bounding box (a hash index when that box exceeds 2^20 cells). Build once;
/// const queries are thread-safe. Buffers are reused by rebuild().
class GridKnn3f {
 public:
  GridKnn3f();
  ~GridKnn3f();
  GridKnn3f(const GridKnn3f&) = delete;
  GridKnn3f& operator=(const GridKnn3f&) = delete;

  /// Indexes `points` (copied; all finite); max_dist_m > 0 is the search radius, and the
  /// cell edge twice that, or once that with subcells 3 or 4 or when the last rebuild's points
  /// were dense (a choice of speed only: the neighbours are the same). With subcells r in [1, 4] it also
  /// takes a voxel subsample (voxel edge max_dist_m / r): the lowest-index point of every
  /// occupied voxel (subcellSamples), each cell split into its voxels -- no hashing beyond
  /// the cell lookup.
  void rebuild(const std::vector<Eigen::Vector3f>& points, double max_dist_m, int subcells = 0);
  const std::vector<Eigen::Vector3f>& points() const;
  /// The last rebuild's sub-cell samples: indices into points(), ascending (empty when it
  /// was called with subcells 0).
  const std::vector<std::size_t>& subcellSamples() const;

  /// The min(k, 64, found) nearest points within max_dist_m of `query`, nearest first (ties:
  /// lower index first): indices into points() and squared distances. Returns the count.
  std::size_t knn(const Eigen::Vector3f& query, std::size_t k, std::vector<std::size_t>* indices,
                  std::vector<float>* sq_dists) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace trail::frontend
