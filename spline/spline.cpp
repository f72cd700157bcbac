#include "spline/spline.hpp"

#include <Eigen/Geometry>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "spline/so3.hpp"
#include "spline/so3_spline_detail.hpp"

namespace trail::spline {

namespace {

// Below this squared angle the closed forms lose digits; the Taylor series are exact to
// machine precision there (truncation error < theta^4 / 720 ~ 1e-19).
constexpr double kSmallAngle2 = 1e-8;

// Exp(phi) and, optionally, Jr(phi) from one sincos, with th = |phi| already known:
//   Exp = I + a K + b K^2,  Jr = I - b K + c K^2,  K = hat(phi),
//   a = sin(th)/th, b = (1 - cos th)/th^2, c = (th - sin th)/th^3.
inline void exp_and_jr(const Eigen::Vector3d& phi, double th, Eigen::Matrix3d* A,
                       Eigen::Matrix3d* Jr) {
  const double th2 = th * th;
  double a, b, c = 0.0;
  if (th2 < kSmallAngle2) {
    a = 1.0 - th2 / 6.0 + th2 * th2 / 120.0;
    b = 0.5 - th2 / 24.0 + th2 * th2 / 720.0;
    c = 1.0 / 6.0 - th2 / 120.0;
  } else {
    const double sn = std::sin(th), cs = std::cos(th);
    const double inv = 1.0 / th;
    a = sn * inv;
    // 1 - cos = sin^2 / (1 + cos) keeps the digits for small th.
    b = (cs > 0.0 ? sn * sn / (1.0 + cs) : 1.0 - cs) * inv * inv;
    if (Jr) c = (th - sn) * inv * inv * inv;
  }
  const Eigen::Matrix3d K = detail::hat3(phi);
  Eigen::Matrix3d K2 = phi * phi.transpose();
  K2.diagonal().array() -= th2;
  *A = a * K + b * K2;
  A->diagonal().array() += 1.0;
  if (Jr) {
    *Jr = c * K2 - b * K;
    Jr->diagonal().array() += 1.0;
  }
}

// d = Log(Q) for a relative rotation Q, its angle th, and optionally the coefficient beta of
//   JrInv(d) = I + K/2 + beta K^2,  JlInv(d) = I - K/2 + beta K^2,
//   beta = 1/th^2 - (1 + cos th)/(2 th sin th) = 1/th^2 - cos(th/2)/(2 th sin(th/2)),
// taken from the quaternion's half-angle terms so no extra trigonometry is needed and the
// near-pi case stays finite. Every formula is invariant to the quaternion's scale, so the
// (unit to rounding) quaternion of a rotation matrix needs no normalisation.
}  // namespace

Eigen::Vector3d detail::log_rel(const Eigen::Matrix3d& Q, double* th_out, double* beta) {
  Eigen::Quaterniond q(Q);
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();
  const Eigen::Vector3d v = q.vec();
  const double s = v.norm();
  const double w = q.w();
  Eigen::Vector3d d;
  double th;
  if (s < 1e-10 * w) {
    // atan(x) ~= x - x^3/3.
    const double k = 2.0 / w * (1.0 - s * s / (3.0 * w * w));
    d = k * v;
    th = k * s;
  } else {
    th = 2.0 * std::atan2(s, w);
    d = (th / s) * v;
  }
  *th_out = th;
  if (beta) {
    const double th2 = th * th;
    *beta = th2 < kSmallAngle2 ? 1.0 / 12.0 + th2 / 720.0 : 1.0 / th2 - w / (2.0 * th * s);
  }
  return d;
}

namespace {

[[noreturn]] __attribute__((noinline, cold)) void throw_out_of_range(double t, double t0,
                                                                      double t_max, double dt,
                                                                      std::size_t n) {
  std::ostringstream os;
  os.precision(12);
  os << "spline: time t = " << t << " s is outside the valid range [" << t0 << ", " << t_max
     << ") (" << n << " control points, dt = " << dt << " s)";
  throw std::out_of_range(os.str());
}

inline SegmentIndex find_segment(double t, double t0, double dt, std::size_t n) {
  const double t_max = n >= 4 ? t0 + static_cast<double>(n - 3) * dt : t0;
  if (!(t >= t0 && t < t_max)) throw_out_of_range(t, t0, t_max, dt, n);
  const double x = (t - t0) / dt;
  int s = static_cast<int>(x);  // x >= 0 here, so truncation is floor
  // Rounding can put t just below t_max onto segment n-3; stay on the last valid one.
  const int s_last = static_cast<int>(n) - 4;
  if (s > s_last) s = s_last;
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

namespace {
/// Fills a cache entry for the pair (R_a, R_b).
void set_rel(detail::So3RelLog* e, const Eigen::Matrix3d& R_a, const Eigen::Matrix3d& R_b) {
  e->R_a = R_a;
  e->R_b = R_b;
  e->d = detail::log_rel(R_a.transpose() * R_b, &e->th, &e->beta);
  detail::jr_jl_inv(e->d, e->th, e->beta, &e->JrInv, &e->JlInv);
}
}  // namespace

void So3Spline::push_back(const Eigen::Matrix3d& R) {
  cps_.push_back(R);
  if (cps_.size() >= 2 && rel_.size() + 1 == cps_.size()) {
    // The cache was complete up to the previous point: extend it by the new pair.
    detail::So3RelLog entry;
    set_rel(&entry, cps_[cps_.size() - 2], R);
    rel_.push_back(entry);
  } else if (cps_.size() == 1) {
    rel_.assign(1, detail::So3RelLog{});  // rel_[0] is a placeholder
  }
}

void So3Spline::update_cache() { update_cache(1, cps_.size()); }

void So3Spline::update_cache(std::size_t first, std::size_t last) {
  rel_.resize(cps_.size());
  for (std::size_t i = std::max<std::size_t>(first, 1); i < std::min(last, cps_.size()); ++i) {
    detail::So3RelLog& entry = rel_[i];
    if (entry.R_a == cps_[i - 1] && entry.R_b == cps_[i]) continue;
    set_rel(&entry, cps_[i - 1], cps_[i]);
  }
}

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

namespace detail {

void jr_jl_inv(const Eigen::Vector3d& d, double th, double beta, Eigen::Matrix3d* JrInv, Eigen::Matrix3d* JlInv) {
  Eigen::Matrix3d B = beta * (d * d.transpose());
  B.diagonal().array() += 1.0 - beta * th * th;
  const Eigen::Matrix3d Kh = 0.5 * hat3(d);
  *JrInv = B + Kh;
  *JlInv = B - Kh;
}

void so3_eval(const Eigen::Matrix3d* c, const So3RelLog* rel, int s, double u, double dt,
              bool need_rate, bool need_jac, So3Eval* e) {
  e->s = s;
  cumulative_basis(u, dt, &e->lambda, need_rate ? &e->dlambda : nullptr, nullptr);
  for (int j = 1; j <= 3; ++j) {
    double th, beta;
    const bool cached = rel && rel[j].R_a == c[j - 1] && rel[j].R_b == c[j];
    if (cached) {
      e->d[j] = rel[j].d;
      th = rel[j].th;
      beta = rel[j].beta;
    } else {
      e->d[j] = log_rel(c[j - 1].transpose() * c[j], &th, need_jac ? &beta : nullptr);
    }
    const double lj = e->lambda[j];
    exp_and_jr(lj * e->d[j], std::abs(lj) * th, &e->A[j], need_jac ? &e->M[j] : nullptr);
    if (need_jac) {
      e->M[j] *= lj;
      if (cached) {
        e->JrInv[j] = rel[j].JrInv;
        e->JlInv[j] = rel[j].JlInv;
      } else {
        jr_jl_inv(e->d[j], th, beta, &e->JrInv[j], &e->JlInv[j]);
      }
    }
  }
  e->R = c[0] * e->A[1] * e->A[2] * e->A[3];
  if (need_rate) {
    e->w[0].setZero();  // DESIGN.md 3: w_0 = 0
    e->w[1] = e->dlambda[1] * e->d[1];
    e->w[2] = e->A[2].transpose() * e->w[1] + e->dlambda[2] * e->d[2];
    e->w[3] = e->A[3].transpose() * e->w[2] + e->dlambda[3] * e->d[3];
  }
}

}  // namespace detail

// See so3_spline_detail.hpp for the formulas (Sommer et al. 2020, Sec. IV).
void So3Spline::rotation_and_rate(double t, Eigen::Matrix3d* R_out, Eigen::Vector3d* omega_out,
                                  So3Jacobian* J_R, So3Jacobian* J_omega) const {
  const SegmentIndex seg = segment(t);
  const bool need_rate = omega_out || J_omega;
  const bool need_jac = J_R || J_omega;
  detail::So3Eval e;
  detail::so3_eval(&cps_[static_cast<std::size_t>(seg.s)], rel_cache(seg.s), seg.s, seg.u, dt_,
                   need_rate, need_jac, &e);
  if (R_out) *R_out = e.R;
  if (omega_out) *omega_out = e.w[3];
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  if (J_R) {
    J_R->start_index = seg.s;
    detail::so3_contract<3>(e, &I, nullptr, &J_R->d_val);
  }
  if (J_omega) {
    J_omega->start_index = seg.s;
    detail::so3_contract<3>(e, nullptr, &I, &J_omega->d_val);
  }
}

}  // namespace trail::spline
