// The real ti_mmwave_rospkg recording in `rio` mode (issue 7, radar-inertial mode), through
// the command line a user runs:
//   trail_odom run ti_mmwave_rospkg_demo.bag --config config/ti_mmwave_demo.yaml --mode rio
// Every radar frame the bag reader delivers is accounted for in summary.json, no window
// fails, the standing-still start and end come out as near-zero velocity, and
// diagnostics.csv and trajectory.tum are written. The recording is shared data, never in the
// repository: without it the test exits with kSkip (ctest SKIP_RETURN_CODE) and says why.
#define CATCH_CONFIG_RUNNER
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <cctype>
#include <sstream>
#include <string>
#include <vector>

#include "sensors/bag/bag_reader.hpp"

namespace fs = std::filesystem;

namespace {

constexpr int kSkip = 77;
const std::string kBag = std::string(TRAIL_SHARED_DIR) + "/data/real/ti_mmwave_rospkg_demo.bag";
const std::string kPreset = std::string(TRAIL_SOURCE_DIR) + "/config/ti_mmwave_demo.yaml";
const std::string kOut = std::string(TRAIL_TEST_OUT_DIR) + "/real_rio";

std::string read_text(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

/// The integer value of "key": N in summary.json (-1 if absent).
long long json_int(const std::string& js, const std::string& key) {
  // A plain scan (std::regex trips GCC 12's maybe-uninitialized under the sanitizer build).
  const std::string quoted = "\"" + key + "\"";
  std::size_t at = js.find(quoted);
  if (at == std::string::npos) return -1;
  at = js.find_first_not_of(" \t\n", at + quoted.size());
  if (at == std::string::npos || js[at] != ':') return -1;
  at = js.find_first_not_of(" \t\n", at + 1);
  if (at == std::string::npos) return -1;
  std::size_t end = at;
  if (end < js.size() && js[end] == '-') ++end;
  while (end < js.size() && std::isdigit(static_cast<unsigned char>(js[end]))) ++end;
  if (end == at || (end == at + 1 && js[at] == '-')) return -1;
  return std::stoll(js.substr(at, end - at));
}

std::vector<std::string> split(const std::string& line, char sep) {
  std::vector<std::string> out;
  std::string cell;
  std::istringstream is(line);
  while (std::getline(is, cell, sep)) out.push_back(cell);
  return out;
}

struct Row {
  double t = 0;      ///< from trajectory.tum (diagnostics.csv prints t with 9 digits only)
  double speed = 0;  ///< |v_W| from diagnostics.csv [m/s]
};

}  // namespace

TEST_CASE("real recording: ti_mmwave_rospkg demo bag in rio mode", "[odometry][real][rio]") {
  // What the reader delivers: the reference count of radar frames.
  trail::sensors::bag::BagConfig config;
  std::string err;
  REQUIRE(trail::sensors::bag::load_bag_config_yaml(kPreset, &config, &err));
  trail::sensors::bag::BagReader reader;
  REQUIRE(reader.open(kBag, config, &err));
  std::vector<trail::sensors::ImuSample> imu;
  std::vector<trail::sensors::RadarFrame> radar;
  REQUIRE(reader.read_all(&imu, &radar, nullptr, &err));
  const long long frames_delivered = static_cast<long long>(radar.size());
  REQUIRE(frames_delivered > 400);

  fs::remove_all(kOut);
  fs::create_directories(kOut);
  const std::string cmd = "'" + std::string(TRAIL_ODOM_BIN) + "' run '" + kBag + "' --config '" +
                          kPreset + "' --mode rio --quiet --out '" + kOut + "' > '" + kOut +
                          "/stdout.txt' 2> '" + kOut + "/stderr.txt'";
  const int rc = std::system(cmd.c_str());
  INFO("command: " << cmd << "\nstderr:\n" << read_text(kOut + "/stderr.txt"));
  REQUIRE(rc == 0);
  for (const char* f : {"summary.json", "diagnostics.csv", "trajectory.tum"})
    REQUIRE(fs::exists(kOut + "/" + f));

  // Every radar frame accounted for.
  const std::string js = read_text(kOut + "/summary.json");
  INFO("summary.json:\n" << js);
  const long long used = json_int(js, "radar_frames_used"), unused = json_int(js, "radar_frames_unused"),
                  late = json_int(js, "radar_frames_dropped_late"),
                  rejected = json_int(js, "radar_rejected");
  REQUIRE(used >= 0);
  REQUIRE(unused >= 0);
  REQUIRE(late >= 0);
  REQUIRE(rejected >= 0);
  CHECK(used + unused + late + rejected == frames_delivered);
  CHECK(used >= frames_delivered - 20);  // start-up and the tail are a second at most
  CHECK(json_int(js, "scans_failed") == 0);
  CHECK(json_int(js, "imu_rejected") == 0);
  // The preset's radar timing and yaw are right: those checks find nothing to warn of
  // (measured: best shift -1.0 ms).
  CHECK(js.find("radar time offset check: the Doppler fits the stamps") != std::string::npos);
  CHECK(js.find("radar stamps look") == std::string::npos);
  CHECK(js.find("ego-velocity points") == std::string::npos);
  // Its pitch is not (the published radar pitch: the trajectory ends 3.09 m above its start
  // over a 24 m loop; T_I_R turned +8.7 deg about the IMU's y levels it): the radar's velocity
  // lies across its boresight plane from the IMU's, which elevation noise cannot do.
  CHECK(js.find("T_I_R's pitch looks off") != std::string::npos);
  CHECK(js.find("T_I_R's yaw fits") == std::string::npos);  // the ok note gives way to the warning
  CHECK(json_int(js, "scans_unfit") == 0);

  // One trajectory pose per window with a pose; the diagnostics have one row more per
  // start-up window without one (none here), plus the header.
  std::vector<double> tum_t;
  {
    std::ifstream f(kOut + "/trajectory.tum");
    std::string line;
    while (std::getline(f, line)) {
      if (line.empty() || line[0] == '#') continue;
      const auto c = split(line, ' ');
      REQUIRE(c.size() == 8);
      tum_t.push_back(std::stod(c[0]));
    }
  }
  std::vector<Row> rows;
  {
    std::ifstream f(kOut + "/diagnostics.csv");
    std::string line;
    REQUIRE(std::getline(f, line));
    const auto head = split(line, ',');
    std::map<std::string, std::size_t> col;
    for (std::size_t i = 0; i < head.size(); ++i) col[head[i]] = i;
    for (const char* k : {"status", "vx", "vy", "vz"}) REQUIRE(col.count(k));
    while (std::getline(f, line)) {
      const auto c = split(line, ',');
      REQUIRE(c.size() > col["vz"]);
      INFO("row " << rows.size() << ": " << line);
      CHECK(c[col["status"]] != "failed");
      const double vx = std::stod(c[col["vx"]]), vy = std::stod(c[col["vy"]]),
                   vz = std::stod(c[col["vz"]]);
      Row r;
      r.speed = std::sqrt(vx * vx + vy * vy + vz * vz);
      rows.push_back(r);
    }
  }
  REQUIRE(rows.size() == tum_t.size());
  REQUIRE(rows.size() > 300);  // ~40 s in 0.1 s windows
  for (std::size_t i = 0; i < rows.size(); ++i) rows[i].t = tum_t[i];
  const double t0 = rows.front().t, t1 = rows.back().t;
  CHECK(t1 - t0 > 35.0);

  // The recording stands still for ~12 s at the start (the estimate's own motion onset is
  // at ~12.6 s) and ~5 s at the end; the first 10 s and the last 2 s of the trajectory must
  // come out still, and the walk in between must not.
  double max_start = 0, max_end = 0, max_mid = 0;
  for (const auto& r : rows) {
    if (r.t - t0 <= 10.0) max_start = std::max(max_start, r.speed);
    if (t1 - r.t <= 2.0) max_end = std::max(max_end, r.speed);
    max_mid = std::max(max_mid, r.speed);
  }
  INFO("max speed: first 10 s " << max_start << ", last 2 s " << max_end << ", overall "
                                << max_mid << " m/s");
  CHECK(max_start < 0.1);
  CHECK(max_end < 0.1);
  CHECK(max_mid > 0.8);
}

int main(int argc, char** argv) {
  if (!fs::exists(kBag)) {
    std::printf("SKIPPED: %s not found (the real recording is shared data, not in the "
                "repository)\n",
                kBag.c_str());
    return kSkip;
  }
  return Catch::Session().run(argc, argv);
}
