#include "estimator/factors.hpp"

#include "spline/so3.hpp"

namespace trail::estimator {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;
using spline::ResidualJacobian;
using spline::SplitSpline;

/// Writes an M x 3 block at column block `col_block` of a row-major M x cols Jacobian.
template <int M>
void put(double* J, int cols, int col_block, const Eigen::Matrix<double, M, 3>& B) {
  for (int r = 0; r < M; ++r)
    for (int c = 0; c < 3; ++c) J[r * cols + 3 * col_block + c] = B(r, c);
}

template <int M>
void put_spline(double* J, int cols, const ResidualJacobian<M>& RJ, bool with_pos, bool with_bias) {
  for (int k = 0; k < 4; ++k) put<M>(J, cols, k, RJ.d_rot[k]);
  if (with_pos)
    for (int k = 0; k < 4; ++k) put<M>(J, cols, 4 + k, RJ.d_pos[k]);
  if (with_bias) put<M>(J, cols, with_pos ? 8 : 4, RJ.d_bias);
}

class GyroFactor final : public solver::ResidualBlock {
 public:
  GyroFactor(const SplitSpline& traj, double t, const Vector3d& gyro, const Vector3d* b_g)
      : traj_(traj), t_(t), gyro_(gyro), b_g_(b_g) {}
  int dim() const override { return 3; }
  bool evaluate(double* r, double* J) const override {
    if (!traj_.contains(t_)) return false;
    ResidualJacobian<3> RJ;
    const Vector3d res = spline::gyro_residual(traj_, t_, *b_g_, gyro_, J ? &RJ : nullptr);
    Eigen::Map<Vector3d> r_out(r);
    r_out = res;
    if (J) put_spline<3>(J, 15, RJ, false, true);
    return true;
  }

 private:
  const SplitSpline& traj_;
  double t_;
  Vector3d gyro_;
  const Vector3d* b_g_;
};

class AccelFactor final : public solver::ResidualBlock {
 public:
  AccelFactor(const SplitSpline& traj, double t, const Vector3d& acc, const Vector3d& g_W,
              const Vector3d* b_a)
      : traj_(traj), t_(t), acc_(acc), g_W_(g_W), b_a_(b_a) {}
  int dim() const override { return 3; }
  bool evaluate(double* r, double* J) const override {
    if (!traj_.contains(t_)) return false;
    ResidualJacobian<3> RJ;
    const Vector3d res = spline::accel_residual(traj_, t_, *b_a_, acc_, g_W_, J ? &RJ : nullptr);
    Eigen::Map<Vector3d> r_out(r);
    r_out = res;
    if (J) put_spline<3>(J, 27, RJ, true, true);
    return true;
  }

 private:
  const SplitSpline& traj_;
  double t_;
  Vector3d acc_, g_W_;
  const Vector3d* b_a_;
};

class DopplerFactor final : public solver::ResidualBlock {
 public:
  DopplerFactor(const SplitSpline& traj, double t, const spline::Extrinsic& T_I_R,
                const Vector3d& l_R, double doppler)
      : traj_(traj), t_(t), T_I_R_(T_I_R), l_R_(l_R), doppler_(doppler) {}
  int dim() const override { return 1; }
  bool evaluate(double* r, double* J) const override {
    if (!traj_.contains(t_)) return false;
    ResidualJacobian<1> RJ;
    *r = spline::doppler_residual(traj_, t_, T_I_R_, l_R_, doppler_, J ? &RJ : nullptr);
    if (J) put_spline<1>(J, 24, RJ, true, false);
    return true;
  }

 private:
  const SplitSpline& traj_;
  double t_;
  spline::Extrinsic T_I_R_;
  Vector3d l_R_;
  double doppler_;
};

class PointPlaneFactor final : public solver::ResidualBlock {
 public:
  PointPlaneFactor(const SplitSpline& traj, double t, const spline::Extrinsic& T_I_L,
                   const Vector3d& p_L, const Vector3d& n_W, const Vector3d& q_W)
      : traj_(traj), t_(t), T_I_L_(T_I_L), p_L_(p_L), n_W_(n_W), q_W_(q_W) {}
  int dim() const override { return 1; }
  bool evaluate(double* r, double* J) const override {
    if (!traj_.contains(t_)) return false;
    ResidualJacobian<1> RJ;
    *r = spline::point_to_plane_residual(traj_, t_, T_I_L_, p_L_, n_W_, q_W_, J ? &RJ : nullptr);
    if (J) put_spline<1>(J, 24, RJ, true, false);
    return true;
  }

 private:
  const SplitSpline& traj_;
  double t_;
  spline::Extrinsic T_I_L_;
  Vector3d p_L_, n_W_, q_W_;
};

class BiasWalkFactor final : public solver::ResidualBlock {
 public:
  BiasWalkFactor(const Vector3d* b_k, const Vector3d* b_km1) : b_k_(b_k), b_km1_(b_km1) {}
  int dim() const override { return 3; }
  bool evaluate(double* r, double* J) const override {
    Eigen::Map<Vector3d> r_out(r);
    r_out = spline::bias_random_walk_residual(*b_k_, *b_km1_);
    if (J) {
      Eigen::Map<Eigen::Matrix<double, 3, 6, Eigen::RowMajor>> M(J);
      M.leftCols<3>().setIdentity();
      M.rightCols<3>() = -Matrix3d::Identity();
    }
    return true;
  }

