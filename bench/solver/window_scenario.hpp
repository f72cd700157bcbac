#pragma once
// The synthetic window of trail_bench_solver: a walking trajectory with planes around it, IMU
// and Doppler measurements, and the trail::solver problem over it built from our residuals.
// The Ceres peers (ceres_window.cpp) solve the same scenario.
#include <chrono>
#include <vector>

#include "solver/solver.hpp"
#include "spline/residuals.hpp"
#include "spline/spline.hpp"

namespace trail::bench {

using Clock = std::chrono::steady_clock;
inline double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

inline constexpr double kDt = 0.02;  ///< [s] knot spacing
inline const Eigen::Vector3d kGravity(0, 0, -9.81);  ///< [m/s^2] in the world frame
// Nominal sigmas (DESIGN.md section 4 style): plane 2 cm, Doppler 5 cm/s, IMU per sample.
inline constexpr double kSigmaPlane = 0.02, kSigmaDoppler = 0.05, kSigmaGyro = 0.01, kSigmaAcc = 0.1;

struct PlaneMeas { double t; Eigen::Vector3d p_L, n_W, q_W; };
struct ImuMeas { double t; Eigen::Vector3d gyro, acc; };
struct DopMeas { double t; Eigen::Vector3d l_R; double doppler, scale; };

/// Synthetic data of one window (or a long batch): a walking trajectory, planes around it.
struct Scenario {
  spline::SplitSpline truth, init;
  Eigen::Vector3d bg_true{0.01, -0.02, 0.005}, ba_true{0.05, 0.02, -0.03};
  spline::Extrinsic T_I_L, T_I_R;
  std::vector<PlaneMeas> planes;
  std::vector<ImuMeas> imu;
  std::vector<DopMeas> dop;
};

/// num_cps control points per spline; n_plane, n_imu, n_dop measurements; seeded.
Scenario make_scenario(int num_cps, int n_plane, int n_imu, int n_dop, unsigned seed);

/// The variables a solve moves.
struct State {
  spline::SplitSpline x;
  Eigen::Vector3d bg = Eigen::Vector3d::Zero(), ba = Eigen::Vector3d::Zero();
};

State initial_state(const Scenario& s);

/// Our problem over *st: every measurement of s as a residual of trail::solver.
void build_problem(const Scenario& s, State* st, solver::Problem* P);

}  // namespace trail::bench
