#include "sensors/dataset.hpp"

#include <yaml-cpp/yaml.h>

#include <Eigen/Geometry>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace trail::sensors {

namespace fs = std::filesystem;

namespace {

bool fail(std::string* error, const std::string& msg) {
  if (error) *error = msg;
  return false;
}

std::vector<std::string> split(const std::string& line, char sep) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : line) {
    if (c == sep) {
      out.push_back(cur);
      cur.clear();
    } else if (c != '\r') {
      cur += c;
    }
  }
  out.push_back(cur);
  return out;
}

std::vector<std::string> split_ws(const std::string& line) {
  std::vector<std::string> out;
  std::istringstream ss(line);
  std::string w;
  while (ss >> w) out.push_back(w);
  return out;
}

// Strict number parse: the whole field must be a finite number.
bool parse_number(const std::string& field, double* v, std::string* why) {
  const char* b = field.c_str();
  while (*b == ' ' || *b == '\t') ++b;
  if (*b == '\0') {
    *why = "empty field";
    return false;
  }
  char* end = nullptr;
  errno = 0;
  const double x = std::strtod(b, &end);
  while (end && (*end == ' ' || *end == '\t')) ++end;
  if (end == b || (end && *end != '\0')) {
    *why = "non-numeric field '" + field + "'";
    return false;
  }
  if (!std::isfinite(x)) {
    *why = "non-finite value '" + field + "'";
    return false;
  }
  *v = x;
  return true;
}

// Parses a CSV with an exact header; calls row(line_no, values) for each data row.
template <class Row>
bool read_csv(const std::string& path, const std::string& header, size_t n_fields, Row row,
              std::string* error) {
  std::ifstream in(path);
  if (!in) return fail(error, path + ": cannot open file");
  std::string line;
  if (!std::getline(in, line)) return fail(error, path + ":1: empty file, expected header '" + header + "'");
  if (!line.empty() && line.back() == '\r') line.pop_back();
  if (line != header)
    return fail(error, path + ":1: bad header '" + line + "', expected '" + header + "'");
  std::vector<double> v(n_fields);
  for (int ln = 2; std::getline(in, line); ++ln) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    const auto f = split(line, ',');
    if (f.size() != n_fields)
      return fail(error, path + ":" + std::to_string(ln) + ": expected " + std::to_string(n_fields) +
                             " fields, got " + std::to_string(f.size()));
    for (size_t i = 0; i < n_fields; ++i) {
      std::string why;
      if (!parse_number(f[i], &v[i], &why))
        return fail(error, path + ":" + std::to_string(ln) + ": column " + std::to_string(i + 1) +
                               ": " + why);
    }
    std::string why;
    if (!row(v, &why)) return fail(error, path + ":" + std::to_string(ln) + ": " + why);
  }
  return true;
}

std::string fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), f, v);
  return buf;
}

std::string transform_yaml(const Transform& T) {
  Eigen::Quaterniond q(T.R);
  q.normalize();
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  std::string s = "{q_xyzw: [";
  s += fmt("%.17g", q.x()) + ", " + fmt("%.17g", q.y()) + ", " + fmt("%.17g", q.z()) + ", " +
       fmt("%.17g", q.w()) + "], t: [";
  s += fmt("%.17g", T.t.x()) + ", " + fmt("%.17g", T.t.y()) + ", " + fmt("%.17g", T.t.z()) + "]}";
  return s;
}

}  // namespace

std::string lidar_scan_path(const std::string& dir, std::int64_t index) {
  char name[32];
  std::snprintf(name, sizeof(name), "%06lld.ply", static_cast<long long>(index));
  return (fs::path(dir) / "lidar" / name).string();
}

// --------------------------------------------------------------------------- meta.yaml

