#include "frontend/radar_filter.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <cmath>
#include <limits>

namespace trail::frontend {

bool RadarFilterOptions::isValid(std::string* why) const {
  if (!(delta_v_mps > 0.0) || !(min_range_m >= 0.0)) {
    if (why) *why = "delta_v_mps must be > 0 and min_range_m >= 0";
    return false;
  }
  return true;
}

bool EgoVelocityOptions::isValid(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (iterations == 0) return fail("iterations must be > 0");
  if (!(inlier_threshold_mps > 0.0)) return fail("inlier_threshold_mps must be > 0");
  if (min_inliers < 3) return fail("min_inliers must be >= 3");
  if (!(max_cond > 1.0)) return fail("max_cond must be > 1");
  return true;
}

bool lineOfSight(const sensors::RadarDetection& det, double min_range_m, Eigen::Vector3d* los_R) {
  if (!det.p_R.allFinite() || !std::isfinite(det.doppler)) return false;
  const double r = det.p_R.norm();
  if (!(r >= min_range_m) || !(r > 0.0)) return false;
  *los_R = det.p_R / r;
  return true;
}

RadarFilterResult filterByVelocity(const std::vector<sensors::RadarDetection>& detections,
                                   const Eigen::Vector3d& v_pred_R, const RadarFilterOptions& options) {
  RadarFilterResult out;
  filterByVelocity(detections, v_pred_R, options, &out);
  return out;
}

void filterByVelocity(const std::vector<sensors::RadarDetection>& detections, const Eigen::Vector3d& v_pred_R,
                      const RadarFilterOptions& options, RadarFilterResult* out_ptr) {
  RadarFilterResult& out = *out_ptr;
  out.inliers.clear();
  out.los_R.clear();
  out.num_invalid = 0;
  out.num_outliers = 0;
  out.inliers.reserve(detections.size());
  out.los_R.reserve(detections.size());
  for (std::size_t j = 0; j < detections.size(); ++j) {
    Eigen::Vector3d l;
    if (!lineOfSight(detections[j], options.min_range_m, &l)) {
      ++out.num_invalid;
      continue;
    }
    // Eq. (velocity_filtering): |-doppler_j - l_j^T v_pred| <= delta_v.
    if (std::abs(-detections[j].doppler - l.dot(v_pred_R)) <= options.delta_v_mps) {
      out.inliers.push_back(j);
      out.los_R.push_back(l);
    } else {
      ++out.num_outliers;
    }
  }
}

namespace {

double condOf(const Eigen::Matrix3d& A) {
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(A, Eigen::EigenvaluesOnly);
  const double lmin = es.eigenvalues()(0), lmax = es.eigenvalues()(2);
  if (!(lmin > 0.0)) return std::numeric_limits<double>::infinity();
  return lmax / lmin;
}

}  // namespace

EgoVelocity fitEgoVelocity(const std::vector<sensors::RadarDetection>& detections,
                           const std::vector<std::size_t>* indices, const EgoVelocityOptions& options) {
  EgoVelocity out;
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  auto add = [&](std::size_t j) {
    Eigen::Vector3d l;
    if (j >= detections.size() || !lineOfSight(detections[j], options.min_range_m, &l)) return;
    A.noalias() += l * l.transpose();
    b += -detections[j].doppler * l;  // normal equations of -doppler_j = l_j^T v
    out.inliers.push_back(j);
  };
  if (indices) {
    for (std::size_t j : *indices) add(j);
  } else {
    for (std::size_t j = 0; j < detections.size(); ++j) add(j);
  }
  if (out.inliers.size() < std::max<std::size_t>(3, options.min_inliers)) {
    out.message = "too few detections for an ego-velocity fit (" + std::to_string(out.inliers.size()) + ")";
    return out;
  }
  out.cond = condOf(A);
  if (!(out.cond <= options.max_cond)) {
    out.message = "ill-conditioned line-of-sight set (cond " + std::to_string(out.cond) + ")";
    return out;
  }
  out.v_R = A.ldlt().solve(b);
  double ss = 0.0;
  for (std::size_t j : out.inliers) {
    const double r = -detections[j].doppler - detections[j].p_R.normalized().dot(out.v_R);
    ss += r * r;
  }
  out.rms_mps = std::sqrt(ss / double(out.inliers.size()));
  out.ok = true;
  return out;
}

EgoVelocity ransacEgoVelocity(const std::vector<sensors::RadarDetection>& detections, std::mt19937_64& rng,
                              const EgoVelocityOptions& options) {
  std::vector<std::size_t> valid;
  std::vector<Eigen::Vector3d> los;
  for (std::size_t j = 0; j < detections.size(); ++j) {
    Eigen::Vector3d l;
    if (lineOfSight(detections[j], options.min_range_m, &l)) {
      valid.push_back(j);
      los.push_back(l);
    }
  }
  EgoVelocity out;
  if (valid.size() < std::max<std::size_t>(3, options.min_inliers)) {
    out.message = "too few valid detections for RANSAC (" + std::to_string(valid.size()) + ")";
    return out;
  }
  const std::size_t n = valid.size();
  auto countInliers = [&](const Eigen::Vector3d& v, std::vector<std::size_t>* in) {
    std::size_t c = 0;
    if (in) in->clear();
    for (std::size_t i = 0; i < n; ++i) {
      if (std::abs(-detections[valid[i]].doppler - los[i].dot(v)) <= options.inlier_threshold_mps) {
        ++c;
        if (in) in->push_back(valid[i]);
      }
    }
    return c;
  };
  std::uniform_int_distribution<std::size_t> pick(0, n - 1);
  std::size_t best_count = 0;
  Eigen::Vector3d best_v = Eigen::Vector3d::Zero();
  for (std::size_t it = 0; it < options.iterations; ++it) {
    const std::size_t i0 = pick(rng), i1 = pick(rng), i2 = pick(rng);
    if (i0 == i1 || i0 == i2 || i1 == i2) continue;
    Eigen::Matrix3d L;
    L.row(0) = los[i0].transpose();
    L.row(1) = los[i1].transpose();
    L.row(2) = los[i2].transpose();
    // Skip nearly coplanar-through-origin (degenerate) minimal sets.
    if (std::abs(L.determinant()) < 1e-3) continue;
    const Eigen::Vector3d rhs(-detections[valid[i0]].doppler, -detections[valid[i1]].doppler,
                              -detections[valid[i2]].doppler);
    const Eigen::Vector3d v = L.partialPivLu().solve(rhs);
    const std::size_t c = countInliers(v, nullptr);
    if (c > best_count) {
      best_count = c;
      best_v = v;
    }
  }
  if (best_count < options.min_inliers) {
    out.message = "RANSAC found too few inliers (" + std::to_string(best_count) + ")";
    return out;
  }
  // Refine twice: least squares on the inliers, then re-select inliers around the fit.
  std::vector<std::size_t> inl;
  Eigen::Vector3d v = best_v;
  for (int round = 0; round < 2; ++round) {
    countInliers(v, &inl);
    if (inl.size() < options.min_inliers) break;
    EgoVelocity fit = fitEgoVelocity(detections, &inl, options);
    if (!fit.ok) return fit;
    v = fit.v_R;
    out = std::move(fit);
  }
  if (!out.ok) out.message = "RANSAC refinement lost its inliers";
  return out;
}

}  // namespace trail::frontend
