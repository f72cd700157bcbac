// The real ti_mmwave_rospkg recording (shared data, never copied into the repository), read
// with the preset config/ti_mmwave_demo.yaml, directly and rewritten as MCAP (into a
// temporary file, removed after). Skipped with a message when the file is absent.
#include <catch2/catch.hpp>

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>

#include "sensors/bag/bag_reader.hpp"
#include "sensors/bag/bag_writer.hpp"
#include "sensors/bag/storage.hpp"

#include <map>
#include <unistd.h>

using namespace trail::sensors;
using namespace trail::sensors::bag;
namespace fs = std::filesystem;

namespace {
const std::string kBag = std::string(TRAIL_SHARED_DIR) + "/data/real/ti_mmwave_rospkg_demo.bag";
const std::string kPreset = std::string(TRAIL_SOURCE_DIR) + "/config/ti_mmwave_demo.yaml";

// `path` read with the preset into *imu and *radar (*c: the preset's config).
void read_with_preset(const std::string& path, BagReader* r, std::vector<ImuSample>* imu,
                      std::vector<RadarFrame>* radar, BagConfig* c) {
  std::string err;
  if (!load_bag_config_yaml(kPreset, c, &err)) FAIL(err);
  if (!r->open(path, *c, &err)) FAIL(err);
  if (!r->read_all(imu, radar, nullptr, &err)) FAIL(err);
}
}  // namespace

TEST_CASE("real recording: ti_mmwave_rospkg demo bag reads completely and plausibly", "[bag][real]") {
  if (!fs::exists(kBag)) {
    WARN("SKIPPED: " << kBag << " not found");
    return;
  }
  BagConfig c;
  BagReader r;
  std::vector<ImuSample> imu;
  std::vector<RadarFrame> radar;
  read_with_preset(kBag, &r, &imu, &radar, &c);
  CHECK(r.format() == BagFormat::kRos1);
  std::string err;
  const BagStats& st = r.stats();
  for (const auto& line : st.summary()) UNSCOPED_INFO(line);

  // IMU: every message delivered, ADIS16448 rate (~204.8 Hz), no gaps, at rest at first.
  const std::int64_t imu_msgs = st.messages_per_topic.at(c.imu_topic);
  CHECK(imu_msgs > 8000);
  CHECK(std::int64_t(imu.size()) == imu_msgs);
  CHECK(st.imu_rate_hz() == Approx(204.8).margin(2.0).epsilon(0));
  double max_gap = 0;
  for (std::size_t i = 1; i < imu.size(); ++i) {
    REQUIRE(imu[i].t > imu[i - 1].t);
    max_gap = std::max(max_gap, imu[i].t - imu[i - 1].t);
  }
  CHECK(max_gap < 2.0 / 204.8);
  Eigen::Vector3d acc0 = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < 100; ++i) acc0 += imu[i].acc / 100.0;
  CHECK(acc0.norm() == Approx(9.81).margin(0.3).epsilon(0));

  // Radar: every cloud became a frame timed by a trigger, or is a counted skip; triggers
  // left over are counted.
  const std::int64_t radar_msgs = st.messages_per_topic.at(c.radar_topic);
  CHECK(radar_msgs > 400);
  std::int64_t radar_skips = 0;
  for (const auto& kv : st.skipped)
    if (kv.first.rfind("radar", 0) == 0) radar_skips += kv.second;
  CHECK(st.radar_frames + radar_skips == radar_msgs);
  CHECK(st.radar_frames_triggered == st.radar_frames);
  CHECK(st.triggers_unmatched == st.triggers - st.radar_frames_triggered);
  CHECK(st.radar_frames >= radar_msgs - 2);
  // First trigger (seq 109) stamp 1631895353.920825 s, plus radar_frame_ms / 2.
  REQUIRE(!radar.empty());
  CHECK(radar.front().t == Approx(1631895353.920825 + 0.00925).margin(1e-6).epsilon(0));
  for (std::size_t i = 1; i < radar.size(); ++i) {
    REQUIRE(radar[i].t > radar[i - 1].t);
    const double dt = radar[i].t - radar[i - 1].t;
    CHECK((dt > 0.05 && dt < 0.25));
  }
  // Same clock as the IMU (the bag's record clock is ~3.9 days away).
  CHECK(radar.front().t >= imu.front().t);
  CHECK(radar.back().t <= imu.back().t);
  std::int64_t detections = 0;
  for (const RadarFrame& f : radar)
    for (const RadarDetection& d : f.detections) {
      ++detections;
      REQUIRE(d.p_R.allFinite());
      REQUIRE(std::abs(d.doppler) < 20.0);
      REQUIRE(d.p_R.norm() < 100.0);
    }
  CHECK(detections == st.radar_detections);
  CHECK(detections > 10 * st.radar_frames);

  // Matching by header seq gives the same times as matching in bag order.
  BagConfig by_seq = c;
  by_seq.radar.trigger_match = TriggerMatch::kSeq;
  BagReader r2;
  if (!r2.open(kBag, by_seq, &err)) FAIL(err);
  std::vector<RadarFrame> radar2;
  if (!r2.read_all(nullptr, &radar2, nullptr, &err)) FAIL(err);
  REQUIRE(radar2.size() == radar.size());
  for (std::size_t i = 0; i < radar.size(); ++i) REQUIRE(radar2[i].t == radar[i].t);
}