bool write_meta(const std::string& path, const DatasetMeta& m, std::string* error) {
  const Calibration& c = m.calibration;
  std::string s = "# trail-odom dataset (DESIGN.md section 7)\n";
  s += "sequence: " + m.sequence + "\n";
  s += "gravity: " + fmt("%.17g", c.gravity) + "\n";
  s += "rates: {imu_hz: " + fmt("%.17g", c.imu_rate_hz) + ", lidar_hz: " + fmt("%.17g", c.lidar_rate_hz) +
       ", radar_hz: " + fmt("%.17g", c.radar_rate_hz) + ", gt_hz: " + fmt("%.17g", m.gt_rate_hz) + "}\n";
  s += "radar_frame_ms: " + fmt("%.17g", c.radar_frame_ms) + "\n";
  if (c.radar_time_offset_s != 0.0) s += "radar_time_offset_s: " + fmt("%.17g", c.radar_time_offset_s) + "\n";
  if (c.lidar_time_offset_s != 0.0) s += "lidar_time_offset_s: " + fmt("%.17g", c.lidar_time_offset_s) + "\n";
  s += "extrinsics:\n  T_I_L: " + transform_yaml(c.T_I_L) + "\n  T_I_R: " + transform_yaml(c.T_I_R) + "\n";
  s += "noise:\n";
  s += "  gyro_noise: " + fmt("%.17g", c.imu_noise.gyro_noise) + "      # rad/s/sqrt(Hz)\n";
  s += "  accel_noise: " + fmt("%.17g", c.imu_noise.accel_noise) + "     # m/s^2/sqrt(Hz)\n";
  s += "  gyro_bias_rw: " + fmt("%.17g", c.imu_noise.gyro_bias_rw) + "    # rad/s^2/sqrt(Hz)\n";
  s += "  accel_bias_rw: " + fmt("%.17g", c.imu_noise.accel_bias_rw) + "   # m/s^3/sqrt(Hz)\n";
  s += "  doppler_sigma: " + fmt("%.17g", c.doppler_sigma) + "   # m/s\n";
  s += "  lidar_range_sigma: " + fmt("%.17g", c.lidar_range_sigma) + "   # m\n";
  s += "num_scans: " + std::to_string(m.num_scans) + "\n";
  if (!m.simulation_yaml.empty()) s += "simulation: " + m.simulation_yaml + "\n";
  std::ofstream out(path, std::ios::binary);
  if (!out) return fail(error, path + ": cannot open for writing");
  out << s;
  return out ? true : fail(error, path + ": write failed");
}

