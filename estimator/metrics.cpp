#include "estimator/metrics.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

namespace trail::estimator {
namespace {

Eigen::Matrix3d translation_free_rel_R(const sensors::Transform& a, const sensors::Transform& b) {
  return a.R.transpose() * b.R;
}
Eigen::Vector3d rel_t(const sensors::Transform& a, const sensors::Transform& b) {
  return a.R.transpose() * (b.t - a.t);
}

}  // namespace

MatchedTrajectories match_by_time(const std::vector<sensors::StampedPose>& ref,
                                  const std::vector<sensors::StampedPose>& est, double max_dt_s) {
  MatchedTrajectories m;
  std::size_t j = 0;
  for (const auto& e : est) {
    while (j + 1 < ref.size() && std::abs(ref[j + 1].t - e.t) <= std::abs(ref[j].t - e.t)) ++j;
    if (j < ref.size() && std::abs(ref[j].t - e.t) <= max_dt_s) {
      m.ref.push_back(ref[j]);
      m.est.push_back(e);
    }
  }
  return m;
}

sensors::Transform umeyama_se3(const std::vector<sensors::StampedPose>& ref,
                               const std::vector<sensors::StampedPose>& est) {
  sensors::Transform T;
  const std::size_t n = std::min(ref.size(), est.size());
  if (n == 0) return T;
  Eigen::Vector3d mu_r = Eigen::Vector3d::Zero(), mu_e = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    mu_r += ref[i].T_W_I.t;
    mu_e += est[i].T_W_I.t;
  }
  mu_r /= double(n);
  mu_e /= double(n);
  Eigen::Matrix3d Sigma = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    Sigma += (ref[i].T_W_I.t - mu_r) * (est[i].T_W_I.t - mu_e).transpose();
  }
  Sigma /= double(n);
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(Sigma, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d S = Eigen::Matrix3d::Identity();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0.0) S(2, 2) = -1.0;
  T.R = svd.matrixU() * S * svd.matrixV().transpose();
  T.t = mu_r - T.R * mu_e;
  return T;
}

double path_length(const std::vector<sensors::StampedPose>& traj) {
  double L = 0.0;
  for (std::size_t i = 1; i < traj.size(); ++i) L += (traj[i].T_W_I.t - traj[i - 1].T_W_I.t).norm();
  return L;
}

std::vector<std::pair<double, double>> rte_segments(const MatchedTrajectories& m, double delta_m) {
  // evo's filter_pairs_by_path: from index i, the first j whose accumulated path length
  // reaches delta; the next segment starts at j (non-overlapping).
  std::vector<std::pair<double, double>> out;
  const auto& P = m.est;
  const auto& Q = m.ref;
  std::size_t i = 0;
  double acc = 0.0;
  for (std::size_t j = 1; j < P.size(); ++j) {
    acc += (P[j].T_W_I.t - P[j - 1].T_W_I.t).norm();
    if (acc >= delta_m) {
      // E = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j); its translation.
      const Eigen::Matrix3d dRq = translation_free_rel_R(Q[i].T_W_I, Q[j].T_W_I);
      const Eigen::Vector3d dtq = rel_t(Q[i].T_W_I, Q[j].T_W_I);
      const Eigen::Vector3d dtp = rel_t(P[i].T_W_I, P[j].T_W_I);
      const Eigen::Vector3d e = dRq.transpose() * (dtp - dtq);
      out.emplace_back(P[i].t, e.norm() / delta_m);
      i = j;
      acc = 0.0;
    }
  }
  return out;
}

TrajectoryMetrics evaluate_trajectory(const std::vector<sensors::StampedPose>& ref,
                                      const std::vector<sensors::StampedPose>& est,
                                      double delta_m, double max_dt_s) {
  TrajectoryMetrics r;
  const MatchedTrajectories m = match_by_time(ref, est, max_dt_s);
  r.matched = m.est.size();
  if (r.matched < 3) {
    r.message = "fewer than 3 poses matched within " + std::to_string(max_dt_s) + " s";
    return r;
  }
  const sensors::Transform T = umeyama_se3(m.ref, m.est);
  double se = 0.0;
  for (std::size_t i = 0; i < r.matched; ++i) {
    const Eigen::Vector3d e = T.R * m.est[i].T_W_I.t + T.t - m.ref[i].T_W_I.t;
    se += e.squaredNorm();
    r.ate_max_m = std::max(r.ate_max_m, e.norm());
  }
  r.ate_rmse_m = std::sqrt(se / double(r.matched));
  const auto segs = rte_segments(m, delta_m);
  r.rte_segments = segs.size();
  double s2 = 0.0;
  for (const auto& s : segs) {
    s2 += s.second * s.second;
    r.rte_max_m_per_m = std::max(r.rte_max_m_per_m, s.second);
  }
  r.rte_rmse_m_per_m = segs.empty() ? 0.0 : std::sqrt(s2 / double(segs.size()));
  r.path_length_m = path_length(m.ref);
  r.return_drift_m = (m.est.back().T_W_I.t - m.est.front().T_W_I.t).norm();
  r.ok = true;
  return r;
}

}  // namespace trail::estimator
