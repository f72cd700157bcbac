#include "spline/spline.hpp"

#include <Eigen/Geometry>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "spline/so3.hpp"

namespace trail::spline {

namespace {

// Below this squared angle the closed forms lose digits; the Taylor series are exact to
// machine precision there (truncation error < theta^4 / 720 ~ 1e-19).
constexpr double kSmallAngle2 = 1e-8;

// Exp(phi) and, optionally, Jr(phi) from one sin/cos evaluation:
//   Exp = I + a K + b K^2,  Jr = I - b K + c K^2,  K = hat(phi),
//   a = sin(th)/th, b = (1 - cos th)/th^2, c = (th - sin th)/th^3.
inline void exp_and_jr(const Eigen::Vector3d& phi, Eigen::Matrix3d* A, Eigen::Matrix3d* Jr) {
  const double th2 = phi.squaredNorm();
  double a, b, c;
  if (th2 < kSmallAngle2) {
    a = 1.0 - th2 / 6.0 + th2 * th2 / 120.0;
    b = 0.5 - th2 / 24.0 + th2 * th2 / 720.0;
    c = 1.0 / 6.0 - th2 / 120.0;
  } else {
    const double th = std::sqrt(th2);
    const double sn = std::sin(th), cs = std::cos(th);
    a = sn / th;
    b = (1.0 - cs) / th2;
    c = (th - sn) / (th2 * th);
  }
  const Eigen::Matrix3d K = so3::hat(phi);
  const Eigen::Matrix3d K2 = phi * phi.transpose() - th2 * Eigen::Matrix3d::Identity();
  *A = Eigen::Matrix3d::Identity() + a * K + b * K2;
  if (Jr) *Jr = Eigen::Matrix3d::Identity() - b * K + c * K2;
}

// d = Log(Q) for a relative rotation Q, and optionally the coefficient beta of
//   JrInv(d) = I + K/2 + beta K^2,  JlInv(d) = I - K/2 + beta K^2,
//   beta = 1/th^2 - (1 + cos th)/(2 th sin th) = 1/th^2 - cos(th/2)/(2 th sin(th/2)),
// taken from the quaternion's half-angle terms so no extra trigonometry is needed and the
// near-pi case stays finite.
inline Eigen::Vector3d log_rel(const Eigen::Matrix3d& Q, double* beta) {
  Eigen::Quaterniond q(Q);
  q.normalize();
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();
  const Eigen::Vector3d v = q.vec();
  const double s = v.norm();
  const double w = q.w();
  Eigen::Vector3d d;
  double th;
  if (s < 1e-10) {
    // atan(x) ~= x - x^3/3.
    d = 2.0 * v / w * (1.0 - s * s / (3.0 * w * w));
    th = d.norm();
  } else {
    th = 2.0 * std::atan2(s, w);
    d = (th / s) * v;
  }
  if (beta) {
    const double th2 = th * th;
    *beta = th2 < kSmallAngle2 ? 1.0 / 12.0 + th2 / 720.0 : 1.0 / th2 - w / (2.0 * th * s);
  }
  return d;
}

// JrInv / JlInv from d and beta (see log_rel).
inline void jr_jl_inv(const Eigen::Vector3d& d, double beta, Eigen::Matrix3d* JrInv,
                      Eigen::Matrix3d* JlInv) {
  const Eigen::Matrix3d Kh = 0.5 * so3::hat(d);
  const Eigen::Matrix3d B =
      Eigen::Matrix3d::Identity() + beta * (d * d.transpose() - d.squaredNorm() * Eigen::Matrix3d::Identity());
  *JrInv = B + Kh;
  *JlInv = B - Kh;
}

SegmentIndex find_segment(double t, double t0, double dt, std::size_t n) {
  const double t_max = n >= 4 ? t0 + static_cast<double>(n - 3) * dt : t0;
  if (!(t >= t0 && t < t_max)) {
    std::ostringstream os;
    os.precision(12);
    os << "spline: time t = " << t << " s is outside the valid range [" << t0 << ", " << t_max
       << ") (" << n << " control points, dt = " << dt << " s)";
    throw std::out_of_range(os.str());
  }
  const double x = (t - t0) / dt;
  int s = static_cast<int>(std::floor(x));
  // Rounding can put t just below t_max onto segment n-3; stay on the last valid one.
  const int s_last = static_cast<int>(n) - 4;
  if (s > s_last) s = s_last;
  if (s < 0) s = 0;
  SegmentIndex out;
  out.s = s;
  out.u = x - static_cast<double>(s);
  return out;
}

}  // namespace

void cumulative_basis(double u, double dt, Eigen::Vector4d* lambda, Eigen::Vector4d* dlambda,
                      Eigen::Vector4d* ddlambda) {
  // DESIGN.md section 3: lambda = C [1, u, u^2, u^3]^T, rows of C written out.
  const double u2 = u * u, u3 = u2 * u;
  if (lambda) {
    *lambda << 1.0, (5.0 + 3.0 * u - 3.0 * u2 + u3) / 6.0, (1.0 + 3.0 * u + 3.0 * u2 - 2.0 * u3) / 6.0,
        u3 / 6.0;
  }
  if (dlambda) {
    const double k = 1.0 / (6.0 * dt);
    *dlambda << 0.0, (3.0 - 6.0 * u + 3.0 * u2) * k, (3.0 + 6.0 * u - 6.0 * u2) * k, 3.0 * u2 * k;
  }
  if (ddlambda) {
    const double k = 1.0 / (6.0 * dt * dt);
    *ddlambda << 0.0, (-6.0 + 6.0 * u) * k, (6.0 - 12.0 * u) * k, 6.0 * u * k;
  }
}

// ---------------------------------------------------------------------------------------
// RdSpline

RdSpline::RdSpline(double t0_s, double dt_s) : t0_(t0_s), dt_(dt_s) {
  if (!(dt_s > 0.0)) throw std::invalid_argument("RdSpline: dt must be > 0");
}

double RdSpline::t_min() const { return t0_; }
double RdSpline::t_max() const {
  return cps_.size() >= 4 ? t0_ + static_cast<double>(cps_.size() - 3) * dt_ : t0_;
}
bool RdSpline::contains(double t) const { return t >= t_min() && t < t_max(); }
SegmentIndex RdSpline::segment(double t) const { return find_segment(t, t0_, dt_, cps_.size()); }

Eigen::Vector3d RdSpline::evaluate(double t, int derivative, RdJacobian* J) const {
  if (derivative < 0 || derivative > 2) {
    throw std::invalid_argument("RdSpline::evaluate: derivative order must be 0, 1 or 2");
  }
  const SegmentIndex seg = segment(t);
  Eigen::Vector4d l;
  if (derivative == 0) {
    cumulative_basis(seg.u, dt_, &l, nullptr, nullptr);
  } else if (derivative == 1) {
    cumulative_basis(seg.u, dt_, nullptr, &l, nullptr);
  } else {
    cumulative_basis(seg.u, dt_, nullptr, nullptr, &l);
  }
  // Cumulative form rewritten as a plain weighted sum: w_k = lambda_k - lambda_{k+1}.
  const double w0 = l[0] - l[1], w1 = l[1] - l[2], w2 = l[2] - l[3], w3 = l[3];
  const Eigen::Vector3d* c = &cps_[static_cast<std::size_t>(seg.s)];
  if (J) {
    J->start_index = seg.s;
    J->w = {w0, w1, w2, w3};
  }
  return w0 * c[0] + w1 * c[1] + w2 * c[2] + w3 * c[3];
}

// ---------------------------------------------------------------------------------------
// So3Spline

So3Spline::So3Spline(double t0_s, double dt_s) : t0_(t0_s), dt_(dt_s) {
  if (!(dt_s > 0.0)) throw std::invalid_argument("So3Spline: dt must be > 0");
}

double So3Spline::t_min() const { return t0_; }
double So3Spline::t_max() const {
  return cps_.size() >= 4 ? t0_ + static_cast<double>(cps_.size() - 3) * dt_ : t0_;
}
bool So3Spline::contains(double t) const { return t >= t_min() && t < t_max(); }
SegmentIndex So3Spline::segment(double t) const { return find_segment(t, t0_, dt_, cps_.size()); }

Eigen::Matrix3d So3Spline::rotation(double t, So3Jacobian* J) const {
  Eigen::Matrix3d R;
  rotation_and_rate(t, &R, nullptr, J, nullptr);
  return R;
}

Eigen::Vector3d So3Spline::angular_velocity(double t, So3Jacobian* J) const {
  Eigen::Vector3d w;
  rotation_and_rate(t, nullptr, &w, nullptr, J);
  return w;
}

// Cumulative SO(3) spline and its derivatives (Sommer et al. 2020, Sec. IV; DESIGN.md 3):
//   R = R_s A_1 A_2 A_3,  A_j = Exp(lambda_j d_j),  d_j = Log(R_{s+j-1}^T R_{s+j}),
//   w_j = A_j^T w_{j-1} + lambda'_j d_j,  omega = w_3.
// Jacobians (right perturbations everywhere). With P_j = A_{j+1} .. A_3 (P_3 = I) and
// M_j = lambda_j Jr(lambda_j d_j):
//   dR/dd_j     = P_j^T M_j                                       (right perturbation of R)
//   domega/dd_j = P_j^T (hat(A_j^T w_{j-1}) M_j + lambda'_j I)
// since d(A^T v)/dd = hat(A^T v) lambda Jr(lambda d). A control point enters d_k through
// its right factor (dd_k/ddelta = JrInv(d_k)) and d_{k+1} through its left factor
// (dd_{k+1}/ddelta = -JlInv(d_{k+1})); R_s also enters R directly (P_0^T).
void So3Spline::rotation_and_rate(double t, Eigen::Matrix3d* R_out, Eigen::Vector3d* omega_out,
                                  So3Jacobian* J_R, So3Jacobian* J_omega) const {
  const SegmentIndex seg = segment(t);
  const Eigen::Matrix3d* c = &cps_[static_cast<std::size_t>(seg.s)];
  const bool need_rate = omega_out || J_omega;
  const bool need_jac = J_R || J_omega;

  Eigen::Vector4d lambda, dlambda;
  cumulative_basis(seg.u, dt_, &lambda, need_rate ? &dlambda : nullptr, nullptr);

  Eigen::Vector3d d[4];  // index 1..3 used
  double beta[4] = {0, 0, 0, 0};
  Eigen::Matrix3d A[4], M[4];
  for (int j = 1; j <= 3; ++j) {
    d[j] = log_rel(c[j - 1].transpose() * c[j], need_jac ? &beta[j] : nullptr);
    exp_and_jr(lambda[j] * d[j], &A[j], need_jac ? &M[j] : nullptr);
    if (need_jac) M[j] *= lambda[j];
  }

  if (R_out) *R_out = c[0] * A[1] * A[2] * A[3];

  Eigen::Vector3d w[4];  // w[0] = 0 (DESIGN.md 3)
  if (need_rate) {
    w[0].setZero();
    w[1] = dlambda[1] * d[1];
    w[2] = A[2].transpose() * w[1] + dlambda[2] * d[2];
    w[3] = A[3].transpose() * w[2] + dlambda[3] * d[3];
    if (omega_out) *omega_out = w[3];
  }

  if (!need_jac) return;

  // P_j^T for j = 0..3.
  Eigen::Matrix3d Pt[4];
  Pt[3].setIdentity();
  Pt[2] = A[3].transpose();
  Pt[1] = Pt[2] * A[2].transpose();
  Pt[0] = Pt[1] * A[1].transpose();

  Eigen::Matrix3d JrInv[4], JlInv[4];
  for (int j = 1; j <= 3; ++j) jr_jl_inv(d[j], beta[j], &JrInv[j], &JlInv[j]);

  if (J_R) {
    Eigen::Matrix3d D[4];
    for (int j = 1; j <= 3; ++j) D[j] = Pt[j] * M[j];
    J_R->start_index = seg.s;
    J_R->d_val[0] = Pt[0] - D[1] * JlInv[1];
    J_R->d_val[1] = D[1] * JrInv[1] - D[2] * JlInv[2];
    J_R->d_val[2] = D[2] * JrInv[2] - D[3] * JlInv[3];
    J_R->d_val[3] = D[3] * JrInv[3];
  }
  if (J_omega) {
    Eigen::Matrix3d D[4];
    // j = 1: w_0 = 0, so the hat term vanishes.
    D[1] = dlambda[1] * Pt[1];
    for (int j = 2; j <= 3; ++j) {
      Eigen::Matrix3d inner = so3::hat(A[j].transpose() * w[j - 1]) * M[j];
      inner.diagonal().array() += dlambda[j];
      D[j] = Pt[j] * inner;
    }
    J_omega->start_index = seg.s;
    J_omega->d_val[0] = -D[1] * JlInv[1];
    J_omega->d_val[1] = D[1] * JrInv[1] - D[2] * JlInv[2];
    J_omega->d_val[2] = D[2] * JrInv[2] - D[3] * JlInv[3];
    J_omega->d_val[3] = D[3] * JrInv[3];
  }
}

}  // namespace trail::spline