bool read_meta(const std::string& path, DatasetMeta* m, std::string* error) {
  if (!fs::exists(path)) return fail(error, path + ": missing file");
  try {
    const YAML::Node root = YAML::LoadFile(path);
    if (!root.IsMap()) return fail(error, path + ":1: top level must be a map");
    auto num = [&](const YAML::Node& parent, const char* key, double* v, bool required) {
      const YAML::Node n = parent[key];
      if (!n) {
        if (required)
          throw std::runtime_error("line " + std::to_string(parent.Mark().line + 1) +
                                   ": missing key '" + key + "'");
        return;
      }
      double x;
      try {
        x = n.as<double>();
      } catch (const YAML::Exception&) {
        throw std::runtime_error("line " + std::to_string(n.Mark().line + 1) + ": '" + key +
                                 "' must be a number");
      }
      if (!std::isfinite(x))
        throw std::runtime_error("line " + std::to_string(n.Mark().line + 1) + ": '" + key +
                                 "' is not finite");
      *v = x;
    };
    auto transform = [&](const YAML::Node& ex, const char* key, Transform* T) {
      const YAML::Node n = ex[key];
      if (!n) throw std::runtime_error("line " + std::to_string(ex.Mark().line + 1) +
                                       ": missing extrinsic '" + key + "'");
      const YAML::Node q = n["q_xyzw"], t = n["t"];
      if (!q || !q.IsSequence() || q.size() != 4 || !t || !t.IsSequence() || t.size() != 3)
        throw std::runtime_error("line " + std::to_string(n.Mark().line + 1) + ": '" + key +
                                 "' needs q_xyzw: [4 numbers] and t: [3 numbers]");
      double qv[4], tv[3];
      for (int i = 0; i < 4; ++i) qv[i] = q[i].as<double>();
      for (int i = 0; i < 3; ++i) tv[i] = t[i].as<double>();
      const Eigen::Quaterniond qq(qv[3], qv[0], qv[1], qv[2]);
      if (!(std::abs(qq.norm() - 1.0) < 1e-3))
        throw std::runtime_error("line " + std::to_string(q.Mark().line + 1) + ": '" + key +
                                 "' quaternion is not unit length");
      T->R = qq.normalized().toRotationMatrix();
      T->t = Eigen::Vector3d(tv[0], tv[1], tv[2]);
      if (!T->t.allFinite()) throw std::runtime_error("'" + std::string(key) + "' t not finite");
    };
    DatasetMeta out;
    if (root["sequence"]) out.sequence = root["sequence"].as<std::string>();
    Calibration& c = out.calibration;
    num(root, "gravity", &c.gravity, true);
    const YAML::Node rates = root["rates"];
    if (!rates) throw std::runtime_error("missing key 'rates'");
    num(rates, "imu_hz", &c.imu_rate_hz, true);
    num(rates, "lidar_hz", &c.lidar_rate_hz, true);
    num(rates, "radar_hz", &c.radar_rate_hz, true);
    num(rates, "gt_hz", &out.gt_rate_hz, false);
    num(root, "radar_frame_ms", &c.radar_frame_ms, true);
    num(root, "radar_time_offset_s", &c.radar_time_offset_s, false);
    num(root, "lidar_time_offset_s", &c.lidar_time_offset_s, false);
    const YAML::Node ex = root["extrinsics"];
    if (!ex) throw std::runtime_error("missing key 'extrinsics'");
    transform(ex, "T_I_L", &c.T_I_L);
    transform(ex, "T_I_R", &c.T_I_R);
    if (const YAML::Node nz = root["noise"]) {
      num(nz, "gyro_noise", &c.imu_noise.gyro_noise, false);
      num(nz, "accel_noise", &c.imu_noise.accel_noise, false);
      num(nz, "gyro_bias_rw", &c.imu_noise.gyro_bias_rw, false);
      num(nz, "accel_bias_rw", &c.imu_noise.accel_bias_rw, false);
      num(nz, "doppler_sigma", &c.doppler_sigma, false);
      num(nz, "lidar_range_sigma", &c.lidar_range_sigma, false);
    }
    double ns = -1;
    num(root, "num_scans", &ns, false);
    // Checked before the conversion: a double outside int64's range does not convert.
    if (!(ns == std::floor(ns) && ns >= -1 && ns < 1e12))
      throw std::runtime_error("line " + std::to_string(root["num_scans"].Mark().line + 1) +
                               ": 'num_scans' must be -1 (unknown) or a count of scans");
    out.num_scans = static_cast<std::int64_t>(ns);
    if (root["simulation"]) {
      YAML::Emitter e;
      e << YAML::Flow << root["simulation"];
      out.simulation_yaml = e.c_str();
    }
    std::string why;
    if (!c.is_valid(&why)) throw std::runtime_error(why);
    *m = out;
    return true;
  } catch (const YAML::Exception& e) {
    return fail(error, path + ":" + std::to_string(e.mark.line + 1) + ": " + e.msg);
  } catch (const std::exception& e) {
    return fail(error, path + ": " + e.what());
  }
}

// --------------------------------------------------------------------------- CSV files

