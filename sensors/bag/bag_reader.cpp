#include "sensors/bag/bag_reader.hpp"

#include <unistd.h>
#include <yaml-cpp/yaml.h>
#include <zstd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <tuple>
#include <variant>

namespace trail::sensors::bag {

namespace fs = std::filesystem;

namespace {

bool fail(std::string* error, const std::string& msg) {
  if (error) *error = msg;
  return false;
}

std::string fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), f, v);
  return buf;
}

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

std::string first_bytes(const std::string& path, std::size_t n) {
  std::ifstream in(path, std::ios::binary);
  std::string s(n, '\0');
  in.read(&s[0], std::streamsize(n));
  s.resize(std::size_t(in.gcount()));
  return s;
}

const char kMcapMagic[] = "\x89MCAP";

// Decompresses a whole-file zstd stream (rosbag2 compression_mode: file) into `out`.
bool unzstd_file(const std::string& in_path, const std::string& out_path, std::string* error) {
  std::ifstream in(in_path, std::ios::binary);
  std::ofstream out(out_path, std::ios::binary | std::ios::trunc);
  if (!in || !out) {
    *error = (in ? out_path + ": cannot create" : in_path + ": cannot open");
    return false;
  }
  ZSTD_DStream* ds = ZSTD_createDStream();
  if (!ds) {
    *error = in_path + ": zstd: cannot create a decompression stream";
    return false;
  }
  std::vector<char> ibuf(ZSTD_DStreamInSize()), obuf(ZSTD_DStreamOutSize());
  std::size_t last = 0;
  bool ok = true;
  while (ok && in) {
    in.read(ibuf.data(), std::streamsize(ibuf.size()));
    ZSTD_inBuffer input{ibuf.data(), std::size_t(in.gcount()), 0};
    while (ok && input.pos < input.size) {
      ZSTD_outBuffer output{obuf.data(), obuf.size(), 0};
      last = ZSTD_decompressStream(ds, &output, &input);
      if (ZSTD_isError(last)) {
        *error = in_path + ": zstd: " + ZSTD_getErrorName(last);
        ok = false;
      }
      out.write(obuf.data(), std::streamsize(output.pos));
    }
  }
  ZSTD_freeDStream(ds);
  if (ok && last != 0) {
    *error = in_path + ": zstd stream ends inside a frame (truncated)";
    ok = false;
  }
  if (ok && !out) {
    *error = out_path + ": write failed (disk full?)";
    ok = false;
  }
  return ok;
}

}  // namespace

// --------------------------------------------------------------------------- formats

