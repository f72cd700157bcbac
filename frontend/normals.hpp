#pragma once
// Scan-only plane normals and the LiDAR degeneracy diagnosis (DESIGN.md section 5 step 4;
// paper eqs. (normal-matrix), (Ud-definition), (gamma-schedule)).
//
// Input points are already deskewed and expressed in the LiDAR frame at the scan end
// (the estimator does the deskew). Pass the preprocessed scan (a few thousand points,
// e.g. PreprocessOptions' 0.2 m voxel): the kd-tree is built over the points passed in.
#include <Eigen/Core>
#include <cstddef>
#include <memory>
#include <string>
#include <vector>

namespace trail::frontend {

struct NormalOptions {
  /// [m] one normal candidate per voxel of about this edge: the neighbour grid's cells
  /// (max_neighbor_dist_m) split into round(max_neighbor_dist_m / sample_voxel_m) per axis
  /// (1..4), the lowest-index point of each.
  double sample_voxel_m = 0.5;
  std::size_t max_samples = 600;   ///< cap on candidates (uniform stride); N needs a few hundred; 0 = all
  std::size_t max_support_points = 8000;  ///< kd-tree support cap (uniform stride); 0 = all
  std::size_t k = 10;              ///< neighbours per PCA fit (including the centre)
  double max_neighbor_dist_m = 1.0;  ///< [m] the k-th neighbour must be this close
  double max_curvature = 0.05;     ///< planarity: l_min / (l_0+l_1+l_2) of the covariance
  double max_plane_dist_m = 0.08;  ///< [m] planarity: max |n^T (p_i - centroid)|
  double min_in_plane_ratio = 0.05;  ///< l_mid / l_max of the covariance (rejects lines)

  bool isValid(std::string* why = nullptr) const;
};

/// The sub-cells per axis of a neighbour-grid cell that make the candidate voxels.
int subcellsPerAxis(const NormalOptions& options);

struct ScanNormals {
  std::vector<Eigen::Vector3d> normals;  ///< unit normals, oriented towards the sensor
  std::vector<Eigen::Vector3d> points;   ///< the sample point each normal was fitted at
  std::size_t candidates = 0;            ///< voxel samples tried (normals.size() passed)
};

/// Normals of locally planar patches, one candidate per sample voxel.
ScanNormals estimateScanNormals(const std::vector<Eigen::Vector3f>& p_L,
                                const NormalOptions& options = {});
ScanNormals estimateScanNormals(const std::vector<Eigen::Vector3d>& p_L,
                                const NormalOptions& options = {});

/// estimateScanNormals with buffers kept across calls (no allocation once sizes settle), and
/// the per-sample fits optionally spread over TBB worker threads (num_threads > 1; they run
/// in the caller's task arena). The result is the same for any thread count. One object per
/// thread; run() returns a reference valid until the next call.
class ScanNormalEstimator {
 public:
  ScanNormalEstimator();
  ~ScanNormalEstimator();
  ScanNormalEstimator(ScanNormalEstimator&&) noexcept;
  ScanNormalEstimator& operator=(ScanNormalEstimator&&) noexcept;
  ScanNormalEstimator(const ScanNormalEstimator&) = delete;
  ScanNormalEstimator& operator=(const ScanNormalEstimator&) = delete;

  const ScanNormals& run(const std::vector<Eigen::Vector3f>& p_L, const NormalOptions& options = {},
                         int num_threads = 1);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

struct DegeneracyOptions {
  double tau = 0.2;               ///< weak axis iff lambda_k <= tau lambda_1, Eq. (Ud-definition)
  std::size_t min_normals = 50;   ///< fewer normals: no LiDAR geometry (valid = false)
  double sphericity_floor = 1e-3; ///< gamma_raw = 1 / max(S, floor), Eq. (gamma-schedule)

  bool isValid(std::string* why = nullptr) const;
};

/// Result of the diagnosis. When valid == false ("no LiDAR geometry this window": fewer
/// than min_normals normals, or lambda_1 == 0) the estimator runs RIO; d is 0, U_d empty,
/// sphericity 0 and gamma_raw 1 then. A valid diagnosis never has d == 3.
struct Degeneracy {
  bool valid = false;
  std::size_t num_normals = 0;
  Eigen::Matrix3d N = Eigen::Matrix3d::Zero();     ///< sum n n^T, Eq. (normal-matrix)
  Eigen::Vector3d lambda = Eigen::Vector3d::Zero();  ///< eigenvalues, l1 >= l2 >= l3
  Eigen::Matrix3d V = Eigen::Matrix3d::Identity();   ///< column k: eigenvector of lambda(k)
  int d = 0;                                        ///< number of weak axes, 0..2
  /// 3 x d weak subspace (LiDAR frame); at most 3 columns, held inline (no heap allocation)
  Eigen::Matrix<double, 3, Eigen::Dynamic, Eigen::ColMajor, 3, 3> U_d;
  double sphericity = 0.0;  ///< S = (l1 l2 l3)^(1/3) / ((l1+l2+l3)/3), in [0, 1]
  double gamma_raw = 1.0;   ///< 1 / max(S, floor)
};

/// Eqs. (normal-matrix), (Ud-definition), (gamma-schedule) over unit normals (LiDAR frame).
Degeneracy diagnoseDegeneracy(const std::vector<Eigen::Vector3d>& normals_L,
                              const DegeneracyOptions& options = {});

/// Sphericity of sorted eigenvalues (negative rounding noise clamped to 0); 0 if all zero.
double sphericity(const Eigen::Vector3d& lambda_desc);

}  // namespace trail::frontend
