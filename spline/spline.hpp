#pragma once
// Cumulative cubic uniform B-splines on R^3 and SO(3), and the split-pose trajectory.
//
// Conventions (DESIGN.md section 3, binding):
//   knots t_i = t0 + i dt, control points c_0 .. c_{n-1}; for t in [t_s, t_{s+1}):
//   u = (t - t_s)/dt, active control points c_s .. c_{s+3}; valid range [t0, t_{n-3}).
//   lambda = C [1, u, u^2, u^3]^T, C = 1/6 [[6,0,0,0],[5,3,-3,1],[1,3,3,-2],[0,0,0,1]].
//   p(t) = c_s + sum_{j=1..3} lambda_j (c_{s+j} - c_{s+j-1})
//   R(t) = R_s prod_{j=1..3} Exp(lambda_j d_j),  d_j = Log(R_{s+j-1}^T R_{s+j})
//   omega (body rate): w_0 = 0, w_j = Exp(-lambda_j d_j) w_{j-1} + lambda'_j d_j, omega = w_3
//   At u = 0, p = (c_s + 4 c_{s+1} + c_{s+2}) / 6.
//
// Rotation Jacobians are w.r.t. the right local update of a control point
//   R_i <- R_i Exp(delta_i)                              (trail::so3::boxplus)
// and, for the rotation value itself, expressed as a right perturbation of R(t):
//   R(t; delta_i) ~= R(t) Exp(J_i delta_i).
//
// Evaluating outside [t_min(), t_max()) throws std::out_of_range naming t and the range;
// callers that cannot rule it out check contains(t) first.
#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <vector>

namespace trail::spline {

/// Jacobian of an evaluated quantity w.r.t. the 4 active control points.
/// start_index = s: block k belongs to control point c_{s+k}.
struct So3Jacobian {
  int start_index = -1;
  std::array<Eigen::Matrix3d, 4> d_val;
};
/// For the R^3 spline every derivative is a scalar times I: d value / d c_{s+k} = w[k] I.
struct RdJacobian {
  int start_index = -1;
  std::array<double, 4> w{};
};

namespace detail {
/// Cached relative rotation of the control point pair (R_a, R_b) = (c_{i-1}, c_i):
/// d = Log(R_a^T R_b), th = |d|, beta = the K^2 coefficient of JrInv(d), and JrInv(d),
/// JlInv(d) themselves (they depend on the pair alone, not on the evaluation time). The copies
/// of R_a and R_b let an evaluation check, bit for bit, that the entry still matches the
/// control points.
struct So3RelLog {
  Eigen::Matrix3d R_a = Eigen::Matrix3d::Zero();  ///< zero: never matches a rotation
  Eigen::Matrix3d R_b = Eigen::Matrix3d::Zero();
  Eigen::Vector3d d = Eigen::Vector3d::Zero();
  double th = 0.0, beta = 0.0;
  Eigen::Matrix3d JrInv = Eigen::Matrix3d::Identity(), JlInv = Eigen::Matrix3d::Identity();
};
}  // namespace detail

/// Segment lookup shared by both splines.
struct SegmentIndex {
  int s = 0;      ///< segment index
  double u = 0;   ///< normalised time in [0, 1)
};

class RdSpline {
 public:
  RdSpline(double t0_s = 0.0, double dt_s = 0.02);

  double t0() const { return t0_; }
  double dt() const { return dt_; }
  std::size_t size() const { return cps_.size(); }
  double t_min() const;  ///< t0
  double t_max() const;  ///< t_{n-3}; exclusive end of the valid range (t0 if n < 4)
  bool contains(double t) const;
  SegmentIndex segment(double t) const;  ///< throws std::out_of_range

  void push_back(const Eigen::Vector3d& c) { cps_.push_back(c); }
  Eigen::Vector3d& cp(std::size_t i) { return cps_[i]; }
  const Eigen::Vector3d& cp(std::size_t i) const { return cps_[i]; }
  std::vector<Eigen::Vector3d>& cps() { return cps_; }
  const std::vector<Eigen::Vector3d>& cps() const { return cps_; }

  /// Derivative order 0 (value), 1 (d/dt), 2 (d2/dt2). Optional Jacobian.
  Eigen::Vector3d evaluate(double t, int derivative = 0, RdJacobian* J = nullptr) const;
  Eigen::Vector3d position(double t, RdJacobian* J = nullptr) const { return evaluate(t, 0, J); }
  Eigen::Vector3d velocity(double t, RdJacobian* J = nullptr) const { return evaluate(t, 1, J); }
  Eigen::Vector3d acceleration(double t, RdJacobian* J = nullptr) const { return evaluate(t, 2, J); }