BagFormat detect_bag_format(const std::string& path, std::vector<std::string>* files,
                            std::string* detail) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) {
    const fs::path meta = fs::path(path) / "metadata.yaml";
    if (!fs::exists(meta)) {
      *detail = "a directory without metadata.yaml (not a ROS 2 bag)";
      return BagFormat::kUnknown;
    }
    std::vector<std::string> listed;
    std::string storage;
    try {
      const YAML::Node info = YAML::LoadFile(meta.string())["rosbag2_bagfile_information"];
      if (info && info["storage_identifier"]) storage = info["storage_identifier"].as<std::string>();
      if (info && info["relative_file_paths"])
        for (const auto& f : info["relative_file_paths"]) listed.push_back(f.as<std::string>());
    } catch (const std::exception& e) {
      *detail = meta.string() + ": " + e.what();
      return BagFormat::kUnknown;
    }
    if (listed.empty()) {
      for (const auto& e : fs::directory_iterator(path, ec))
        if (ends_with(e.path().string(), ".db3") || ends_with(e.path().string(), ".mcap"))
          listed.push_back(e.path().filename().string());
      std::sort(listed.begin(), listed.end());
    }
    for (const auto& f : listed)
      if (ends_with(f, ".mcap")) storage = "mcap";
    const bool mcap = storage == "mcap";
    const char* ext = mcap ? ".mcap" : ".db3";
    files->clear();
    for (const auto& f : listed) {
      const fs::path p = fs::path(path) / f;
      if (!fs::exists(p)) {
        *detail = "metadata.yaml lists " + f + ", which does not exist";
        return BagFormat::kUnknown;
      }
      // rosbag2's compression_mode file: each file zstd-compressed whole (BagReader::open
      // decompresses it to a temporary file).
      if (ends_with(f, ".lz4")) {
        *detail = "metadata.yaml lists " + f + ", lz4-compressed as a whole file: decompress it first (lz4 -d)";
        return BagFormat::kUnknown;
      }
      const std::string plain = ends_with(f, ".zstd") ? f.substr(0, f.size() - 5) : f;
      if (!ends_with(plain, ext)) {
        *detail = "metadata.yaml lists " + f + " in a bag of " + (mcap ? "MCAP" : "sqlite3") + " storage";
        return BagFormat::kUnknown;
      }
      files->push_back(p.string());
    }
    if (files->empty()) {
      *detail = std::string("a ROS 2 bag directory without ") + ext + " files";
      return BagFormat::kUnknown;
    }
    *detail = "ROS 2 bag directory, " + std::to_string(files->size()) + " " + ext + " file(s)";
    for (const auto& f : *files)
      if (ends_with(f, ".zstd")) *detail += ", zstd-compressed whole";
    return mcap ? BagFormat::kMcap : BagFormat::kRos2Sqlite;
  }
  if (!fs::is_regular_file(path, ec)) {
    *detail = "no such file or directory";
    return BagFormat::kUnknown;
  }
  const std::string head = first_bytes(path, 16);
  if (head.compare(0, 13, "#ROSBAG V2.0\n") == 0) {
    *detail = "ROS 1 bag (V2.0)";
    return BagFormat::kRos1;
  }
  if (head.compare(0, 8, "#ROSBAG ") == 0) {
    *detail = "ROS 1 bag of an unsupported version (" + head.substr(0, 12) + ")";
    return BagFormat::kUnknown;
  }
  if (head.size() == 16 && std::memcmp(head.data(), "SQLite format 3\0", 16) == 0) {
    *files = {path};
    *detail = "ROS 2 sqlite3 bag file";
    return BagFormat::kRos2Sqlite;
  }
  if (head.compare(0, 5, kMcapMagic) == 0) {
    *files = {path};
    *detail = "MCAP file";
    return BagFormat::kMcap;
  }
  *detail = head.empty() ? "an empty file" : "not a ROS bag (unknown magic bytes)";
  return BagFormat::kUnknown;
}

bool looks_like_bag(const std::string& path) {
  std::vector<std::string> files;
  std::string detail;
  if (detect_bag_format(path, &files, &detail) != BagFormat::kUnknown) return true;
  std::error_code ec;
  if (fs::is_directory(path, ec)) return fs::exists(fs::path(path) / "metadata.yaml");
  return ends_with(path, ".bag") || ends_with(path, ".db3") || ends_with(path, ".mcap") ||
         ends_with(path, ".mcap.zstd") || ends_with(path, ".db3.zstd");
}

// --------------------------------------------------------------------------- stats

std::int64_t BagStats::skipped_total() const {
  std::int64_t n = 0;
  for (const auto& kv : skipped) n += kv.second;
  return n;
}

double BagStats::imu_rate_hz() const {
  return imu_samples >= 2 && imu_t_last > imu_t_first
             ? double(imu_samples - 1) / (imu_t_last - imu_t_first)
             : 0.0;
}

