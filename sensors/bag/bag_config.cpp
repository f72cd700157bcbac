#include "sensors/bag/bag_config.hpp"

#include <yaml-cpp/yaml.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>
#include <stdexcept>

namespace trail::sensors::bag {

namespace {

struct ConfigError : std::runtime_error {
  ConfigError(const YAML::Node& n, const std::string& what)
      : std::runtime_error("line " + std::to_string(n.Mark().line + 1) + ": " + what) {}
};

using Handler = std::function<void(const YAML::Node&)>;

// Walks a map, dispatching each key to its handler; an unknown key is an error.
void walk(const YAML::Node& map, const std::string& where,
          const std::map<std::string, Handler>& handlers) {
  if (!map.IsMap()) throw ConfigError(map, "'" + where + "' must be a map");
  for (const auto& kv : map) {
    const std::string key = kv.first.as<std::string>();
    const auto it = handlers.find(key);
    if (it == handlers.end()) {
      std::string known;
      for (const auto& h : handlers) known += (known.empty() ? "" : ", ") + h.first;
      throw ConfigError(kv.first, "unknown key '" + key + "' in '" + where + "' (known: " + known + ")");
    }
    it->second(kv.second);
  }
}

double number(const YAML::Node& n, const std::string& key) {
  double v;
  try {
    v = n.as<double>();
  } catch (const YAML::Exception&) {
    throw ConfigError(n, "'" + key + "' must be a number");
  }
  if (!std::isfinite(v)) throw ConfigError(n, "'" + key + "' is not finite");
  return v;
}

std::string text(const YAML::Node& n, const std::string& key) {
  if (!n.IsScalar()) throw ConfigError(n, "'" + key + "' must be a string");
  return n.as<std::string>();
}

Transform transform(const YAML::Node& n, const std::string& key) {
  const YAML::Node q = n["q_xyzw"], t = n["t"];
  if (!n.IsMap() || n.size() != 2 || !q || !q.IsSequence() || q.size() != 4 || !t ||
      !t.IsSequence() || t.size() != 3)
    throw ConfigError(n, "'" + key + "' needs exactly q_xyzw: [4 numbers] and t: [3 numbers]");
  double qv[4], tv[3];
  for (int i = 0; i < 4; ++i) qv[i] = number(q[i], key + ".q_xyzw");
  for (int i = 0; i < 3; ++i) tv[i] = number(t[i], key + ".t");
  const Eigen::Quaterniond qq(qv[3], qv[0], qv[1], qv[2]);
  if (!(std::abs(qq.norm() - 1.0) < 1e-3))
    throw ConfigError(q, "'" + key + "' quaternion is not unit length (norm " +
                             std::to_string(qq.norm()) + ")");
  Transform T;
  T.R = qq.normalized().toRotationMatrix();
  T.t = Eigen::Vector3d(tv[0], tv[1], tv[2]);
  return T;
}

void parse(const YAML::Node& root, BagConfig* c) {
  const YAML::Node bag = root["bag"];
  if (!bag) throw ConfigError(root, "no 'bag:' section");
  // Layout defaults first, so that explicit field names given in any order win.
  RadarFields radar_fields = c->radar.fields;
  std::string lidar_time_field = c->lidar.fields.time;
  if (const YAML::Node r = bag["radar"]; r && r.IsMap() && r["layout"]) {
    if (!parse_radar_layout(text(r["layout"], "layout"), &c->radar.layout))
      throw ConfigError(r["layout"], "unknown radar layout '" + r["layout"].as<std::string>() +
                                         "' (ti_mmwave, rio, coloradar)");
    radar_fields = default_radar_fields(c->radar.layout);
  }
  if (const YAML::Node l = bag["lidar"]; l && l.IsMap() && l["time_layout"]) {
    if (!parse_lidar_time_layout(text(l["time_layout"], "time_layout"), &c->lidar.time_layout))
      throw ConfigError(l["time_layout"], "unknown lidar time_layout '" +
                                              l["time_layout"].as<std::string>() +
                                              "' (ouster, relative_s, absolute_s, absolute_ns, none)");
    lidar_time_field = default_lidar_time_field(c->lidar.time_layout);
  }
  c->radar.fields = radar_fields;
  c->lidar.fields.time = lidar_time_field;

  auto str_into = [](std::string* dst, const std::string& key) {
    return [dst, key](const YAML::Node& n) { *dst = text(n, key); };
  };
  auto num_into = [](double* dst, const std::string& key) {
    return [dst, key](const YAML::Node& n) { *dst = number(n, key); };
  };

  std::map<std::string, Handler> radar_fields_h = {
      {"x", str_into(&c->radar.fields.x, "x")},
      {"y", str_into(&c->radar.fields.y, "y")},
      {"z", str_into(&c->radar.fields.z, "z")},
      {"doppler", str_into(&c->radar.fields.doppler, "doppler")},
      {"power", str_into(&c->radar.fields.power, "power")}};
  std::map<std::string, Handler> radar_h = {
      {"layout", [](const YAML::Node&) {}},  // applied above
      {"fields", [&](const YAML::Node& n) { walk(n, "radar.fields", radar_fields_h); }},
      {"time_source",
       [c](const YAML::Node& n) {
         const std::string s = text(n, "time_source");
         if (s == "header") c->radar.time_source = RadarTimeSource::kHeader;
         else if (s == "trigger") c->radar.time_source = RadarTimeSource::kTrigger;
         else if (s == "auto") c->radar.time_source = RadarTimeSource::kAuto;
         else throw ConfigError(n, "unknown time_source '" + s + "' (header, trigger, auto)");
       }},
      {"trigger_match",
       [c](const YAML::Node& n) {
         const std::string s = text(n, "trigger_match");
         if (s == "bag_order") c->radar.trigger_match = TriggerMatch::kBagOrder;
         else if (s == "seq") c->radar.trigger_match = TriggerMatch::kSeq;
         else throw ConfigError(n, "unknown trigger_match '" + s + "' (bag_order, seq)");
       }},
      {"trigger_min_latency_s", num_into(&c->radar.trigger_min_latency_s, "trigger_min_latency_s")},
      {"trigger_max_latency_s", num_into(&c->radar.trigger_max_latency_s, "trigger_max_latency_s")},
      {"doppler_sign",
       [c](const YAML::Node& n) {
         const double s = number(n, "doppler_sign");
         if (s != 1.0 && s != -1.0) throw ConfigError(n, "doppler_sign must be +1 or -1");
         c->radar.doppler_sign = s;
       }}};
  std::map<std::string, Handler> lidar_fields_h = {
      {"x", str_into(&c->lidar.fields.x, "x")},
      {"y", str_into(&c->lidar.fields.y, "y")},
      {"z", str_into(&c->lidar.fields.z, "z")},
      {"intensity", str_into(&c->lidar.fields.intensity, "intensity")},
      {"time", str_into(&c->lidar.fields.time, "time")}};
  std::map<std::string, Handler> lidar_h = {
      {"time_layout", [](const YAML::Node&) {}},  // applied above
      {"fields", [&](const YAML::Node& n) { walk(n, "lidar.fields", lidar_fields_h); }},
      {"scan_period_s", num_into(&c->lidar.scan_period_s, "scan_period_s")},
      {"min_range_m", num_into(&c->lidar.min_range_m, "min_range_m")}};

  Calibration& k = c->calibration;
  std::map<std::string, Handler> rates_h = {{"imu_hz", num_into(&k.imu_rate_hz, "imu_hz")},
                                            {"lidar_hz", num_into(&k.lidar_rate_hz, "lidar_hz")},
                                            {"radar_hz", num_into(&k.radar_rate_hz, "radar_hz")}};
  std::map<std::string, Handler> extr_h = {
      {"T_I_L", [&k](const YAML::Node& n) { k.T_I_L = transform(n, "T_I_L"); }},
      {"T_I_R", [&k](const YAML::Node& n) { k.T_I_R = transform(n, "T_I_R"); }}};
  std::map<std::string, Handler> noise_h = {
      {"gyro_noise", num_into(&k.imu_noise.gyro_noise, "gyro_noise")},
      {"accel_noise", num_into(&k.imu_noise.accel_noise, "accel_noise")},
      {"gyro_bias_rw", num_into(&k.imu_noise.gyro_bias_rw, "gyro_bias_rw")},
      {"accel_bias_rw", num_into(&k.imu_noise.accel_bias_rw, "accel_bias_rw")},
      {"doppler_sigma", num_into(&k.doppler_sigma, "doppler_sigma")},
      {"lidar_range_sigma", num_into(&k.lidar_range_sigma, "lidar_range_sigma")}};
  std::map<std::string, Handler> calib_h = {
      {"gravity", num_into(&k.gravity, "gravity")},
      {"radar_frame_ms", num_into(&k.radar_frame_ms, "radar_frame_ms")},
      {"radar_time_offset_s", num_into(&k.radar_time_offset_s, "radar_time_offset_s")},
      {"lidar_time_offset_s", num_into(&k.lidar_time_offset_s, "lidar_time_offset_s")},
      {"rates", [&](const YAML::Node& n) { walk(n, "calibration.rates", rates_h); }},
      {"extrinsics", [&](const YAML::Node& n) { walk(n, "calibration.extrinsics", extr_h); }},
      {"noise", [&](const YAML::Node& n) { walk(n, "calibration.noise", noise_h); }}};

  std::map<std::string, Handler> bag_h = {
      {"sequence", str_into(&c->sequence, "sequence")},
      {"imu_topic", str_into(&c->imu_topic, "imu_topic")},
      {"lidar_topic", str_into(&c->lidar_topic, "lidar_topic")},
      {"radar_topic", str_into(&c->radar_topic, "radar_topic")},
      {"radar_trigger_topic", str_into(&c->radar_trigger_topic, "radar_trigger_topic")},
      {"reorder_window_s", num_into(&c->reorder_window_s, "reorder_window_s")},
      {"radar", [&](const YAML::Node& n) { walk(n, "radar", radar_h); }},
      {"lidar", [&](const YAML::Node& n) { walk(n, "lidar", lidar_h); }},
      {"calibration", [&](const YAML::Node& n) { walk(n, "calibration", calib_h); }}};
  walk(bag, "bag", bag_h);
}

}  // namespace

RadarFields default_radar_fields(RadarLayout layout) {
  RadarFields f;
  switch (layout) {
    case RadarLayout::kTiMmwave:
      f.doppler = "velocity";
      f.power = "intensity";
      break;
    case RadarLayout::kRio:
      f.doppler = "v_doppler_mps";
      f.power = "snr_db";
      break;
    case RadarLayout::kColoRadar:
      f.doppler = "doppler";
      f.power = "intensity";
      break;
  }
  return f;
}

std::string default_lidar_time_field(LidarTimeLayout layout) {
  switch (layout) {
    case LidarTimeLayout::kOuster: return "t";
    case LidarTimeLayout::kRelativeS: return "time";
    case LidarTimeLayout::kAbsoluteS:
    case LidarTimeLayout::kAbsoluteNs: return "timestamp";
    case LidarTimeLayout::kNone: return "";
  }
  return "";
}

bool parse_radar_layout(const std::string& s, RadarLayout* out) {
  if (s == "ti_mmwave") *out = RadarLayout::kTiMmwave;
  else if (s == "rio") *out = RadarLayout::kRio;
  else if (s == "coloradar") *out = RadarLayout::kColoRadar;
  else return false;
  return true;
}

bool parse_lidar_time_layout(const std::string& s, LidarTimeLayout* out) {
  if (s == "ouster") *out = LidarTimeLayout::kOuster;
  else if (s == "relative_s") *out = LidarTimeLayout::kRelativeS;
  else if (s == "absolute_s") *out = LidarTimeLayout::kAbsoluteS;
  else if (s == "absolute_ns") *out = LidarTimeLayout::kAbsoluteNs;
  else if (s == "none") *out = LidarTimeLayout::kNone;
  else return false;
  return true;
}

const char* to_string(RadarLayout layout) {
  switch (layout) {
    case RadarLayout::kTiMmwave: return "ti_mmwave";
    case RadarLayout::kRio: return "rio";
    case RadarLayout::kColoRadar: return "coloradar";
  }
  return "?";
}

const char* to_string(LidarTimeLayout layout) {
  switch (layout) {
    case LidarTimeLayout::kOuster: return "ouster";
    case LidarTimeLayout::kRelativeS: return "relative_s";
    case LidarTimeLayout::kAbsoluteS: return "absolute_s";
    case LidarTimeLayout::kAbsoluteNs: return "absolute_ns";
    case LidarTimeLayout::kNone: return "none";
  }
  return "?";
}

bool BagConfig::is_valid(std::string* why) const {
  auto bad = [why](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (imu_topic.empty()) return bad("imu_topic must be set");
  if (lidar_topic.empty() && radar_topic.empty())
    return bad("at least one of lidar_topic and radar_topic must be set");
  if (!(reorder_window_s >= 0)) return bad("reorder_window_s must be >= 0");
  if (radar.doppler_sign != 1.0 && radar.doppler_sign != -1.0)
    return bad("radar.doppler_sign must be +1 or -1");
  if (!(radar.trigger_min_latency_s >= 0 &&
        radar.trigger_max_latency_s > radar.trigger_min_latency_s))
    return bad("radar: need 0 <= trigger_min_latency_s < trigger_max_latency_s");
  if (radar.time_source == RadarTimeSource::kTrigger && radar_trigger_topic.empty())
    return bad("radar.time_source is 'trigger' but radar_trigger_topic is not set");
  if (radar.fields.x.empty() || radar.fields.y.empty() || radar.fields.z.empty() ||
      radar.fields.doppler.empty())
    return bad("radar.fields x, y, z and doppler must be named");
  if (lidar.fields.x.empty() || lidar.fields.y.empty() || lidar.fields.z.empty())
    return bad("lidar.fields x, y and z must be named");
  if (lidar.time_layout != LidarTimeLayout::kNone && lidar.fields.time.empty())
    return bad("lidar.fields.time must be named for time_layout " +
               std::string(to_string(lidar.time_layout)));
  if (!(lidar.scan_period_s >= 0)) return bad("lidar.scan_period_s must be >= 0");
  if (!(lidar.min_range_m >= 0)) return bad("lidar.min_range_m must be >= 0");
  std::string calib_why;
  if (!calibration.is_valid(&calib_why)) return bad("calibration: " + calib_why);
  return true;
}

bool load_bag_config_text(const std::string& yaml, const std::string& name, BagConfig* config,
                          std::string* error) {
  BagConfig c = *config;
  try {
    const YAML::Node root = YAML::Load(yaml);
    if (!root.IsMap()) {
      *error = name + ":1: top level must be a map";
      return false;
    }
    parse(root, &c);
  } catch (const YAML::Exception& e) {
    *error = name + ":" + std::to_string(e.mark.line + 1) + ": " + e.msg;
    return false;
  } catch (const std::exception& e) {
    *error = name + ": " + e.what();
    return false;
  }
  std::string why;
  if (!c.is_valid(&why)) {
    *error = name + ": bag: " + why;
    return false;
  }
  *config = c;
  return true;
}

bool load_bag_config_yaml(const std::string& path, BagConfig* config, std::string* error) {
  std::string text;
  {
    std::FILE* f = std::fopen(path.c_str(), "rb");
    if (!f) {
      *error = path + ": cannot open";
      return false;
    }
    char buf[4096];
    std::size_t n;
    while ((n = std::fread(buf, 1, sizeof(buf), f)) > 0) text.append(buf, n);
    std::fclose(f);
  }
  return load_bag_config_text(text, path, config, error);
}

}  // namespace trail::sensors::bag