bool read_imu_csv(const std::string& path, std::vector<ImuSample>* out, std::string* error) {
  out->clear();
  double last = -INFINITY;
  return read_csv(
      path, "t,gx,gy,gz,ax,ay,az", 7,
      [&](const std::vector<double>& v, std::string* why) {
        if (!(v[0] > last)) {
          *why = "time " + fmt("%.9f", v[0]) + " does not increase (previous " + fmt("%.9f", last) + ")";
          return false;
        }
        last = v[0];
        ImuSample s;
        s.t = v[0];
        s.gyro = Eigen::Vector3d(v[1], v[2], v[3]);
        s.acc = Eigen::Vector3d(v[4], v[5], v[6]);
        out->push_back(s);
        return true;
      },
      error);
}

bool read_radar_csv(const std::string& path, std::vector<RadarFrame>* out, std::string* error) {
  out->clear();
  return read_csv(
      path, "frame,t,x,y,z,doppler,power", 7,
      [&](const std::vector<double>& v, std::string* why) {
        // Below 2^53: exact as a double, and in range of the int64 id.
        if (v[0] != std::floor(v[0]) || v[0] < 0 || v[0] >= 9007199254740992.0) {
          *why = "frame id must be a non-negative integer (< 2^53)";
          return false;
        }
        const auto id = static_cast<std::int64_t>(v[0]);
        if (out->empty() || id != out->back().id) {
          if (!out->empty() && (id < out->back().id || !(v[1] > out->back().t))) {
            *why = "frame " + std::to_string(id) + " at t " + fmt("%.9f", v[1]) +
                   " goes backwards (previous frame " + std::to_string(out->back().id) + " at t " +
                   fmt("%.9f", out->back().t) + ")";
            return false;
          }
          RadarFrame f;
          f.id = id;
          f.t = v[1];
          out->push_back(f);
        } else if (v[1] != out->back().t) {
          *why = "time differs within frame " + std::to_string(id);
          return false;
        }
        RadarDetection d;
        d.p_R = Eigen::Vector3d(v[2], v[3], v[4]);
        d.doppler = v[5];
        d.power = v[6];
        out->back().detections.push_back(d);
        return true;
      },
      error);
}

// --------------------------------------------------------------------------- PLY

bool write_lidar_ply(const std::string& path, const LidarScan& scan, std::string* error) {
  std::string h = "ply\nformat binary_little_endian 1.0\n";
  h += "comment trail-odom scan " + std::to_string(scan.id) + " t_start " + fmt("%.9f", scan.t_start) +
       " t_end " + fmt("%.9f", scan.t_end) + "\n";
  h += "element vertex " + std::to_string(scan.points.size()) + "\n";
  h += "property float x\nproperty float y\nproperty float z\nproperty float intensity\n"
       "property double t\nend_header\n";
  std::string body(scan.points.size() * 24, '\0');
  char* p = body.data();
  for (const LidarPoint& pt : scan.points) {
    const float f[4] = {pt.p_L.x(), pt.p_L.y(), pt.p_L.z(), pt.intensity};
    std::memcpy(p, f, 16);  // host is little-endian (x86-64, aarch64)
    std::memcpy(p + 16, &pt.t, 8);
    p += 24;
  }
  std::ofstream out(path, std::ios::binary);
  if (!out) return fail(error, path + ": cannot open for writing");
  out.write(h.data(), static_cast<std::streamsize>(h.size()));
  out.write(body.data(), static_cast<std::streamsize>(body.size()));
  return out ? true : fail(error, path + ": write failed");
}

