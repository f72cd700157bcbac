#include "sensors/bag/cloud.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

namespace trail::sensors::bag {

namespace {

template <typename T>
T load(const std::uint8_t* p, bool swap) {
  std::uint8_t b[sizeof(T)];
  std::memcpy(b, p, sizeof(T));
  if (swap) std::reverse(b, b + sizeof(T));
  T v;
  std::memcpy(&v, b, sizeof(T));
  return v;
}

template <typename T>
void store(std::uint8_t* p, T v, bool swap) {
  std::uint8_t b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  if (swap) std::reverse(b, b + sizeof(T));
  std::memcpy(p, b, sizeof(T));
}

constexpr bool kHostBigEndian = false;  // x86-64 / aarch64 little-endian hosts only

}  // namespace

bool FieldReader::init(const PointCloud2Msg& c, const std::string& name, std::string* error) {
  for (const auto& f : c.fields) {
    if (f.name != name) continue;
    const int size = point_field_size(f.datatype);
    if (size == 0) {
      *error = "field '" + name + "' has unknown datatype " + std::to_string(int(f.datatype));
      return false;
    }
    if (f.count == 0) {
      *error = "field '" + name + "' has count 0";
      return false;
    }
    if (std::uint64_t(f.offset) + std::uint64_t(size) > c.point_step) {
      *error = "field '" + name + "' (offset " + std::to_string(f.offset) + ", " +
               std::to_string(size) + " bytes) does not fit in point_step " +
               std::to_string(c.point_step);
      return false;
    }
    offset_ = f.offset;
    datatype_ = f.datatype;
    size_ = size;
    swap_ = c.is_bigendian != kHostBigEndian;
    return true;
  }
  std::string have;
  for (const auto& f : c.fields) have += (have.empty() ? "" : ", ") + f.name;
  *error = "no field '" + name + "' (fields: " + (have.empty() ? "none" : have) + ")";
  return false;
}

double FieldReader::read(const std::uint8_t* point) const {
  const std::uint8_t* p = point + offset_;
  switch (datatype_) {
    case kInt8: return double(load<std::int8_t>(p, false));
    case kUint8: return double(load<std::uint8_t>(p, false));
    case kInt16: return double(load<std::int16_t>(p, swap_));
    case kUint16: return double(load<std::uint16_t>(p, swap_));
    case kInt32: return double(load<std::int32_t>(p, swap_));
    case kUint32: return double(load<std::uint32_t>(p, swap_));
    case kFloat32: return double(load<float>(p, swap_));
    case kFloat64: return load<double>(p, swap_);
    default: return std::nan("");
  }
}

bool check_cloud_geometry(const PointCloud2Msg& c, std::string* error) {
  const std::uint64_t n = std::uint64_t(c.width) * c.height;
  if (n == 0) return true;
  if (c.point_step == 0) {
    *error = "point_step is 0";
    return false;
  }
  if (std::uint64_t(c.row_step) < std::uint64_t(c.width) * c.point_step) {
    *error = "row_step " + std::to_string(c.row_step) + " < width " + std::to_string(c.width) +
             " x point_step " + std::to_string(c.point_step);
    return false;
  }
  const std::uint64_t need = std::uint64_t(c.row_step) * (c.height - 1) +
                             std::uint64_t(c.width) * c.point_step;
  if (c.data.size() < need) {
    *error = "truncated cloud: data has " + std::to_string(c.data.size()) +
             " bytes, width " + std::to_string(c.width) + " x height " +
             std::to_string(c.height) + " with point_step " + std::to_string(c.point_step) +
             " and row_step " + std::to_string(c.row_step) + " needs " + std::to_string(need);
    return false;
  }
  return true;
}

namespace {
template <typename F>
void for_each_point(const PointCloud2Msg& c, F&& f) {
  // An empty cloud may still claim 4e9 rows of width 0: not a loop to run.
  if (c.width == 0 || c.height == 0) return;
  for (std::uint32_t r = 0; r < c.height; ++r)
    for (std::uint32_t i = 0; i < c.width; ++i)
      f(c.data.data() + std::size_t(r) * c.row_step + std::size_t(i) * c.point_step);
}

// Nanoseconds since the epoch as seconds, whole seconds and the rest apart (the count
// exceeds a double's 53 bits).
double ns_to_s(std::uint64_t ns) { return double(ns / 1000000000u) + 1e-9 * double(ns % 1000000000u); }

void sort_by_time(LidarScan* out) {
  std::stable_sort(out->points.begin(), out->points.end(),
                   [](const LidarPoint& a, const LidarPoint& b) { return a.t < b.t; });
}

// [t_start, t_end): t_end = max(t_start + scan_period_s, last point time + 1 us), so every
// point of the (sorted) scan lies inside.
void set_span(double t_start, double scan_period_s, LidarScan* out) {
  out->t_start = t_start;
  out->t_end = t_start + scan_period_s;
  if (!out->points.empty()) out->t_end = std::max(out->t_end, out->points.back().t + 1e-6);
}
}  // namespace

bool radar_detections(const PointCloud2Msg& c, const RadarReadOptions& opt,
                      std::vector<RadarDetection>* out, PointDrops* drops, std::string* error) {
  out->clear();
  if (!check_cloud_geometry(c, error)) return false;
  FieldReader fx, fy, fz, fd, fp;
  if (!fx.init(c, opt.fields.x, error) || !fy.init(c, opt.fields.y, error) ||
      !fz.init(c, opt.fields.z, error) || !fd.init(c, opt.fields.doppler, error))
    return false;
  if (!opt.fields.power.empty() && !fp.init(c, opt.fields.power, error)) return false;
  out->reserve(std::size_t(c.width) * c.height);
  for_each_point(c, [&](const std::uint8_t* p) {
    RadarDetection d;
    d.p_R = Eigen::Vector3d(fx.read(p), fy.read(p), fz.read(p));
    d.doppler = opt.doppler_sign * fd.read(p);
    d.power = fp.valid() ? fp.read(p) : 0.0;
    if (!d.p_R.allFinite() || !std::isfinite(d.doppler) || !std::isfinite(d.power)) {
      ++drops->non_finite;
      return;
    }
    out->push_back(d);
  });
  return true;
}

bool lidar_scan(const PointCloud2Msg& c, const LidarReadOptions& opt, double scan_period_s,
                LidarScan* out, PointDrops* drops, std::string* error) {
  out->points.clear();
  if (!check_cloud_geometry(c, error)) return false;
  FieldReader fx, fy, fz, fi, ft;
  if (!fx.init(c, opt.fields.x, error) || !fy.init(c, opt.fields.y, error) ||
      !fz.init(c, opt.fields.z, error))
    return false;
  if (!opt.fields.intensity.empty() && !fi.init(c, opt.fields.intensity, error)) return false;
  const bool timed = opt.time_layout != LidarTimeLayout::kNone;
  if (timed && !ft.init(c, opt.fields.time, error)) return false;
  const double stamp = c.header.stamp_s();
  const double min_r2 = opt.min_range_m * opt.min_range_m;
  out->points.reserve(std::size_t(c.width) * c.height);
  for_each_point(c, [&](const std::uint8_t* p) {
    LidarPoint q;
    const double x = fx.read(p), y = fy.read(p), z = fz.read(p);
    const double in = fi.valid() ? fi.read(p) : 0.0;
    const double tv = timed ? ft.read(p) : 0.0;
    // Stored as float: a finite double beyond float's range is as unusable as a NaN.
    constexpr double kFloatMax = std::numeric_limits<float>::max();
    if (!(std::abs(x) <= kFloatMax) || !(std::abs(y) <= kFloatMax) || !(std::abs(z) <= kFloatMax) ||
        !(std::abs(in) <= kFloatMax) || !std::isfinite(tv)) {
      ++drops->non_finite;
      return;
    }
    if (x * x + y * y + z * z < min_r2) {
      ++drops->too_close;
      return;
    }
    switch (opt.time_layout) {
      case LidarTimeLayout::kOuster:
        if (tv < 0) {
          ++drops->bad_time;
          return;
        }
        q.t = stamp + 1e-9 * tv;
        break;
      case LidarTimeLayout::kRelativeS: q.t = stamp + tv; break;  // before the stamp too
      case LidarTimeLayout::kAbsoluteS: q.t = tv; break;
      case LidarTimeLayout::kAbsoluteNs: q.t = 1e-9 * tv; break;
      case LidarTimeLayout::kNone: q.t = stamp; break;
    }
    q.p_L = Eigen::Vector3f(float(x), float(y), float(z));
    q.intensity = float(in);
    out->points.push_back(q);
  });
  sort_by_time(out);
  // t_start: the stamp for offset layouts (their points follow it), the earliest point for
  // absolute ones, the earlier of the two for relative seconds (points may precede it).
  double t_start = stamp;
  if (!out->points.empty()) {
    const double first = out->points.front().t;
    if (opt.time_layout == LidarTimeLayout::kAbsoluteS || opt.time_layout == LidarTimeLayout::kAbsoluteNs)
      t_start = first;
    else if (opt.time_layout == LidarTimeLayout::kRelativeS)
      t_start = std::min(stamp, first);
  }
  set_span(t_start, scan_period_s, out);
  return true;
}

bool livox_scan(const LivoxCustomMsg& m, const LidarReadOptions& opt, double scan_period_s, LidarScan* out,
                PointDrops* drops) {
  out->points.clear();
  out->points.reserve(m.points.size());
  const double min_r2 = opt.min_range_m * opt.min_range_m;
  for (const LivoxPointMsg& p : m.points) {
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) {
      ++drops->non_finite;
      continue;
    }
    const Eigen::Vector3f x(p.x, p.y, p.z);
    if (double(x.squaredNorm()) < min_r2) {
      ++drops->too_close;
      continue;
    }
    LidarPoint q;
    q.t = ns_to_s(m.timebase + p.offset_time);
    q.p_L = x;
    q.intensity = float(p.reflectivity);
    out->points.push_back(q);
  }
  sort_by_time(out);
  set_span(out->points.empty() ? ns_to_s(m.timebase) : out->points.front().t, scan_period_s, out);
  return true;
}

