#include "spline/jacobian_check.hpp"

#include <algorithm>
#include <cmath>
#include <functional>

#include "spline/numeric_diff.hpp"
#include "spline/so3.hpp"

namespace trail::spline {

namespace {

constexpr double kPi = 3.14159265358979323846;

Eigen::Vector3d random_unit(std::mt19937_64& rng) {
  std::normal_distribution<double> n01(0.0, 1.0);
  Eigen::Vector3d v;
  do {
    v = Eigen::Vector3d(n01(rng), n01(rng), n01(rng));
  } while (v.norm() < 1e-6);
  return v.normalized();
}

Eigen::Vector3d random_normal(std::mt19937_64& rng, double sigma) {
  std::normal_distribution<double> n(0.0, sigma);
  return Eigen::Vector3d(n(rng), n(rng), n(rng));
}

double uniform(std::mt19937_64& rng, double a, double b) {
  return std::uniform_real_distribution<double>(a, b)(rng);
}

Eigen::VectorXd to_vec(const Eigen::Vector3d& v) { return v; }
Eigen::VectorXd to_vec(double v) { return Eigen::VectorXd::Constant(1, v); }

template <int M>
Eigen::MatrixXd full_jacobian(const ResidualJacobian<M>& J) {
  Eigen::MatrixXd out(M, 27);
  for (int k = 0; k < 4; ++k) {
    out.block(0, 3 * k, M, 3) = J.d_rot[k];
    out.block(0, 12 + 3 * k, M, 3) = J.d_pos[k];
  }
  out.block(0, 24, M, 3) = J.d_bias;
  return out;
}

void accumulate(JacobianCheckResult* res, const Eigen::MatrixXd& J_a, const Eigen::MatrixXd& J_n) {
  res->states += 1;
  const double abs_err = (J_a - J_n).cwiseAbs().maxCoeff();
  const double rel_err = numdiff::jacobian_rel_error(J_a, J_n);
  // NaN must fail: compare so that a NaN error propagates into max.
  res->max_abs_err = std::isnan(abs_err) ? abs_err : std::max(res->max_abs_err, abs_err);
  res->max_rel_err = std::isnan(rel_err) ? rel_err : std::max(res->max_rel_err, rel_err);
}

}  // namespace

Eigen::Matrix3d random_rotation(std::mt19937_64& rng) {
  return so3::Exp(random_unit(rng) * uniform(rng, 0.0, kPi - 1e-3));
}

SplitSpline random_split_spline(std::mt19937_64& rng, const JacobianCheckOptions& opt) {
  SplitSpline traj(uniform(rng, -5.0, 5.0), opt.dt);
  Eigen::Matrix3d R = random_rotation(rng);
  Eigen::Vector3d p = random_normal(rng, 5.0);
  for (int i = 0; i < opt.num_control_points; ++i) {
    traj.push_back(R, p);
    R = R * so3::Exp(random_unit(rng) * uniform(rng, 0.0, opt.max_rel_angle));
    p += random_normal(rng, opt.pos_step_sigma);
  }
  return traj;
}

RandomState random_state(std::mt19937_64& rng, const JacobianCheckOptions& opt) {
  RandomState st;
  st.traj = random_split_spline(rng, opt);
  st.t = uniform(rng, st.traj.t_min(), st.traj.t_max());
  if (!st.traj.contains(st.t)) st.t = st.traj.t_min();
  st.b_g = random_normal(rng, 0.05);
  st.b_a = random_normal(rng, 0.2);
  st.gyro = random_normal(rng, 1.0);
  st.acc = random_normal(rng, 5.0);
  st.g_W = Eigen::Vector3d(0.0, 0.0, -9.81);
  st.T_I_R.R = random_rotation(rng);
  st.T_I_R.t = random_normal(rng, 0.3);
  st.T_I_L.R = random_rotation(rng);
  st.T_I_L.t = random_normal(rng, 0.3);
  st.l_R = random_unit(rng);
  st.doppler = uniform(rng, -3.0, 3.0);
  st.p_L = random_unit(rng) * uniform(rng, 0.5, 30.0);
  st.n_W = random_unit(rng);
  st.q_W = random_normal(rng, 10.0);
  st.b_k = random_normal(rng, 0.1);
  st.b_km1 = random_normal(rng, 0.1);
  return st;
}

SplitSpline perturb_split_spline(const SplitSpline& traj, int s, const Eigen::VectorXd& delta) {
  SplitSpline out = traj;
  const int n = static_cast<int>(traj.size());
  for (int k = 0; k < 4; ++k) {
    const int i = s + k;
    if (i < 0 || i >= n) continue;
    const std::size_t ui = static_cast<std::size_t>(i);
    out.rot.cp(ui) = so3::boxplus(out.rot.cp(ui), delta.segment<3>(3 * k));
    out.pos.cp(ui) += delta.segment<3>(12 + 3 * k);
  }
  return out;
}

std::vector<JacobianCheckResult> check_all_jacobians(const JacobianCheckOptions& opt) {
  const char* names[] = {"spline_rotation", "spline_angular_velocity", "spline_position",
                         "spline_velocity", "spline_acceleration",     "gyro",
                         "accel",           "doppler",                 "point_to_plane",
                         "bias_random_walk"};
  std::vector<JacobianCheckResult> results;
  for (const char* n : names) {
    JacobianCheckResult r;
    r.name = n;
    results.push_back(r);
  }
  std::mt19937_64 rng(opt.seed);
  const double h = opt.h;

  for (int i = 0; i < opt.states; ++i) {
    const RandomState st = random_state(rng, opt);
    const SplitSpline& traj = st.traj;
    const double t = st.t;
    const int s = traj.rot.segment(t).s;

    // Perturbation of the 27 residual parameters: 24 spline + 3 bias.
    auto traj_of = [&](const Eigen::VectorXd& x) { return perturb_split_spline(traj, s, x.head(24)); };
    auto rot_only = [&](const Eigen::VectorXd& x12) {
      Eigen::VectorXd x = Eigen::VectorXd::Zero(24);
      x.head(12) = x12;
      return perturb_split_spline(traj, s, x);
    };
    auto pos_only = [&](const Eigen::VectorXd& x12) {
      Eigen::VectorXd x = Eigen::VectorXd::Zero(24);
      x.tail(12) = x12;
      return perturb_split_spline(traj, s, x);
    };

    // --- spline_rotation: R(t; delta) ~= R(t) Exp(J delta)
    {
      So3Jacobian J;
      const Eigen::Matrix3d R0 = traj.rot.rotation(t, &J);
      Eigen::MatrixXd J_a(3, 12);
      for (int k = 0; k < 4; ++k) J_a.block<3, 3>(0, 3 * k) = J.d_val[k];
      const Eigen::MatrixXd J_n = numdiff::numeric_jacobian(
          [&](const Eigen::VectorXd& x) {
            return to_vec(so3::Log(R0.transpose() * rot_only(x).rot.rotation(t)));
          },
          12, h);
      accumulate(&results[0], J_a, J_n);
    }
    // --- spline_angular_velocity
    {
      So3Jacobian J;
      traj.rot.angular_velocity(t, &J);
      Eigen::MatrixXd J_a(3, 12);
      for (int k = 0; k < 4; ++k) J_a.block<3, 3>(0, 3 * k) = J.d_val[k];
      const Eigen::MatrixXd J_n = numdiff::numeric_jacobian(
          [&](const Eigen::VectorXd& x) { return to_vec(rot_only(x).rot.angular_velocity(t)); },
          12, h);
      accumulate(&results[1], J_a, J_n);
    }
    // --- spline_position / velocity / acceleration
    for (int order = 0; order <= 2; ++order) {
      RdJacobian J;
      traj.pos.evaluate(t, order, &J);
      Eigen::MatrixXd J_a(3, 12);
      for (int k = 0; k < 4; ++k) J_a.block<3, 3>(0, 3 * k) = J.w[k] * Eigen::Matrix3d::Identity();
      const Eigen::MatrixXd J_n = numdiff::numeric_jacobian(
          [&](const Eigen::VectorXd& x) { return to_vec(pos_only(x).pos.evaluate(t, order)); }, 12, h);
      accumulate(&results[2 + order], J_a, J_n);
    }
    // --- gyro
    {
      ResidualJacobian<3> J;
      gyro_residual(traj, t, st.b_g, st.gyro, &J);
      const Eigen::MatrixXd J_n = numdiff::numeric_jacobian(
          [&](const Eigen::VectorXd& x) {
            return to_vec(gyro_residual(traj_of(x), t, st.b_g + x.tail<3>(), st.gyro));
          },
          27, h);
      accumulate(&results[5], full_jacobian(J), J_n);
    }
    // --- accel
    {
      ResidualJacobian<3> J;
      accel_residual(traj, t, st.b_a, st.acc, st.g_W, &J);
      const Eigen::MatrixXd J_n = numdiff::numeric_jacobian(
          [&](const Eigen::VectorXd& x) {
            return to_vec(accel_residual(traj_of(x), t, st.b_a + x.tail<3>(), st.acc, st.g_W));
          },
          27, h);
      accumulate(&results[6], full_jacobian(J), J_n);
    }
    // --- doppler
    {
      ResidualJacobian<1> J;
      doppler_residual(traj, t, st.T_I_R, st.l_R, st.doppler, &J);
      const Eigen::MatrixXd J_n = numdiff::numeric_jacobian(
          [&](const Eigen::VectorXd& x) {
            return to_vec(doppler_residual(traj_of(x), t, st.T_I_R, st.l_R, st.doppler));
          },
          27, h);
      accumulate(&results[7], full_jacobian(J), J_n);
    }
    // --- point_to_plane
    {
      ResidualJacobian<1> J;
      point_to_plane_residual(traj, t, st.T_I_L, st.p_L, st.n_W, st.q_W, &J);
      const Eigen::MatrixXd J_n = numdiff::numeric_jacobian(
          [&](const Eigen::VectorXd& x) {
            return to_vec(point_to_plane_residual(traj_of(x), t, st.T_I_L, st.p_L, st.n_W, st.q_W));
          },
          27, h);
      accumulate(&results[8], full_jacobian(J), J_n);
    }
    // --- bias_random_walk: parameters [b_k | b_{k-1}]
    {
      Eigen::Matrix3d J_k, J_km1;
      bias_random_walk_jacobian(&J_k, &J_km1);
      Eigen::MatrixXd J_a(3, 6);
      J_a << J_k, J_km1;
      const Eigen::MatrixXd J_n = numdiff::numeric_jacobian(
          [&](const Eigen::VectorXd& x) {
            return to_vec(bias_random_walk_residual(st.b_k + x.head<3>(), st.b_km1 + x.tail<3>()));
          },
          6, h);
      accumulate(&results[9], J_a, J_n);
    }
  }
  for (auto& r : results) r.pass = r.states > 0 && r.max_rel_err <= opt.tol;
  return results;
}

}  // namespace trail::spline
