#include "frontend/weighting.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>

namespace trail::frontend {

const char* toString(Mode mode) {
  switch (mode) {
    case Mode::lio: return "lio";
    case Mode::fixed: return "fixed";
    case Mode::alpha: return "alpha";
    case Mode::gamma: return "gamma";
    case Mode::full: return "full";
  }
  return "unknown";
}

std::optional<Mode> parseMode(const std::string& name) {
  for (Mode m : {Mode::lio, Mode::fixed, Mode::alpha, Mode::gamma, Mode::full})
    if (name == toString(m)) return m;
  return std::nullopt;
}

bool WeightOptions::isValid(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (!(eta > 0.0 && std::isfinite(eta))) return fail("eta must be > 0");
  if (!(max_cond_M > 1.0)) return fail("max_cond_M must be > 1");
  if (!(rel_eig_eps >= 0.0 && rel_eig_eps < 1.0)) return fail("rel_eig_eps in [0, 1)");
  if (!(gamma_max == 0.0 || (gamma_max >= 1.0 && std::isfinite(gamma_max))))
    return fail("gamma_max must be 0 (none) or a finite number >= 1");
  return true;
}

double RadarWeights::scale(Mode mode, std::size_t j) const {
  const double a = j < alpha.size() ? alpha[j] : 1.0;
  switch (mode) {
    case Mode::lio: return 0.0;
    case Mode::fixed: return 1.0;
    case Mode::alpha: return a;
    case Mode::gamma: return gamma_applied;
    case Mode::full: return gamma_applied * a;  // Eq. (wR_eff)
  }
  return 1.0;
}

RadarWeights computeRadarWeights(const Degeneracy& deg, const Eigen::Matrix3d& R_L_R,
                                 const std::vector<Eigen::Vector3d>& los_R, const WeightOptions& options) {
  RadarWeights w;
  computeRadarWeights(deg, R_L_R, los_R, options, &w);
  return w;
}

void computeRadarWeights(const Degeneracy& deg, const Eigen::Matrix3d& R_L_R, const std::vector<Eigen::Vector3d>& los_R,
                         const WeightOptions& options, RadarWeights* out) {
  RadarWeights& w = *out;  // every field set below; the vectors keep their memory
  w.lidar_valid = deg.valid;
  w.d = deg.valid ? deg.d : 0;
  w.lambda = deg.lambda;
  if (deg.valid)
    w.U_d = deg.U_d;
  else
    w.U_d.resize(3, 0);
  w.sphericity = deg.sphericity;
  w.gamma_raw = deg.gamma_raw;
  w.coverage_ok = false;
  w.gate_on = false;
  w.gamma_applied = 1.0;
  w.alpha_min = w.alpha_mean = w.alpha_max = 1.0;
  const std::size_t q = los_R.size();
  w.cond_M = std::numeric_limits<double>::quiet_NaN();
  auto unit_alpha = [&] { w.alpha.assign(q, 1.0); };
  if (w.d == 0 || q == 0) return unit_alpha();

  // Eq. (zj_def) z_j = U_d^T R_L_R l_j; a_j = |z_j|^2, Eq. (alignment-score), held in alpha
  // until the weights replace it; M, Eq. (M_def). d <= 2: fixed-capacity matrices, no heap
  // allocation per detection.
  using Pd = Eigen::Matrix<double, Eigen::Dynamic, 3, 0, 2, 3>;
  using Zd = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 2, 1>;
  using Md = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 2, 2>;
  const Pd P = w.U_d.transpose() * R_L_R;  // d x 3
  std::vector<double>& a = w.alpha;
  a.resize(q);
  Md M = Md::Zero(w.d, w.d);
  for (std::size_t j = 0; j < q; ++j) {
    const Zd z = P * los_R[j];
    a[j] = z.squaredNorm();
    M.noalias() += z * z.transpose();
  }
  if (w.d == 1) {
    w.cond_M = 1.0;
    w.coverage_ok = true;
  } else {
    const Eigen::Matrix2d M2 = M.topLeftCorner<2, 2>();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(M2, Eigen::EigenvaluesOnly);
    const double lmin = es.eigenvalues()(0), lmax = es.eigenvalues()(1);
    if (q < 2 || !(lmax > 0.0) || lmin <= options.rel_eig_eps * lmax)
      w.cond_M = std::numeric_limits<double>::infinity();
    else
      w.cond_M = lmax / lmin;
    w.coverage_ok = w.cond_M < options.max_cond_M;
  }
  w.gate_on = w.coverage_ok;  // d > 0 here
  if (!w.gate_on) return unit_alpha();

  w.gamma_applied = options.gamma_max > 0.0 ? std::min(w.gamma_raw, options.gamma_max) : w.gamma_raw;
  // Eq. (exp-weights), shifted by max a for overflow safety (the shift cancels).
  const double a_max = *std::max_element(a.begin(), a.end());
  double sum = 0.0;
  for (std::size_t j = 0; j < q; ++j) {
    w.alpha[j] = std::exp(options.eta * (a[j] - a_max));
    sum += w.alpha[j];
  }
  const double inv_mean = double(q) / sum;
  w.alpha_min = std::numeric_limits<double>::infinity();
  w.alpha_max = 0.0;
  double acc = 0.0;
  for (double& x : w.alpha) {
    x *= inv_mean;
    w.alpha_min = std::min(w.alpha_min, x);
    w.alpha_max = std::max(w.alpha_max, x);
    acc += x;
  }
  w.alpha_mean = acc / double(q);
}

}  // namespace trail::frontend