PointCloud2Msg make_cloud(const HeaderMsg& header, const std::vector<PointFieldMsg>& fields,
                          std::uint32_t point_step,
                          const std::vector<std::vector<double>>& columns, bool big_endian) {
  PointCloud2Msg c;
  c.header = header;
  c.fields = fields;
  c.point_step = point_step;
  c.is_bigendian = big_endian;
  const std::size_t n = columns.empty() ? 0 : columns.front().size();
  c.height = 1;
  c.width = std::uint32_t(n);
  c.row_step = std::uint32_t(n * point_step);
  c.data.assign(n * point_step, 0);
  const bool swap = big_endian != kHostBigEndian;
  for (std::size_t k = 0; k < fields.size() && k < columns.size(); ++k) {
    const auto& f = fields[k];
    for (std::size_t i = 0; i < n; ++i) {
      std::uint8_t* p = c.data.data() + i * point_step + f.offset;
      const double v = columns[k][i];
      switch (f.datatype) {
        case kInt8: store<std::int8_t>(p, std::int8_t(v), false); break;
        case kUint8: store<std::uint8_t>(p, std::uint8_t(v), false); break;
        case kInt16: store<std::int16_t>(p, std::int16_t(v), swap); break;
        case kUint16: store<std::uint16_t>(p, std::uint16_t(v), swap); break;
        case kInt32: store<std::int32_t>(p, std::int32_t(v), swap); break;
        case kUint32: store<std::uint32_t>(p, std::uint32_t(v), swap); break;
        case kFloat32: store<float>(p, float(v), swap); break;
        case kFloat64: store<double>(p, v, swap); break;
        default: break;
      }
    }
  }
  return c;
}

}  // namespace trail::sensors::bag
