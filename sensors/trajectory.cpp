#include "sensors/trajectory.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "sensors/random.hpp"

namespace trail::sensors {

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
constexpr int kTable = 2048;
}  // namespace

void Trajectory::smoothstep(double x, double* s, double* ds, double* dds) {
  if (x <= 0.0 || x >= 1.0) {
    *s = x <= 0.0 ? 0.0 : 1.0;
    *ds = 0.0;
    *dds = 0.0;
    return;
  }
  // f(x) = exp(-1/x), f' = f / x^2, f'' = f (1 - 2x) / x^4.
  auto f = [](double y, double* v, double* d1, double* d2) {
    const double e = std::exp(-1.0 / y);
    const double y2 = y * y;
    *v = e;
    *d1 = e / y2;
    *d2 = e * (1.0 - 2.0 * y) / (y2 * y2);
  };
  double a, a1, a2, b, b1, b2;
  f(x, &a, &a1, &a2);
  f(1.0 - x, &b, &b1, &b2);
  b1 = -b1;  // d/dx f(1 - x)
  const double sum = a + b;
  const double num = a1 * b - a * b1;
  const double dnum = a2 * b - a * b2;
  *s = a / sum;
  *ds = num / (sum * sum);
  *dds = (dnum * sum - 2.0 * num * (a1 + b1)) / (sum * sum * sum);
}

Trajectory::Trajectory(const PathSpec& path, double duration_s, std::uint64_t seed,
                       const TrajectoryOptions& options)
    : opt_(options), seed_(seed), duration_(duration_s) {
  // --- Smoothed loop: Fourier series of the polygon parameterised by arc length.
  const auto& w = path.waypoints;
  std::vector<double> cum(w.size() + 1, 0.0);
  for (size_t i = 0; i < w.size(); ++i) cum[i + 1] = cum[i] + (w[(i + 1) % w.size()] - w[i]).norm();
  loop_length_ = std::max(cum.back(), 1e-6);
  const int M = 4096;
  const int K = path.harmonics;
  std::vector<Eigen::Vector3d> samples(M);
  size_t seg = 0;
  for (int j = 0; j < M; ++j) {
    const double s = loop_length_ * j / M;
    while (seg + 1 < w.size() && cum[seg + 1] <= s) ++seg;
    const double len = cum[seg + 1] - cum[seg];
    const double u = len > 0.0 ? (s - cum[seg]) / len : 0.0;
    samples[j] = w[seg] + u * (w[(seg + 1) % w.size()] - w[seg]);
  }
  a0_.setZero();
  for (const auto& x : samples) a0_ += x / M;
  fa_.assign(K, Eigen::Vector3d::Zero());
  fb_.assign(K, Eigen::Vector3d::Zero());
  for (int k = 1; k <= K; ++k) {
    // Lanczos sigma factor damps the ringing of the truncated series at corners.
    const double z = kPi * k / (K + 1);
    const double sigma = std::sin(z) / z;
    for (int j = 0; j < M; ++j) {
      const double th = 2.0 * kPi * k * j / M;
      fa_[k - 1] += samples[j] * (2.0 / M * std::cos(th) * sigma);
      fb_[k - 1] += samples[j] * (2.0 / M * std::sin(th) * sigma);
    }
  }

  // --- Timing: standstill, ramp up, walk, ramp down, standstill.
  t_a_ = opt_.standstill_s;
  const double walk = duration_ - opt_.standstill_s - opt_.end_standstill_s;
  ramp_ = opt_.ramp_s;
  if (walk < 2.0 * ramp_) ramp_ = std::max(walk, 0.02) / 2.0;
  const double tau_e = std::max(walk - ramp_, 0.0);  // distance = v tau_e
  t_b_ = t_a_ + tau_e;
  laps_ = static_cast<int>(std::round(path.speed_mps * tau_e / loop_length_));
  speed_ = path.speed_mps;
  if (laps_ >= 1) speed_ = laps_ * loop_length_ / tau_e;
  if (walk <= 0.02) speed_ = 0.0;

  // --- Integral of the smoothstep, G(x) = int_0^x S, 5-point Gauss-Legendre per cell.
  static const double gx[5] = {0.0, -0.5384693101056831, 0.5384693101056831,
                               -0.9061798459386640, 0.9061798459386640};
  static const double gw[5] = {0.5688888888888889, 0.4786286704993665, 0.4786286704993665,
                               0.2369268850561891, 0.2369268850561891};
  g_table_.assign(kTable + 1, 0.0);
  for (int i = 0; i < kTable; ++i) {
    const double lo = static_cast<double>(i) / kTable, half = 0.5 / kTable;
    double acc = 0.0;
    for (int q = 0; q < 5; ++q) {
      double s, ds, dds;
      smoothstep(lo + half * (1.0 + gx[q]), &s, &ds, &dds);
      acc += gw[q] * s;
    }
    g_table_[i + 1] = g_table_[i] + acc * half;
  }

  // --- Gait channels (x, y, z in the world, roll, pitch, yaw), seeded.
  Rng rng(seed ^ 0x7a11ULL);
  const double base[6] = {opt_.sway_m, opt_.sway_m, opt_.bob_m, opt_.roll_deg * kDeg,
                          opt_.pitch_deg * kDeg, opt_.yaw_deg * kDeg};
  const double impact[6] = {0.0, 0.0, -opt_.impact_m, opt_.impact_deg * kDeg,
                            opt_.impact_deg * kDeg, 0.5 * opt_.impact_deg * kDeg};
  for (int c = 0; c < 6; ++c) {
    for (int k = 1; k <= opt_.gait_harmonics; ++k) {
      const double amp = base[c] * rng.uniform(0.5, 1.0) / std::pow(k, 1.5);
      ch_[c].harmonics.push_back({amp, k * opt_.step_hz, rng.uniform(0.0, 2.0 * kPi)});
    }
    ch_[c].impact_amp = impact[c];
    ch_[c].alternate = (c == 3 || c == 5);
  }

  // --- Cadence: the step frequency wanders about step_hz by step_hz_variation (RMS), a sum of
  // kCadenceTerms slow sinusoids whose phase integrates into the gait's (their own generator,
  // so that the locked gait draws the same harmonics as before the cadence existed).
  if (opt_.step_hz_variation > 0.0) {
    constexpr int kCadenceTerms = 3;
    Rng crng(seed ^ 0xcade0ULL);
    const double eps = opt_.step_hz_variation * std::sqrt(2.0 / kCadenceTerms);
    for (int i = 0; i < kCadenceTerms; ++i) {
      const double rate = 2.0 * kPi / crng.uniform(3.0, 20.0);
      // f(t) = step_hz (1 + eps cos(rate t + phase)): the phase gains step_hz eps / rate sin(.).
      cadence_.push_back({opt_.step_hz * eps / rate, rate, crng.uniform(0.0, 2.0 * kPi)});
    }
  }
  double dm, ddm;
  phase_offset(t_a_, &m_a_, &dm, &ddm);
  // Impact k where the gait has run k + 0.25 cycles since t_a_ (Newton; the cycle count is
  // monotone, its rate within a few per cent of step_hz).
  const double f = opt_.step_hz;
  for (std::int64_t k = 0; t_a_ + (k + 0.25) / f < duration_ + 2.0; ++k) {
    double t = t_a_ + (k + 0.25) / f;
    if (!cadence_.empty()) {
      for (int it = 0; it < 8; ++it) {
        double m;
        phase_offset(t, &m, &dm, &ddm);
        const double step = (f * (t - t_a_) + m - m_a_ - (k + 0.25)) / (f + dm);
        t -= step;
        if (std::abs(step) < 1e-12) break;
      }
    }
    impact_t_.push_back(t);
  }
}

