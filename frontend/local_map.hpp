#pragma once
// Local map for point-to-plane association (DESIGN.md section 5 steps 7 and 9).
//
// Design (see bench/README.md "Frontend" for the measurements): a voxel hash of cells of
// edge cell_m (default 1 m = the association radius), each holding at most
// max_points_per_cell world points at least min_point_spacing_m apart (the map's voxel
// downsampling). k-nearest-neighbour search visits only the cells that intersect the
// query ball, so it is exact within max_dist and O(1) in the map size; inserting and
// cropping are O(points inserted) / O(cells). No map-sized kd-tree is ever rebuilt.
//
// Thread-safety: const member functions may run concurrently; insert/crop must not run
// concurrently with anything else.
#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "frontend/voxel_key.hpp"

namespace trail::frontend {

struct LocalMapOptions {
  double cell_m = 1.0;                 ///< [m] hash cell edge
  std::size_t max_points_per_cell = 20;  ///< bound per cell
  double min_point_spacing_m = 0.2;    ///< [m] a new point closer than this to a stored one is dropped
  double radius_m = 80.0;              ///< [m] cells whose centre is farther from the robot are removed
  std::size_t knn = 5;                 ///< neighbours of a plane fit
  double max_knn_dist_m = 1.0;         ///< [m] the k-th neighbour must be this close
  double max_plane_dist_m = 0.1;       ///< [m] max |n^T (m_i - q)| of the fit
  double min_in_plane_ratio = 0.01;    ///< l_mid / l_max of the fit covariance (rejects lines)
  /// l_min / (l_0 + l_1 + l_2) of the fit's covariance; 0 = no limit (the default: DESIGN.md
  /// 5.7 has only the distance gate). Rejects fits across an edge that the 0.1 m distance
  /// gate passes, and curved patches too (see the notes of issue 5 for the trade-off).
  double max_plane_curvature = 0.0;
  /// Visibility gate of associate() when given a viewpoint: a plane is rejected when the
  /// viewpoint lies behind the side its points were seen from, or when its points were seen
  /// from both sides (both faces of a thin wall). Sides count only where the cosine between
  /// the normal and the viewing direction exceeds this (grazing views decide nothing).
  double visibility_min_cos = 0.1;
  bool visibility_check = true;

  bool isValid(std::string* why = nullptr) const;
};

/// A plane for the residual r_L = n_W^T (x_W - q_W).
struct PlaneMatch {
  Eigen::Vector3d n_W = Eigen::Vector3d::UnitZ();  ///< unit normal (world)
  Eigen::Vector3d q_W = Eigen::Vector3d::Zero();   ///< point on the plane: the neighbours' centroid
};

class LocalMap {
 public:
  explicit LocalMap(const LocalMapOptions& options = {});

  const LocalMapOptions& options() const { return options_; }
  std::size_t size() const { return num_points_; }   ///< stored points
  std::size_t numCells() const { return cells_.size(); }
  bool empty() const { return num_points_ == 0; }
  void clear();

  /// Adds deskewed world points (downsampled on insert), then removes cells farther than
  /// radius_m from position_W. position_W is where the points were seen from (the sensor at
  /// the scan end): each point keeps its viewing direction for the visibility gate. Returns
  /// the number of points actually stored.
  std::size_t insert(const std::vector<Eigen::Vector3d>& p_W, const Eigen::Vector3d& position_W);
  /// Removes every cell whose centre is farther than radius_m from position_W.
  void cropAround(const Eigen::Vector3d& position_W);

  /// Up to k stored points within max_dist_m of query, nearest first (exact). Returns count.
  std::size_t knn(const Eigen::Vector3d& query_W, std::size_t k, double max_dist_m,
                  std::vector<Eigen::Vector3d>* neighbors, std::vector<double>* sq_dists) const;

  /// Plane association of one point: k = options().knn nearest, the k-th within
  /// max_knn_dist_m, PCA plane with max |n^T(m_i - q)| <= max_plane_dist_m; else none.
  /// With viewpoint_W (the sensor that saw x_W) and options().visibility_check, also the
  /// visibility gate: a point seen from the far side of a thin wall must not match the
  /// near face, 0.2 m away and perfectly planar, that the map holds from the other room.
  std::optional<PlaneMatch> associate(const Eigen::Vector3d& x_W,
                                      const std::optional<Eigen::Vector3d>& viewpoint_W = std::nullopt) const;
  /// associate() for a batch seen from one viewpoint. num_threads > 1 splits the batch over
  /// the TBB worker threads of the caller's task arena (the answer is identical to the
  /// serial one); queries are visited in cell order.
  std::vector<std::optional<PlaneMatch>> associate(const std::vector<Eigen::Vector3d>& x_W, int num_threads = 1,
                                                   const std::optional<Eigen::Vector3d>& viewpoint_W = std::nullopt) const;
  /// Working memory of the batch associate() below, kept by the caller (one per caller).
  struct AssociateScratch {
    std::vector<std::pair<std::uint64_t, std::size_t>> order;
  };
  /// The batch associate() into *out (resized to x_W.size()): with *out and *scratch kept
  /// across calls, no heap allocation once their sizes have been seen.
  void associate(const std::vector<Eigen::Vector3d>& x_W, std::vector<std::optional<PlaneMatch>>* out,
                 AssociateScratch* scratch, int num_threads = 1,
                 const std::optional<Eigen::Vector3d>& viewpoint_W = std::nullopt) const;

  /// All stored points (copy; for tests, visualisation).
  std::vector<Eigen::Vector3d> points() const;

 private:
  // A cell's points live in pool_[slot * max_points_per_cell, + count): one allocation
  // for the whole map and one fewer pointer chase per visited cell.
  struct Cell {
    Eigen::Vector3i index = Eigen::Vector3i::Zero();  ///< integer cell coordinates
    std::uint32_t slot = 0;
    std::uint32_t count = 0;
  };
  using Key = std::uint64_t;
  Eigen::Vector3i cellIndex(const Eigen::Vector3d& p) const;
  static Key pack(const Eigen::Vector3i& c);

  LocalMapOptions options_;
  std::vector<Cell> cells_;        ///< dense; cell_keys_[i] is the key of cells_[i]
  std::vector<Key> cell_keys_;
  detail::FlatKeyIndex index_;     ///< key -> position in cells_
  std::vector<Eigen::Vector3f> pool_;
  std::vector<Eigen::Vector3f> pool_view_;  ///< per pool_ entry: unit direction point -> sensor
  std::vector<std::uint32_t> free_slots_;
  std::size_t num_points_ = 0;
};

}  // namespace trail::frontend
