#pragma once
// Residual blocks of the odometry window: thin adaptors from the spline residual functions
// (spline/residuals.hpp) to the solver's ResidualBlock interface. Internal to
// trail_estimator. Block order of every spline factor: the 4 rotation control points
// c_s..c_{s+3}, then (where the residual depends on position) the 4 position control points,
// then the bias - the Jacobian column order of solver::ResidualBlock::evaluate(). Each
// factory builds its residual in `arena` when given (a problem's arena(), see
// solver::Problem::add_residual), on the heap otherwise.
#include <array>
#include <cassert>
#include <cstddef>
#include <memory>
#include <vector>

#include "solver/problem.hpp"
#include "spline/residuals.hpp"

namespace trail::estimator {

/// Registers the rotation (and position) control points c_s..c_{s+3} of traj in problem and
/// returns their ids, rotations first.
std::vector<solver::BlockId> spline_blocks(solver::Problem& problem, spline::SplitSpline& traj,
                                           int s, bool with_position);
/// A residual's block ids on the stack: a segment's 8 control points and up to two more
/// (a bias), for solver::Problem::add_residual(residual, ids.data(), ids.size(), w).
class BlockList {
 public:
  static constexpr std::size_t kCapacity = 10;
  void clear() { size_ = 0; }
  void push_back(solver::BlockId id) {
    assert(size_ < kCapacity);
    ids_[size_++] = id;
  }
  const solver::BlockId* data() const { return ids_.data(); }
  std::size_t size() const { return size_; }

 private:
  std::array<solver::BlockId, kCapacity> ids_{};
  std::size_t size_ = 0;
};
/// The same ids into *ids (cleared first).
void spline_blocks(solver::Problem& problem, spline::SplitSpline& traj, int s, bool with_position, BlockList* ids);

solver::ResidualPtr make_gyro_factor(const spline::SplitSpline& traj, double t,
                                     const Eigen::Vector3d& gyro, const Eigen::Vector3d* b_g,
                                     solver::ResidualArena* arena = nullptr);
solver::ResidualPtr make_accel_factor(const spline::SplitSpline& traj, double t,
                                      const Eigen::Vector3d& acc, const Eigen::Vector3d& g_W,
                                      const Eigen::Vector3d* b_a,
                                      solver::ResidualArena* arena = nullptr);
solver::ResidualPtr make_doppler_factor(const spline::SplitSpline& traj, double t,
                                        const spline::Extrinsic& T_I_R, const Eigen::Vector3d& l_R,
                                        double doppler, solver::ResidualArena* arena = nullptr);
solver::ResidualPtr make_point_plane_factor(const spline::SplitSpline& traj, double t,
                                            const spline::Extrinsic& T_I_L,
                                            const Eigen::Vector3d& p_L, const Eigen::Vector3d& n_W,
                                            const Eigen::Vector3d& q_W,
                                            solver::ResidualArena* arena = nullptr);
/// r = p''(t), the world acceleration of the position spline: the motion prior of an IMU gap
/// (no accelerometer sample there). Blocks as the accel factor without the bias: 4 rot
/// (zero Jacobian) + 4 pos.
solver::ResidualPtr make_accel_smoothness_factor(const spline::SplitSpline& traj, double t,
                                                 solver::ResidualArena* arena = nullptr);
/// r = p'_z(t) - vz0, the world vertical velocity of the position spline about vz0: with the
/// motion prior, the bridge of an accelerometer gap in what the radar barely sees (the mean
/// vertical velocity before it). Blocks as make_accel_smoothness_factor.
solver::ResidualPtr make_vertical_velocity_prior_factor(const spline::SplitSpline& traj, double t, double vz0,
                                                        solver::ResidualArena* arena = nullptr);
/// r = b_k - b_{k-1}; blocks (b_k, b_{k-1}).
solver::ResidualPtr make_bias_walk_factor(const Eigen::Vector3d* b_k, const Eigen::Vector3d* b_km1,
                                          solver::ResidualArena* arena = nullptr);
/// r = b - b0; block (b).
solver::ResidualPtr make_bias_prior_factor(const Eigen::Vector3d* b, const Eigen::Vector3d& b0,
                                           solver::ResidualArena* arena = nullptr);
/// r = Log(R0^T R); block (R), a rotation block.
solver::ResidualPtr make_rotation_prior_factor(const Eigen::Matrix3d* R, const Eigen::Matrix3d& R0,
                                               solver::ResidualArena* arena = nullptr);
/// Gauge anchors of window 1 (DESIGN.md section 5): r = p(t0) - p0 (3 rows) and
/// r = e_z^T Log(R(t0) R_ref^T) (1 row, world yaw). Blocks: 4 rot + 4 pos at s = seg(t0).
solver::ResidualPtr make_anchor_factor(const spline::SplitSpline& traj, double t0,
                                       const Eigen::Vector3d& p0, const Eigen::Matrix3d& R_ref,
                                       solver::ResidualArena* arena = nullptr);

}  // namespace trail::estimator
