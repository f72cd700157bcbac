#include <catch2/catch.hpp>

#include <cmath>
#include <random>

#include "frontend/weighting.hpp"

using namespace trail::frontend;

namespace {
Degeneracy makeDeg(int d) {
  Degeneracy g;
  g.valid = true;
  g.d = d;
  g.num_normals = 100;
  g.U_d.resize(3, d);
  if (d >= 1) g.U_d.col(0) = Eigen::Vector3d::UnitX();
  if (d >= 2) g.U_d.col(1) = Eigen::Vector3d::UnitY();
  g.sphericity = d == 0 ? 0.9 : 0.2;
  g.gamma_raw = 1.0 / g.sphericity;
  return g;
}
Eigen::Vector3d azEl(double az_deg, double el_deg) {
  const double a = az_deg * M_PI / 180.0, e = el_deg * M_PI / 180.0;
  return Eigen::Vector3d(std::cos(e) * std::cos(a), std::cos(e) * std::sin(a), std::sin(e));
}
std::vector<Eigen::Vector3d> spreadLos() {
  std::vector<Eigen::Vector3d> l;
  for (int az = -60; az <= 60; az += 10)
    for (int el = -15; el <= 15; el += 15) l.push_back(azEl(az, el));
  return l;
}
}  // namespace

TEST_CASE("coverage: d = 1 passes, d = 2 needs spread LOS", "[frontend][weighting]") {
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  const RadarWeights w1 = computeRadarWeights(makeDeg(1), I, {azEl(0, 0), azEl(0, 5)});
  CHECK(w1.coverage_ok);
  CHECK(w1.gate_on);
  CHECK(w1.cond_M == 1.0);

  // All LOS on one line through the weak plane: z_j parallel -> rank-1 M -> cond = inf.
  const RadarWeights line = computeRadarWeights(makeDeg(2), I, {azEl(30, 0), azEl(30, 10), azEl(30, -10)});
  CHECK_FALSE(line.coverage_ok);
  CHECK(std::isinf(line.cond_M));
  CHECK_FALSE(line.gate_on);
  CHECK(line.gamma_applied == 1.0);
  for (double a : line.alpha) CHECK(a == 1.0);

  // A single LOS: q < 2 -> infinite.
  CHECK(std::isinf(computeRadarWeights(makeDeg(2), I, {azEl(10, 0)}).cond_M));

  const RadarWeights spread = computeRadarWeights(makeDeg(2), I, spreadLos());
  CHECK(spread.coverage_ok);
  CHECK(spread.cond_M < 30.0);
  CHECK(spread.gate_on);
  CHECK(spread.gamma_applied == Approx(5.0));

  // Narrow azimuth (+-5 deg) around x: the y axis barely excited -> cond >= 30, gate off.
  std::vector<Eigen::Vector3d> narrow;
  for (int az = -5; az <= 5; ++az) narrow.push_back(azEl(az, 0));
  const RadarWeights nw = computeRadarWeights(makeDeg(2), I, narrow);
  CHECK(nw.cond_M >= 30.0);
  CHECK_FALSE(nw.gate_on);
}

TEST_CASE("z_j uses the radar->LiDAR rotation", "[frontend][weighting]") {
  // R_L_R maps radar x onto LiDAR y; with U_d = LiDAR x, radar-x LOS carry no alignment.
  Eigen::Matrix3d R_L_R;
  R_L_R << 0, -1, 0, 1, 0, 0, 0, 0, 1;
  const RadarWeights w = computeRadarWeights(makeDeg(1), R_L_R, {Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY()});
  REQUIRE(w.alpha.size() == 2);
  CHECK(w.alpha[1] > w.alpha[0]);  // radar y -> LiDAR -x: aligned with the weak axis
  CHECK(w.alpha[1] / w.alpha[0] == Approx(std::exp(2.0)));
}

TEST_CASE("alpha has unit mean and orders with alignment", "[frontend][weighting]") {
  const auto los = spreadLos();
  const RadarWeights w = computeRadarWeights(makeDeg(1), Eigen::Matrix3d::Identity(), los);
  REQUIRE(w.gate_on);
  REQUIRE(w.alpha.size() == los.size());
  double sum = 0.0;
  for (double a : w.alpha) sum += a;
  CHECK(sum / double(los.size()) == Approx(1.0).epsilon(1e-12));
  CHECK(w.alpha_mean == Approx(1.0).epsilon(1e-12));
  for (std::size_t i = 0; i < los.size(); ++i)
    for (std::size_t j = 0; j < los.size(); ++j)
      if (std::abs(los[i].x()) > std::abs(los[j].x()) + 1e-9) CHECK(w.alpha[i] > w.alpha[j]);
  // Hand value: two LOS with a = 1 and a = 0 -> alpha = 2 e^2/(e^2+1), 2/(e^2+1).
  const RadarWeights h = computeRadarWeights(makeDeg(1), Eigen::Matrix3d::Identity(),
                                             {Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY()});
  const double e2 = std::exp(2.0);
  CHECK(h.alpha[0] == Approx(2.0 * e2 / (e2 + 1.0)));
  CHECK(h.alpha[1] == Approx(2.0 / (e2 + 1.0)));
  CHECK(h.alpha_min == Approx(h.alpha[1]));
  CHECK(h.alpha_max == Approx(h.alpha[0]));
  // Numerically safe for a huge eta.
  WeightOptions o;
  o.eta = 5000.0;
  const RadarWeights big = computeRadarWeights(makeDeg(1), Eigen::Matrix3d::Identity(), los, o);
  for (double a : big.alpha) CHECK(std::isfinite(a));
  CHECK(big.alpha_mean == Approx(1.0));
}

