// PoseTable: the interpolated deskew agrees with exact spline evaluation.
#include <catch2/catch.hpp>

#include <random>

#include <Eigen/Eigenvalues>

#include "estimator/window_steps.hpp"
#include "solver/solver.hpp"
#include "spline/so3.hpp"

using namespace trail;

TEST_CASE("window steps: PoseTable matches the spline to micrometres at walking motion",
          "[window_steps]") {
  std::mt19937_64 rng(21);
  std::normal_distribution<double> n(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  // A walking-like trajectory: ~1.5 m/s, ~1 rad/s, with gait-like wiggles on the knots.
  spline::SplitSpline traj(0.0, 0.02);
  Eigen::Matrix3d R = so3::Exp(Eigen::Vector3d(n(rng), n(rng), n(rng)));
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  for (int i = 0; i < 12; ++i) {
    R = R * so3::Exp(0.02 * Eigen::Vector3d(n(rng), n(rng), 1.0 + 0.3 * n(rng)));
    p += 0.02 * Eigen::Vector3d(1.5, 0.1 * n(rng), 0.05 * n(rng));
    traj.push_back(R, p);
  }
  spline::Extrinsic T;
  T.R = so3::Exp(Eigen::Vector3d(0.1, -0.2, 0.3));
  T.t = Eigen::Vector3d(0.1, 0.0, 0.05);
  const double t0 = traj.t_min() + 0.01, t1 = traj.t_min() + 0.11;
  const estimator::PoseTable table(traj, t0, t1);
  const estimator::PoseTable fine(traj, t0, t1, 0.0005);
  double worst = 0.0, worst_fine = 0.0, moved = 0.0;
  for (int i = 0; i < 2000; ++i) {
    const double t = t0 + u(rng) * (t1 - t0);
    const Eigen::Vector3d q = 20.0 * Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
    const Eigen::Vector3d exact = traj.rot.rotation(t) * (T.R * q + T.t) + traj.pos.position(t);
    worst = std::max(worst, (table.world(t, T, q) - exact).norm());
    worst_fine = std::max(worst_fine, (fine.world(t, T, q) - exact).norm());
    const Eigen::Vector3d at_t0 = traj.rot.rotation(t0) * (T.R * q + T.t) + traj.pos.position(t0);
    moved = std::max(moved, (exact - at_t0).norm());
  }
  INFO("worst " << worst << " m (step 0.5 ms: " << worst_fine << " m), motion over the window up to "
                 << moved << " m");
  // Angular acceleration here is ~50 rad/s^2 (knot-to-knot wiggles): the 2 ms grid stays
  // under 1/8 of the LiDAR's 2 cm range noise at 20 m, and the error is the interpolation's:
  // it falls with the square of the step.
  CHECK(worst < 2.5e-3);
  CHECK(worst_fine < worst / 10.0);
  CHECK(moved > 0.1);   // the test is not trivially static
  // The ends of the range are exact grid poses.
  const Eigen::Vector3d q(3.0, -1.0, 2.0);
  const Eigen::Vector3d e0 = traj.rot.rotation(t0) * (T.R * q + T.t) + traj.pos.position(t0);
  CHECK((table.world(t0, T, q) - e0).norm() < 1e-12);
}

// Options::doppler_los_sigma_*: a Doppler fit on lines of sight with elevation noise shrinks
// the velocity along the radar's narrow elevation axis (errors in variables); the negative-
// weight terms built from los_noise_directions() remove that bias. Solved with our solver on
// one velocity block, the way the window adds them.
TEST_CASE("window steps: LOS-noise correction removes the errors-in-variables Doppler bias",
          "[window_steps]") {
  const double s_el = 4.0 * M_PI / 180.0, s_az = 1.0 * M_PI / 180.0, s_d = 0.05;
  // Tangents: orthogonal to the LOS, lengths sigma_el and sigma_az cos(el).
  const Eigen::Vector3d l0 = Eigen::Vector3d(0.9, 0.3, 0.2).normalized();
  const auto u0 = estimator::los_noise_directions(l0, s_el, s_az);
  REQUIRE(u0.size() == 2);
  CHECK(std::abs(u0[0].dot(l0)) < 1e-12);
  CHECK(std::abs(u0[1].dot(l0)) < 1e-12);
  CHECK(std::abs(u0[0].dot(u0[1])) < 1e-12);
  CHECK(u0[0].norm() == Approx(s_el));
  CHECK(u0[1].norm() == Approx(s_az * std::sqrt(1.0 - l0.z() * l0.z())));
  CHECK(estimator::los_noise_directions(l0, 0.0, 0.0).empty());

  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> az_u(-M_PI / 3, M_PI / 3), el_u(-M_PI / 12, M_PI / 12);
  std::normal_distribution<double> n(0.0, 1.0);
  const Eigen::Vector3d v_true(0.94, 0.0, -0.34);  // 1 m/s forward, radar tilted 20 deg
  struct Det { Eigen::Vector3d l; double d; };
  std::vector<Det> dets;
  for (int j = 0; j < 20000; ++j) {
    const double az = az_u(rng), el = el_u(rng);
    const Eigen::Vector3d l(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
    const double azm = az + s_az * n(rng), elm = el + s_el * n(rng);
    dets.push_back({Eigen::Vector3d(std::cos(elm) * std::cos(azm), std::cos(elm) * std::sin(azm), std::sin(elm)),
                    -l.dot(v_true) + s_d * n(rng)});
  }
  auto fit = [&](bool corrected) {
    Eigen::Vector3d v = Eigen::Vector3d::Zero();
    solver::Problem P;
    const solver::BlockId b = P.add_vector_block(&v);
    const double w = 1.0 / (s_d * s_d);
    for (const Det& det : dets) {
      P.add_residual(1, {b}, [&v, det](double* r, double* J) {
        r[0] = det.d + det.l.dot(v);
        if (J) Eigen::Map<Eigen::RowVector3d>{J} = det.l.transpose();
        return true;
      }, solver::ResidualWeight(w));
      if (!corrected) continue;
      for (const Eigen::Vector3d& u : estimator::los_noise_directions(det.l, s_el, s_az))
        P.add_residual(1, {b}, [&v, u](double* r, double* J) {
          r[0] = u.dot(v);
          if (J) Eigen::Map<Eigen::RowVector3d>{J} = u.transpose();
          return true;
        }, solver::ResidualWeight(w, -1.0));
    }
    solver::SolverOptions so;
    so.max_iterations = 5;
    solver::Solver s(so);
    REQUIRE(s.solve(P).usable());
    return v;
  };
  const Eigen::Vector3d plain = fit(false), corrected = fit(true);
  // Standard error along z: s_d / sqrt(N E[l_z^2]) ~ 2.3e-3 m/s.
  INFO("plain " << plain.transpose() << "  corrected " << corrected.transpose());
  CHECK(std::abs(plain.z() - v_true.z()) > 0.03);      // attenuated by ~20 %
  CHECK(std::abs(corrected.z() - v_true.z()) < 0.01);  // within ~4 standard errors
  CHECK((corrected - v_true).norm() < 0.5 * (plain - v_true).norm());
}

// The correction removes sum w Sigma_l from a frame's information sum w l l^T: where the
// LOS sigmas rival the lines' spread (the radar's narrow elevation) the difference turns
// indefinite, and the share keeps it at >= (1 - max_fraction) of the information.
TEST_CASE("window steps: the LOS-noise correction's share keeps a frame's information positive",
          "[window_steps]") {
  const double deg = M_PI / 180.0;
  std::mt19937_64 rng(9);
  auto frame = [&](double el_half_deg, int n) {
    std::uniform_real_distribution<double> az_u(-M_PI / 3, M_PI / 3), el_u(-el_half_deg * deg, el_half_deg * deg);
    std::vector<Eigen::Vector3d> l;
    for (int j = 0; j < n; ++j) {
      const double az = az_u(rng), el = el_u(rng);
      l.emplace_back(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
    }
    return l;
  };
  // A = sum w l l^T and C = sum w Sigma_l of a frame, as the window builds them.
  auto moments = [](const std::vector<Eigen::Vector3d>& l, const std::vector<double>& w, double s_el,
                    double s_az) {
    Eigen::Matrix3d A = Eigen::Matrix3d::Zero(), C = Eigen::Matrix3d::Zero();
    for (std::size_t j = 0; j < l.size(); ++j) {
      A += w[j] * l[j] * l[j].transpose();
      for (const auto& u : estimator::los_noise_directions(l[j], s_el, s_az)) C += w[j] * u * u.transpose();
    }
    return std::pair<Eigen::Matrix3d, Eigen::Matrix3d>(A, C);
  };
  auto share_of = [&](const std::vector<Eigen::Vector3d>& l, const std::vector<double>& w, double s_el,
                      double s_az, double max_fraction) {
    const auto [A, C] = moments(l, w, s_el, s_az);
    return estimator::los_correction_share(A, C, max_fraction);
  };
  // A and A - share C.
  auto info = [&](const std::vector<Eigen::Vector3d>& l, const std::vector<double>& w, double s_el, double s_az,
                  double share) {
    const auto [A, C] = moments(l, w, s_el, s_az);
    return std::pair<Eigen::Matrix3d, Eigen::Matrix3d>(A, A - share * C);
  };
  const auto wide = frame(15.0, 120);
  const std::vector<double> w(120, 100.0);
  // The simulated radar's sigmas (4 / 1 deg) on a +-15 deg field: nothing to cap.
  CHECK(share_of(wide, w, 4.0 * deg, 1.0 * deg, 0.5) == 1.0);
  // No sigma: nothing to correct.
  CHECK(share_of(wide, w, 0.0, 0.0, 0.5) == 1.0);
  // 10 and 15 deg of elevation noise on that field: the full correction is indefinite, the
  // share leaves at least half of the information in every direction.
  for (double s_el : {10.0 * deg, 15.0 * deg}) {
    const auto [A, full] = info(wide, w, s_el, 1.0 * deg, 1.0);
    CHECK(Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(full).eigenvalues()(0) < 0.0);
    const double share = share_of(wide, w, s_el, 1.0 * deg, 0.5);
    CHECK(share > 0.0);
    CHECK(share < 1.0);
    const auto [A2, capped] = info(wide, w, s_el, 1.0 * deg, share);
    // capped - 0.5 A is PSD with its smallest eigenvalue at ~0 (the bound is tight).
    const Eigen::Vector3d ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(capped - 0.5 * A2).eigenvalues();
    CHECK(ev(0) > -1e-9 * A2.trace());
    CHECK(ev(0) < 1e-6 * A2.trace());
  }
  // Weights scale A and C alike: the share does not depend on them.
  const std::vector<double> w2(120, 7.0);
  CHECK(share_of(wide, w2, 12.0 * deg, 1.0 * deg, 0.5) ==
        Approx(share_of(wide, w, 12.0 * deg, 1.0 * deg, 0.5)));
  // Two lines of sight span no 3-d velocity: no correction at all.
  const std::vector<Eigen::Vector3d> two(wide.begin(), wide.begin() + 2);
  CHECK(share_of(two, {100.0, 100.0}, 4.0 * deg, 1.0 * deg, 0.5) == 0.0);
}

TEST_CASE("window steps: the per-frame Doppler floor saturates a frame's total weight",
          "[window_steps]") {
  estimator::Options o;
  sensors::Calibration c;
  o.radar_weight_scale = 2.0;
  const estimator::WindowWeights w = estimator::nominal_weights(o, c);
  // Off (the default): every detection has the independent nominal weight k / sigma_d^2.
  CHECK(estimator::doppler_detection_weight(w, o, 1) == w.doppler);
  CHECK(estimator::doppler_detection_weight(w, o, 120) == w.doppler);
  CHECK(w.doppler == Approx(2.0 / (0.1 * 0.1)));
  // On: k / (sigma_d^2 + n s_v^2); n detections together approach k / s_v^2.
  o.doppler_frame_sigma_mps = 0.03;
  CHECK(estimator::doppler_detection_weight(w, o, 1) == Approx(2.0 / (0.01 + 0.0009)));
  CHECK(estimator::doppler_detection_weight(w, o, 100) == Approx(2.0 / (0.01 + 0.09)));
  const double total_1000 = 1000 * estimator::doppler_detection_weight(w, o, 1000);
  CHECK(total_1000 < 2.0 / 0.0009);
  CHECK(total_1000 > 0.98 * 2.0 / 0.0009);
  o.doppler_frame_sigma_mps = -1.0;
  std::string why;
  CHECK_FALSE(o.is_valid(&why));
  CHECK(why.find("doppler_frame_sigma_mps") != std::string::npos);
}

TEST_CASE("window steps: a time offset check's lag minimum is the parabola's vertex on either grid direction",
          "[estimator]") {
  // J(lag) = (lag - 0.0123)^2 + 1 sampled on 5 ms over +-0.05 s: the vertex is exact for a
  // parabola, whichever way the grid runs; the middle sample is lag 0.
  auto sample = [](double lag0, double step) {
    std::vector<double> J;
    for (int k = 0; k < 21; ++k) J.push_back(std::pow(lag0 + step * k - 0.0123, 2) + 1.0);
    return J;
  };
  for (const double sgn : {1.0, -1.0}) {
    const std::vector<double> J = sample(-0.05 * sgn, 0.005 * sgn);
    const estimator::LagMinimum m = estimator::lag_minimum(J, -0.05 * sgn, 0.005 * sgn);
    CHECK(m.lag == Approx(0.0123).margin(1e-12));
    CHECK_FALSE(m.at_edge);
    CHECK(m.best_cost == J[std::size_t(m.best)]);
    CHECK(m.zero_cost == Approx(1.0 + 0.0123 * 0.0123).margin(1e-15));
    CHECK(m.worst_cost == Approx(std::pow(0.05 + 0.0123, 2) + 1.0).margin(1e-15));
  }
  // The least cost at the grid's end: that lag, flagged (the offset may lie beyond).
  std::vector<double> J(21);
  for (int k = 0; k < 21; ++k) J[std::size_t(k)] = 21.0 - k;
  const estimator::LagMinimum e = estimator::lag_minimum(J, -0.05, 0.005);
  CHECK(e.at_edge);
  CHECK(e.best == 20);
  CHECK(e.lag == Approx(0.05).margin(1e-12));
  // The verdicts: an offset of 20 ms is noted from 8 ms, not from 30; a flat curve decides nothing.
  std::vector<double> Jo(21);
  for (int k = 0; k < 21; ++k) Jo[std::size_t(k)] = 1e-4 + std::pow(-0.05 + 0.005 * k - 0.02, 2);
  const estimator::LagMinimum o = estimator::lag_minimum(Jo, -0.05, 0.005);
  CHECK(o.verdict(0.008) == estimator::LagMinimum::Verdict::kOffset);
  CHECK(o.verdict(0.03) == estimator::LagMinimum::Verdict::kFits);
  const estimator::LagMinimum flat = estimator::lag_minimum(std::vector<double>(21, 1.0), -0.05, 0.005);
  CHECK(flat.verdict(0.008) == estimator::LagMinimum::Verdict::kUndecided);
}

TEST_CASE("window steps: a still start's gyro bias prior is the standard error of its mean gyro",
          "[estimator][startup]") {
  // White gyro noise of known sigma per axis: the mean over n samples has sigma / sqrt(n).
  std::mt19937_64 rng(11);
  std::normal_distribution<double> g(0.0, 0.003);
  std::deque<trail::sensors::ImuSample> imu;
  const Eigen::Vector3d b(0.002, -0.001, 0.0015);
  for (int i = 0; i <= 400; ++i) {
    trail::sensors::ImuSample s;
    s.t = 0.005 * i;
    s.gyro = b + Eigen::Vector3d(g(rng), g(rng), g(rng));
    s.acc = Eigen::Vector3d(0, 0, 9.81);
    imu.push_back(s);
  }
  const auto still = estimator::standstill_stats(imu, 0.0, 2.0);
  REQUIRE(still.samples >= 399);
  const double se = 0.003 / std::sqrt(double(still.samples));
  CHECK(estimator::still_gyro_bias_sigma(still, 1e-6, 0.01) == Approx(se).epsilon(0.1));
  CHECK((still.mean_gyro - b).cwiseAbs().maxCoeff() < 4.0 * se);
  // Clamped to the floor and to the not-still prior; no samples -> the not-still prior.
  CHECK(estimator::still_gyro_bias_sigma(still, 1e-3, 0.01) == 1e-3);
  CHECK(estimator::still_gyro_bias_sigma(still, 1e-6, 1e-5) == 1e-5);
  CHECK(estimator::still_gyro_bias_sigma(estimator::StillStats{}, 1e-6, 0.01) == 0.01);
}

TEST_CASE("window steps: start-up spikes are held at the span's median, the rest untouched",
          "[estimator][startup]") {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> n(0.0, 0.05);
  std::deque<trail::sensors::ImuSample> imu;
  for (int i = 0; i < 300; ++i) {
    trail::sensors::ImuSample s;
    s.t = 0.005 * i;
    s.gyro = Eigen::Vector3d(n(rng), n(rng), n(rng)) * 0.1;
    s.acc = Eigen::Vector3d(0.1, -0.2, 9.81) + Eigen::Vector3d(n(rng), n(rng), n(rng));
    imu.push_back(s);
  }
  const auto before = imu;
  imu[100].acc = Eigen::Vector3d::Constant(3000.0);  // ~300 g
  imu[101].acc.x() += 59.0;                          // inside 60 m/s^2
  imu[200].gyro = Eigen::Vector3d(0.0, 0.0, 40.0);
  imu[290].acc = Eigen::Vector3d::Constant(500.0);  // outside the span
  const auto spikes = estimator::hold_spikes_about_median(&imu, 0.0, 1.4, 60.0, 10.0);
  CHECK(spikes.accel == 1);
  CHECK(spikes.gyro == 1);
  CHECK(spikes.accel_dev > 5000.0);
  CHECK(spikes.gyro_dev == Approx(40.0).margin(0.1));
  CHECK(spikes.accel_t == imu[100].t);
  CHECK(spikes.gyro_t == imu[200].t);
  // Held at the median: within the noise of the true specific force and rate.
  CHECK((imu[100].acc - Eigen::Vector3d(0.1, -0.2, 9.81)).norm() < 0.05);
  CHECK(imu[200].gyro.norm() < 0.01);
  CHECK(imu[101].acc.x() == before[101].acc.x() + 59.0);
  CHECK(imu[290].acc.x() == 500.0);
  for (std::size_t i = 0; i < imu.size(); ++i)
    if (i != 100 && i != 101 && i != 200 && i != 290) {
      CHECK(imu[i].acc == before[i].acc);
      CHECK(imu[i].gyro == before[i].gyro);
    }
  // Thresholds 0: nothing screened.
  auto again = before;
  again[10].acc.setConstant(3000.0);
  const auto off = estimator::hold_spikes_about_median(&again, 0.0, 1.4, 0.0, 0.0);
  CHECK(off.accel == 0);
  CHECK(again[10].acc.x() == 3000.0);
}

TEST_CASE("window steps: the propagation bridges an IMU gap with the mean reading before it",
          "[estimator]") {
  // A gait-like roll rate, 2 Hz and zero mean, at 200 Hz; no samples in [1, 3) s.
  std::deque<trail::sensors::ImuSample> imu;
  const double kPi = 3.14159265358979;
  for (int i = 0; i <= 800; ++i) {
    trail::sensors::ImuSample s;
    s.t = 0.005 * i;
    if (s.t >= 1.0 && s.t < 3.0) continue;
    s.gyro = Eigen::Vector3d(0.8 * std::sin(2.0 * kPi * 2.0 * s.t + 0.3), 0.0, 0.1);
    s.acc = Eigen::Vector3d(0.0, 0.0, 9.81);
    imu.push_back(s);
  }
  // The mean over the half second before the gap: one gait period, so the roll rate averages out.
  std::size_t k_last = 0;
  while (imu[k_last + 1].t < 1.0) ++k_last;
  const auto mean = estimator::imu_mean_before(imu, k_last, estimator::kGapMeanSpan_s);
  CHECK(std::abs(mean.gyro.x()) < 0.02);
  CHECK(mean.gyro.z() == Approx(0.1));
  CHECK(std::abs(imu[k_last].gyro.x()) > 0.1);  // the last reading itself is mid-swing
  const Eigen::Vector3d g(0, 0, -9.81);
  estimator::NavState x0;
  const auto bridged = estimator::propagate_imu(imu, 0.0, x0, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), g,
                                                {0.99, 3.0}, 0.05);
  const auto held = estimator::propagate_imu(imu, 0.0, x0, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), g,
                                             {0.99, 3.0});
  auto roll = [](const Eigen::Matrix3d& R) { return std::atan2(R(2, 1), R(2, 2)); };
  // Across the 2 s gap: the mean turns it by 2 s x mean rate, the held last reading by far more.
  const double d_bridged = roll(bridged[1].R) - roll(bridged[0].R);
  const double d_held = roll(held[1].R) - roll(held[0].R);
  INFO("roll across the gap: " << d_bridged << " rad bridged, " << d_held << " rad held");
  CHECK(std::abs(d_bridged) < 0.05);
  CHECK(std::abs(d_held) > 0.2);
  CHECK(bridged[0].R.isApprox(held[0].R));  // before the gap both read every sample
}

TEST_CASE("window steps: the input checks' median is the upper middle element", "[estimator]") {
  CHECK(estimator::upper_median({3.0, -1.0, 2.0}) == 2.0);
  CHECK(estimator::upper_median({4.0, 1.0, 3.0, 2.0}) == 3.0);  // even: the upper of the two
  CHECK(estimator::upper_median({}) == 0.0);
}
