#include "frontend/normals.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "frontend/kdtree.hpp"
#include "frontend/preprocess.hpp"
#include "frontend/sym3_impl.hpp"

namespace trail::frontend {

bool NormalOptions::isValid(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (!(sample_voxel_m > 0.0)) return fail("sample_voxel_m must be > 0");
  if (k < 3) return fail("k must be >= 3");
  if (!(max_neighbor_dist_m > 0.0)) return fail("max_neighbor_dist_m must be > 0");
  if (max_neighbor_dist_m / sample_voxel_m > 4.5) return fail("sample_voxel_m must be >= max_neighbor_dist_m / 4");
  if (!(max_curvature > 0.0 && max_curvature <= 1.0 / 3.0)) return fail("max_curvature in (0, 1/3]");
  if (!(max_plane_dist_m > 0.0)) return fail("max_plane_dist_m must be > 0");
  if (!(min_in_plane_ratio >= 0.0 && min_in_plane_ratio <= 1.0)) return fail("min_in_plane_ratio in [0, 1]");
  return true;
}

int subcellsPerAxis(const NormalOptions& options) {
  const double r = options.max_neighbor_dist_m / options.sample_voxel_m;
  return std::clamp(static_cast<int>(std::lround(r)), 1, 4);
}

bool DegeneracyOptions::isValid(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (!(tau > 0.0 && tau < 1.0)) return fail("tau must be in (0, 1)");
  if (!(sphericity_floor > 0.0)) return fail("sphericity_floor must be > 0");
  return true;
}

struct ScanNormalEstimator::Impl {
  std::vector<Eigen::Vector3f> finite;
  std::vector<std::size_t> samples;
  GridKnn3f grid;
  struct Fit {
    bool ok = false;
    Eigen::Vector3d n, p;
  };
  std::vector<Fit> fits;
  ScanNormals out;

  /// The plane fit at support point s (false: rejected by the neighbour or planarity checks).
  static bool fit(const GridKnn3f& grid, std::size_t s, const NormalOptions& options, std::vector<std::size_t>* idx,
                  std::vector<float>* d2, Fit* f) {
    const auto& pts = grid.points();
    const float max_d2 = static_cast<float>(options.max_neighbor_dist_m * options.max_neighbor_dist_m);
    if (grid.knn(pts[s], options.k, idx, d2) < options.k) return false;
    if (d2->back() > max_d2) return false;
    // One pass: the moments about the sample point (every neighbour within max_dist of it, so
    // no cancellation in double), then the covariance about the centroid.
    const Eigen::Vector3d o = pts[s].cast<double>();
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    double xx = 0, xy = 0, xz = 0, yy = 0, yz = 0, zz = 0;
    for (std::size_t i : *idx) {
      const Eigen::Vector3d e = pts[i].cast<double>() - o;
      sum += e;
      xx += e.x() * e.x();
      xy += e.x() * e.y();
      xz += e.x() * e.z();
      yy += e.y() * e.y();
      yz += e.y() * e.z();
      zz += e.z() * e.z();
    }
    const double inv_n = 1.0 / double(idx->size());
    const Eigen::Vector3d mu = sum * inv_n;
    Eigen::Matrix3d C;  // upper triangle
    C(0, 0) = xx * inv_n - mu.x() * mu.x();
    C(0, 1) = xy * inv_n - mu.x() * mu.y();
    C(0, 2) = xz * inv_n - mu.x() * mu.z();
    C(1, 1) = yy * inv_n - mu.y() * mu.y();
    C(1, 2) = yz * inv_n - mu.y() * mu.z();
    C(2, 2) = zz * inv_n - mu.z() * mu.z();
    const Eigen::Vector3d ev = detail::eigenvaluesSym3(C);  // ascending
    const double tr = ev.sum();
    if (!(tr > 0.0)) return false;
    if (ev(0) / tr > options.max_curvature) return false;
    if (ev(1) < options.min_in_plane_ratio * ev(2)) return false;
    Eigen::Vector3d n = detail::smallestEigenvectorSym3(C, ev);
    double max_dist = 0.0;
    for (std::size_t i : *idx) max_dist = std::max(max_dist, std::abs(n.dot(pts[i].cast<double>() - o - mu)));
    if (max_dist > options.max_plane_dist_m) return false;
    if (n.dot(o) > 0.0) n = -n;  // towards the sensor at the origin
    f->n = n;
    f->p = o;
    return true;
  }
};

ScanNormalEstimator::ScanNormalEstimator() : impl_(std::make_unique<Impl>()) {}
ScanNormalEstimator::~ScanNormalEstimator() = default;
ScanNormalEstimator::ScanNormalEstimator(ScanNormalEstimator&&) noexcept = default;
ScanNormalEstimator& ScanNormalEstimator::operator=(ScanNormalEstimator&&) noexcept = default;

const ScanNormals& ScanNormalEstimator::run(const std::vector<Eigen::Vector3f>& p_L, const NormalOptions& options,
                                            int num_threads) {
  Impl& I = *impl_;
  ScanNormals& out = I.out;
  out.normals.clear();
  out.points.clear();
  out.candidates = 0;
  I.finite.clear();
  I.finite.reserve(p_L.size());
  const std::size_t stride_n = capCount(p_L.size(), options.max_support_points);
  for (std::size_t i = 0; i < stride_n; ++i) {
    const auto& p = p_L[capIndex(i, p_L.size(), stride_n)];
    if (p.allFinite()) I.finite.push_back(p);
  }
  if (I.finite.size() < options.k) return out;
  // Exact k nearest within max_neighbor_dist_m on a grid of that cell size: the same
  // neighbours as a kd-tree for every candidate the distance check can accept. The
  // candidates are the grid's sub-cells: sample_voxel_m rounded to divide the cell.
  I.grid.rebuild(I.finite, options.max_neighbor_dist_m, subcellsPerAxis(options));
  const std::vector<std::size_t>& voxel_samples = I.grid.subcellSamples();
  const std::size_t m = capCount(voxel_samples.size(), options.max_samples);
  I.samples.resize(m);
  for (std::size_t i = 0; i < m; ++i) I.samples[i] = voxel_samples[capIndex(i, voxel_samples.size(), m)];
  out.candidates = m;
  I.fits.resize(m);
  // Each sample's fit is independent and lands in its own slot, so the parallel loop and
  // the serial one give the same normals in the same order.
  auto fit_range = [&](std::size_t begin, std::size_t end) {
    // Neighbour lists per thread (the loop may run on any of the arena's threads): no heap
    // allocation once each thread has seen k.
    thread_local std::vector<std::size_t> idx;
    thread_local std::vector<float> d2;
    idx.reserve(options.k);
    d2.reserve(options.k);
    for (std::size_t i = begin; i < end; ++i) I.fits[i].ok = Impl::fit(I.grid, I.samples[i], options, &idx, &d2, &I.fits[i]);
  };
  if (num_threads > 1 && m >= 64) {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, m, 32),
                      [&](const tbb::blocked_range<std::size_t>& r) { fit_range(r.begin(), r.end()); });
  } else {
    fit_range(0, m);
  }
  out.normals.reserve(m);
  out.points.reserve(m);
  for (const Impl::Fit& f : I.fits) {
    if (!f.ok) continue;
    out.normals.push_back(f.n);
    out.points.push_back(f.p);
  }
  return out;
}