 private:
  const Vector3d* b_k_;
  const Vector3d* b_km1_;
};

class BiasPriorFactor final : public solver::ResidualBlock {
 public:
  BiasPriorFactor(const Vector3d* b, const Vector3d& b0) : b_(b), b0_(b0) {}
  int dim() const override { return 3; }
  bool evaluate(double* r, double* J) const override {
    Eigen::Map<Vector3d> r_out(r);
    r_out = *b_ - b0_;
    if (J) Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(J).setIdentity();
    return true;
  }

 private:
  const Vector3d* b_;
  Vector3d b0_;
};

class AnchorFactor final : public solver::ResidualBlock {
 public:
  AnchorFactor(const SplitSpline& traj, double t0, const Vector3d& p0, const Matrix3d& R_ref)
      : traj_(traj), t0_(t0), p0_(p0), R_ref_(R_ref) {}
  int dim() const override { return 4; }
  bool evaluate(double* r, double* J) const override {
    if (!traj_.contains(t0_)) return false;
    spline::RdJacobian Jp;
    spline::So3Jacobian JR;
    const Vector3d p = traj_.pos.position(t0_, J ? &Jp : nullptr);
    const Matrix3d R = traj_.rot.rotation(t0_, J ? &JR : nullptr);
    // World-frame rotation error phi = Log(R R_ref^T); R Exp(e) R_ref^T = Exp(R e) R R_ref^T,
    // so d phi / d e = Jl^-1(phi) R.
    const Vector3d phi = so3::Log(R * R_ref_.transpose());
    Eigen::Map<Vector3d> r_out(r);
    r_out = p - p0_;
    r[3] = phi.z();
    if (J) {
      Eigen::Map<Eigen::Matrix<double, 4, 24, Eigen::RowMajor>> M(J);
      M.setZero();
      const Eigen::RowVector3d dyaw = (so3::JlInv(phi) * R).row(2);
      for (int k = 0; k < 4; ++k) {
        M.block<1, 3>(3, 3 * k) = dyaw * JR.d_val[k];
        M.block<3, 3>(0, 12 + 3 * k) = Jp.w[k] * Matrix3d::Identity();
      }
    }
    return true;
  }

 private:
  const SplitSpline& traj_;
  double t0_;
  Vector3d p0_;
  Matrix3d R_ref_;
};

}  // namespace

std::vector<solver::BlockId> spline_blocks(solver::Problem& problem, SplitSpline& traj, int s,
                                           bool with_position) {
  std::vector<solver::BlockId> ids;
  ids.reserve(with_position ? 8 : 4);
  for (int k = 0; k < 4; ++k) ids.push_back(problem.add_rotation_block(&traj.rot.cp(s + k)));
  if (with_position)
    for (int k = 0; k < 4; ++k) ids.push_back(problem.add_vector_block(&traj.pos.cp(s + k)));
  return ids;
}

std::unique_ptr<solver::ResidualBlock> make_gyro_factor(const SplitSpline& traj, double t,
                                                        const Vector3d& gyro, const Vector3d* b_g) {
  return std::make_unique<GyroFactor>(traj, t, gyro, b_g);
}
std::unique_ptr<solver::ResidualBlock> make_accel_factor(const SplitSpline& traj, double t,
                                                         const Vector3d& acc, const Vector3d& g_W,
                                                         const Vector3d* b_a) {
  return std::make_unique<AccelFactor>(traj, t, acc, g_W, b_a);
}
std::unique_ptr<solver::ResidualBlock> make_doppler_factor(const SplitSpline& traj, double t,
                                                           const spline::Extrinsic& T_I_R,
                                                           const Vector3d& l_R, double doppler) {
  return std::make_unique<DopplerFactor>(traj, t, T_I_R, l_R, doppler);
}
std::unique_ptr<solver::ResidualBlock> make_point_plane_factor(const SplitSpline& traj, double t,
                                                               const spline::Extrinsic& T_I_L,
                                                               const Vector3d& p_L,
                                                               const Vector3d& n_W,
                                                               const Vector3d& q_W) {
  return std::make_unique<PointPlaneFactor>(traj, t, T_I_L, p_L, n_W, q_W);
}
std::unique_ptr<solver::ResidualBlock> make_bias_walk_factor(const Vector3d* b_k,
                                                             const Vector3d* b_km1) {
  return std::make_unique<BiasWalkFactor>(b_k, b_km1);
}
std::unique_ptr<solver::ResidualBlock> make_bias_prior_factor(const Vector3d* b,
                                                              const Vector3d& b0) {
  return std::make_unique<BiasPriorFactor>(b, b0);
}
std::unique_ptr<solver::ResidualBlock> make_anchor_factor(const SplitSpline& traj, double t0,
                                                          const Vector3d& p0,
                                                          const Matrix3d& R_ref) {
  return std::make_unique<AnchorFactor>(traj, t0, p0, R_ref);
}

}  // namespace trail::estimator