void Trajectory::phase_offset(double t, double* m, double* dm, double* ddm) const {
  *m = *dm = *ddm = 0.0;
  for (const auto& c : cadence_) {
    const double sn = std::sin(c.rate * t + c.phase), cs = std::cos(c.rate * t + c.phase);
    *m += c.cycles * sn;
    *dm += c.cycles * c.rate * cs;
    *ddm -= c.cycles * c.rate * c.rate * sn;
  }
}

double Trajectory::ramp_integral(double x) const {
  if (x <= 0.0) return 0.0;
  if (x >= 1.0) return x - 0.5;
  const double fx = x * kTable;
  const int i = std::min(static_cast<int>(fx), kTable - 1);
  const double u = fx - i, hx = 1.0 / kTable;
  double s0, s1, d, dd;
  smoothstep(static_cast<double>(i) / kTable, &s0, &d, &dd);
  smoothstep(static_cast<double>(i + 1) / kTable, &s1, &d, &dd);
  // Cubic Hermite with the exact slopes S.
  const double u2 = u * u, u3 = u2 * u;
  return (2 * u3 - 3 * u2 + 1) * g_table_[i] + (u3 - 2 * u2 + u) * hx * s0 +
         (-2 * u3 + 3 * u2) * g_table_[i + 1] + (u3 - u2) * hx * s1;
}

void Trajectory::envelope(double t, double* e, double* de, double* dde, double* h) const {
  double s1, d1, dd1, s2, d2, dd2;
  const double xa = (t - t_a_) / ramp_, xb = (t - t_b_) / ramp_;
  smoothstep(xa, &s1, &d1, &dd1);
  smoothstep(xb, &s2, &d2, &dd2);
  *e = s1 - s2;
  *de = (d1 - d2) / ramp_;
  *dde = (dd1 - dd2) / (ramp_ * ramp_);
  *h = ramp_ * (ramp_integral(xa) - ramp_integral(xb));
}

