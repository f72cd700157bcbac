#include "sensors/simulator.hpp"

#include <yaml-cpp/yaml.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <functional>
#include <stdexcept>

#include "sensors/random.hpp"

namespace trail::sensors {

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
enum Stream : std::uint64_t { kImu = 11, kLidar = 12, kRadar = 13, kMiscal = 14, kBias = 15 };

Eigen::Vector3d random_unit(Rng* rng) {
  Eigen::Vector3d v(rng->normal(), rng->normal(), rng->normal());
  return v.normalized();
}

Transform compose(const Transform& a, const Transform& b) {
  Transform c;
  c.R = a.R * b.R;
  c.t = a.R * b.t + a.t;
  return c;
}

struct PoseSample {
  Eigen::Quaterniond q;
  Eigen::Vector3d p;
};
}  // namespace

SensorConfig::SensorConfig() {
  T_I_L.R.setIdentity();
  T_I_L.t = Eigen::Vector3d(0.0, 0.0, 0.10);
  // Radar x forward, pitched 20 deg down: Ry(+20 deg) maps x to (cos, 0, -sin).
  T_I_R.R = Eigen::AngleAxisd(20.0 * kDeg, Eigen::Vector3d::UnitY()).toRotationMatrix();
  T_I_R.t = Eigen::Vector3d(0.10, 0.02, 0.03);
}

bool SensorConfig::IsValid(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (!(gravity > 0)) return fail("gravity must be > 0");
  if (!(imu_rate_hz >= 50 && imu_rate_hz <= 2000)) return fail("imu rate_hz must be in [50, 2000]");
  if (!(lidar_rate_hz > 0 && lidar_rate_hz <= 100)) return fail("lidar rate_hz must be in (0, 100]");
  if (lidar_points_per_scan < 1) return fail("lidar points_per_scan must be >= 1");
  if (!(lidar_range_min_m >= 0 && lidar_range_max_m > lidar_range_min_m))
    return fail("lidar range limits invalid");
  if (!(lidar_elev_max_deg > lidar_elev_min_deg)) return fail("lidar elevation limits invalid");
  if (!(radar_rate_hz > 0)) return fail("radar rate_hz must be > 0");
  if (!(radar_frame_ms > 0 && radar_frame_ms < 1000.0 / radar_rate_hz))
    return fail("radar frame_ms must be in (0, 1000 / rate_hz)");
  if (radar_rays_per_frame < 1 || radar_max_detections < 1) return fail("radar ray counts invalid");
  if (!(radar_outlier_rate >= 0 && radar_outlier_rate < 0.9)) return fail("radar outlier_rate must be in [0, 0.9)");
  if (!(radar_ghost_rate >= 0 && radar_ghost_rate <= 1)) return fail("radar ghost_rate must be in [0, 1]");
  if (!(doppler_max > 0 && doppler_resolution >= 0)) return fail("doppler_max / resolution invalid");
  return true;
}

namespace {
struct CfgError {
  std::string msg;
};

void read(const YAML::Node& n, const char* key, double* v) {
  if (!n[key]) return;
  try {
    *v = n[key].as<double>();
  } catch (const YAML::Exception&) {
    throw CfgError{"line " + std::to_string(n[key].Mark().line + 1) + ": '" + key +
                   "' must be a number"};
  }
}
void read(const YAML::Node& n, const char* key, int* v) {
  double d = *v;
  read(n, key, &d);
  *v = static_cast<int>(d);
}
Eigen::Vector3d vec3(const YAML::Node& n, const char* key) {
  const YAML::Node v = n[key];
  if (!v.IsSequence() || v.size() != 3)
    throw CfgError{"line " + std::to_string(n.Mark().line + 1) + ": '" + key + "' needs 3 numbers"};
  return {v[0].as<double>(), v[1].as<double>(), v[2].as<double>()};
}
void read_transform(const YAML::Node& n, const char* key, Transform* T) {
  const YAML::Node t = n[key];
  if (!t) return;
  if (t["rpy_deg"]) {
    const Eigen::Vector3d rpy = vec3(t, "rpy_deg") * kDeg;
    T->R = (Eigen::AngleAxisd(rpy.z(), Eigen::Vector3d::UnitZ()) *
            Eigen::AngleAxisd(rpy.y(), Eigen::Vector3d::UnitY()) *
            Eigen::AngleAxisd(rpy.x(), Eigen::Vector3d::UnitX()))
               .toRotationMatrix();
  } else if (t["q_xyzw"]) {
    const YAML::Node q = t["q_xyzw"];
    if (!q.IsSequence() || q.size() != 4)
      throw CfgError{"line " + std::to_string(q.Mark().line + 1) + ": q_xyzw needs 4 numbers"};
    T->R = Eigen::Quaterniond(q[3].as<double>(), q[0].as<double>(), q[1].as<double>(),
                              q[2].as<double>())
               .normalized()
               .toRotationMatrix();
  }
  if (t["t"]) T->t = vec3(t, "t");
}
}  // namespace