bool read_lidar_ply(const std::string& path, LidarScan* scan, std::string* error) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return fail(error, path + ": cannot open file");
  std::string data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const size_t end = data.find("end_header\n");
  if (data.compare(0, 4, "ply\n") != 0) return fail(error, path + ": byte 0: not a PLY file (missing 'ply' magic)");
  if (end == std::string::npos) return fail(error, path + ": byte 0: PLY header without 'end_header'");
  const size_t body = end + 11;
  std::istringstream hs(data.substr(0, end));
  std::string line;
  long long n = -1;
  std::vector<std::string> props;
  bool fmt_ok = false;
  double t_start = NAN, t_end = NAN;
  long long id = -1;
  size_t offset = 0;
  while (std::getline(hs, line)) {
    const size_t line_offset = offset;
    offset += line.size() + 1;
    const auto w = split_ws(line);
    if (w.empty() || w[0] == "ply") continue;
    if (w[0] == "format") {
      if (w.size() != 3 || w[1] != "binary_little_endian" || w[2] != "1.0")
        return fail(error, path + ": byte " + std::to_string(line_offset) + ": unsupported format '" + line +
                               "' (need binary_little_endian 1.0)");
      fmt_ok = true;
    } else if (w[0] == "comment") {
      for (size_t i = 1; i + 1 < w.size(); ++i) {
        if (w[i] == "t_start") t_start = std::strtod(w[i + 1].c_str(), nullptr);
        if (w[i] == "t_end") t_end = std::strtod(w[i + 1].c_str(), nullptr);
        if (w[i] == "scan") id = std::strtoll(w[i + 1].c_str(), nullptr, 10);
      }
    } else if (w[0] == "element") {
      if (w.size() != 3 || w[1] != "vertex" || n >= 0)
        return fail(error, path + ": byte " + std::to_string(line_offset) + ": unexpected element '" + line + "'");
      char* e = nullptr;
      n = std::strtoll(w[2].c_str(), &e, 10);
      if (*e != '\0' || n < 0)
        return fail(error, path + ": byte " + std::to_string(line_offset) + ": bad vertex count '" + w[2] + "'");
    } else if (w[0] == "property") {
      props.push_back(line);
    } else {
      return fail(error, path + ": byte " + std::to_string(line_offset) + ": unknown header line '" + line + "'");
    }
  }
  if (!fmt_ok) return fail(error, path + ": byte 0: missing 'format' line");
  if (n < 0) return fail(error, path + ": byte 0: missing 'element vertex'");
  const std::vector<std::string> want = {"property float x", "property float y", "property float z",
                                         "property float intensity", "property double t"};
  if (props != want)
    return fail(error, path + ": bad vertex properties; expected float x, y, z, intensity, double t");
  // Compared as a count, not as n * 24 bytes: an absurd vertex count must not wrap around
  // size_t and pass as a small file (then allocate n points).
  const size_t present = data.size() - body;
  if (static_cast<unsigned long long>(n) > present / 24)
    return fail(error, path + ": truncated at byte " + std::to_string(data.size()) + ": " + std::to_string(n) +
                           " vertices need " + std::to_string(n) + " x 24 bytes from byte " + std::to_string(body) +
                           ", only " + std::to_string(present) + " present");
  const size_t need = static_cast<size_t>(n) * 24;
  if (data.size() - body > need)
    return fail(error, path + ": byte " + std::to_string(body + need) + ": trailing data after the vertices");
  scan->points.resize(static_cast<size_t>(n));
  double last = -INFINITY;
  for (long long i = 0; i < n; ++i) {
    const char* p = data.data() + body + i * 24;
    float f[4];
    double t;
    std::memcpy(f, p, 16);
    std::memcpy(&t, p + 16, 8);
    const size_t at = body + static_cast<size_t>(i) * 24;
    if (!std::isfinite(f[0]) || !std::isfinite(f[1]) || !std::isfinite(f[2]) || !std::isfinite(f[3]) ||
        !std::isfinite(t))
      return fail(error, path + ": byte " + std::to_string(at) + ": vertex " + std::to_string(i) +
                             " has a non-finite value");
    if (t < last)
      return fail(error, path + ": byte " + std::to_string(at + 16) + ": vertex " + std::to_string(i) +
                             " time goes backwards");
    last = t;
    LidarPoint& pt = scan->points[static_cast<size_t>(i)];
    pt.p_L = Eigen::Vector3f(f[0], f[1], f[2]);
    pt.intensity = f[3];
    pt.t = t;
  }
  scan->id = id;
  scan->t_start = std::isfinite(t_start) ? t_start : (n > 0 ? scan->points.front().t : 0.0);
  scan->t_end = std::isfinite(t_end) ? t_end : (n > 0 ? scan->points.back().t : 0.0);
  return true;
}