 private:
  double t0_, dt_;
  std::vector<Eigen::Vector3d> cps_;
};

class So3Spline {
 public:
  So3Spline(double t0_s = 0.0, double dt_s = 0.02);

  double t0() const { return t0_; }
  double dt() const { return dt_; }
  std::size_t size() const { return cps_.size(); }
  double t_min() const;
  double t_max() const;
  bool contains(double t) const;
  SegmentIndex segment(double t) const;  ///< throws std::out_of_range

  /// Appends a control point (and caches its relative rotation, see update_cache()).
  void push_back(const Eigen::Matrix3d& R);
  Eigen::Matrix3d& cp(std::size_t i) { return cps_[i]; }
  const Eigen::Matrix3d& cp(std::size_t i) const { return cps_[i]; }
  std::vector<Eigen::Matrix3d>& cps() { return cps_; }
  const std::vector<Eigen::Matrix3d>& cps() const { return cps_; }

  /// R(t); J (optional): R(t; delta_i) ~= R(t) Exp(J.d_val[k] delta_i).
  Eigen::Matrix3d rotation(double t, So3Jacobian* J = nullptr) const;
  /// Body angular velocity omega(t) (rad/s, body frame); J: d omega / d delta_i.
  Eigen::Vector3d angular_velocity(double t, So3Jacobian* J = nullptr) const;
  /// Both at once (cheaper than two calls); either Jacobian may be null.
  void rotation_and_rate(double t, Eigen::Matrix3d* R, Eigen::Vector3d* omega,
                         So3Jacobian* J_R, So3Jacobian* J_omega) const;

  /// Recomputes the cached Log(R_{i-1}^T R_i) of every control point pair. Call it after
  /// changing control points through cp()/cps() (e.g. after each solver step), before
  /// evaluating in parallel. The cache only saves time: an evaluation compares each entry
  /// with the current control points and recomputes a stale one on the fly, so forgetting
  /// this call is never wrong, only slower. Not safe concurrently with evaluation.
  void update_cache();
  /// Same, for the pairs ending at control points first..last-1 only (a window's points):
  /// O(last - first) however long the spline has grown.
  void update_cache(std::size_t first, std::size_t last);
  /// Cache entries for segment s (entry j belongs to the pair (c_{s+j-1}, c_{s+j}));
  /// null when the cache does not reach that far. Internal use.
  const detail::So3RelLog* rel_cache(int s) const {
    return rel_.size() >= static_cast<std::size_t>(s) + 4 ? &rel_[static_cast<std::size_t>(s)] : nullptr;
  }

 private:
  double t0_, dt_;
  std::vector<Eigen::Matrix3d> cps_;
  std::vector<detail::So3RelLog> rel_;  ///< rel_[i]: pair (c_{i-1}, c_i); rel_[0] unused
};

/// The split-pose trajectory of the body (= IMU) frame: R_W_I(t) and p_W_I(t) on the same
/// knots. Both splines always hold the same number of control points.
struct SplitSpline {
  So3Spline rot;
  RdSpline pos;

  SplitSpline(double t0_s = 0.0, double dt_s = 0.02) : rot(t0_s, dt_s), pos(t0_s, dt_s) {}
  double t0() const { return rot.t0(); }
  double dt() const { return rot.dt(); }
  std::size_t size() const { return rot.size(); }
  double t_min() const { return rot.t_min(); }
  double t_max() const { return rot.t_max(); }
  bool contains(double t) const { return rot.contains(t); }
  void push_back(const Eigen::Matrix3d& R, const Eigen::Vector3d& p) {
    rot.push_back(R);
    pos.push_back(p);
  }
};

/// Uniform cubic B-spline basis (cumulative form) and its derivatives at u, already scaled by
/// 1/dt^k: out[0] = lambda, out[1] = lambda', out[2] = lambda''. Entry 0 of each is the
/// coefficient of the segment's first control point (1, 0, 0 for the cumulative form).
void cumulative_basis(double u, double dt, Eigen::Vector4d* lambda, Eigen::Vector4d* dlambda,
                      Eigen::Vector4d* ddlambda);

}  // namespace trail::spline
