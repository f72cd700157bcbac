#include "frontend/sym3_impl.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

namespace trail::frontend::detail {

Eigen::Vector3d eigenvaluesSym3(const Eigen::Matrix3d& C) {
  const double a = C(0, 0), b = C(0, 1), c = C(0, 2), d = C(1, 1), e = C(1, 2), f = C(2, 2);
  // det(lambda I - C) = lambda^3 - tr lambda^2 + m lambda - det, m the sum of the principal
  // 2 x 2 minors.
  const double tr = a + d + f;
  const double m_df = d * f - e * e, m_af = a * f - c * c, m_ad = a * d - b * b;
  const double m = m_df + m_af + m_ad;
  const double det = a * m_df - b * (b * f - c * e) + c * (b * e - c * d);
  Eigen::Vector3d out = Eigen::Vector3d::Zero();
  if (!(tr > 0.0)) return out;
  // Newton from 0. Below the smallest root the cubic rises and is concave (its inflection
  // is at tr / 3, above the smallest eigenvalue), so each step lands at or below the root:
  // monotone, quadratic for a simple root, halving the error at a double root (50 steps
  // reach rounding from any start). A det rounded below 0 puts the root just below 0: the
  // first step overshoots to the left of it, and the rest approach it from there.
  double l0 = 0.0;
  const double tol = 1e-15 * tr;
  for (int it = 0; it < 60; ++it) {
    const double p = ((l0 - tr) * l0 + m) * l0 - det;
    const double dp = (3.0 * l0 - 2.0 * tr) * l0 + m;
    if (!(dp > 0.0)) break;  // at a repeated root (p' = 0 there)
    const double step = p / dp;
    l0 -= step;
    if (std::abs(step) <= tol) break;
  }
  l0 = std::clamp(l0, 0.0, tr / 3.0);
  // The other two: sum s = tr - l0, product q = m - l0 s (the cubic divided by lambda - l0).
  // The larger from the quadratic formula, the smaller as q / larger (no cancellation).
  const double s = tr - l0;
  const double q = std::max(0.0, m - l0 * s);
  const double l2 = 0.5 * s + std::sqrt(std::max(0.0, 0.25 * s * s - q));
  const double l1 = l2 > 0.0 ? q / l2 : 0.0;
  out << l0, std::max(l0, l1), std::max(l1, l2);
  // Near a repeated smallest root the cubic is flat and rounding in it moves the root by
  // ~sqrt(eps) of the scale (cbrt(eps) at a triple one: 1.4e-6 for the identity): such spectra
  // (no plane; the planarity checks reject them) take Eigen's closed form, which holds them to
  // ~1e-8 (test_sym3.cpp).
  if (out(1) - out(0) <= 1e-3 * out(2)) {
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
    const Eigen::Matrix3d S = C.selfadjointView<Eigen::Upper>();
    es.computeDirect(S, Eigen::EigenvaluesOnly);
    out = es.eigenvalues().cwiseMax(0.0);
  }
  return out;
}

Eigen::Vector3d smallestEigenvectorSym3(const Eigen::Matrix3d& C, const Eigen::Vector3d& lambda) {
  // C - l0 I has rank 2 for a simple l0: its null space is the cross product of two
  // independent rows. The largest of the three cross products is the best conditioned.
  Eigen::Matrix3d M = C.selfadjointView<Eigen::Upper>();
  M.diagonal().array() -= lambda(0);
  const Eigen::Vector3d r0 = M.row(0).transpose(), r1 = M.row(1).transpose(), r2 = M.row(2).transpose();
  const Eigen::Vector3d x01 = r0.cross(r1), x02 = r0.cross(r2), x12 = r1.cross(r2);
  const double n01 = x01.squaredNorm(), n02 = x02.squaredNorm(), n12 = x12.squaredNorm();
  const double best = std::max({n01, n02, n12});
  // |cross| ~ (l1 - l0)(l2 - l0) for the best pair: an l0 repeated to within ~1e-6 l2 leaves
  // its eigenvector to the general solver.
  const double gap = (lambda(1) - lambda(0)) * (lambda(2) - lambda(0));
  const double scale = lambda(2) * lambda(2);
  if (!(best > 0.0) || !(gap > 1e-6 * scale)) {
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
    const Eigen::Matrix3d S = C.selfadjointView<Eigen::Upper>();
    es.computeDirect(S);
    return es.eigenvectors().col(0).normalized();
  }
  const Eigen::Vector3d& x = best == n01 ? x01 : (best == n02 ? x02 : x12);
  return x / std::sqrt(best);
}

SmallestEigen smallestEigenSym3(const Eigen::Matrix3d& C) {
  SmallestEigen out;
  out.lambda = eigenvaluesSym3(C);
  out.n = smallestEigenvectorSym3(C, out.lambda);
  return out;
}

}  // namespace trail::frontend::detail