namespace {
// Radar ego velocity of one frame in the radar frame: least squares over doppler_j =
// -l_j^T v_R (DESIGN.md section 3), refit on the detections within 0.2 m/s.
bool ego_velocity(const RadarFrame& f, Eigen::Vector3d* v_R) {
  if (f.detections.size() < 6) return false;
  for (int pass = 0; pass < 2; ++pass) {
    Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
    Eigen::Vector3d b = Eigen::Vector3d::Zero();
    int n = 0;
    for (const RadarDetection& d : f.detections) {
      const Eigen::Vector3d l = d.p_R.normalized();
      if (pass == 1 && std::abs(-l.dot(*v_R) - d.doppler) > 0.2) continue;
      A += l * l.transpose();
      b += -l * d.doppler;
      ++n;
    }
    if (n < 6 || std::abs(A.determinant()) < 1e-9) return pass == 1;
    *v_R = A.ldlt().solve(b);
  }
  return true;
}
}  // namespace

TEST_CASE("real recording: preset extrinsic and Doppler sign agree with the IMU", "[bag][real]") {
  if (!fs::exists(kBag)) {
    WARN("SKIPPED: " << kBag << " not found");
    return;
  }
  BagConfig c;
  BagReader r;
  std::vector<ImuSample> imu;
  std::vector<RadarFrame> radar;
  read_with_preset(kBag, &r, &imu, &radar, &c);
  // Motion starts at the first frame whose ego speed exceeds 0.2 m/s (the rig stands still
  // for ~13 s first); IMU strapdown from 0.5 s before, biases and gravity from the second
  // before that, is compared with R_I_R v_R over the next 1.5 s.
  std::vector<std::pair<double, Eigen::Vector3d>> ego;
  for (const RadarFrame& f : radar) {
    Eigen::Vector3d v;
    if (ego_velocity(f, &v)) ego.emplace_back(f.t, v);
  }
  std::size_t m0 = 0;
  while (m0 < ego.size() && ego[m0].second.norm() < 0.2) ++m0;
  REQUIRE(m0 < ego.size());
  const double t_s = ego[m0].first - 0.5;
  Eigen::Vector3d g0 = Eigen::Vector3d::Zero(), bg = Eigen::Vector3d::Zero();
  int n0 = 0;
  for (const ImuSample& s : imu)
    if (s.t > t_s - 1.0 && s.t < t_s) {
      g0 += s.acc;
      bg += s.gyro;
      ++n0;
    }
  REQUIRE(n0 > 100);
  g0 /= n0;
  bg /= n0;
  Eigen::Matrix3d R_W_I = Eigen::Matrix3d::Identity();
  Eigen::Vector3d v_W = Eigen::Vector3d::Zero();
  std::size_t k = 0;
  while (k + 1 < imu.size() && imu[k].t < t_s) ++k;
  double sq_ok = 0, sq_flipped = 0;
  int compared = 0;
  std::size_t m = 0;
  for (; k + 1 < imu.size() && imu[k].t < t_s + 1.5; ++k) {
    const double dt = imu[k + 1].t - imu[k].t;
    v_W += (R_W_I * imu[k].acc - g0) * dt;
    const Eigen::Vector3d w = (imu[k].gyro - bg) * dt;
    if (w.norm() > 0) R_W_I = R_W_I * Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
    while (m < ego.size() && ego[m].first <= imu[k + 1].t) {
      if (ego[m].first > t_s && ego[m].second.norm() > 0.1) {
        const Eigen::Vector3d v_I = R_W_I.transpose() * v_W;
        const Eigen::Vector3d pred = c.calibration.T_I_R.R * ego[m].second;
        sq_ok += (pred - v_I).squaredNorm();
        sq_flipped += (-pred - v_I).squaredNorm();
        ++compared;
      }
      ++m;
    }
  }
  REQUIRE(compared >= 8);
  const double rms = std::sqrt(sq_ok / compared), rms_flipped = std::sqrt(sq_flipped / compared);
  INFO("rms " << rms << " m/s, with the Doppler sign flipped " << rms_flipped << " m/s, "
              << compared << " frames");
  CHECK(rms < 0.25);
  CHECK(rms_flipped > 3 * rms);
}

