#pragma once
// Shared by the BagReader tests (test_bag_reader.cpp, test_bag_input.cpp): a base config, IMU
// filler, reading a whole bag with its deliveries in order.
#include <catch2/catch.hpp>

#include <string>
#include <vector>

#include "sensors/bag/bag_reader.hpp"
#include "sensors_bag/bag_fixture.hpp"

// Times here are absolute (~1.6e9 s): every Approx on them sets epsilon(0), as Catch's
// default relative tolerance (1.2e-5) would accept errors of hours. A double resolves
// 2.4e-7 s at that magnitude, so margins are 1e-6 s.

// REQUIRE for a call that reports through the local `err`, showing the message on failure.
#define REQUIRE_OK(expr) \
  do {                   \
    if (!(expr)) FAIL(err); \
  } while (0)

namespace trail::sensors::bag::testing {

inline bool contains(const std::string& s, const std::string& what) { return s.find(what) != std::string::npos; }

inline BagConfig base_config() {
  BagConfig c;
  c.imu_topic = "/imu";
  c.radar_topic = "/radar";
  c.calibration.radar_frame_ms = 18.5;
  return c;
}

// 1 s of 200 Hz IMU, recorded in step with its stamps.
inline void write_imu(FixtureBag* b, double t_begin, double t_end) {
  for (double t = t_begin; t < t_end - 1e-9; t += 0.005)
    b->imu(t, Eigen::Vector3d(0.01, -0.02, 0.03), Eigen::Vector3d(0.1, 0.2, 9.8), t + 0.001);
}

inline const std::vector<Det> kDets = {{1.0, 0.5, -0.25, -0.75, 12.5}, {4.0, -2.0, 1.0, 0.5, 20.0},
                                {10.0, 3.0, 0.0, 0.0, 7.25}};

struct Delivery {
  double t;
  int kind;  // 0 imu, 1 scan, 2 radar
};

inline bool read_everything(BagReader* r, std::vector<ImuSample>* imu, std::vector<RadarFrame>* radar,
                     std::vector<LidarScan>* scans, std::vector<Delivery>* order, std::string* err) {
  BagSink sink;
  sink.on_imu = [&](const ImuSample& s, std::string*) {
    imu->push_back(s);
    order->push_back({s.t, 0});
    return true;
  };
  sink.on_radar = [&](RadarFrame&& f, std::string*) {
    order->push_back({f.t, 2});
    radar->push_back(std::move(f));
    return true;
  };
  sink.on_scan = [&](LidarScan&& s, std::string*) {
    order->push_back({s.t_end, 1});
    scans->push_back(std::move(s));
    return true;
  };
  return r->read(sink, err);
}

inline void check_time_order(const std::vector<Delivery>& order) {
  for (std::size_t i = 1; i < order.size(); ++i) {
    INFO("delivery " << i);
    REQUIRE(order[i].t >= order[i - 1].t);
    if (order[i].t == order[i - 1].t) REQUIRE(order[i].kind >= order[i - 1].kind);
  }
}

// What a bag delivered.
struct BagContents {
  std::vector<ImuSample> imu;
  std::vector<RadarFrame> radar;
  std::vector<LidarScan> scans;
};

// Opens `path` with c and reads it through *r (whose stats() the caller may check), its
// deliveries required in time order.
inline BagContents read_in_order(BagReader* r, const std::string& path, const BagConfig& c) {
  std::string err;
  REQUIRE_OK(r->open(path, c, &err));
  BagContents out;
  std::vector<Delivery> order;
  REQUIRE_OK(read_everything(r, &out.imu, &out.radar, &out.scans, &order, &err));
  check_time_order(order);
  return out;
}

// The scans of read_in_order.
inline std::vector<LidarScan> read_scans(BagReader* r, const std::string& path, const BagConfig& c) {
  return read_in_order(r, path, c).scans;
}

}  // namespace trail::sensors::bag::testing