bool parse_sensor_config(const std::string& yaml_text, const std::string& source,
                         SensorConfig* c, std::string* error) {
  try {
    const YAML::Node root = YAML::Load(yaml_text);
    if (root.IsNull()) return true;
    const YAML::Node s = root["sensors"] ? root["sensors"] : root;
    read(s, "gravity", &c->gravity);
    if (const YAML::Node n = s["imu"]) {
      read(n, "rate_hz", &c->imu_rate_hz);
      read(n, "gyro_noise", &c->imu_noise.gyro_noise);
      read(n, "accel_noise", &c->imu_noise.accel_noise);
      read(n, "gyro_bias_rw", &c->imu_noise.gyro_bias_rw);
      read(n, "accel_bias_rw", &c->imu_noise.accel_bias_rw);
      read(n, "gyro_bias_init", &c->gyro_bias_init);
      read(n, "accel_bias_init", &c->accel_bias_init);
    }
    if (const YAML::Node n = s["lidar"]) {
      read(n, "rate_hz", &c->lidar_rate_hz);
      read(n, "points_per_scan", &c->lidar_points_per_scan);
      read(n, "range_min_m", &c->lidar_range_min_m);
      read(n, "range_max_m", &c->lidar_range_max_m);
      read(n, "elevation_min_deg", &c->lidar_elev_min_deg);
      read(n, "elevation_max_deg", &c->lidar_elev_max_deg);
      read(n, "range_sigma_m", &c->lidar_range_sigma);
      read_transform(n, "T_I_L", &c->T_I_L);
    }
    if (const YAML::Node n = s["radar"]) {
      read(n, "rate_hz", &c->radar_rate_hz);
      read(n, "frame_ms", &c->radar_frame_ms);
      read(n, "az_fov_deg", &c->radar_az_fov_deg);
      read(n, "el_fov_deg", &c->radar_el_fov_deg);
      read(n, "range_max_m", &c->radar_range_max_m);
      read(n, "rays_per_frame", &c->radar_rays_per_frame);
      read(n, "max_detections", &c->radar_max_detections);
      read(n, "snr_ref_db", &c->radar_snr_ref_db);
      read(n, "snr_threshold_db", &c->radar_snr_threshold_db);
      read(n, "cos_power", &c->radar_cos_power);
      read(n, "az_sigma_deg", &c->radar_az_sigma_deg);
      read(n, "el_sigma_deg", &c->radar_el_sigma_deg);
      read(n, "range_sigma_m", &c->radar_range_sigma);
      read(n, "doppler_sigma", &c->doppler_sigma);
      read(n, "doppler_resolution", &c->doppler_resolution);
      read(n, "doppler_max", &c->doppler_max);
      read(n, "outlier_rate", &c->radar_outlier_rate);
      read(n, "ghost_rate", &c->radar_ghost_rate);
      read_transform(n, "T_I_R", &c->T_I_R);
    }
    if (const YAML::Node n = s["miscal"]) {
      read(n, "rot_deg", &c->miscal_rot_deg);
      read(n, "trans_m", &c->miscal_trans_m);
      read(n, "dt_min_s", &c->miscal_dt_min_s);
      read(n, "dt_max_s", &c->miscal_dt_max_s);
      read(n, "imu_scale", &c->miscal_imu_scale);
      read(n, "imu_misalign_deg", &c->miscal_imu_misalign_deg);
    }
  } catch (const CfgError& e) {
    if (error) *error = source + ": " + e.msg;
    return false;
  } catch (const YAML::Exception& e) {
    if (error) *error = source + ": line " + std::to_string(e.mark.line + 1) + ": " + e.msg;
    return false;
  }
  std::string why;
  if (!c->IsValid(&why)) {
    if (error) *error = source + ": " + why;
    return false;
  }
  return true;
}

