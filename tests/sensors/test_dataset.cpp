// Dataset reader/writer round trip and a corpus of broken files (generated here).
#include <catch2/catch.hpp>

#include <Eigen/Geometry>
#include <filesystem>
#include <fstream>

#include "sensors/dataset.hpp"
#include "sensors/scene.hpp"
#include "sensors/simulator.hpp"

using namespace trail::sensors;
namespace fs = std::filesystem;

namespace {
void put(const fs::path& p, const std::string& text) {
  std::ofstream out(p, std::ios::binary);
  out << text;
}
std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}
bool contains(const std::string& s, const std::string& what) { return s.find(what) != std::string::npos; }

// Writes a short simulated sequence; returns the simulator's chunks for comparison.
std::vector<SimChunk> make_dataset(const std::string& dir, Calibration* calib) {
  fs::remove_all(dir);
  Scene scene;
  std::string err;
  REQUIRE(load_scene_preset("corridor_loop", &scene, &err));
  SimOptions o;
  o.duration_s = 1.5;
  o.lidar_points_per_scan = 400;
  Simulator sim(scene, o);
  DatasetWriter w;
  REQUIRE(w.open(dir, &err));
  std::vector<SimChunk> chunks;
  SimChunk c;
  while (sim.next(&c)) {
    REQUIRE(w.add_imu(c.imu, &err));
    REQUIRE(w.add_radar(c.radar, &err));
    REQUIRE(w.add_scan(c.scan, &err));
    chunks.push_back(c);
  }
  REQUIRE(w.write_ground_truth(sim.ground_truth(200), &err));
  DatasetMeta m;
  m.sequence = "corridor_loop";
  m.calibration = sim.calibration();
  m.gt_rate_hz = 200;
  REQUIRE(w.close(m, &err));
  *calib = sim.calibration();
  return chunks;
}
}  // namespace

TEST_CASE("dataset round trip: what is written is read back", "[dataset]") {
  Calibration calib;
  const auto chunks = make_dataset("ds_roundtrip", &calib);
  DatasetReader r;
  std::string err;
  REQUIRE(r.open("ds_roundtrip", &err));
  const Calibration& c = r.meta().calibration;
  CHECK(r.meta().sequence == "corridor_loop");
  CHECK(c.gravity == calib.gravity);
  CHECK(c.imu_rate_hz == calib.imu_rate_hz);
  CHECK(c.radar_frame_ms == calib.radar_frame_ms);
  CHECK(c.T_I_R.R.isApprox(calib.T_I_R.R, 1e-15));
  CHECK(c.T_I_R.t.isApprox(calib.T_I_R.t, 1e-15));
  CHECK(c.T_I_L.t.isApprox(calib.T_I_L.t, 1e-15));
  CHECK(c.imu_noise.accel_bias_rw == calib.imu_noise.accel_bias_rw);
  CHECK(r.meta().gt_rate_hz == 200);
  REQUIRE(r.num_scans() == static_cast<std::int64_t>(chunks.size()));
  size_t imu_i = 0, radar_i = 0;
  for (size_t k = 0; k < chunks.size(); ++k) {
    for (const auto& s : chunks[k].imu) {
      REQUIRE(imu_i < r.imu().size());
      const ImuSample& q = r.imu()[imu_i++];
      REQUIRE(q.t == Approx(s.t).margin(1e-9));
      REQUIRE((q.gyro - s.gyro).norm() < 1e-9);
      REQUIRE((q.acc - s.acc).norm() < 1e-8);
    }
    for (const auto& f : chunks[k].radar) {
      if (f.detections.empty()) continue;
      REQUIRE(radar_i < r.radar().size());
      const RadarFrame& g = r.radar()[radar_i++];
      REQUIRE(g.id == f.id);
      REQUIRE(g.t == Approx(f.t).margin(1e-9));
      REQUIRE(g.detections.size() == f.detections.size());
      for (size_t j = 0; j < f.detections.size(); ++j) {
        REQUIRE((g.detections[j].p_R - f.detections[j].p_R).norm() < 2e-6);
        REQUIRE(g.detections[j].doppler == Approx(f.detections[j].doppler).margin(1e-6));
      }
    }
    LidarScan scan;
    REQUIRE(r.read_scan(static_cast<std::int64_t>(k), &scan, &err));
    REQUIRE(scan.id == chunks[k].scan.id);
    REQUIRE(scan.t_start == Approx(chunks[k].scan.t_start).margin(1e-9));
    REQUIRE(scan.points.size() == chunks[k].scan.points.size());
    for (size_t j = 0; j < scan.points.size(); ++j) {
      REQUIRE(scan.points[j].p_L == chunks[k].scan.points[j].p_L);  // binary: exact
      REQUIRE(scan.points[j].t == chunks[k].scan.points[j].t);
    }
  }
  CHECK(imu_i == r.imu().size());
  CHECK(radar_i == r.radar().size());
  REQUIRE(r.has_ground_truth());
  CHECK(r.ground_truth().size() == 301);
  fs::remove_all("ds_roundtrip");
}