std::vector<std::string> BagStats::summary() const {
  std::vector<std::string> s;
  s.push_back("messages read: " + std::to_string(messages));
  for (const auto& kv : messages_per_topic)
    s.push_back("  " + kv.first + ": " + std::to_string(kv.second));
  std::string imu = "imu: " + std::to_string(imu_samples) + " samples";
  if (imu_samples >= 2)
    imu += ", " + fmt("%.1f", imu_rate_hz()) + " Hz over " + fmt("%.3f", imu_t_last - imu_t_first) + " s";
  s.push_back(imu);
  std::string radar = "radar: " + std::to_string(radar_frames) + " frames (" +
                      std::to_string(radar_frames_empty) + " without detections), " +
                      std::to_string(radar_detections) + " detections";
  if (triggers > 0)
    radar += "; " + std::to_string(radar_frames_triggered) + " timed by a trigger, " +
             std::to_string(triggers) + " triggers read, " + std::to_string(triggers_unmatched) +
             " unmatched";
  if (radar_drops.non_finite > 0)
    radar += "; " + std::to_string(radar_drops.non_finite) + " non-finite detections dropped";
  s.push_back(radar);
  std::string lidar = "lidar: " + std::to_string(scans) + " scans, " + std::to_string(lidar_points) + " points";
  if (lidar_drops.non_finite + lidar_drops.too_close + lidar_drops.bad_time > 0)
    lidar += "; dropped " + std::to_string(lidar_drops.non_finite) + " non-finite, " +
             std::to_string(lidar_drops.too_close) + " too close, " +
             std::to_string(lidar_drops.bad_time) + " with a negative time offset";
  s.push_back(lidar);
  if (skipped.empty()) {
    s.push_back("skipped messages: none");
  } else {
    s.push_back("skipped messages: " + std::to_string(skipped_total()));
    for (const auto& kv : skipped) s.push_back("  " + kv.first + ": " + std::to_string(kv.second));
  }
  return s;
}

// --------------------------------------------------------------------------- reader

BagReader::BagReader() = default;
BagReader::~BagReader() { remove_temp_dir(); }

void BagReader::remove_temp_dir() {
  storage_.reset();  // it may hold the files open
  if (temp_dir_.empty()) return;
  std::error_code ec;
  fs::remove_all(temp_dir_, ec);
  temp_dir_.clear();
}

const std::vector<TopicInfo>& BagReader::topics() const {
  static const std::vector<TopicInfo> none;
  return storage_ ? storage_->topics() : none;
}

bool BagReader::open(const std::string& path, const BagConfig& config, std::string* error) {
  storage_.reset();
  lidar_livox_ = false;
  path_ = path;
  config_ = config;
  std::string why;
  if (!config.is_valid(&why)) return fail(error, "bag config: " + why);
  std::error_code ec;
  if (!fs::exists(path, ec)) return fail(error, path + ": no such file or directory");
  // Files compressed whole (rosbag2 compression_mode: file; a .zstd file given directly or
  // listed by metadata.yaml) are read from decompressed temporary copies, removed with the
  // reader.
  remove_temp_dir();
  auto unpack = [&](std::string* f) {
    if (temp_dir_.empty()) {
      static std::atomic<int> counter{0};  // readers may open in several threads
      temp_dir_ = (fs::temp_directory_path() /
                   ("trail_bag_" + std::to_string(::getpid()) + "_" + std::to_string(counter++)))
                      .string();
      fs::create_directories(temp_dir_, ec);
    }
    const std::string plain = (fs::path(temp_dir_) / fs::path(*f).filename().replace_extension()).string();
    if (!unzstd_file(*f, plain, error)) return false;
    *f = plain;
    return true;
  };
  std::string source = path;
  if (fs::is_regular_file(path, ec) && ends_with(path, ".zstd") && !unpack(&source)) return false;
  std::vector<std::string> files;
  std::string detail;
  format_ = detect_bag_format(source, &files, &detail);
  for (std::string& f : files)
    if (ends_with(f, ".zstd") && !unpack(&f)) return false;
  switch (format_) {
    case BagFormat::kMcap:
      storage_ = open_mcap_storage(files, error);
      break;
    case BagFormat::kUnknown:
      return fail(error, path + ": " + detail);
    case BagFormat::kRos1:
      storage_ = open_ros1_storage(source, error);
      break;
    case BagFormat::kRos2Sqlite:
      storage_ = open_ros2_storage(files, error);
      break;
  }
  if (!storage_) return false;
  const Encoding enc = storage_->encoding();
  if (enc == Encoding::kCdr && config.radar.trigger_match == TriggerMatch::kSeq &&
      !config.radar_trigger_topic.empty())
    return fail(error, path + ": radar.trigger_match 'seq' needs ROS 1 headers (ROS 2 headers "
                              "carry no seq); use bag_order");
  const std::vector<std::tuple<std::string, std::string, std::string>> wanted = {
      {"imu_topic", config.imu_topic, type_name("sensor_msgs", "Imu", enc)},
      {"lidar_topic", config.lidar_topic, type_name("sensor_msgs", "PointCloud2", enc)},  // or Livox
      {"radar_topic", config.radar_topic, type_name("sensor_msgs", "PointCloud2", enc)},
      {"radar_trigger_topic", config.radar_trigger_topic, type_name("std_msgs", "Header", enc)}};
  message_count_ = 0;
  for (const auto& [key, topic, type] : wanted) {
    if (topic.empty()) continue;
    const TopicInfo* found = nullptr;
    for (const auto& t : storage_->topics())
      if (t.name == topic) found = &t;
    if (!found) {
      std::string have;
      for (const auto& t : storage_->topics()) have += "\n  " + t.name + " [" + t.type + "]";
      return fail(error, path + ": " + key + " '" + topic + "' is not in the bag; topics:" +
                             (have.empty() ? std::string(" none") : have));
    }
    // The LiDAR may come as Livox's CustomMsg instead of a PointCloud2 (xfer_format 1).
    const bool lidar = key == std::string("lidar_topic");
    const bool livox = lidar && is_livox_custom_type(found->type, enc);
    if (lidar) lidar_livox_ = livox;
    if (found->type != type && !livox)
      return fail(error, path + ": " + key + " '" + topic + "' has type " + found->type + ", expected " + type +
                             (lidar ? " or " + type_name("livox_ros_driver2", "CustomMsg", enc) : std::string()));
    message_count_ += found->count;
  }
  sequence_ = config.sequence.empty() ? fs::path(source).filename().replace_extension().string()
                                      : config.sequence;
  if (sequence_.empty()) sequence_ = fs::path(path).parent_path().filename().string();
  return true;
}