// --------------------------------------------------------------------------- TUM

bool read_tum(const std::string& path, std::vector<StampedPose>* out, std::string* error) {
  out->clear();
  std::ifstream in(path);
  if (!in) return fail(error, path + ": cannot open file");
  std::string line;
  double last = -INFINITY;
  for (int ln = 1; std::getline(in, line); ++ln) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const auto w = split_ws(line);
    if (w.empty() || w[0][0] == '#') continue;
    if (w.size() != 8)
      return fail(error, path + ":" + std::to_string(ln) + ": expected 8 fields (t tx ty tz qx qy qz qw), got " +
                             std::to_string(w.size()));
    double v[8];
    for (int i = 0; i < 8; ++i) {
      std::string why;
      if (!parse_number(w[i], &v[i], &why))
        return fail(error, path + ":" + std::to_string(ln) + ": field " + std::to_string(i + 1) + ": " + why);
    }
    if (!(v[0] > last))
      return fail(error, path + ":" + std::to_string(ln) + ": time " + fmt("%.9f", v[0]) + " does not increase");
    last = v[0];
    const Eigen::Quaterniond q(v[7], v[4], v[5], v[6]);
    if (std::abs(q.norm() - 1.0) > 1e-3)
      return fail(error, path + ":" + std::to_string(ln) + ": quaternion is not unit length");
    StampedPose p;
    p.t = v[0];
    p.T_W_I.R = q.normalized().toRotationMatrix();
    p.T_W_I.t = Eigen::Vector3d(v[1], v[2], v[3]);
    out->push_back(p);
  }
  return true;
}

bool write_tum(const std::string& path, const std::vector<StampedPose>& poses, std::string* error) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) return fail(error, path + ": cannot open for writing");
  for (const auto& p : poses) {
    Eigen::Quaterniond q(p.T_W_I.R);
    q.normalize();
    if (q.w() < 0) q.coeffs() = -q.coeffs();
    std::fprintf(f, "%.9f %.9f %.9f %.9f %.12f %.12f %.12f %.12f\n", p.t, p.T_W_I.t.x(), p.T_W_I.t.y(),
                 p.T_W_I.t.z(), q.x(), q.y(), q.z(), q.w());
  }
  const bool ok = std::fclose(f) == 0;
  return ok ? true : fail(error, path + ": write failed");
}

// --------------------------------------------------------------------------- writer

DatasetWriter::~DatasetWriter() {
  if (imu_) std::fclose(imu_);
  if (radar_) std::fclose(radar_);
}

bool DatasetWriter::open(const std::string& dir, std::string* error) {
  std::error_code ec;
  fs::create_directories(fs::path(dir) / "lidar", ec);
  if (ec) return fail(error, dir + ": cannot create directory: " + ec.message());
  dir_ = dir;
  scans_ = 0;
  const std::string ip = (fs::path(dir) / "imu.csv").string(), rp = (fs::path(dir) / "radar.csv").string();
  imu_ = std::fopen(ip.c_str(), "wb");
  if (!imu_) return fail(error, ip + ": cannot open for writing");
  radar_ = std::fopen(rp.c_str(), "wb");
  if (!radar_) return fail(error, rp + ": cannot open for writing");
  std::fputs("t,gx,gy,gz,ax,ay,az\n", imu_);
  std::fputs("frame,t,x,y,z,doppler,power\n", radar_);
  return true;
}

bool DatasetWriter::add_imu(const std::vector<ImuSample>& samples, std::string* error) {
  if (!imu_) return fail(error, "DatasetWriter: not open");
  for (const auto& s : samples)
    std::fprintf(imu_, "%.9f,%.10g,%.10g,%.10g,%.10g,%.10g,%.10g\n", s.t, s.gyro.x(), s.gyro.y(), s.gyro.z(),
                 s.acc.x(), s.acc.y(), s.acc.z());
  return std::ferror(imu_) ? fail(error, dir_ + "/imu.csv: write failed") : true;
}

