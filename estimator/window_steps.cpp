#include "estimator/window_steps.hpp"

#include <algorithm>
#include <cmath>
#include <exception>

#include <tbb/task_arena.h>
#include <tbb/task_group.h>

#include <Eigen/Eigenvalues>

#include "frontend/radar_filter.hpp"
#include "spline/so3.hpp"

namespace trail::estimator {

std::vector<Eigen::Vector3d> los_noise_directions(const Eigen::Vector3d& l_R, double sigma_el,
                                                  double sigma_az) {
  std::vector<Eigen::Vector3d> out;
  const double el = std::asin(std::clamp(l_R.z(), -1.0, 1.0)), az = std::atan2(l_R.y(), l_R.x());
  if (sigma_el > 0.0)
    out.push_back(sigma_el * Eigen::Vector3d(-std::sin(el) * std::cos(az), -std::sin(el) * std::sin(az),
                                             std::cos(el)));
  if (sigma_az > 0.0)
    out.push_back(sigma_az * std::cos(el) * Eigen::Vector3d(-std::sin(az), std::cos(az), 0.0));
  return out;
}

using Eigen::Matrix3d;
using Eigen::Vector3d;

double los_correction_share(const Matrix3d& A, const Matrix3d& C, double max_fraction) {
  if (!(C.trace() > 0.0)) return 1.0;  // nothing to correct
  Eigen::SelfAdjointEigenSolver<Matrix3d> ea(A);
  const double a_max = ea.eigenvalues()(2);
  if (!(a_max > 0.0) || !(ea.eigenvalues()(0) > 1e-9 * a_max)) return 0.0;
  // C x = mu A x  <=>  (A^-1/2 C A^-1/2) y = mu y.
  const Matrix3d S = ea.eigenvectors() * ea.eigenvalues().cwiseInverse().cwiseSqrt().asDiagonal() *
                     ea.eigenvectors().transpose();
  const Matrix3d M = S * C * S;
  Eigen::SelfAdjointEigenSolver<Matrix3d> em(0.5 * (M + M.transpose()), Eigen::EigenvaluesOnly);
  const double mu = em.eigenvalues()(2);
  if (!(mu > 0.0)) return 1.0;
  return std::min(1.0, max_fraction / mu);
}

WindowWeights nominal_weights(const Options& o, const sensors::Calibration& c) {
  WindowWeights w;
  const double f = c.imu_rate_hz;
  const double sg = c.imu_noise.gyro_noise * std::sqrt(f);
  const double sa = c.imu_noise.accel_noise * std::sqrt(f);
  w.gyro = 1.0 / (sg * sg + o.gyro_model_sigma * o.gyro_model_sigma);
  w.accel = 1.0 / (sa * sa + o.accel_model_sigma * o.accel_model_sigma);
  w.doppler = o.radar_weight_scale / (o.doppler_sigma * o.doppler_sigma);
  w.lidar = 1.0 / (o.lidar_sigma * o.lidar_sigma);
  w.gyro_bias_rw_density2 = c.imu_noise.gyro_bias_rw * c.imu_noise.gyro_bias_rw;
  w.accel_bias_rw_density2 = c.imu_noise.accel_bias_rw * c.imu_noise.accel_bias_rw;
  return w;
}

double doppler_detection_weight(const WindowWeights& w, const Options& o, int detections_in_frame) {
  if (!(o.doppler_frame_sigma_mps > 0.0)) return w.doppler;
  const double sv2 = o.doppler_frame_sigma_mps * o.doppler_frame_sigma_mps;
  return o.radar_weight_scale /
         (o.doppler_sigma * o.doppler_sigma + std::max(1, detections_in_frame) * sv2);
}

LagMinimum lag_minimum(const std::vector<double>& J, double lag0, double step) {
  LagMinimum m;
  if (J.empty()) return m;
  const int lags = int(J.size());
  m.best = int(std::min_element(J.begin(), J.end()) - J.begin());
  m.at_edge = m.best == 0 || m.best == lags - 1;
  m.best_cost = J[std::size_t(m.best)];
  m.zero_cost = J[std::size_t(lags / 2)];
  m.worst_cost = *std::max_element(J.begin(), J.end());
  m.lag = lag0 + step * m.best;
  if (!m.at_edge) {
    const double jm = J[std::size_t(m.best - 1)], jp = J[std::size_t(m.best + 1)];
    const double den = jm - 2.0 * m.best_cost + jp;
    if (den > 0.0) m.lag += step * 0.5 * (jm - jp) / den;
  }
  return m;
}

LagMinimum::Verdict LagMinimum::verdict(double note_lag) const {
  if (!(worst_cost > 1.2 * best_cost)) return Verdict::kUndecided;
  if (std::abs(lag) >= note_lag && zero_cost > 1.1 * best_cost) return Verdict::kOffset;
  return Verdict::kFits;
}

void prepend_message(std::string* message, const std::string& text) {
  *message = message->empty() ? text : text + "; " + *message;
}

double upper_median_in_place(std::vector<double>* v) {
  if (v->empty()) return 0.0;
  std::nth_element(v->begin(), v->begin() + std::ptrdiff_t(v->size() / 2), v->end());
  return (*v)[v->size() / 2];
}

double upper_median(std::vector<double> v) { return upper_median_in_place(&v); }

double still_gyro_bias_sigma(const StillStats& still, double lo, double hi) {
  const double se = still.samples > 0 ? still.gyro_rms / std::sqrt(3.0 * still.samples) : hi;
  return std::clamp(std::isfinite(se) ? se : hi, lo, std::max(lo, hi));
}

SpikeCount hold_readings(std::deque<sensors::ImuSample>* imu, double t_from, double t_to, const HoldRule& acc,
                         const HoldRule& gyro, bool all_over_quarter, std::vector<std::uint8_t>* held) {
  SpikeCount out;
  std::vector<std::uint8_t> local;
  std::vector<std::uint8_t>& h = held ? *held : local;
  h.clear();
  int acc_off = 0, gyro_off = 0;
  for (const sensors::ImuSample& m : *imu) {
    if (!in_span(m.t, t_from, t_to)) continue;
    const double da = (m.acc - acc.judge).norm(), dg = (m.gyro - gyro.judge).norm();
    out.accel_dev = std::max(out.accel_dev, da);
    out.gyro_dev = std::max(out.gyro_dev, dg);
    const bool a_off = acc.max > 0.0 && (acc.hold_all || da > acc.max);
    const bool g_off = gyro.max > 0.0 && (gyro.hold_all || dg > gyro.max);
    h.push_back(std::uint8_t((a_off ? kAccelHeld : 0) | (g_off ? kGyroHeld : 0)));
    acc_off += a_off ? 1 : 0;
    gyro_off += g_off ? 1 : 0;
    ++out.readings;
  }
  if (acc_off == 0 && gyro_off == 0) {
    h.clear();
    return out;
  }
  const bool acc_all = all_over_quarter && 4 * acc_off > out.readings;
  const bool gyro_all = all_over_quarter && 4 * gyro_off > out.readings;
  std::size_t k = 0;
  for (sensors::ImuSample& m : *imu) {
    if (!in_span(m.t, t_from, t_to)) continue;
    std::uint8_t& b = h[k++];
    if (acc_all) b |= kAccelHeld;
    if (gyro_all) b |= kGyroHeld;
    if (b & kAccelHeld) {
      m.acc = acc.hold;
      if (out.accel++ == 0) out.accel_t = m.t;
    }
    if (b & kGyroHeld) {
      m.gyro = gyro.hold;
      if (out.gyro++ == 0) out.gyro_t = m.t;
    }
  }
  return out;
}

namespace {
/// Component `axis` of the readings of [t_from, t_to) into *out: 0-2 the accelerometer's, 3-5
/// the gyro's.
void span_axis(const std::deque<sensors::ImuSample>& imu, double t_from, double t_to, int axis,
               std::vector<double>* out) {
  out->clear();
  for (const auto& m : imu)
    if (in_span(m.t, t_from, t_to)) out->push_back(axis < 3 ? m.acc(axis) : m.gyro(axis - 3));
}
}  // namespace

bool median_reading(const std::deque<sensors::ImuSample>& imu, double t_from, double t_to, Vector3d* acc_med,
                    Vector3d* gyro_med, std::vector<double>* scratch) {
  std::vector<double>& c = *scratch;
  for (int a = 0; a < 6; ++a) {
    span_axis(imu, t_from, t_to, a, &c);
    if (c.size() < 3) return false;
    (a < 3 ? (*acc_med)(a) : (*gyro_med)(a - 3)) = upper_median_in_place(&c);
  }
  return true;
}

double gyro_spread(const std::deque<sensors::ImuSample>& imu, double t_from, double t_to,
                   std::vector<double>* scratch) {
  std::vector<double>& c = *scratch;
  double sum2 = 0.0;
  for (int a = 0; a < 3; ++a) {
    span_axis(imu, t_from, t_to, 3 + a, &c);
    if (c.size() < 3) return -1.0;
    const double med = upper_median_in_place(&c);
    for (double& x : c) x = std::abs(x - med);
    const double mad = upper_median_in_place(&c);
    sum2 += mad * mad;
  }
  return std::sqrt(sum2);
}

bool mean_reading(const std::deque<sensors::ImuSample>& imu, double t_from, double t_to, Vector3d* acc_mean,
                  Vector3d* gyro_mean) {
  Vector3d acc = Vector3d::Zero(), gyro = Vector3d::Zero();
  int n = 0;
  for (const auto& m : imu)
    if (in_span(m.t, t_from, t_to)) {
      acc += m.acc;
      gyro += m.gyro;
      ++n;
    }
  if (n < 3) return false;
  *acc_mean = acc / n;
  *gyro_mean = gyro / n;
  return true;
}

SpikeCount hold_spikes_about_median(std::deque<sensors::ImuSample>* imu, double t_from, double t_to, double acc_max,
                                    double gyro_max) {
  Vector3d acc_med, gyro_med;
  std::vector<double> scratch;
  if (!median_reading(*imu, t_from, t_to, &acc_med, &gyro_med, &scratch)) return {};
  return hold_readings(imu, t_from, t_to, {acc_med, acc_med, acc_max}, {gyro_med, gyro_med, gyro_max}, false);
}

StillStats standstill_stats(const std::deque<sensors::ImuSample>& imu, double t_from,
                            double t_to) {
  StillStats s;
  if (!imu_spans(imu, t_from, t_to)) return s;
  std::vector<const sensors::ImuSample*> in;
  for (const auto& m : imu)
    if (m.t >= t_from && m.t < t_to) in.push_back(&m);
  if (in.size() < 5) return s;
  s.covered = true;
  s.samples = int(in.size());
  double mean_norm = 0.0;
  for (const auto* m : in) {
    s.mean_gyro += m->gyro;
    s.mean_acc += m->acc;
    mean_norm += m->acc.norm();
  }
  s.mean_gyro /= double(in.size());
  s.mean_acc /= double(in.size());
  mean_norm /= double(in.size());
  double var = 0.0, gyro_sq = 0.0;
  for (const auto* m : in) {
    s.max_gyro = std::max(s.max_gyro, (m->gyro - s.mean_gyro).norm());
    gyro_sq += (m->gyro - s.mean_gyro).squaredNorm();
    var += std::pow(m->acc.norm() - mean_norm, 2);
  }
  s.acc_norm_std = std::sqrt(var / double(in.size()));
  s.gyro_rms = std::sqrt(gyro_sq / double(in.size()));
  // A large mean rate is motion too, not bias (MEMS biases are far below 0.05 rad/s).
  s.max_gyro = std::max(s.max_gyro, s.mean_gyro.norm());
  return s;
}

Matrix3d gravity_aligned_rotation(const Vector3d& a) {
  const double roll = std::atan2(a.y(), a.z());
  const double pitch = std::atan2(-a.x(), std::sqrt(a.y() * a.y() + a.z() * a.z()));
  return so3::Exp(Vector3d(0, pitch, 0)) * so3::Exp(Vector3d(roll, 0, 0));
}

Vector3d initial_velocity_from_radar(const std::deque<sensors::RadarFrame>& radar, double t_from,
                                     double t_to, const Matrix3d& R_W_I,
                                     const spline::Extrinsic& T_I_R, std::mt19937_64& rng) {
  for (auto it = radar.rbegin(); it != radar.rend(); ++it) {
    if (it->t < t_from || it->t >= t_to) continue;
    const frontend::EgoVelocity ev = frontend::ransacEgoVelocity(it->detections, rng);
    if (ev.ok) return R_W_I * (T_I_R.R * ev.v_R);  // lever-arm term ignored at start-up
  }
  return Vector3d::Zero();
}

ImuMean imu_mean_before(const std::deque<sensors::ImuSample>& imu, std::size_t k, double span_s) {
  ImuMean m;
  if (k >= imu.size()) return m;
  int n = 0;
  for (std::size_t j = k + 1; j-- > 0;) {
    if (imu[j].t < imu[k].t - span_s) break;
    m.gyro += imu[j].gyro;
    m.acc += imu[j].acc;
    ++n;
  }
  m.gyro /= double(n);
  m.acc /= double(n);
  return m;
}

std::vector<NavState> propagate_imu(const std::deque<sensors::ImuSample>& imu, double t_a,
                                    const NavState& start, const Vector3d& b_g,
                                    const Vector3d& b_a, const Vector3d& g_W,
                                    const std::vector<double>& query_times, double gap_s) {
  std::vector<NavState> out;
  propagate_imu(imu, t_a, start, b_g, b_a, g_W, query_times, gap_s, &out);
  return out;
}

void propagate_imu(const std::deque<sensors::ImuSample>& imu, double t_a, const NavState& start,
                   const Vector3d& b_g, const Vector3d& b_a, const Vector3d& g_W,
                   const std::vector<double>& query_times, double gap_s, std::vector<NavState>* out_states) {
  std::vector<NavState>& out = *out_states;
  out.clear();
  out.reserve(query_times.size());
  NavState x = start;
  double t = t_a;
  // Index of the sample in effect at t: the last one with m.t <= t (or the first).
  std::size_t k = 0;
  while (k + 1 < imu.size() && imu[k + 1].t <= t) ++k;
  // The reading held from sample k on: its own, or across a gap the mean before it.
  std::size_t held_k = imu.size();
  ImuMean held;
  auto reading = [&](std::size_t kk) -> const ImuMean& {
    if (kk != held_k) {
      held_k = kk;
      const bool gap = kk + 1 < imu.size() && imu[kk + 1].t - imu[kk].t > gap_s;
      held = gap ? imu_mean_before(imu, kk, kGapMeanSpan_s) : ImuMean{imu[kk].gyro, imu[kk].acc};
    }
    return held;
  };
  auto step = [&](double t_to) {
    while (t < t_to) {
      const double t_next =
          (k + 1 < imu.size() && imu[k + 1].t > t) ? std::min(t_to, imu[k + 1].t) : t_to;
      const double dt = t_next - t;
      if (!imu.empty()) {
        const ImuMean& r = reading(k);
        const Vector3d w = r.gyro - b_g;
        const Vector3d a_W = x.R * (r.acc - b_a) + g_W;
        x.p += x.v * dt + 0.5 * a_W * dt * dt;
        x.v += a_W * dt;
        x.R = x.R * so3::Exp(w * dt);
      } else {
        x.p += x.v * dt;
      }
      t = t_next;
      if (k + 1 < imu.size() && imu[k + 1].t <= t) ++k;
    }
  };
  for (double tq : query_times) {
    step(tq);
    out.push_back(x);
  }
}

struct WorkerArena::Impl {
  explicit Impl(int threads) : arena(threads) {}
  tbb::task_arena arena;
};

WorkerArena::WorkerArena(int threads)
    : threads_(std::max(1, threads)), impl_(threads_ > 1 ? std::make_unique<Impl>(threads_) : nullptr) {}
WorkerArena::~WorkerArena() = default;

void WorkerArena::execute(TaskRef f) {
  if (!impl_) return f();
  impl_->arena.execute(f);
}

void WorkerArena::run_pair(TaskRef background, TaskRef foreground) {
  if (!impl_) {
    background();
    foreground();
    return;
  }
  impl_->arena.execute([&] {
    tbb::task_group group;
    group.run(background);
    std::exception_ptr error;
    try {
      foreground();
    } catch (...) {
      error = std::current_exception();
    }
    group.wait();  // rethrows the background's exception
    if (error) std::rethrow_exception(error);
  });
}

PoseTable::PoseTable(const spline::SplitSpline& traj, double t0, double t1, double step_s) {
  reset(traj, t0, t1, step_s);
}

void PoseTable::reset(const spline::SplitSpline& traj, double t0, double t1, double step_s) {
  const double span = std::max(t1 - t0, 0.0);
  n_ = std::max(1, int(std::ceil(span / step_s)));
  const double step = span > 0 ? span / n_ : 1.0;
  t0_ = t0;
  inv_step_ = 1.0 / step;
  R_.resize(n_ + 1);
  p_.resize(n_ + 1);
  for (int k = 0; k <= n_; ++k) {
    // The last grid time sits on t1, which may be the spline's open end: stay inside.
    const double t = std::min(t0 + k * step, std::nextafter(traj.t_max(), traj.t_min()));
    R_[k] = traj.rot.rotation(t);
    p_[k] = traj.pos.position(t);
  }
  dR_.resize(n_);
  dp_.resize(n_);
  for (int k = 0; k < n_; ++k) {
    dR_[k] = R_[k] * so3::hat(so3::Log(R_[k].transpose() * R_[k + 1]));
    dp_[k] = p_[k + 1] - p_[k];
  }
}

Eigen::Vector3d PoseTable::world(double t, const spline::Extrinsic& T, const Eigen::Vector3d& p_L) const {
  const double x = std::clamp((t - t0_) * inv_step_, 0.0, double(n_));
  const int k = std::min(int(x), n_ - 1);
  const double s = x - k;
  const Eigen::Vector3d q = T.R * p_L + T.t;
  return R_[k] * q + s * (dR_[k] * q) + p_[k] + s * dp_[k];
}

}  // namespace trail::estimator