ScanNormals estimateScanNormals(const std::vector<Eigen::Vector3f>& p_L, const NormalOptions& options) {
  ScanNormalEstimator est;
  return est.run(p_L, options);
}

ScanNormals estimateScanNormals(const std::vector<Eigen::Vector3d>& p_L, const NormalOptions& options) {
  std::vector<Eigen::Vector3f> f(p_L.size());
  for (std::size_t i = 0; i < p_L.size(); ++i) f[i] = p_L[i].cast<float>();
  return estimateScanNormals(f, options);
}

double sphericity(const Eigen::Vector3d& lambda_desc) {
  const Eigen::Vector3d l = lambda_desc.cwiseMax(0.0);
  const double mean = l.sum() / 3.0;
  if (!(mean > 0.0)) return 0.0;
  // Eq. (gamma-schedule): geometric over arithmetic mean of the eigenvalues.
  return std::min(1.0, std::cbrt(l(0) * l(1) * l(2)) / mean);
}

Degeneracy diagnoseDegeneracy(const std::vector<Eigen::Vector3d>& normals_L, const DegeneracyOptions& options) {
  Degeneracy out;
  out.U_d.resize(3, 0);
  out.num_normals = normals_L.size();
  for (const auto& n : normals_L) out.N.noalias() += n * n.transpose();  // Eq. (normal-matrix)
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
  es.computeDirect(out.N);
  // Descending order: lambda(0) = l1 >= lambda(1) = l2 >= lambda(2) = l3.
  for (int k = 0; k < 3; ++k) {
    out.lambda(k) = es.eigenvalues()(2 - k);
    out.V.col(k) = es.eigenvectors().col(2 - k);
  }
  const double l1 = out.lambda(0);
  if (normals_L.size() < options.min_normals || !(l1 > 0.0)) return out;  // no LiDAR geometry
  out.valid = true;
  // Eq. (Ud-definition); k = 1 never qualifies (l1 > tau l1), so d <= 2.
  int weak[2];
  out.d = 0;
  for (int k = 1; k < 3; ++k)
    if (out.lambda(k) <= options.tau * l1) weak[out.d++] = k;
  out.U_d.resize(3, out.d);
  for (int i = 0; i < out.d; ++i) out.U_d.col(i) = out.V.col(weak[i]);
  out.sphericity = sphericity(out.lambda);
  out.gamma_raw = 1.0 / std::max(out.sphericity, options.sphericity_floor);
  return out;
}

}  // namespace trail::frontend