namespace {

// A measurement waiting in the reorder buffer.
using Item = std::variant<ImuSample, LidarScan, RadarFrame>;  // index = rank on equal times
using Key = std::tuple<double, int, std::int64_t>;             // time, rank, arrival

struct Trigger {
  std::int64_t bag_time_ns;
  std::uint32_t seq;
  double stamp_s;
};

}  // namespace

bool BagReader::read(const BagSink& sink, std::string* error,
                     const std::function<void(std::int64_t)>& progress) {
  if (!storage_) return fail(error, "BagReader: not open");
  stats_ = BagStats();
  const BagConfig& c = config_;
  const Encoding enc = storage_->encoding();
  // A frame's time: its stamp plus half the exposure, minus the radar's known lateness.
  const double half_frame_s = 0.5e-3 * c.calibration.radar_frame_ms - c.calibration.radar_time_offset_s;
  const double scan_period_s =
      c.lidar.scan_period_s > 0 ? c.lidar.scan_period_s : 1.0 / c.calibration.lidar_rate_hz;
  const std::int64_t max_latency_ns = std::int64_t(c.radar.trigger_max_latency_s * 1e9);
  const std::int64_t min_latency_ns = std::int64_t(c.radar.trigger_min_latency_s * 1e9);

  std::vector<std::string> topics;
  for (const std::string* t : {&c.imu_topic, &c.lidar_topic, &c.radar_topic, &c.radar_trigger_topic})
    if (!t->empty() && std::find(topics.begin(), topics.end(), *t) == topics.end()) topics.push_back(*t);

  std::map<Key, Item> pending;
  std::int64_t arrivals = 0;
  double newest = -INFINITY, last_emitted = -INFINITY;
  double last_imu = -INFINITY, last_radar = -INFINITY, last_scan = -INFINITY;
  std::int64_t next_radar_id = 0, next_scan_id = 0;
  std::deque<Trigger> fifo;
  std::map<std::uint32_t, Trigger> by_seq;
  std::string stop_error;
  bool stopped = false;

  auto skip = [&](const std::string& reason) { ++stats_.skipped[reason]; };

  auto emit = [&](Item&& item) -> bool {
    if (auto* s = std::get_if<ImuSample>(&item)) {
      if (stats_.imu_samples++ == 0) stats_.imu_t_first = s->t;
      stats_.imu_t_last = s->t;
      return !sink.on_imu || sink.on_imu(*s, &stop_error);
    }
    if (auto* f = std::get_if<RadarFrame>(&item)) {
      f->id = next_radar_id++;
      if (stats_.radar_frames++ == 0) stats_.radar_t_first = f->t;
      stats_.radar_t_last = f->t;
      stats_.radar_detections += std::int64_t(f->detections.size());
      if (f->detections.empty()) ++stats_.radar_frames_empty;
      return !sink.on_radar || sink.on_radar(std::move(*f), &stop_error);
    }
    auto& s = std::get<LidarScan>(item);
    s.id = next_scan_id++;
    if (stats_.scans++ == 0) stats_.scan_t_first = s.t_end;
    stats_.scan_t_last = s.t_end;
    stats_.lidar_points += std::int64_t(s.points.size());
    return !sink.on_scan || sink.on_scan(std::move(s), &stop_error);
  };
  auto drain = [&](double upto) -> bool {
    while (!pending.empty() && std::get<0>(pending.begin()->first) <= upto) {
      last_emitted = std::get<0>(pending.begin()->first);
      Item item = std::move(pending.begin()->second);
      pending.erase(pending.begin());
      if (!emit(std::move(item))) return false;
    }
    return true;
  };
  auto push = [&](double t, const char* stream, Item&& item) -> bool {
    if (t < last_emitted) {
      skip(std::string(stream) + ": arrived more than reorder_window_s (" +
           fmt("%g", c.reorder_window_s) + " s) behind newer measurements");
      return true;
    }
    const int rank = int(item.index());
    pending.emplace(Key(t, rank, arrivals++), std::move(item));
    newest = std::max(newest, t);
    return drain(newest - c.reorder_window_s);
  };

  PointCloud2Msg cloud;
  LivoxCustomMsg livox;
  auto visit = [&](const RawMessage& raw) -> bool {
    const std::string& topic = *raw.topic;
    ++stats_.messages;
    const std::int64_t index = stats_.messages_per_topic[topic]++;
    if (progress && stats_.messages % 256 == 0) progress(stats_.messages);
    auto bad = [&](const std::string& what) {
      stop_error = path_ + ": " + topic + " message " + std::to_string(index) + " (bag time " +
                   fmt("%.6f", 1e-9 * double(raw.bag_time_ns)) + " s): " + what;
      return false;
    };
    std::string err;
    if (topic == c.imu_topic) {
      ImuMsg m;
      if (!decode(raw.data, raw.size, enc, &m, &err)) return bad(err);
      ImuSample s;
      s.t = m.header.stamp_s();
      s.gyro = m.angular_velocity;
      s.acc = m.linear_acceleration;
      if (m.header.stamp_is_zero()) skip("imu: zero header stamp");
      else if (!s.gyro.allFinite() || !s.acc.allFinite()) skip("imu: non-finite value");
      else if (!(s.t > last_imu)) skip("imu: time not increasing");
      else {
        last_imu = s.t;
        return push(s.t, "imu", std::move(s));
      }
      return true;
    }
    if (topic == c.radar_trigger_topic) {
      HeaderMsg h;
      if (!decode(raw.data, raw.size, enc, &h, &err)) return bad(err);
      ++stats_.triggers;
      if (h.stamp_is_zero()) {
        skip("trigger: zero header stamp");
        return true;
      }
      const Trigger t{raw.bag_time_ns, h.seq, h.stamp_s()};
      if (c.radar.trigger_match == TriggerMatch::kSeq) {
        if (by_seq.count(h.seq)) ++stats_.triggers_unmatched;  // a repeated seq replaces
        by_seq[h.seq] = t;
      } else {
        fifo.push_back(t);
      }
      return true;
    }
    if (topic == c.radar_topic) {
      if (!decode(raw.data, raw.size, enc, &cloud, &err)) return bad(err);
      // Triggers too old for any later frame are unmatched (bag_order only).
      while (c.radar.trigger_match == TriggerMatch::kBagOrder && !fifo.empty() &&
             fifo.front().bag_time_ns < raw.bag_time_ns - max_latency_ns) {
        fifo.pop_front();
        ++stats_.triggers_unmatched;
      }
      const bool zero = cloud.header.stamp_is_zero();
      const bool use_trigger = c.radar.time_source == RadarTimeSource::kTrigger ||
                               (c.radar.time_source == RadarTimeSource::kAuto && zero);
      double t0 = cloud.header.stamp_s();
      if (use_trigger) {
        if (c.radar_trigger_topic.empty()) {
          skip("radar: zero header stamp and no radar_trigger_topic configured");
          return true;
        }
        if (c.radar.trigger_match == TriggerMatch::kSeq) {
          auto it = by_seq.find(cloud.header.seq);
          if (it == by_seq.end()) {
            skip("radar: no trigger with the frame's header seq");
            return true;
          }
          t0 = it->second.stamp_s;
          for (auto j = by_seq.begin(); j != it; ++j) ++stats_.triggers_unmatched;
          by_seq.erase(by_seq.begin(), std::next(it));
        } else {
          if (fifo.empty() || fifo.front().bag_time_ns > raw.bag_time_ns - min_latency_ns) {
            skip("radar: no unmatched trigger recorded trigger_min/max_latency_s before the frame");
            return true;
          }
          t0 = fifo.front().stamp_s;
          fifo.pop_front();
        }
        ++stats_.radar_frames_triggered;
      } else if (zero) {
        skip("radar: zero header stamp (time_source header)");
        return true;
      }
      RadarFrame f;
      f.t = t0 + half_frame_s;
      if (!radar_detections(cloud, c.radar, &f.detections, &stats_.radar_drops, &err))
        return bad(err);
      if (!(f.t > last_radar)) {
        skip("radar: time not increasing");
        return true;
      }
      last_radar = f.t;
      return push(f.t, "radar", std::move(f));
    }
    if (topic == c.lidar_topic) {
      LidarScan s;
      if (lidar_livox_) {
        if (!decode(raw.data, raw.size, enc, &livox, &err)) return bad(err);
        if (livox.timebase == 0) {
          skip("lidar: zero Livox timebase");
          return true;
        }
        livox_scan(livox, c.lidar, scan_period_s, &s, &stats_.lidar_drops);
      } else {
        if (!decode(raw.data, raw.size, enc, &cloud, &err)) return bad(err);
        if (cloud.header.stamp_is_zero() && c.lidar.time_layout != LidarTimeLayout::kAbsoluteS &&
            c.lidar.time_layout != LidarTimeLayout::kAbsoluteNs) {
          skip("lidar: zero header stamp");
          return true;
        }
        if (!lidar_scan(cloud, c.lidar, scan_period_s, &s, &stats_.lidar_drops, &err)) return bad(err);
      }
      if (s.points.empty()) {
        skip("lidar: no valid points");
        return true;
      }
      if (const double dt = c.calibration.lidar_time_offset_s; dt != 0.0) {  // stamps late by dt
        s.t_start -= dt;
        s.t_end -= dt;
        for (LidarPoint& p : s.points) p.t -= dt;
      }
      if (!(s.t_end > last_scan)) {
        skip("lidar: time not increasing");
        return true;
      }
      last_scan = s.t_end;
      return push(s.t_end, "lidar", std::move(s));
    }
    return true;
  };

  std::string storage_error;
  if (!storage_->for_each(topics, visit, &storage_error)) {
    stopped = true;
    if (stop_error.empty()) stop_error = storage_error;
  }
  if (!stopped && !drain(INFINITY)) stopped = true;
  stats_.triggers_unmatched += std::int64_t(fifo.size() + by_seq.size());
  if (progress) progress(stats_.messages);
  if (stopped) return fail(error, stop_error.empty() ? path_ + ": read stopped" : stop_error);
  return true;
}

bool BagReader::read_all(std::vector<ImuSample>* imu, std::vector<RadarFrame>* radar,
                         std::vector<LidarScan>* scans, std::string* error) {
  if (imu) imu->clear();
  if (radar) radar->clear();
  if (scans) scans->clear();
  BagSink sink;
  if (imu) sink.on_imu = [imu](const ImuSample& s, std::string*) {
    imu->push_back(s);
    return true;
  };
  if (radar) sink.on_radar = [radar](RadarFrame&& f, std::string*) {
    radar->push_back(std::move(f));
    return true;
  };
  if (scans) sink.on_scan = [scans](LidarScan&& s, std::string*) {
    scans->push_back(std::move(s));
    return true;
  };
  return read(sink, error);
}

}  // namespace trail::sensors::bag
