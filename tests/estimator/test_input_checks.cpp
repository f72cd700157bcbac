// Misconfigured input (README "Input checks"): a unit, clock or time-base error is named in
// the run's notes (and, for the LiDAR, in each affected window's message) while the run goes
// on; the same stream without the error says nothing. Each case streams a short simulated
// scene through run_modes (sim_run.hpp), tampering with every chunk or the calibration.
#include <catch2/catch.hpp>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <string>

#include "sim_run.hpp"

using namespace trail;
using trail::testing::SimSpec;

namespace {

/// One `full` run of spec.
estimator::RunRecord run_full(const SimSpec& spec) {
  return trail::testing::run_modes(spec, {estimator::Mode::kFull}).runs.front().run;
}

SimSpec spec(const std::string& scene, std::uint64_t seed, double duration_s, int points) {
  SimSpec s;
  s.scene = scene;
  s.seed = seed;
  s.duration_s = duration_s;
  s.points = points;
  return s;
}

/// Notes of run containing text, and the last of them.
int notes_with(const estimator::RunRecord& run, const std::string& text) {
  int n = 0;
  for (const auto& s : run.notes) n += s.find(text) != std::string::npos ? 1 : 0;
  return n;
}
std::string note_with(const estimator::RunRecord& run, const std::string& text) {
  std::string last;
  for (const auto& s : run.notes)
    if (s.find(text) != std::string::npos) last = s;
  return last;
}

/// The number right after `prefix` in note (NaN when the prefix is absent).
double number_after(const std::string& note, const std::string& prefix) {
  const std::size_t at = note.find(prefix);
  return at == std::string::npos ? NAN : std::stod(note.substr(at + prefix.size()));
}

/// The rotation of the first "q_xyzw [x, y, z, w]" in note at or after the text `after`.
Eigen::Matrix3d proposed_rotation(const std::string& note, const std::string& after = "") {
  const std::size_t from = note.find(after);
  REQUIRE(from != std::string::npos);
  const std::size_t at = note.find("q_xyzw [", from);
  REQUIRE(at != std::string::npos);
  double q[4];
  REQUIRE(std::sscanf(note.c_str() + at, "q_xyzw [%lf, %lf, %lf, %lf]", &q[0], &q[1], &q[2], &q[3]) == 4);
  return Eigen::Quaterniond(q[3], q[0], q[1], q[2]).normalized().toRotationMatrix();
}

/// The angle between two rotations [deg].
double angle_deg(const Eigen::Matrix3d& A, const Eigen::Matrix3d& B) {
  return Eigen::AngleAxisd(A.transpose() * B).angle() * 180.0 / M_PI;
}

}  // namespace

TEST_CASE("input checks: point times relative to the scan start are named while they last", "[estimator]") {
  // Every point lies outside its window: radar-inertial windows that say why, one note; the
  // LiDAR is used again once the times are absolute (from 4 s).
  SimSpec s = spec("tunnel", 6, 5.0, 2000);
  s.tamper = [](estimator::InputChunk& in, std::int64_t) {
    if (in.has_scan && in.scan.t_end <= 4.0)
      for (auto& p : in.scan.points) p.t -= in.scan.t_start;
  };
  const estimator::RunRecord r = run_full(s);
  int named = 0, named_late = 0, lidar_used_late = 0;
  for (const auto& w : r.results) {
    if (!w.has_pose) continue;
    CHECK(w.diag.status != "failed");
    const bool says = w.diag.message.find("LiDAR points have times outside the window") != std::string::npos;
    if (w.t <= 4.0 && w.diag.status != "startup" && says) ++named;
    if (w.t > 4.0 + 1e-9 && says) ++named_late;
    if (w.t > 4.2 && w.diag.plane_matches > 0) ++lidar_used_late;
  }
  CHECK(named >= 15);  // every post-start-up window until 4 s
  CHECK(named_late == 0);
  CHECK(lidar_used_late > 0);
  CHECK(notes_with(r, "relative to the scan start") == 1);
}

