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

inline void store(double* r, const Vector3d& v) { Eigen::Map<Vector3d>(r, 3) = v; }
inline void store(double* r, double v) { *r = v; }

/// One adaptor for every spline residual: Eval(traj, t, ResidualJacobian<M>*) returns the
/// residual (Vector3d or double); blocks are 4 rotation, optionally 4 position, optionally
/// one bias (factors.hpp).
template <int M, class Eval>
class SplineFactor final : public solver::ResidualBlock {
 public:
  SplineFactor(const SplitSpline& traj, double t, bool with_pos, bool with_bias, Eval eval)
      : traj_(traj), t_(t), with_pos_(with_pos), with_bias_(with_bias), eval_(std::move(eval)) {}
  int dim() const override { return M; }
  bool evaluate(double* r, double* J) const override {
    if (!traj_.contains(t_)) return false;
    ResidualJacobian<M> RJ;
    store(r, eval_(traj_, t_, J ? &RJ : nullptr));
    if (J) {
      const int cols = 3 * (4 + (with_pos_ ? 4 : 0) + (with_bias_ ? 1 : 0));
      put_spline<M>(J, cols, RJ, with_pos_, with_bias_);
    }
    return true;
  }

 private:
  const SplitSpline& traj_;
  double t_;
  bool with_pos_, with_bias_;
  Eval eval_;
};

/// T from args, in the arena when given.
template <class T, class... Args>
solver::ResidualPtr make_in(solver::ResidualArena* arena, Args&&... args) {
  if (arena) return arena->make<T>(std::forward<Args>(args)...);
  return solver::ResidualPtr(new T(std::forward<Args>(args)...));
}

template <int M, class Eval>
solver::ResidualPtr make_spline_factor(solver::ResidualArena* arena, const SplitSpline& traj,
                                       double t, bool with_pos, bool with_bias, Eval eval) {
  return make_in<SplineFactor<M, Eval>>(arena, traj, t, with_pos, with_bias, std::move(eval));
}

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

/// r = Log(R0^T R) for a rotation block; with R <- R Exp(delta), dr/ddelta = Jr^-1(r).
class RotationPriorFactor final : public solver::ResidualBlock {
 public:
  RotationPriorFactor(const Matrix3d* R, const Matrix3d& R0) : R_(R), R0_(R0) {}
  int dim() const override { return 3; }
  bool evaluate(double* r, double* J) const override {
    const Vector3d phi = so3::Log(R0_.transpose() * *R_);
    Eigen::Map<Vector3d> r_out(r);
    r_out = phi;
    if (J) {
      Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> J_out(J);
      J_out = so3::JrInv(phi);
    }
    return true;
  }

 private:
  const Matrix3d* R_;
  Matrix3d R0_;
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
  BlockList ids;
  spline_blocks(problem, traj, s, with_position, &ids);
  return {ids.data(), ids.data() + ids.size()};
}

void spline_blocks(solver::Problem& problem, SplitSpline& traj, int s, bool with_position, BlockList* ids) {
  ids->clear();
  for (int k = 0; k < 4; ++k) ids->push_back(problem.add_rotation_block(&traj.rot.cp(s + k)));
  if (with_position)
    for (int k = 0; k < 4; ++k) ids->push_back(problem.add_vector_block(&traj.pos.cp(s + k)));
}