TEST_CASE("meta.yaml's radar_time_offset_s is read back and taken off the radar frame times", "[dataset]") {
  Calibration calib;
  make_dataset("ds_radar_offset", &calib);
  DatasetReader plain;
  std::string err;
  REQUIRE(plain.open("ds_radar_offset", &err));
  CHECK(plain.meta().calibration.radar_time_offset_s == 0.0);
  CHECK_FALSE(contains(slurp("ds_radar_offset/meta.yaml"), "radar_time_offset_s"));  // written only when set
  // The same data with the radar's stamps declared 40 ms late.
  DatasetMeta m = plain.meta();
  m.calibration.radar_time_offset_s = 0.04;
  REQUIRE(write_meta("ds_radar_offset/meta.yaml", m, &err));
  DatasetReader late;
  REQUIRE(late.open("ds_radar_offset", &err));
  CHECK(late.meta().calibration.radar_time_offset_s == 0.04);
  REQUIRE(late.radar().size() == plain.radar().size());
  REQUIRE(!late.radar().empty());
  for (std::size_t i = 0; i < late.radar().size(); ++i)
    REQUIRE(late.radar()[i].t == Approx(plain.radar()[i].t - 0.04).margin(1e-12));
  CHECK(late.imu().front().t == plain.imu().front().t);  // the other streams as stored
  std::string text = slurp("ds_radar_offset/meta.yaml");
  const std::size_t at = text.find("radar_time_offset_s:");
  REQUIRE(at != std::string::npos);
  text.replace(at, text.find('\n', at) - at, "radar_time_offset_s: .nan");
  put("ds_radar_offset/meta.yaml", text);
  DatasetReader bad;
  CHECK_FALSE(bad.open("ds_radar_offset", &err));
  CHECK(contains(err, "radar_time_offset_s"));
  fs::remove_all("ds_radar_offset");
}

TEST_CASE("meta.yaml's lidar_time_offset_s is read back and taken off the scans' times", "[dataset]") {
  Calibration calib;
  make_dataset("ds_lidar_offset", &calib);
  DatasetReader plain;
  std::string err;
  REQUIRE(plain.open("ds_lidar_offset", &err));
  CHECK(plain.meta().calibration.lidar_time_offset_s == 0.0);
  CHECK_FALSE(contains(slurp("ds_lidar_offset/meta.yaml"), "lidar_time_offset_s"));  // written only when set
  REQUIRE(plain.num_scans() > 0);
  LidarScan a, b;
  REQUIRE(plain.read_scan(0, &a, &err));
  REQUIRE(!a.points.empty());
  // The same data with the LiDAR's stamps declared 30 ms late.
  DatasetMeta m = plain.meta();
  m.calibration.lidar_time_offset_s = 0.03;
  REQUIRE(write_meta("ds_lidar_offset/meta.yaml", m, &err));
  DatasetReader late;
  REQUIRE(late.open("ds_lidar_offset", &err));
  CHECK(late.meta().calibration.lidar_time_offset_s == 0.03);
  REQUIRE(late.read_scan(0, &b, &err));
  REQUIRE(b.points.size() == a.points.size());
  CHECK(b.t_start == Approx(a.t_start - 0.03).margin(1e-12).epsilon(0));
  CHECK(b.t_end == Approx(a.t_end - 0.03).margin(1e-12).epsilon(0));
  for (std::size_t i = 0; i < a.points.size(); ++i) REQUIRE(b.points[i].t == Approx(a.points[i].t - 0.03).margin(1e-12).epsilon(0));
  CHECK(late.imu().front().t == plain.imu().front().t);  // the other streams as stored
  CHECK(late.radar().front().t == plain.radar().front().t);
  fs::remove_all("ds_lidar_offset");
}

