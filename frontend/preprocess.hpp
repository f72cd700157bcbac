#pragma once
// LiDAR preprocessing (DESIGN.md section 5): range crop, voxel downsampling, point cap.
// Plain functions over plain data. Every output point is one of the input points (never
// an average), so each keeps its own timestamp for the estimator's deskew.
#include <Eigen/Core>
#include <cstddef>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "sensors/types.hpp"

namespace trail::frontend {

struct PreprocessOptions {
  double min_range_m = 0.5;    ///< [m] drop points closer than this (robot body, rain)
  double max_range_m = 100.0;  ///< [m] drop points farther than this
  double voxel_m = 0.2;        ///< [m] voxel edge of the downsampling grid; <= 0 disables
  std::size_t max_points = 0;  ///< cap after downsampling (uniform stride); 0 = no cap
  /// [s] ScanPreprocessor only: keep points with t_min <= t < t_max (one window of a scan).
  double t_min = -std::numeric_limits<double>::infinity();
  double t_max = std::numeric_limits<double>::infinity();

  bool isValid(std::string* why = nullptr) const;
};

/// Keep points with min_range_m <= |p_L| <= max_range_m and finite coordinates; order kept.
std::vector<sensors::LidarPoint> cropRange(const std::vector<sensors::LidarPoint>& points,
                                           double min_range_m, double max_range_m);

/// Indices (ascending) of one representative per occupied voxel of edge voxel_m: the point
/// nearest to the voxel's centroid. Non-finite points are skipped. voxel_m <= 0 keeps all.
std::vector<std::size_t> voxelSelect(const std::vector<Eigen::Vector3f>& points, double voxel_m);
std::vector<std::size_t> voxelSelect(const std::vector<Eigen::Vector3d>& points, double voxel_m);

/// voxelSelect applied to scan points (timestamps and intensities preserved).
std::vector<sensors::LidarPoint> voxelDownsample(const std::vector<sensors::LidarPoint>& points,
                                                 double voxel_m);
std::vector<Eigen::Vector3d> voxelDownsample(const std::vector<Eigen::Vector3d>& points,
                                             double voxel_m);

/// The uniform stride of capPoints, for callers that cap an index list or a subset in place:
/// capCount(n, max) items are kept (max == 0: all), the i-th being item capIndex(i, n, m) =
/// floor(i n / m) — deterministic and spread over the whole input.
inline std::size_t capCount(std::size_t n, std::size_t max_points) {
  return max_points == 0 || n <= max_points ? n : max_points;
}
inline std::size_t capIndex(std::size_t i, std::size_t n, std::size_t m) { return i * n / m; }

/// Deterministic uniform-stride selection of at most max_points points (0 = keep all).
std::vector<sensors::LidarPoint> capPoints(const std::vector<sensors::LidarPoint>& points,
                                           std::size_t max_points);

/// cropRange -> voxelDownsample -> capPoints.
std::vector<sensors::LidarPoint> preprocess(const std::vector<sensors::LidarPoint>& points,
                                            const PreprocessOptions& options);

/// voxelSelect with its scratch (hash index, per-voxel sums, marks) and its result kept
/// between calls: a stream of similar scans stops allocating once the buffers have grown.
/// Fresh pages are what a 20k-point scan pays most for otherwise. Same answers as
/// voxelSelect. Not thread-safe; one object per thread.
class VoxelSelector {
 public:
  VoxelSelector();
  ~VoxelSelector();
  VoxelSelector(VoxelSelector&&) noexcept;
  VoxelSelector& operator=(VoxelSelector&&) noexcept;

  /// The indices stay valid until the next call on this object.
  const std::vector<std::size_t>& select(const std::vector<Eigen::Vector3f>& points, double voxel_m);
  const std::vector<std::size_t>& select(const std::vector<Eigen::Vector3d>& points, double voxel_m);
  const std::vector<std::size_t>& select(const std::vector<sensors::LidarPoint>& points, double voxel_m);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// What ScanPreprocessor::run dropped before the voxel grid.
struct PreprocessStats {
  std::size_t outside_time = 0;   ///< t outside [t_min, t_max)
  std::size_t non_finite = 0;     ///< NaN / inf coordinates
  std::size_t outside_range = 0;  ///< |p_L| outside [min_range_m, max_range_m]
};

/// preprocess() with the time span of the options applied in the same pass and with
/// reused buffers (see VoxelSelector); for the full time span the output is identical to
/// preprocess(). The estimator keeps one per instance. Not thread-safe.
class ScanPreprocessor {
 public:
  /// The returned points stay valid until the next call on this object.
  const std::vector<sensors::LidarPoint>& run(const std::vector<sensors::LidarPoint>& points,
                                              const PreprocessOptions& options);
  const PreprocessStats& stats() const { return stats_; }  ///< of the last run

 private:
  std::vector<sensors::LidarPoint> cropped_, out_;
  VoxelSelector voxel_;
  PreprocessStats stats_;
};

}  // namespace trail::frontend