TEST_CASE("input checks: an accelerometer in g or off scale is named at start-up", "[estimator]") {
  auto run = [](double acc_scale) {
    SimSpec s = spec("tunnel", 8, 3.0, 2000);
    s.tamper = [acc_scale](estimator::InputChunk& in, std::int64_t) {
      for (auto& m : in.imu) m.acc *= acc_scale;
    };
    return run_full(s);
  };
  const estimator::RunRecord in_g = run(1.0 / 9.80665);
  CHECK(notes_with(in_g, "the still accelerometer reads") == 1);
  CHECK(note_with(in_g, "the still accelerometer reads").find("in g") != std::string::npos);
  CHECK(in_g.counters.scans_processed > 10);  // the run goes on
  CHECK(note_with(run(1.2), "the still accelerometer reads").find("unit or scale") != std::string::npos);
  CHECK(notes_with(run(1.0), "the still accelerometer reads") == 0);
}

TEST_CASE("input checks: a gyro in deg/s is named at start-up", "[estimator]") {
  // In deg/s the still gyro's noise reads 57x its calibration: the start-up then calls the
  // platform moving and the run goes wrong, so the note must say why.
  auto run = [](double gyro_scale) {
    SimSpec s = spec("tunnel", 11, 2.0, 500);
    s.tamper = [gyro_scale](estimator::InputChunk& in, std::int64_t) {
      for (auto& m : in.imu) m.gyro *= gyro_scale;
    };
    return run_full(s);
  };
  const estimator::RunRecord deg = run(180.0 / M_PI);
  CHECK(notes_with(deg, "its calibrated white noise") == 1);
  CHECK(note_with(deg, "its calibrated white noise").find("deg/s") != std::string::npos);
  CHECK(notes_with(run(1.0), "its calibrated white noise") == 0);
}

TEST_CASE("input checks: an IMU rate other than the calibration's is named at start-up", "[estimator]") {
  auto run = [](double calib_rate_hz) {  // the simulator's IMU runs at 200 Hz
    SimSpec s = spec("tunnel", 14, 2.0, 500);
    if (calib_rate_hz > 0) s.calibration_edit = [calib_rate_hz](sensors::Calibration& c) { c.imu_rate_hz = calib_rate_hz; };
    return run_full(s);
  };
  CHECK(notes_with(run(100.0), "samples/s, the calibration says") == 1);
  CHECK(notes_with(run(400.0), "samples/s, the calibration says") == 1);
  CHECK(notes_with(run(0.0), "samples/s, the calibration says") == 0);
}

TEST_CASE("input checks: radar stamps on another clock are named when the run ends", "[estimator]") {
  // Every frame far from every window: each window runs without radar, and finish() says
  // why. No radar at all, or a correct clock, says nothing.
  auto run = [](double offset_s, bool radar_on) {
    SimSpec s = spec("tunnel", 9, 3.0, 2000);
    s.tamper = [=](estimator::InputChunk& in, std::int64_t) {
      if (!radar_on) in.radar.clear();
      for (auto& f : in.radar) f.t += offset_s;
    };
    return run_full(s);
  };
  const estimator::RunRecord late = run(500.0, true), early = run(-500.0, true), ok = run(0.0, true);
  CHECK(notes_with(late, "different clocks") == 1);
  CHECK(late.counters.radar_frames_used == 0);
  CHECK(notes_with(early, "different clocks") == 1);
  CHECK(early.counters.radar_frames_used == 0);
  CHECK(notes_with(ok, "different clocks") == 0);
  CHECK(ok.counters.radar_frames_used > 10);
  CHECK(notes_with(run(0.0, false), "different clocks") == 0);
}

TEST_CASE("input checks: LiDAR stamps on another clock are named, while waiting and when the run ends",
          "[estimator]") {
  auto run = [](double offset_s) {  // 12 s: 120 scans, more than the 100 that may wait
    SimSpec s = spec("tunnel", 10, 12.0, 500);
    s.tamper = [offset_s](estimator::InputChunk& in, std::int64_t) {
      if (!in.has_scan) return;
      in.scan.t_start += offset_s;
      in.scan.t_end += offset_s;
      for (auto& p : in.scan.points) p.t += offset_s;
    };
    return run_full(s);
  };
  const estimator::RunRecord off = run(1000.0), ok = run(0.0);
  CHECK(notes_with(off, "LiDAR scans are waiting for IMU data") == 1);
  CHECK(notes_with(off, "no LiDAR scan was processed") == 1);
  CHECK(note_with(off, "no LiDAR scan was processed").find("different clocks?") != std::string::npos);
  CHECK(estimator::result_poses(off.results).empty());
  CHECK(notes_with(ok, "LiDAR scans are waiting for IMU data") == 0);
  CHECK(notes_with(ok, "no LiDAR scan was processed") == 0);
  CHECK(estimator::result_poses(ok.results).size() > 100);
}