bool SimOptions::IsValid(std::string* why) const {
  auto fail = [&](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (duration_s < 0 || duration_s > 24 * 3600) return fail("duration_s must be in [0, 86400]");
  if (!(gt_rate_hz > 0 && gt_rate_hz <= 10000)) return fail("gt_rate_hz must be in (0, 10000]");
  if (lidar_points_per_scan < 0) return fail("lidar_points_per_scan must be >= 0");
  if (imu_rate_hz != 0 && !(imu_rate_hz >= 50 && imu_rate_hz <= 2000))
    return fail("imu_rate_hz must be 0 or in [50, 2000]");
  return true;
}

// ---------------------------------------------------------------------------------------

struct Simulator::Impl {
  Scene scene;
  SimOptions opt;
  SensorConfig cfg;
  Calibration calib;
  Miscalibration mis;
  std::unique_ptr<Trajectory> traj;
  double duration = 0.0;
  std::int64_t n_chunks = 0;
  std::int64_t chunk = 0;
  std::int64_t imu_index = 0;
  std::int64_t radar_index = 0;
  Rng imu_rng{0};
  Eigen::Vector3d bg = Eigen::Vector3d::Zero(), ba = Eigen::Vector3d::Zero();

  Transform T_W(double t) const { return traj->pose(t); }
  ImuSample ideal_imu(double t) const;
  Eigen::Vector3d v_R(const TrajectoryState& s) const {
    return mis.T_I_R.R.transpose() * (s.R_W_I.transpose() * s.v_W + s.omega_I.cross(mis.T_I_R.t));
  }
  void init_state();
  void make_imu(double t_end, std::vector<ImuSample>* out);
  void make_scan(std::int64_t k, LidarScan* scan) const;
  void make_radar(std::int64_t m, RadarFrame* frame) const;
};

ImuSample Simulator::Impl::ideal_imu(double t) const {
  // Average over [t - dt/2, t + dt/2]: 4-point Gauss-Legendre on each of 2 halves.
  static const double x4[4] = {-0.8611363115940526, -0.3399810435848563, 0.3399810435848563,
                               0.8611363115940526};
  static const double w4[4] = {0.3478548451374538, 0.6521451548625461, 0.6521451548625461,
                               0.3478548451374538};
  const double dt = 1.0 / calib.imu_rate_hz;
  const Eigen::Vector3d g_W(0.0, 0.0, -cfg.gravity);
  ImuSample s;
  s.t = t;
  for (int half = 0; half < 2; ++half) {
    const double mid = t + (half == 0 ? -0.25 : 0.25) * dt;
    for (int q = 0; q < 4; ++q) {
      const TrajectoryState st = traj->state(mid + 0.25 * dt * x4[q]);
      const double w = 0.25 * w4[q];  // (1/2 of each half) x (1/2 halves)
      s.gyro += w * st.omega_I;
      s.acc += w * (st.R_W_I.transpose() * (st.a_W - g_W));
    }
  }
  return s;
}

void Simulator::Impl::init_state() {
  chunk = 0;
  imu_index = 0;
  radar_index = 0;
  imu_rng = Rng(splitmix64(opt.seed ^ kImu));
  bg.setZero();
  ba.setZero();
  if (!opt.clean) {
    Rng b(splitmix64(opt.seed ^ kBias));
    bg = Eigen::Vector3d(b.normal(), b.normal(), b.normal()) * cfg.gyro_bias_init;
    ba = Eigen::Vector3d(b.normal(), b.normal(), b.normal()) * cfg.accel_bias_init;
  }
}

void Simulator::Impl::make_imu(double t_end, std::vector<ImuSample>* out) {
  const double f = calib.imu_rate_hz;
  const double dt = 1.0 / f;
  const ImuNoise& nz = cfg.imu_noise;
  for (;; ++imu_index) {
    const double t = imu_index / f;
    if (t >= t_end - 1e-12 || t > duration + 1e-9) break;
    ImuSample s = ideal_imu(t);
    s.gyro = mis.gyro_M * s.gyro;
    s.acc = mis.accel_M * s.acc;
    if (!opt.clean) {
      // Continuous-time densities: white sigma_c sqrt(f); random walk sigma_rw sqrt(dt).
      Eigen::Vector3d ng(imu_rng.normal(), imu_rng.normal(), imu_rng.normal());
      Eigen::Vector3d na(imu_rng.normal(), imu_rng.normal(), imu_rng.normal());
      s.gyro += bg + ng * (nz.gyro_noise * std::sqrt(f));
      s.acc += ba + na * (nz.accel_noise * std::sqrt(f));
      bg += Eigen::Vector3d(imu_rng.normal(), imu_rng.normal(), imu_rng.normal()) *
            (nz.gyro_bias_rw * std::sqrt(dt));
      ba += Eigen::Vector3d(imu_rng.normal(), imu_rng.normal(), imu_rng.normal()) *
            (nz.accel_bias_rw * std::sqrt(dt));
    }
    out->push_back(s);
  }
}

void Simulator::Impl::make_scan(std::int64_t k, LidarScan* scan) const {
  const double period = 1.0 / calib.lidar_rate_hz;
  scan->id = k;
  scan->t_start = k * period;
  scan->t_end = (k + 1) * period;
  scan->points.clear();
  const int n = opt.lidar_points_per_scan > 0 ? opt.lidar_points_per_scan : cfg.lidar_points_per_scan;
  scan->points.reserve(n);
  Rng rng(splitmix64(splitmix64(opt.seed ^ kLidar) ^ static_cast<std::uint64_t>(k)));
  // Exact poses every 0.25 ms, interpolated per point (error < 1e-6 m at 10 m/s^2).
  const int n_grid = std::max(2, static_cast<int>(std::ceil(period / 0.00025)) + 1);
  std::vector<PoseSample> grid(n_grid);
  for (int i = 0; i < n_grid; ++i) {
    const Transform T = compose(T_W(scan->t_start + mis.lidar_dt_s + period * i / (n_grid - 1)),
                                mis.T_I_L);
    grid[i] = {Eigen::Quaterniond(T.R), T.t};
  }
  const double smin = std::sin(cfg.lidar_elev_min_deg * kDeg);
  const double smax = std::sin(cfg.lidar_elev_max_deg * kDeg);
  const double a1 = 0.7548776662466927, a2 = 0.5698402909980532;  // R2 sequence
  for (int i = 0; i < n; ++i) {
    const double t = scan->t_start + period * i / n;
    if (t > duration + 1e-9) break;
    const std::uint64_t g = static_cast<std::uint64_t>(k) * static_cast<std::uint64_t>(n) + i;
    const double u1 = std::fmod(0.5 + a1 * static_cast<double>(g % 100000007ULL), 1.0);
    const double u2 = std::fmod(0.5 + a2 * static_cast<double>(g % 100000007ULL), 1.0);
    const double az = 2.0 * kPi * u1;
    const double se = smin + (smax - smin) * u2;
    const double ce = std::sqrt(1.0 - se * se);
    const Eigen::Vector3d d_L(ce * std::cos(az), ce * std::sin(az), se);
    const double x = (static_cast<double>(i) / n) * (n_grid - 1);
    const int j = std::min(static_cast<int>(x), n_grid - 2);
    const double u = x - j;
    const Eigen::Quaterniond q = grid[j].q.slerp(u, grid[j + 1].q);
    const Eigen::Vector3d o = (1.0 - u) * grid[j].p + u * grid[j + 1].p;
    const Eigen::Vector3d d_W = q * d_L;
    Hit h;
    if (!scene.cast(o, d_W, cfg.lidar_range_min_m, cfg.lidar_range_max_m, t + mis.lidar_dt_s,
                    !opt.clean, &h))
      continue;
    double r = h.t;
    if (!opt.clean) r += rng.normal(cfg.lidar_range_sigma);
    LidarPoint p;
    p.p_L = (r * d_L).cast<float>();
    p.t = t;
    const double refl = scene.primitives()[h.primitive].lidar_reflectivity;
    p.intensity = static_cast<float>(std::round(255.0 * refl * std::abs(h.normal.dot(d_W))));
    scan->points.push_back(p);
  }
}

void Simulator::Impl::make_radar(std::int64_t m, RadarFrame* frame) const {
  const double t_frame = cfg.radar_phase_s + m / calib.radar_rate_hz + 0.5e-3 * calib.radar_frame_ms;
  frame->id = m;
  frame->t = t_frame;
  frame->detections.clear();
  Rng rng(splitmix64(splitmix64(opt.seed ^ kRadar) ^ static_cast<std::uint64_t>(m)));
  const double t_true = t_frame + mis.radar_dt_s;
  const TrajectoryState st = traj->state(t_true);
  Transform T_W_I;
  T_W_I.R = st.R_W_I;
  T_W_I.t = st.p_W;
  const Transform T_W_R = compose(T_W_I, mis.T_I_R);
  const Eigen::Vector3d vR = v_R(st);
  const bool moving = !opt.clean;

  struct Det {
    Eigen::Vector3d p_R;
    double doppler, snr;
  };
  std::vector<Det> dets;
  const double saz = std::sin(cfg.radar_el_fov_deg * kDeg);
  auto snr_of = [&](double rcs, double cos_inc, double r) {
    return cfg.radar_snr_ref_db + 10.0 * std::log10(std::max(rcs, 1e-6) *
                                                    std::pow(std::max(cos_inc, 1e-6), cfg.radar_cos_power)) -
           40.0 * std::log10(std::max(r, 0.1));
  };
  auto detect = [&](double snr) {
    const double p = 1.0 / (1.0 + std::exp(-(snr - cfg.radar_snr_threshold_db) / cfg.radar_snr_slope_db));
    return rng.uniform() < p;
  };
  std::function<void(const Eigen::Vector3d&, bool, int)> add_direct;
  add_direct = [&](const Eigen::Vector3d& d_R, bool allow_cluster, int depth) -> void {
    const Eigen::Vector3d d_W = T_W_R.R * d_R;
    Hit h;
    if (!scene.cast(T_W_R.t, d_W, 0.2, cfg.radar_range_max_m, t_true, moving, &h)) return;
    const Primitive& prim = scene.primitives()[h.primitive];
    const bool ghost = !opt.clean && h.planar && prim.mirror && rng.uniform() < cfg.radar_ghost_rate;
    if (ghost) {
      // Multipath: bounce off the plane; the return appears along d at the total path
      // length, i.e. at the target mirrored through the plane, Doppler of that static point.
      const Eigen::Vector3d d2 = d_W - 2.0 * d_W.dot(h.normal) * h.normal;
      Hit h2;
      if (!scene.cast(h.point, d2, 1e-3, cfg.radar_range_max_m - h.t, t_true, false, &h2)) return;
      const double r = h.t + h2.t;
      const double snr = snr_of(scene.primitives()[h2.primitive].radar_rcs,
                                std::abs(h2.normal.dot(d2)), r) - 6.0;
      if (!detect(snr)) return;
      dets.push_back({d_R * r, -d_R.dot(vR), snr});
      return;
    }
    const double snr = snr_of(prim.radar_rcs, std::abs(h.normal.dot(d_W)), h.t);
    if (!detect(snr)) return;
    const Eigen::Vector3d p_R = d_R * h.t;
    const Eigen::Vector3d l = d_R;
    double doppler = -l.dot(vR);
    if (prim.motion.enabled) doppler = l.dot(T_W_R.R.transpose() * prim.motion.velocity(t_true) - vR);
    dets.push_back({p_R, doppler, snr});
    if (allow_cluster && depth == 0 && prim.radar_rcs >= cfg.radar_cluster_rcs) {
      // Strong reflectors return a small cluster of detections.
      const int extra = 1 + static_cast<int>(rng.uniform() * 3.0);
      for (int e = 0; e < extra; ++e) {
        Eigen::Vector3d d2 = d_R + Eigen::Vector3d(0.0, rng.normal(0.012), rng.normal(0.012));
        add_direct(d2.normalized(), false, 1);
      }
    }
  };
  // Candidate rays uniform in solid angle over the field of view.
  for (int i = 0; i < cfg.radar_rays_per_frame; ++i) {
    const double az = rng.uniform(-cfg.radar_az_fov_deg, cfg.radar_az_fov_deg) * kDeg;
    const double se = rng.uniform(-saz, saz);
    const double ce = std::sqrt(1.0 - se * se);
    add_direct(Eigen::Vector3d(ce * std::cos(az), ce * std::sin(az), se), true, 0);
  }
  // Cap: keep a random subset (the order of the survivors is preserved).
  if (static_cast<int>(dets.size()) > cfg.radar_max_detections) {
    std::vector<int> idx(dets.size());
    for (size_t i = 0; i < idx.size(); ++i) idx[i] = static_cast<int>(i);
    for (int i = 0; i < cfg.radar_max_detections; ++i) {
      const int j = i + static_cast<int>(rng.uniform() * (idx.size() - i));
      std::swap(idx[i], idx[std::min<size_t>(j, idx.size() - 1)]);
    }
    idx.resize(cfg.radar_max_detections);
    std::sort(idx.begin(), idx.end());
    std::vector<Det> kept;
    for (int i : idx) kept.push_back(dets[i]);
    dets.swap(kept);
  }
  if (!opt.clean && cfg.radar_outlier_rate > 0.0) {
    // Clutter: random position and Doppler, interleaved at random places.
    const double q = cfg.radar_outlier_rate / (1.0 - cfg.radar_outlier_rate);
    const size_t n_real = dets.size();
    for (size_t i = 0; i < n_real; ++i) {
      if (rng.uniform() >= q) continue;
      const double az = rng.uniform(-cfg.radar_az_fov_deg, cfg.radar_az_fov_deg) * kDeg;
      const double el = rng.uniform(-cfg.radar_el_fov_deg, cfg.radar_el_fov_deg) * kDeg;
      const double r = rng.uniform(1.0, cfg.radar_range_max_m);
      Det c{r * Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el)),
            rng.uniform(-cfg.doppler_max, cfg.doppler_max),
            cfg.radar_snr_threshold_db + rng.uniform(0.0, 10.0)};
      const size_t at = static_cast<size_t>(rng.uniform() * (dets.size() + 1));
      dets.insert(dets.begin() + std::min(at, dets.size()), c);
    }
  }
  for (const Det& d : dets) {
    RadarDetection out;
    out.p_R = d.p_R;
    out.doppler = d.doppler;
    out.power = d.snr;
    if (!opt.clean) {
      // Doppler from the true LOS first, then angle/range noise on the position.
      out.doppler += rng.normal(cfg.doppler_sigma);
      if (cfg.doppler_resolution > 0)
        out.doppler = std::round(out.doppler / cfg.doppler_resolution) * cfg.doppler_resolution;
      const double r = d.p_R.norm() + rng.normal(cfg.radar_range_sigma);
      const double az = std::atan2(d.p_R.y(), d.p_R.x()) + rng.normal(cfg.radar_az_sigma_deg * kDeg);
      const double el = std::asin(std::clamp(d.p_R.z() / d.p_R.norm(), -1.0, 1.0)) +
                        rng.normal(cfg.radar_el_sigma_deg * kDeg);
      out.p_R = r * Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
      out.power += rng.normal(1.0);
    }
    // Wrap-around at the unambiguous velocity: [-vmax, vmax).
    const double vmax = cfg.doppler_max;
    out.doppler -= 2.0 * vmax * std::floor((out.doppler + vmax) / (2.0 * vmax));
    out.power = std::round(out.power * 100.0) / 100.0;
    frame->detections.push_back(out);
  }
}