TEST_CASE("meta.yaml with a calibration the estimator cannot use is refused, naming the field", "[dataset]") {
  // A zero noise density gives an infinite weight (a zero gyro_bias_rw failed every
  // marginalisation of a run, with no word on why); an offset of NaN or a non-positive rate
  // cannot be used either.
  const std::vector<std::pair<std::string, std::string>> edits = {
      {"  gyro_bias_rw:", "  gyro_bias_rw: 0"},
      {"  doppler_sigma:", "  doppler_sigma: -0.05"},
      {"radar_frame_ms:", "radar_frame_ms: -1"},
      {"rates:", "rates: {imu_hz: 200, lidar_hz: 0, radar_hz: 10}"}};
  const std::vector<std::string> named = {"gyro_bias_rw", "doppler_sigma", "radar_frame_ms", "lidar_hz"};
  for (std::size_t e = 0; e < edits.size(); ++e) {
    INFO(edits[e].second);
    Calibration calib;
    make_dataset("ds_bad_calib", &calib);
    std::string text = slurp("ds_bad_calib/meta.yaml");
    const std::size_t at = text.find(edits[e].first);
    REQUIRE(at != std::string::npos);
    text.replace(at, text.find('\n', at) - at, edits[e].second);
    put("ds_bad_calib/meta.yaml", text);
    DatasetReader r;
    std::string err;
    CHECK_FALSE(r.open("ds_bad_calib", &err));
    INFO(err);
    CHECK(contains(err, "meta.yaml"));
    CHECK(contains(err, named[e]));
    fs::remove_all("ds_bad_calib");
  }
}