bool DatasetWriter::add_radar(const std::vector<RadarFrame>& frames, std::string* error) {
  if (!radar_) return fail(error, "DatasetWriter: not open");
  for (const auto& f : frames)
    for (const auto& d : f.detections)
      std::fprintf(radar_, "%lld,%.9f,%.6f,%.6f,%.6f,%.6f,%.2f\n", static_cast<long long>(f.id), f.t, d.p_R.x(),
                   d.p_R.y(), d.p_R.z(), d.doppler, d.power);
  return std::ferror(radar_) ? fail(error, dir_ + "/radar.csv: write failed") : true;
}

bool DatasetWriter::add_scan(const LidarScan& scan, std::string* error) {
  if (dir_.empty()) return fail(error, "DatasetWriter: not open");
  ++scans_;
  return write_lidar_ply(lidar_scan_path(dir_, scan.id), scan, error);
}

bool DatasetWriter::write_ground_truth(const std::vector<StampedPose>& poses, std::string* error) {
  return write_tum((fs::path(dir_) / "groundtruth.tum").string(), poses, error);
}

bool DatasetWriter::close(const DatasetMeta& meta, std::string* error) {
  bool ok = true;
  if (imu_ && std::fclose(imu_) != 0) ok = false;
  if (radar_ && std::fclose(radar_) != 0) ok = false;
  imu_ = radar_ = nullptr;
  if (!ok) return fail(error, dir_ + ": closing the CSV files failed");
  DatasetMeta m = meta;
  if (m.num_scans < 0) m.num_scans = scans_;
  return write_meta((fs::path(dir_) / "meta.yaml").string(), m, error);
}

// --------------------------------------------------------------------------- reader

bool DatasetReader::open(const std::string& dir, std::string* error) {
  dir_ = dir;
  if (!fs::is_directory(dir)) return fail(error, dir + ": not a dataset directory");
  if (!read_meta((fs::path(dir) / "meta.yaml").string(), &meta_, error)) return false;
  if (!read_imu_csv((fs::path(dir) / "imu.csv").string(), &imu_, error)) return false;
  if (!read_radar_csv((fs::path(dir) / "radar.csv").string(), &radar_, error)) return false;
  // Stamps late by the calibration's offset: the frames' times on the IMU's clock.
  for (RadarFrame& f : radar_) f.t -= meta_.calibration.radar_time_offset_s;
  const std::string gt = (fs::path(dir) / "groundtruth.tum").string();
  has_gt_ = fs::exists(gt);
  if (has_gt_ && !read_tum(gt, &gt_, error)) return false;
  num_scans_ = meta_.num_scans;
  if (num_scans_ < 0) {
    num_scans_ = 0;
    while (fs::exists(lidar_scan_path(dir, num_scans_))) ++num_scans_;
  }
  for (std::int64_t i = 0; i < num_scans_; ++i)
    if (!fs::exists(lidar_scan_path(dir, i))) return fail(error, lidar_scan_path(dir, i) + ": missing file");
  return true;
}

bool DatasetReader::read_scan(std::int64_t index, LidarScan* scan, std::string* error) const {
  if (index < 0 || index >= num_scans_)
    return fail(error, dir_ + ": scan index " + std::to_string(index) + " out of range");
  if (!read_lidar_ply(lidar_scan_path(dir_, index), scan, error)) return false;
  if (scan->id < 0) scan->id = index;
  // Stamps late by the calibration's offset: the scan on the IMU's clock.
  if (const double dt = meta_.calibration.lidar_time_offset_s; dt != 0.0) {
    scan->t_start -= dt;
    scan->t_end -= dt;
    for (LidarPoint& p : scan->points) p.t -= dt;
  }
  return true;
}

}  // namespace trail::sensors