Simulator::Simulator(const Scene& scene, const SimOptions& options)
    : Simulator(scene, options, [&] {
        SensorConfig c;
        std::string err;
        if (!scene.sensors_yaml().empty() &&
            !parse_sensor_config(scene.sensors_yaml(), "scene " + scene.name() + " sensors", &c, &err))
          throw std::invalid_argument(err);
        return c;
      }()) {}

Simulator::Simulator(const Scene& scene, const SimOptions& options, const SensorConfig& sensors)
    : impl_(std::make_unique<Impl>()) {
  Impl& s = *impl_;
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("SimOptions: " + why);
  if (!sensors.IsValid(&why)) throw std::invalid_argument("SensorConfig: " + why);
  s.scene = scene;
  s.opt = options;
  s.cfg = sensors;
  if (options.imu_rate_hz > 0) s.cfg.imu_rate_hz = options.imu_rate_hz;
  if (options.lidar_points_per_scan > 0) s.cfg.lidar_points_per_scan = options.lidar_points_per_scan;
  s.duration = options.duration_s > 0 ? options.duration_s : scene.default_duration_s();
  s.traj = std::make_unique<Trajectory>(scene.path(), s.duration, options.seed, options.trajectory);
  s.n_chunks = static_cast<std::int64_t>(std::ceil(s.duration * s.cfg.lidar_rate_hz - 1e-9));

  Calibration& c = s.calib;
  c.T_I_L = s.cfg.T_I_L;
  c.T_I_R = s.cfg.T_I_R;
  c.gravity = s.cfg.gravity;
  c.imu_rate_hz = s.cfg.imu_rate_hz;
  c.lidar_rate_hz = s.cfg.lidar_rate_hz;
  c.radar_rate_hz = s.cfg.radar_rate_hz;
  c.radar_frame_ms = s.cfg.radar_frame_ms;
  c.imu_noise = s.cfg.imu_noise;
  c.doppler_sigma = s.cfg.doppler_sigma;
  c.lidar_range_sigma = s.cfg.lidar_range_sigma;

  s.mis.T_I_L = c.T_I_L;
  s.mis.T_I_R = c.T_I_R;
  if (options.miscal) {
    Rng r(splitmix64(options.seed ^ kMiscal));
    auto perturb = [&](Transform* T) {
      T->R = T->R * Eigen::AngleAxisd(s.cfg.miscal_rot_deg * kDeg, random_unit(&r)).toRotationMatrix();
      T->t += s.cfg.miscal_trans_m * random_unit(&r);
    };
    perturb(&s.mis.T_I_L);
    perturb(&s.mis.T_I_R);
    auto offset = [&] {
      const double m = r.uniform(s.cfg.miscal_dt_min_s, s.cfg.miscal_dt_max_s);
      return r.uniform() < 0.5 ? -m : m;
    };
    s.mis.lidar_dt_s = offset();
    s.mis.radar_dt_s = offset();
    auto imu_matrix = [&] {
      Eigen::Matrix3d M = Eigen::Matrix3d::Identity();
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
          M(i, j) += i == j ? r.normal(s.cfg.miscal_imu_scale)
                            : r.normal(s.cfg.miscal_imu_misalign_deg * kDeg);
      return M;
    };
    s.mis.gyro_M = imu_matrix();
    s.mis.accel_M = imu_matrix();
  }
  s.init_state();
}