TEST_CASE("TUM round trip", "[dataset]") {
  std::vector<StampedPose> poses(3);
  for (int i = 0; i < 3; ++i) {
    poses[i].t = 0.1 * i;
    poses[i].T_W_I.R = Eigen::AngleAxisd(0.3 * i, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
    poses[i].T_W_I.t = Eigen::Vector3d(i, -2.0 * i, 0.5);
  }
  std::string err;
  REQUIRE(write_tum("rt.tum", poses, &err));
  std::vector<StampedPose> back;
  REQUIRE(read_tum("rt.tum", &back, &err));
  REQUIRE(back.size() == 3);
  for (int i = 0; i < 3; ++i) {
    CHECK(back[i].t == Approx(poses[i].t));
    CHECK(back[i].T_W_I.R.isApprox(poses[i].T_W_I.R, 1e-9));
    CHECK(back[i].T_W_I.t.isApprox(poses[i].T_W_I.t, 1e-9));
  }
  fs::remove("rt.tum");
}

TEST_CASE("broken files give errors naming the file and the line or byte", "[dataset]") {
  Calibration calib;
  make_dataset("ds_good", &calib);
  const std::string imu_hdr = "t,gx,gy,gz,ax,ay,az\n";
  struct Case {
    const char* name;
    std::string file;     // relative to the dataset
    std::string content;  // replaces the file ("" = delete it)
    std::string expect;   // substring of the error
  };
  const std::string ply_good = slurp("ds_good/lidar/000003.ply");
  std::string ply_nan = ply_good;
  {
    const size_t body = ply_nan.find("end_header\n") + 11;
    const float nan = std::numeric_limits<float>::quiet_NaN();
    std::memcpy(&ply_nan[body + 24 * 2 + 4], &nan, 4);
  }
  std::string ply_bad_prop = ply_good;
  ply_bad_prop.replace(ply_bad_prop.find("property double t"), 17, "property float  t");
  const std::vector<Case> cases = {
      {"missing imu", "imu.csv", "", "imu.csv: cannot open"},
      {"missing meta", "meta.yaml", "", "meta.yaml: missing file"},
      {"bad imu header", "imu.csv", "time,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,9.8\n", "imu.csv:1: bad header"},
      {"non-numeric", "imu.csv", imu_hdr + "0,0,0,0,0,0,9.8\n0.005,0,abc,0,0,0,9.8\n", "imu.csv:3: column 3: non-numeric"},
      {"nan", "imu.csv", imu_hdr + "0,0,0,0,0,0,9.8\n0.005,0,0,nan,0,0,9.8\n", "imu.csv:3: column 4: non-finite"},
      {"field count", "imu.csv", imu_hdr + "0,0,0,0,0,0\n", "imu.csv:2: expected 7 fields"},
      {"imu backwards", "imu.csv", imu_hdr + "0.01,0,0,0,0,0,9.8\n0.005,0,0,0,0,0,9.8\n", "imu.csv:3: time"},
      {"radar backwards", "radar.csv",
       "frame,t,x,y,z,doppler,power\n1,0.1,1,0,0,0,10\n2,0.05,1,0,0,0,10\n", "radar.csv:3: frame 2"},
      {"radar time in frame", "radar.csv",
       "frame,t,x,y,z,doppler,power\n1,0.1,1,0,0,0,10\n1,0.2,1,0,0,0,10\n", "radar.csv:3: time differs"},
      {"truncated ply", "lidar/000003.ply", ply_good.substr(0, ply_good.size() - 30), "000003.ply: truncated at byte"},
      {"ply nan", "lidar/000003.ply", ply_nan, "000003.ply: byte"},
      {"ply property", "lidar/000003.ply", ply_bad_prop, "000003.ply: bad vertex properties"},
      {"ply magic", "lidar/000003.ply", "PLY\n", "000003.ply: byte 0: not a PLY"},
      {"missing scan", "lidar/000002.ply", "", "000002.ply: missing file"},
      {"tum fields", "groundtruth.tum", "0 1 2 3 0 0 0\n", "groundtruth.tum:1: expected 8 fields"},
      {"tum backwards", "groundtruth.tum", "0.1 0 0 0 0 0 0 1\n0.05 0 0 0 0 0 0 1\n", "groundtruth.tum:2: time"},
      {"meta key", "meta.yaml", "sequence: x\ngravity: 9.81\nradar_frame_ms: 18.5\n", "meta.yaml: missing key 'rates'"},
      {"meta number", "meta.yaml", slurp("ds_good/meta.yaml").replace(slurp("ds_good/meta.yaml").find("gravity: "), 9, "gravity: g"),
       "meta.yaml: line 3: 'gravity' must be a number"},
  };
  for (const Case& c : cases) {
    INFO(c.name);
    fs::remove_all("ds_bad");
    fs::copy("ds_good", "ds_bad", fs::copy_options::recursive);
    if (c.content.empty()) fs::remove(fs::path("ds_bad") / c.file);
    else put(fs::path("ds_bad") / c.file, c.content);
    DatasetReader r;
    std::string err;
    bool ok = r.open("ds_bad", &err);
    if (ok && c.file.rfind("lidar/", 0) == 0) {
      LidarScan s;
      ok = r.read_scan(3, &s, &err);
    }
    CHECK_FALSE(ok);
    INFO("error: " << err);
    CHECK(contains(err, c.expect));
  }
  fs::remove_all("ds_bad");
  fs::remove_all("ds_good");
}