TEST_CASE("input checks: LiDAR points in millimetres are named; the run goes on radar-inertial", "[estimator]") {
  SimSpec s = spec("tunnel", 12, 3.0, 1000);
  s.tamper = [](estimator::InputChunk& in, std::int64_t) {
    for (auto& p : in.scan.points) p.p_L *= 1000.0f;
  };
  const estimator::RunRecord r = run_full(s);
  int named = 0, failed = 0, windows = 0;
  for (const auto& w : r.results) {
    if (!w.has_pose || w.diag.status == "startup") continue;
    ++windows;
    failed += w.diag.status == "failed" ? 1 : 0;
    named += w.diag.message.find("outside the range crop") != std::string::npos ? 1 : 0;
  }
  CHECK(windows > 10);
  CHECK(failed == 0);
  CHECK(named == windows);
  CHECK(notes_with(r, "millimetres") == 1);
}

TEST_CASE("input checks: radar Doppler in km/h is named once the sign check has run", "[estimator]") {
  // A scaled Doppler passes the sign check (its direction is right), then fails the velocity
  // gate; its scale against the estimated velocity names it.
  auto run = [](double doppler_scale) {
    SimSpec s = spec("building", 13, 9.0, 2000);
    s.tamper = [doppler_scale](estimator::InputChunk& in, std::int64_t) {
      for (auto& f : in.radar)
        for (auto& d : f.detections) d.doppler *= doppler_scale;
    };
    return run_full(s);
  };
  const auto kmh = run(3.6);
  CHECK(note_with(kmh, "radar Doppler magnitudes are").find("Doppler unit or scale") != std::string::npos);
  CHECK(kmh.counters.velocity_resets == 0);  // a radar 3.6x off is no velocity to reset to
  CHECK(notes_with(run(1.0), "radar Doppler magnitudes are") == 0);
}

TEST_CASE("input checks: radar stamps late or early against the IMU are named", "[estimator]") {
  // Every radar frame's time shifted by 60 ms either way: the Doppler fits the spline best
  // with the shift undone, and the note says by how much and which way (within 15 ms: the
  // solved spline carries some of the radar's own timing). The stamps as simulated say so
  // too, without a warning.
  auto run = [](double shift_s) {
    SimSpec s = spec("park", 14, 8.0, 2000);
    s.tamper = [shift_s](estimator::InputChunk& in, std::int64_t) {
      for (auto& f : in.radar) f.t += shift_s;
    };
    return run_full(s);
  };
  auto shown_ms = [](const std::string& note) { return number_after(note, "radar stamps look "); };
  const estimator::RunRecord late = run(0.06), early = run(-0.06), ok = run(0.0);
  const std::string late_note = note_with(late, "radar stamps look");
  INFO(late_note);
  CHECK(late_note.find("ms late against the IMU") != std::string::npos);
  CHECK(std::abs(shown_ms(late_note) - 60.0) < 15.0);
  const std::string early_note = note_with(early, "radar stamps look");
  INFO(early_note);
  CHECK(early_note.find("ms early against the IMU") != std::string::npos);
  CHECK(std::abs(shown_ms(early_note) - 60.0) < 15.0);
  CHECK(notes_with(ok, "radar stamps look") == 0);
  CHECK(notes_with(ok, "radar time offset check: the Doppler fits the stamps") == 1);
}