Simulator::~Simulator() = default;

bool Simulator::next(SimChunk* out) {
  Impl& s = *impl_;
  if (s.chunk >= s.n_chunks) return false;
  const double period = 1.0 / s.calib.lidar_rate_hz;
  out->index = s.chunk;
  out->t_begin = s.chunk * period;
  out->t_end = (s.chunk + 1) * period;
  out->imu.clear();
  out->radar.clear();
  const bool last = s.chunk + 1 == s.n_chunks;
  s.make_imu(last ? s.duration + 1.0 : out->t_end, &out->imu);
  for (;; ++s.radar_index) {
    const double tf = s.cfg.radar_phase_s + s.radar_index / s.calib.radar_rate_hz +
                      0.5e-3 * s.calib.radar_frame_ms;
    if ((tf >= out->t_end && !last) || tf > s.duration) break;
    RadarFrame f;
    s.make_radar(s.radar_index, &f);
    out->radar.push_back(std::move(f));
  }
  s.make_scan(s.chunk, &out->scan);
  ++s.chunk;
  return true;
}

void Simulator::reset() { impl_->init_state(); }
std::int64_t Simulator::num_chunks() const { return impl_->n_chunks; }
double Simulator::duration() const { return impl_->duration; }
const Calibration& Simulator::calibration() const { return impl_->calib; }
const Miscalibration& Simulator::miscalibration() const { return impl_->mis; }
const SensorConfig& Simulator::sensors() const { return impl_->cfg; }
const SimOptions& Simulator::options() const { return impl_->opt; }
const Scene& Simulator::scene() const { return impl_->scene; }
const Trajectory& Simulator::trajectory() const { return *impl_->traj; }

StampedPose Simulator::ground_truth_pose(double t) const {
  StampedPose p;
  p.t = t;
  p.T_W_I = impl_->traj->pose(t);
  return p;
}

std::vector<StampedPose> Simulator::ground_truth(double rate_hz) const {
  std::vector<StampedPose> out;
  const std::int64_t n = static_cast<std::int64_t>(std::floor(impl_->duration * rate_hz + 1e-9));
  out.reserve(n + 1);
  for (std::int64_t i = 0; i <= n; ++i) out.push_back(ground_truth_pose(i / rate_hz));
  return out;
}

ImuSample Simulator::ideal_imu(double t) const { return impl_->ideal_imu(t); }

Eigen::Vector3d Simulator::radar_velocity(double t) const {
  return impl_->v_R(impl_->traj->state(t));
}

}  // namespace trail::sensors