solver::ResidualPtr make_gyro_factor(const SplitSpline& traj, double t, const Vector3d& gyro,
                                     const Vector3d* b_g, solver::ResidualArena* arena) {
  return make_spline_factor<3>(arena, traj, t, false, true,
                               [gyro, b_g](const SplitSpline& tr, double tt, ResidualJacobian<3>* J) {
                                 return spline::gyro_residual(tr, tt, *b_g, gyro, J);
                               });
}
solver::ResidualPtr make_accel_factor(const SplitSpline& traj, double t, const Vector3d& acc,
                                      const Vector3d& g_W, const Vector3d* b_a,
                                      solver::ResidualArena* arena) {
  return make_spline_factor<3>(
      arena, traj, t, true, true, [acc, g_W, b_a](const SplitSpline& tr, double tt, ResidualJacobian<3>* J) {
        return spline::accel_residual(tr, tt, *b_a, acc, g_W, J);
      });
}
solver::ResidualPtr make_accel_smoothness_factor(const SplitSpline& traj, double t,
                                                 solver::ResidualArena* arena) {
  return make_spline_factor<3>(arena, traj, t, true, false,
                               [](const SplitSpline& tr, double tt, ResidualJacobian<3>* J) {
                                 spline::RdJacobian Ja;
                                 const Vector3d a = tr.pos.acceleration(tt, J ? &Ja : nullptr);
                                 if (J) {
                                   J->start_index = Ja.start_index;
                                   for (int k = 0; k < 4; ++k) {
                                     J->d_rot[k].setZero();
                                     J->d_pos[k] = Ja.w[std::size_t(k)] * Matrix3d::Identity();
                                   }
                                   J->d_bias.setZero();
                                 }
                                 return a;
                               });
}
solver::ResidualPtr make_vertical_velocity_prior_factor(const SplitSpline& traj, double t, double vz0,
                                                        solver::ResidualArena* arena) {
  return make_spline_factor<1>(arena, traj, t, true, false,
                               [vz0](const SplitSpline& tr, double tt, ResidualJacobian<1>* J) {
                                 spline::RdJacobian Jv;
                                 const Vector3d v = tr.pos.velocity(tt, J ? &Jv : nullptr);
                                 if (J) {
                                   J->start_index = Jv.start_index;
                                   for (int k = 0; k < 4; ++k) {
                                     J->d_rot[k].setZero();
                                     J->d_pos[k] = Jv.w[std::size_t(k)] * Eigen::RowVector3d::UnitZ();
                                   }
                                   J->d_bias.setZero();
                                 }
                                 return v.z() - vz0;
                               });
}
solver::ResidualPtr make_doppler_factor(const SplitSpline& traj, double t,
                                        const spline::Extrinsic& T_I_R, const Vector3d& l_R,
                                        double doppler, solver::ResidualArena* arena) {
  return make_spline_factor<1>(
      arena, traj, t, true, false,
      [T_I_R, l_R, doppler](const SplitSpline& tr, double tt, ResidualJacobian<1>* J) {
        return spline::doppler_residual(tr, tt, T_I_R, l_R, doppler, J);
      });
}
solver::ResidualPtr make_point_plane_factor(const SplitSpline& traj, double t,
                                            const spline::Extrinsic& T_I_L, const Vector3d& p_L,
                                            const Vector3d& n_W, const Vector3d& q_W,
                                            solver::ResidualArena* arena) {
  return make_spline_factor<1>(
      arena, traj, t, true, false,
      [T_I_L, p_L, n_W, q_W](const SplitSpline& tr, double tt, ResidualJacobian<1>* J) {
        return spline::point_to_plane_residual(tr, tt, T_I_L, p_L, n_W, q_W, J);
      });
}
solver::ResidualPtr make_bias_walk_factor(const Vector3d* b_k, const Vector3d* b_km1,
                                          solver::ResidualArena* arena) {
  return make_in<BiasWalkFactor>(arena, b_k, b_km1);
}
solver::ResidualPtr make_bias_prior_factor(const Vector3d* b, const Vector3d& b0,
                                           solver::ResidualArena* arena) {
  return make_in<BiasPriorFactor>(arena, b, b0);
}
solver::ResidualPtr make_rotation_prior_factor(const Matrix3d* R, const Matrix3d& R0,
                                               solver::ResidualArena* arena) {
  return make_in<RotationPriorFactor>(arena, R, R0);
}
solver::ResidualPtr make_anchor_factor(const SplitSpline& traj, double t0, const Vector3d& p0,
                                       const Matrix3d& R_ref, solver::ResidualArena* arena) {
  return make_in<AnchorFactor>(arena, traj, t0, p0, R_ref);
}

}  // namespace trail::estimator