TEST_CASE("the gate and the per-mode scales", "[frontend][weighting]") {
  const auto los = spreadLos();
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  SECTION("d = 0: gate off") {
    const RadarWeights w = computeRadarWeights(makeDeg(0), I, los);
    CHECK_FALSE(w.gate_on);
    CHECK(w.gamma_raw == Approx(1.0 / 0.9));
    CHECK(w.gamma_applied == 1.0);
    CHECK(std::isnan(w.cond_M));
    for (Mode m : {Mode::fixed, Mode::alpha, Mode::gamma, Mode::full}) CHECK(w.scale(m, 3) == 1.0);
    CHECK(w.scale(Mode::lio, 3) == 0.0);
  }
  SECTION("no LiDAR geometry: gate off") {
    Degeneracy g = makeDeg(1);
    g.valid = false;
    const RadarWeights w = computeRadarWeights(g, I, los);
    CHECK_FALSE(w.gate_on);
    CHECK(w.scale(Mode::full, 0) == 1.0);
  }
  SECTION("gate on: fixed 1, alpha alpha_j, gamma gamma, full gamma alpha_j") {
    const RadarWeights w = computeRadarWeights(makeDeg(1), I, los);
    REQUIRE(w.gate_on);
    CHECK(w.scale(Mode::fixed, 2) == 1.0);
    CHECK(w.scale(Mode::alpha, 2) == w.alpha[2]);
    CHECK(w.scale(Mode::gamma, 2) == Approx(5.0));
    CHECK(w.scale(Mode::full, 2) == Approx(5.0 * w.alpha[2]));
    CHECK(w.scale(Mode::lio, 2) == 0.0);
  }
  CHECK(parseMode("full") == Mode::full);
  CHECK(parseMode("lio") == Mode::lio);
  CHECK_FALSE(parseMode("nope").has_value());
  CHECK(std::string(toString(Mode::gamma)) == "gamma");
}

TEST_CASE("gamma_max caps gamma_applied, never gamma_raw; 0 leaves the paper's schedule", "[frontend][weighting]") {
  const auto los = spreadLos();
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  Degeneracy g = makeDeg(1);
  g.sphericity = 1e-3;
  g.gamma_raw = 1000.0;
  WeightOptions o;
  CHECK(computeRadarWeights(g, I, los, o).gamma_applied == 1000.0);
  o.gamma_max = 10.0;
  REQUIRE(o.isValid());
  const RadarWeights w = computeRadarWeights(g, I, los, o);
  CHECK(w.gamma_raw == 1000.0);
  CHECK(w.gamma_applied == 10.0);
  CHECK(w.scale(Mode::full, 1) == Approx(10.0 * w.alpha[1]));
  g.gamma_raw = 4.0;  // below the cap: untouched
  CHECK(computeRadarWeights(g, I, los, o).gamma_applied == 4.0);
  o.gamma_max = 0.5;
  std::string why;
  CHECK_FALSE(o.isValid(&why));
  CHECK(why.find("gamma_max") != std::string::npos);
}

TEST_CASE("weights into a reused result equal fresh ones whatever came before", "[frontend][weighting]") {
  // The estimator keeps one RadarWeights across windows; a window with the gate on, one
  // with it off and one without LiDAR geometry must each read as if computed afresh.
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  Degeneracy invalid;  // no LiDAR geometry
  std::vector<Eigen::Vector3d> narrow;
  for (int az = -5; az <= 5; ++az) narrow.push_back(azEl(az, 0));
  struct Case {
    Degeneracy deg;
    std::vector<Eigen::Vector3d> los;
  };
  const std::vector<Case> cases = {{makeDeg(2), spreadLos()}, {makeDeg(2), narrow}, {makeDeg(1), {azEl(0, 0), azEl(20, 5)}},
                                   {invalid, spreadLos()},    {makeDeg(0), narrow}, {makeDeg(2), spreadLos()},
                                   {makeDeg(1), {}}};
  RadarWeights reused;
  for (std::size_t c = 0; c < cases.size(); ++c) {
    INFO("case " << c);
    const RadarWeights fresh = computeRadarWeights(cases[c].deg, I, cases[c].los);
    computeRadarWeights(cases[c].deg, I, cases[c].los, {}, &reused);
    CHECK(reused.lidar_valid == fresh.lidar_valid);
    CHECK(reused.d == fresh.d);
    CHECK(reused.U_d == fresh.U_d);
    CHECK(reused.gamma_raw == fresh.gamma_raw);
    CHECK(reused.coverage_ok == fresh.coverage_ok);
    CHECK(reused.gate_on == fresh.gate_on);
    CHECK(reused.gamma_applied == fresh.gamma_applied);
    CHECK((reused.cond_M == fresh.cond_M || (std::isnan(reused.cond_M) && std::isnan(fresh.cond_M))));
    CHECK(reused.alpha == fresh.alpha);
    CHECK(reused.alpha_min == fresh.alpha_min);
    CHECK(reused.alpha_mean == fresh.alpha_mean);
    CHECK(reused.alpha_max == fresh.alpha_max);
  }
}