TEST_CASE("input checks: a wrong radar rotation is named by the sign check's frames", "[estimator]") {
  // The estimator's T_I_R turned about the radar's z axis: the radar's ego-velocity points
  // away from the estimated velocity by about that much. Turned 90 deg the sign votes are
  // void (a flipped sign is not claimed); turned 25 deg they still count.
  auto run = [](double deg) {
    SimSpec s = spec("building", 13, 9.0, 2000);
    s.calibration_edit = [deg](sensors::Calibration& c) {
      c.T_I_R.R = c.T_I_R.R * Eigen::AngleAxisd(deg * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    };
    return run_full(s);
  };
  auto shown_deg = [](const std::string& note) { return number_after(note, "ego-velocity points "); };
  const estimator::RunRecord r90 = run(90.0), r25 = run(25.0), ok = run(0.0);
  const std::string n90 = note_with(r90, "ego-velocity points"), n25 = note_with(r25, "ego-velocity points");
  INFO(n90 << "\n" << n25);
  CHECK(shown_deg(n90) > 60.0);
  CHECK(shown_deg(n90) < 120.0);
  CHECK(n90.find("cannot be checked") != std::string::npos);
  CHECK(notes_with(r90, "sign disagrees") == 0);
  CHECK(shown_deg(n25) > 12.0);
  CHECK(shown_deg(n25) < 35.0);
  CHECK(n25.find("cannot be checked") == std::string::npos);
  CHECK(notes_with(r25, "radar Doppler sign agrees") == 1);
  CHECK(notes_with(ok, "ego-velocity points") == 0);
  CHECK(notes_with(ok, "radar Doppler sign agrees") == 1);
  // The estimated velocity follows the LiDAR: a LiDAR turned about z reads the same way, and
  // the note names both extrinsics.
  CHECK(n25.find("or of T_I_L") != std::string::npos);
  SimSpec s = spec("building", 13, 9.0, 2000);
  s.calibration_edit = [](sensors::Calibration& c) {
    c.T_I_L.R = c.T_I_L.R * Eigen::AngleAxisd(25.0 * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  };
  const std::string n_lidar = note_with(run_full(s), "ego-velocity points");
  INFO(n_lidar);
  CHECK(shown_deg(n_lidar) > 12.0);
  CHECK(n_lidar.find("or of T_I_L") != std::string::npos);
}

TEST_CASE("input checks: a yaw between T_I_R and T_I_L is named with the rotations that align them",
          "[estimator]") {
  // 5 deg about the IMU's z in the estimator's T_I_L or T_I_R: the radar's ego-velocity turns
  // against the estimated one (which follows the LiDAR's map) by about that much in lio, about
  // half in full; the sign says which way, the proposed rotations undo it. The 3-d angle of
  // the sign check reads 3-6 deg for the right rotation and cannot see it.
  auto run = [](bool lidar, double deg, Eigen::Matrix3d* R_true, estimator::Mode mode) {
    SimSpec s = spec("building", 13, 15.0, 2000);
    s.calibration_edit = [=](sensors::Calibration& c) {
      Eigen::Matrix3d& R = lidar ? c.T_I_L.R : c.T_I_R.R;
      *R_true = R;
      R = Eigen::AngleAxisd(deg * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix() * R;
    };
    return trail::testing::run_modes(s, {mode}).runs.front().run;
  };
  auto shown_deg = [](const std::string& note) { return number_after(note, "ego-velocity lies "); };
  const std::string kWarn = "warning: the radar's ego-velocity lies";
  Eigen::Matrix3d R_L, R_R, R_ok, R_Lf;
  const auto lidar_lio = run(true, 5.0, &R_L, estimator::Mode::kLio);
  const auto radar_lio = run(false, 5.0, &R_R, estimator::Mode::kLio);
  const auto lidar_full = run(true, 5.0, &R_Lf, estimator::Mode::kFull);
  const auto ok = run(true, 0.0, &R_ok, estimator::Mode::kLio);
  const std::string nL = note_with(lidar_lio, kWarn), nR = note_with(radar_lio, kWarn);
  const std::string nLf = note_with(lidar_full, kWarn);
  INFO(nL << "\n" << nR << "\n" << nLf);
  CHECK(shown_deg(nL) < -3.5);
  CHECK(shown_deg(nL) > -6.5);
  CHECK(angle_deg(proposed_rotation(nL, "or T_I_L by"), R_L) < 1.5);
  CHECK(shown_deg(nR) > 3.5);
  CHECK(shown_deg(nR) < 6.5);
  CHECK(angle_deg(proposed_rotation(nR, "Turning T_I_R by"), R_R) < 1.5);
  // The radar-IMU alignment check (the radar against the IMU's own strapdown) tells which.
  CHECK(nL.find("T_I_L is the likelier one") != std::string::npos);
  CHECK(nR.find("T_I_R is the likelier one") != std::string::npos);
  CHECK(shown_deg(nLf) < -1.5);  // full leans towards the radar: read smaller
  CHECK(nLf.find("up to twice") != std::string::npos);
  CHECK(notes_with(ok, kWarn) == 0);
  const std::string ok_note = note_with(ok, "ok: radar heading check: the radar's ego-velocity lies ");
  INFO(ok_note);
  CHECK(std::abs(shown_deg(ok_note)) < 1.2);
}

TEST_CASE("input checks: a radar yaw against the IMU is named in rio from the sign check's strapdown",
          "[estimator]") {
  // rio has no LiDAR to compare with: the radar's ego-velocity against the IMU's own strapdown
  // over the first 3 s of motion. T_I_R turned 5 deg about the IMU's z reads about that.
  auto run = [](double deg, Eigen::Matrix3d* R_true) {
    SimSpec s = spec("building", 13, 8.0, 2000);
    s.calibration_edit = [=](sensors::Calibration& c) {
      *R_true = c.T_I_R.R;
      c.T_I_R.R = Eigen::AngleAxisd(deg * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix() * c.T_I_R.R;
    };
    return trail::testing::run_modes(s, {estimator::Mode::kRio}).runs.front().run;
  };
  auto shown_deg = [](const std::string& note) { return number_after(note, "ego-velocity lies "); };
  Eigen::Matrix3d R_bad, R_ok;
  const auto bad = run(5.0, &R_bad), ok = run(0.0, &R_ok);
  const std::string kWarn = "from the IMU's own strapdown velocity";
  const std::string n = note_with(bad, "warning: the radar's ego-velocity lies");
  const std::string n_ok = note_with(ok, "ok: radar-IMU alignment check");
  INFO(n << "\n" << n_ok);
  CHECK(n.find(kWarn) != std::string::npos);
  CHECK(shown_deg(n) > 3.5);
  CHECK(shown_deg(n) < 7.5);
  CHECK(angle_deg(proposed_rotation(n), R_bad) < 2.0);
  CHECK(notes_with(ok, "warning: the radar's ego-velocity lies") == 0);
  CHECK(std::abs(shown_deg(n_ok)) < 2.0);
  // rio has no heading check (its estimate is the radar's)
  CHECK(notes_with(ok, "radar heading check") == 0);
}

// The strapdown's b_a comes from the standstill's own accelerometer: the estimate's b_a need
// not fit its rotation at rest (lio on park sat 0.07 m/s^2 off, and over 3 s the strapdown
// turned by 5-6 deg: a right T_I_R was named as turned). Every mode now reads it alike. The
// pitch is reported with the turn that would null it.
TEST_CASE("input checks: the radar-IMU alignment reads a right T_I_R alike in lio, full and rio",
          "[estimator]") {
  SimSpec s = spec("park", 2, 9.0, 4000);
  Eigen::Matrix3d R_I_R;
  s.calibration_edit = [&](sensors::Calibration& c) { R_I_R = c.T_I_R.R; };
  const auto res =
      trail::testing::run_modes(s, {estimator::Mode::kLio, estimator::Mode::kFull, estimator::Mode::kRio});
  for (const auto& m : res.runs) {
    const std::string n = note_with(m.run, "ok: radar-IMU alignment check");
    INFO(estimator::to_string(m.mode) << ": " << n);
    REQUIRE(!n.empty());
    CHECK(notes_with(m.run, "from the IMU's own strapdown velocity (median") == 1);  // the ok note only
    CHECK(notes_with(m.run, "T_I_R's pitch looks off") == 0);
    CHECK(std::abs(number_after(n, "ego-velocity lies ")) < 2.0);
    const double pitch = number_after(n, "deg about the IMU's z and ");
    // The simulated radar's elevation noise biases the pitch by +1..+6 deg.
    CHECK(pitch > 0.0);
    CHECK(pitch < 7.0);
    // The proposed rotation is T_I_R turned by -pitch about the IMU's y.
    const Eigen::Matrix3d R_null =
        Eigen::AngleAxisd(-pitch * M_PI / 180.0, Eigen::Vector3d::UnitY()).toRotationMatrix() * R_I_R;
    CHECK(angle_deg(proposed_rotation(n), R_null) < 0.1);
  }
}

// A radar pitched 10 deg less than T_I_R says: its fitted velocity lies farther from its
// boresight plane than the strapdown's, which the Doppler's elevation noise (it only draws the
// fit towards that plane) cannot explain. The proposed turn nulls the reading, which the noise
// biases by ~3.5 deg on the simulated radar: most of the way to the truth.
TEST_CASE("input checks: a radar pitch error away from its boresight plane is named", "[estimator]") {
  SimSpec s = spec("building", 13, 8.0, 2000);
  Eigen::Matrix3d R_true, R_bad;
  s.calibration_edit = [&](sensors::Calibration& c) {
    R_true = c.T_I_R.R;
    c.T_I_R.R = Eigen::AngleAxisd(-10.0 * M_PI / 180.0, Eigen::Vector3d::UnitY()).toRotationMatrix() * c.T_I_R.R;
    R_bad = c.T_I_R.R;
  };
  const auto run = trail::testing::run_modes(s, {estimator::Mode::kRio}).runs.front().run;
  const std::string n = note_with(run, "warning: the radar's ego-velocity lies");
  INFO(n);
  REQUIRE(n.find("T_I_R's pitch looks off") != std::string::npos);
  CHECK(n.find("farther from the radar's boresight plane") != std::string::npos);
  const double err_before = angle_deg(R_bad, R_true), err_after = angle_deg(proposed_rotation(n), R_true);
  INFO("error of T_I_R " << err_before << " deg, of the proposal " << err_after);
  CHECK(err_after < err_before - 4.0);
  CHECK(notes_with(run, "T_I_R's yaw looks off") == 0);
}

// lio on bare ground: only the gyro holds the estimate's heading, so the heading check's angle
// is that drift as much as an extrinsic (airfield, right calibration, read +2.3..+4.3 deg and
// warned): no verdict there; the radar-IMU alignment check judges T_I_R's yaw without it.
TEST_CASE("input checks: the radar heading is not judged in lio on bare ground", "[estimator]") {
  SimSpec s = spec("airfield", 1, 16.0, 4000);
  const auto run = trail::testing::run_modes(s, {estimator::Mode::kLio}).runs.front().run;
  const std::string n = note_with(run, "radar heading check");
  INFO(n << "\n" << note_with(run, "from the estimated velocity"));
  CHECK(n.find("not judged, as most of these windows' scans had no horizontal geometry") != std::string::npos);
  CHECK(notes_with(run, "from the estimated velocity (median over") == 1);  // that note only, no warning
  CHECK(notes_with(run, "ok: radar-IMU alignment check") == 1);
}

TEST_CASE("input checks: a wrong LiDAR roll or pitch is named with the rotation that levels it", "[estimator]") {
  // The estimator's T_I_L turned 3 deg about the LiDAR's x (roll) or y (pitch): the level
  // surfaces of the first scans lie that far off the IMU's vertical, and the rotation the
  // note proposes is the true one within a degree. Turned about z (yaw) nothing shows: the
  // vertical cannot see it. The calibration as simulated passes.
  auto run = [](const Eigen::Vector3d& axis, double deg, Eigen::Matrix3d* R_true) {
    SimSpec s = spec("building", 13, 6.0, 2000);
    s.calibration_edit = [axis, deg, R_true](sensors::Calibration& c) {
      *R_true = c.T_I_L.R;
      c.T_I_L.R = c.T_I_L.R * Eigen::AngleAxisd(deg * M_PI / 180.0, axis).toRotationMatrix();
    };
    return run_full(s);
  };
  auto shown_deg = [](const std::string& note) { return number_after(note, "of the first 30 scans lie "); };
  Eigen::Matrix3d R_x, R_y, R_z, R_ok;
  const estimator::RunRecord roll = run(Eigen::Vector3d::UnitX(), 3.0, &R_x);
  const estimator::RunRecord pitch = run(Eigen::Vector3d::UnitY(), -3.0, &R_y);
  const estimator::RunRecord yaw = run(Eigen::Vector3d::UnitZ(), 5.0, &R_z);
  const estimator::RunRecord ok = run(Eigen::Vector3d::UnitX(), 0.0, &R_ok);
  for (const auto* r : {&roll, &pitch}) {
    const std::string note = note_with(*r, "T_I_L's roll or pitch looks wrong");
    INFO(note);
    CHECK(std::abs(shown_deg(note) - 3.0) < 0.7);
    CHECK(angle_deg(proposed_rotation(note), r == &roll ? R_x : R_y) < 1.0);
  }
  CHECK(notes_with(yaw, "T_I_L's roll or pitch looks wrong") == 0);
  CHECK(notes_with(ok, "T_I_L's roll or pitch looks wrong") == 0);
  const std::string ok_note = note_with(ok, "LiDAR tilt check: the level surfaces lie ");
  INFO(ok_note);
  CHECK(number_after(ok_note, "LiDAR tilt check: the level surfaces lie ") < 1.0);
}

TEST_CASE("input checks: LiDAR stamps late or early against the IMU are named", "[estimator]") {
  // Every scan's times (its span and each point's) shifted by 40 ms either way: deskewed with
  // the gyro, the scans fit their planes best with the shift undone, and the note says by
  // how much and which way (reading low by up to a third: the map carries part of it). The
  // stamps as simulated fit within 3 ms, without a warning.
  auto run = [](double shift_s) {
    SimSpec s = spec("park", 14, 8.0, 2000);
    s.tamper = [shift_s](estimator::InputChunk& in, std::int64_t) {
      if (!in.has_scan) return;
      in.scan.t_start += shift_s;
      in.scan.t_end += shift_s;
      for (auto& p : in.scan.points) p.t += shift_s;
    };
    return run_full(s);
  };
  auto shown_ms = [](const std::string& note) { return number_after(note, "LiDAR point times look "); };
  const estimator::RunRecord late = run(0.04), early = run(-0.04), ok = run(0.0);
  const std::string late_note = note_with(late, "LiDAR point times look");
  INFO(late_note);
  CHECK(late_note.find("ms late against the IMU") != std::string::npos);
  CHECK(shown_ms(late_note) > 26.0);
  CHECK(shown_ms(late_note) < 45.0);
  const std::string early_note = note_with(early, "LiDAR point times look");
  INFO(early_note);
  CHECK(early_note.find("ms early against the IMU") != std::string::npos);
  CHECK(shown_ms(early_note) > 26.0);
  CHECK(shown_ms(early_note) < 45.0);
  CHECK(notes_with(ok, "LiDAR point times look") == 0);
  const std::string ok_note = note_with(ok, "LiDAR time offset check: the scans fit the stamps (best shift ");
  INFO(ok_note);
  CHECK(std::abs(number_after(ok_note, "(best shift ")) < 3.0);
}

TEST_CASE("input checks: a LiDAR turned far from T_I_L is named by its moving fit", "[estimator]") {
  // The estimator's T_I_L turned 180 deg about x (a LiDAR mounted upside down, which the
  // tilt check takes for level floors and ceilings swapped) or 90 deg about z (a yaw the
  // vertical cannot see): at standstill the scans still fit the map seen from the same
  // pose, moving they fit it several times worse. The calibration as simulated does not.
  // Full-density scans: at 2000 points the standstill's own fit is too coarse to tell.
  auto run = [](const Eigen::Vector3d& axis, double deg) {
    SimSpec s = spec("park", 14, 8.0, 20000);
    s.calibration_edit = [axis, deg](sensors::Calibration& c) {
      c.T_I_L.R = c.T_I_L.R * Eigen::AngleAxisd(deg * M_PI / 180.0, axis).toRotationMatrix();
    };
    return run_full(s);
  };
  auto shown_ratio = [](const std::string& note) { return number_after(note, "the scans fit their map "); };
  const estimator::RunRecord flipped = run(Eigen::Vector3d::UnitX(), 180.0);
  const estimator::RunRecord turned = run(Eigen::Vector3d::UnitZ(), 90.0);
  const estimator::RunRecord ok = run(Eigen::Vector3d::UnitX(), 0.0);
  const std::string n_flipped = note_with(flipped, "worse than at the standstill");
  const std::string n_turned = note_with(turned, "worse than at the standstill");
  INFO(n_flipped << "\n" << n_turned);
  CHECK(shown_ratio(n_flipped) > 2.0);
  CHECK(shown_ratio(n_turned) > 2.0);
  CHECK(n_flipped.find("check T_I_L") != std::string::npos);
  CHECK(notes_with(ok, "worse than at the standstill") == 0);
}