TEST_CASE("real recording: rewritten as MCAP (zstd and lz4), it reads back identically", "[bag][real][mcap]") {
  if (!fs::exists(kBag)) {
    WARN("SKIPPED: " << kBag << " not found");
    return;
  }
  BagConfig c;
  BagReader direct;
  std::vector<ImuSample> imu;
  std::vector<RadarFrame> radar;
  read_with_preset(kBag, &direct, &imu, &radar, &c);
  std::string err;

  // Every message of the bag, bytes and record times as stored, into MCAP files.
  auto ros1 = open_ros1_storage(kBag, &err);
  if (!ros1) FAIL(err);
  std::vector<std::string> all;
  std::map<std::string, std::string> type_of;
  for (const TopicInfo& t : ros1->topics()) {
    all.push_back(t.name);
    type_of[t.name] = t.type;
  }
  for (McapCompression comp : {McapCompression::kZstd, McapCompression::kLz4}) {
    const std::string path = "real_rewritten." + std::to_string(int(comp)) + "." + std::to_string(::getpid()) + ".mcap";
    {
      auto w = BagWriter::create_mcap(path, Encoding::kRos1, comp, &err);
      if (!w) FAIL(err);
      std::vector<std::uint8_t> bytes;
      const bool ok = ros1->for_each(all, [&](const RawMessage& m) {
        bytes.assign(m.data, m.data + m.size);
        return w->write(*m.topic, type_of.at(*m.topic), m.bag_time_ns, bytes, &err);
      }, &err);
      if (!ok || !w->close(&err)) FAIL(err);
    }
    BagReader r;
    std::vector<ImuSample> imu2;
    std::vector<RadarFrame> radar2;
    read_with_preset(path, &r, &imu2, &radar2, &c);
    CHECK(r.format() == BagFormat::kMcap);
    CHECK(r.message_count() == direct.message_count());
    fs::remove(path);
    CHECK(r.stats().summary() == direct.stats().summary());
    REQUIRE(imu2.size() == imu.size());
    for (std::size_t i = 0; i < imu.size(); ++i) {
      REQUIRE(imu2[i].t == imu[i].t);
      REQUIRE(imu2[i].gyro == imu[i].gyro);
      REQUIRE(imu2[i].acc == imu[i].acc);
    }
    REQUIRE(radar2.size() == radar.size());
    for (std::size_t i = 0; i < radar.size(); ++i) {
      REQUIRE(radar2[i].t == radar[i].t);
      REQUIRE(radar2[i].detections.size() == radar[i].detections.size());
      for (std::size_t j = 0; j < radar[i].detections.size(); ++j) {
        REQUIRE(radar2[i].detections[j].p_R == radar[i].detections[j].p_R);
        REQUIRE(radar2[i].detections[j].doppler == radar[i].detections[j].doppler);
      }
    }
  }
}