void Trajectory::curve(double s, Eigen::Vector3d* c, Eigen::Vector3d* dc,
                       Eigen::Vector3d* ddc) const {
  const double w = 2.0 * kPi / loop_length_;
  const double th = w * std::fmod(s, loop_length_);
  const double c1 = std::cos(th), s1 = std::sin(th);
  double ck = 1.0, sk = 0.0;
  *c = a0_;
  dc->setZero();
  ddc->setZero();
  for (size_t k = 1; k <= fa_.size(); ++k) {
    const double cn = ck * c1 - sk * s1;  // cos(k th), sin(k th) by rotation
    sk = sk * c1 + ck * s1;
    ck = cn;
    const double kw = k * w;
    *c += fa_[k - 1] * ck + fb_[k - 1] * sk;
    *dc += kw * (fb_[k - 1] * ck - fa_[k - 1] * sk);
    *ddc -= kw * kw * (fa_[k - 1] * ck + fb_[k - 1] * sk);
  }
}

double Trajectory::impact_time(std::int64_t k) const {
  const double jitter = 0.03 * (hash_uniform(seed_, 0x1357ULL, static_cast<std::uint64_t>(k)) - 0.5);
  const double base = k < static_cast<std::int64_t>(impact_t_.size())
                          ? impact_t_[static_cast<size_t>(k)]
                          : t_a_ + (k + 0.25) / opt_.step_hz;
  return base + jitter;
}

void Trajectory::channel(const Channel& ch, double t, double m, double dm, double ddm, double* v,
                         double* dv, double* ddv) const {
  *v = *dv = *ddv = 0.0;
  // Harmonic k of the cadence: angle 2 pi k (step_hz t + m(t)) + phase (m = 0: locked).
  for (const auto& h : ch.harmonics) {
    const double w = 2.0 * kPi * h.freq_hz, k2pi = w / opt_.step_hz;
    const double th = w * t + k2pi * m + h.phase, dth = w + k2pi * dm, ddth = k2pi * ddm;
    const double sn = std::sin(th), cs = std::cos(th);
    *v += h.amp * sn;
    *dv += h.amp * dth * cs;
    *ddv += h.amp * (ddth * cs - dth * dth * sn);
  }
  if (ch.impact_amp != 0.0 && t > t_a_ - 1.0) {
    const std::int64_t k0 =
        static_cast<std::int64_t>(std::floor((t - t_a_) * opt_.step_hz + (m - m_a_)));
    const double sig2 = opt_.impact_sigma_s * opt_.impact_sigma_s;
    for (std::int64_t k = k0 - 1; k <= k0 + 1; ++k) {
      if (k < 0) continue;
      const double dt = t - impact_time(k);
      if (std::abs(dt) > 10.0 * opt_.impact_sigma_s) continue;
      const double a = (ch.alternate && (k & 1)) ? -ch.impact_amp : ch.impact_amp;
      const double g = a * std::exp(-0.5 * dt * dt / sig2);
      *v += g;
      *dv += -g * dt / sig2;
      *ddv += g * (dt * dt / sig2 - 1.0) / sig2;
    }
  }
}

TrajectoryState Trajectory::state(double t) const {
  double e, de, dde, h;
  envelope(t, &e, &de, &dde, &h);
  Eigen::Vector3d c, dc, ddc;
  curve(speed_ * h, &c, &dc, &ddc);
  const double sdot = speed_ * e, sddot = speed_ * de;

  double m, dm, ddm;
  phase_offset(t, &m, &dm, &ddm);
  double g[6], dg[6], ddg[6];
  for (int i = 0; i < 6; ++i) {
    double v, dv, ddv;
    channel(ch_[i], t, m, dm, ddm, &v, &dv, &ddv);
    // Gait scaled by the envelope: (E g)' and (E g)''.
    g[i] = e * v;
    dg[i] = de * v + e * dv;
    ddg[i] = dde * v + 2.0 * de * dv + e * ddv;
  }
  TrajectoryState st;
  st.t = t;
  st.p_W = c + Eigen::Vector3d(g[0], g[1], g[2]);
  st.v_W = dc * sdot + Eigen::Vector3d(dg[0], dg[1], dg[2]);
  st.a_W = ddc * (sdot * sdot) + dc * sddot + Eigen::Vector3d(ddg[0], ddg[1], ddg[2]);

  const double n2 = dc.x() * dc.x() + dc.y() * dc.y();
  const double heading = std::atan2(dc.y(), dc.x());
  const double dheading = n2 > 1e-18 ? sdot * (dc.x() * ddc.y() - dc.y() * ddc.x()) / n2 : 0.0;
  const double roll = g[3], pitch = g[4], yaw = heading + g[5];
  const double droll = dg[3], dpitch = dg[4], dyaw = dheading + dg[5];
  st.R_W_I = (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
              Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
              Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
                 .toRotationMatrix();
  // Body rate of R = Rz(yaw) Ry(pitch) Rx(roll).
  const double sr = std::sin(roll), cr = std::cos(roll);
  const double sp = std::sin(pitch), cp = std::cos(pitch);
  st.omega_I = Eigen::Vector3d(droll - dyaw * sp, dpitch * cr + dyaw * cp * sr,
                               -dpitch * sr + dyaw * cp * cr);
  return st;
}

Transform Trajectory::pose(double t) const {
  const TrajectoryState s = state(t);
  Transform T;
  T.R = s.R_W_I;
  T.t = s.p_W;
  return T;
}

}  // namespace trail::sensors
