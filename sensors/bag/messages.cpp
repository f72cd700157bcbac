#include "sensors/bag/messages.hpp"

#include <fastcdr/Cdr.h>
#include <fastcdr/FastBuffer.h>

#include <cstring>
#include <stdexcept>

namespace trail::sensors::bag {

namespace {

struct DecodeError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// ------------------------------------------------------------------ ROS 1 serialization

class Ros1In {
 public:
  Ros1In(const std::uint8_t* b, std::size_t n) : b_(b), n_(n) {}
  template <typename T>
  T get(const char* what) {
    need(sizeof(T), what);
    T v;
    std::memcpy(&v, b_ + pos_, sizeof(T));  // ROS 1 is little-endian, as is this host
    pos_ += sizeof(T);
    return v;
  }
  std::string str(const char* what) {
    const std::uint32_t len = get<std::uint32_t>(what);
    need(len, what);
    std::string s(reinterpret_cast<const char*>(b_ + pos_), len);
    pos_ += len;
    return s;
  }
  void bytes(std::uint32_t len, std::vector<std::uint8_t>* out, const char* what) {
    need(len, what);
    out->assign(b_ + pos_, b_ + pos_ + len);
    pos_ += len;
  }
  std::size_t remaining() const { return n_ - pos_; }
  std::size_t pos() const { return pos_; }

 private:
  void need(std::size_t k, const char* what) const {
    if (k > n_ - pos_)
      throw DecodeError(std::string("truncated at byte ") + std::to_string(pos_) + " of " +
                        std::to_string(n_) + " reading " + what + " (needs " +
                        std::to_string(k) + " bytes)");
  }
  const std::uint8_t* b_;
  std::size_t n_;
  std::size_t pos_ = 0;
};

class Ros1Out {
 public:
  template <typename T>
  void put(T v) {
    const auto* p = reinterpret_cast<const std::uint8_t*>(&v);
    b_.insert(b_.end(), p, p + sizeof(T));
  }
  void str(const std::string& s) {
    put<std::uint32_t>(std::uint32_t(s.size()));
    b_.insert(b_.end(), s.begin(), s.end());
  }
  std::vector<std::uint8_t> b_;
};

HeaderMsg ros1_header(Ros1In& in) {
  HeaderMsg h;
  h.seq = in.get<std::uint32_t>("header.seq");
  h.sec = in.get<std::uint32_t>("header.stamp.sec");
  h.nsec = in.get<std::uint32_t>("header.stamp.nsec");
  h.frame_id = in.str("header.frame_id");
  return h;
}

void ros1_header(Ros1Out& out, const HeaderMsg& h) {
  out.put<std::uint32_t>(h.seq);
  out.put<std::uint32_t>(std::uint32_t(h.sec));
  out.put<std::uint32_t>(h.nsec);
  out.str(h.frame_id);
}

// ------------------------------------------------------------------ CDR (fastcdr 1.0)

using eprosima::fastcdr::Cdr;
using eprosima::fastcdr::FastBuffer;

// fastcdr reads through a non-const buffer pointer but does not write to it.
struct CdrIn {
  CdrIn(const std::uint8_t* b, std::size_t n)
      : buf(reinterpret_cast<char*>(const_cast<std::uint8_t*>(b)), n), cdr(buf, Cdr::DEFAULT_ENDIAN, Cdr::DDS_CDR), n(n) {
    if (n < 4) throw DecodeError("shorter than the 4-byte CDR encapsulation header");
    cdr.read_encapsulation();
  }
  std::size_t remaining() const { return n - cdr.getSerializedDataLength(); }
  // A sequence length is checked against the bytes left before anything is allocated.
  std::uint32_t length(std::size_t min_element_size, const char* what) {
    std::uint32_t len;
    cdr >> len;
    if (std::size_t(len) * min_element_size > remaining())
      throw DecodeError(std::string("truncated: ") + what + " claims " + std::to_string(len) +
                        " elements but only " + std::to_string(remaining()) + " bytes are left");
    return len;
  }
  std::string str(const char* what) {
    const std::uint32_t len = length(1, what);  // includes the terminating NUL
    std::string s(len, '\0');
    if (len > 0) cdr.deserializeArray(&s[0], len);
    if (!s.empty() && s.back() == '\0') s.pop_back();
    return s;
  }
  FastBuffer buf;
  Cdr cdr;
  std::size_t n;
};

HeaderMsg cdr_header(CdrIn& in) {
  HeaderMsg h;
  std::int32_t sec;
  std::uint32_t nsec;
  in.cdr >> sec >> nsec;
  h.sec = sec;
  h.nsec = nsec;
  h.frame_id = in.str("header.frame_id");
  return h;
}

// Serializes into a zeroed buffer of a known upper bound, so alignment padding (which
// fastcdr skips over without writing) is deterministic.
struct CdrOut {
  explicit CdrOut(std::size_t capacity)
      : storage(capacity, '\0'), buf(storage.data(), capacity),
        cdr(buf, Cdr::DEFAULT_ENDIAN, Cdr::DDS_CDR) {
    cdr.serialize_encapsulation();
  }
  void str(const std::string& s) {
    cdr << std::uint32_t(s.size() + 1);
    cdr.serializeArray(s.c_str(), s.size() + 1);
  }
  std::vector<std::uint8_t> bytes() const {
    const auto* p = reinterpret_cast<const std::uint8_t*>(storage.data());
    return std::vector<std::uint8_t>(p, p + cdr.getSerializedDataLength());
  }
  std::vector<char> storage;
  FastBuffer buf;
  Cdr cdr;
};

void cdr_header(CdrOut& out, const HeaderMsg& h) {
  out.cdr << std::int32_t(h.sec) << h.nsec;
  out.str(h.frame_id);
}

void check_stamp(const HeaderMsg& h) {
  if (h.nsec >= 1000000000u)
    throw DecodeError("header stamp nanoseconds " + std::to_string(h.nsec) + " >= 1e9");
}

template <typename F>
bool guarded(F&& f, std::string* error) {
  try {
    f();
    return true;
  } catch (const DecodeError& e) {
    *error = e.what();
  } catch (const std::exception& e) {  // fastcdr's NotEnoughMemoryException and friends
    *error = std::string("truncated or malformed CDR: ") + e.what();
  }
  return false;
}

}  // namespace

int point_field_size(std::uint8_t datatype) {
  switch (datatype) {
    case kInt8: case kUint8: return 1;
    case kInt16: case kUint16: return 2;
    case kInt32: case kUint32: case kFloat32: return 4;
    case kFloat64: return 8;
    default: return 0;
  }
}

std::string type_name(const std::string& package, const std::string& msg, Encoding enc) {
  return enc == Encoding::kRos1 ? package + "/" + msg : package + "/msg/" + msg;
}

bool decode(const std::uint8_t* b, std::size_t n, Encoding enc, HeaderMsg* out, std::string* error) {
  return guarded([&] {
    if (enc == Encoding::kRos1) {
      Ros1In in(b, n);
      *out = ros1_header(in);
    } else {
      CdrIn in(b, n);
      *out = cdr_header(in);
    }
    check_stamp(*out);
  }, error);
}

bool decode(const std::uint8_t* b, std::size_t n, Encoding enc, ImuMsg* out, std::string* error) {
  return guarded([&] {
    ImuMsg m;
    double cov[9];
    if (enc == Encoding::kRos1) {
      Ros1In in(b, n);
      m.header = ros1_header(in);
      for (int i = 0; i < 4; ++i) m.orientation_xyzw[i] = in.get<double>("orientation");
      for (double& c : cov) c = in.get<double>("orientation_covariance");
      for (int i = 0; i < 3; ++i) m.angular_velocity[i] = in.get<double>("angular_velocity");
      for (double& c : cov) c = in.get<double>("angular_velocity_covariance");
      for (int i = 0; i < 3; ++i) m.linear_acceleration[i] = in.get<double>("linear_acceleration");
      for (double& c : cov) c = in.get<double>("linear_acceleration_covariance");
    } else {
      CdrIn in(b, n);
      m.header = cdr_header(in);
      in.cdr.deserializeArray(m.orientation_xyzw.data(), 4);
      in.cdr.deserializeArray(cov, 9);
      in.cdr.deserializeArray(m.angular_velocity.data(), 3);
      in.cdr.deserializeArray(cov, 9);
      in.cdr.deserializeArray(m.linear_acceleration.data(), 3);
      in.cdr.deserializeArray(cov, 9);
    }
    check_stamp(m.header);
    *out = m;
  }, error);
}

bool decode(const std::uint8_t* b, std::size_t n, Encoding enc, PointCloud2Msg* out,
            std::string* error) {
  return guarded([&] {
    PointCloud2Msg m;
    if (enc == Encoding::kRos1) {
      Ros1In in(b, n);
      m.header = ros1_header(in);
      m.height = in.get<std::uint32_t>("height");
      m.width = in.get<std::uint32_t>("width");
      const std::uint32_t nf = in.get<std::uint32_t>("fields length");
      if (std::size_t(nf) * 13 > in.remaining())
        throw DecodeError("truncated: fields claims " + std::to_string(nf) + " entries");
      m.fields.resize(nf);
      for (auto& f : m.fields) {
        f.name = in.str("field.name");
        f.offset = in.get<std::uint32_t>("field.offset");
        f.datatype = in.get<std::uint8_t>("field.datatype");
        f.count = in.get<std::uint32_t>("field.count");
      }
      m.is_bigendian = in.get<std::uint8_t>("is_bigendian") != 0;
      m.point_step = in.get<std::uint32_t>("point_step");
      m.row_step = in.get<std::uint32_t>("row_step");
      in.bytes(in.get<std::uint32_t>("data length"), &m.data, "data");
      m.is_dense = in.get<std::uint8_t>("is_dense") != 0;
    } else {
      CdrIn in(b, n);
      m.header = cdr_header(in);
      in.cdr >> m.height >> m.width;
      const std::uint32_t nf = in.length(13, "fields");
      m.fields.resize(nf);
      for (auto& f : m.fields) {
        f.name = in.str("field.name");
        in.cdr >> f.offset >> f.datatype >> f.count;
      }
      in.cdr >> m.is_bigendian >> m.point_step >> m.row_step;
      const std::uint32_t nd = in.length(1, "data");
      m.data.resize(nd);
      if (nd > 0) in.cdr.deserializeArray(m.data.data(), nd);
      in.cdr >> m.is_dense;
    }
    check_stamp(m.header);
    *out = std::move(m);
  }, error);
}

bool is_livox_custom_type(const std::string& type, Encoding enc) {
  for (const char* pkg : {"livox_ros_driver", "livox_ros_driver2"})
    if (type == type_name(pkg, "CustomMsg", enc)) return true;
  return false;
}

bool decode(const std::uint8_t* b, std::size_t n, Encoding enc, LivoxCustomMsg* out, std::string* error) {
  // A point is 19 bytes packed (ROS 1); in CDR each uint32 offset_time aligns to 4, so 20
  // apart, the last one 19 long.
  constexpr std::size_t kPointBytes = 19;
  return guarded([&] {
    LivoxCustomMsg m;
    if (enc == Encoding::kRos1) {
      Ros1In in(b, n);
      m.header = ros1_header(in);
      m.timebase = in.get<std::uint64_t>("timebase");
      m.point_num = in.get<std::uint32_t>("point_num");
      m.lidar_id = in.get<std::uint8_t>("lidar_id");
      for (int i = 0; i < 3; ++i) in.get<std::uint8_t>("rsvd");
      const std::uint32_t np = in.get<std::uint32_t>("points length");
      if (std::size_t(np) * kPointBytes > in.remaining())
        throw DecodeError("truncated: points claims " + std::to_string(np) + " entries but only " +
                          std::to_string(in.remaining()) + " bytes are left");
      m.points.resize(np);
      for (auto& p : m.points) {
        p.offset_time = in.get<std::uint32_t>("point.offset_time");
        p.x = in.get<float>("point.x");
        p.y = in.get<float>("point.y");
        p.z = in.get<float>("point.z");
        p.reflectivity = in.get<std::uint8_t>("point.reflectivity");
        p.tag = in.get<std::uint8_t>("point.tag");
        p.line = in.get<std::uint8_t>("point.line");
      }
    } else {
      CdrIn in(b, n);
      m.header = cdr_header(in);
      std::uint8_t rsvd[3];
      in.cdr >> m.timebase >> m.point_num >> m.lidar_id;
      in.cdr.deserializeArray(rsvd, 3);
      const std::uint32_t np = in.length(kPointBytes, "points");
      m.points.resize(np);
      for (auto& p : m.points) in.cdr >> p.offset_time >> p.x >> p.y >> p.z >> p.reflectivity >> p.tag >> p.line;
    }
    check_stamp(m.header);
    *out = std::move(m);
  }, error);
}

std::vector<std::uint8_t> encode(const HeaderMsg& h, Encoding enc) {
  if (enc == Encoding::kRos1) {
    Ros1Out out;
    ros1_header(out, h);
    return out.b_;
  }
  CdrOut out(32 + h.frame_id.size());
  cdr_header(out, h);
  return out.bytes();
}

std::vector<std::uint8_t> encode(const ImuMsg& m, Encoding enc) {
  const double zero9[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
  if (enc == Encoding::kRos1) {
    Ros1Out out;
    ros1_header(out, m.header);
    for (int i = 0; i < 4; ++i) out.put<double>(m.orientation_xyzw[i]);
    for (double c : zero9) out.put<double>(c);
    for (int i = 0; i < 3; ++i) out.put<double>(m.angular_velocity[i]);
    for (double c : zero9) out.put<double>(c);
    for (int i = 0; i < 3; ++i) out.put<double>(m.linear_acceleration[i]);
    for (double c : zero9) out.put<double>(c);
    return out.b_;
  }
  CdrOut out(32 + m.header.frame_id.size() + 8 * (4 + 3 + 3 + 27));
  cdr_header(out, m.header);
  out.cdr.serializeArray(m.orientation_xyzw.data(), 4);
  out.cdr.serializeArray(zero9, 9);
  out.cdr.serializeArray(m.angular_velocity.data(), 3);
  out.cdr.serializeArray(zero9, 9);
  out.cdr.serializeArray(m.linear_acceleration.data(), 3);
  out.cdr.serializeArray(zero9, 9);
  return out.bytes();
}

std::vector<std::uint8_t> encode(const PointCloud2Msg& m, Encoding enc) {
  if (enc == Encoding::kRos1) {
    Ros1Out out;
    ros1_header(out, m.header);
    out.put<std::uint32_t>(m.height);
    out.put<std::uint32_t>(m.width);
    out.put<std::uint32_t>(std::uint32_t(m.fields.size()));
    for (const auto& f : m.fields) {
      out.str(f.name);
      out.put<std::uint32_t>(f.offset);
      out.put<std::uint8_t>(f.datatype);
      out.put<std::uint32_t>(f.count);
    }
    out.put<std::uint8_t>(m.is_bigendian ? 1 : 0);
    out.put<std::uint32_t>(m.point_step);
    out.put<std::uint32_t>(m.row_step);
    out.put<std::uint32_t>(std::uint32_t(m.data.size()));
    out.b_.insert(out.b_.end(), m.data.begin(), m.data.end());
    out.put<std::uint8_t>(m.is_dense ? 1 : 0);
    return out.b_;
  }
  std::size_t capacity = 64 + m.header.frame_id.size() + m.data.size();
  for (const auto& f : m.fields) capacity += 24 + f.name.size();
  CdrOut out(capacity);
  cdr_header(out, m.header);
  out.cdr << m.height << m.width << std::uint32_t(m.fields.size());
  for (const auto& f : m.fields) {
    out.str(f.name);
    out.cdr << f.offset << f.datatype << f.count;
  }
  out.cdr << m.is_bigendian << m.point_step << m.row_step << std::uint32_t(m.data.size());
  if (!m.data.empty()) out.cdr.serializeArray(m.data.data(), m.data.size());
  out.cdr << m.is_dense;
  return out.bytes();
}

std::vector<std::uint8_t> encode(const LivoxCustomMsg& m, Encoding enc) {
  const std::uint8_t rsvd[3] = {0, 0, 0};
  if (enc == Encoding::kRos1) {
    Ros1Out out;
    ros1_header(out, m.header);
    out.put<std::uint64_t>(m.timebase);
    out.put<std::uint32_t>(m.point_num);
    out.put<std::uint8_t>(m.lidar_id);
    for (std::uint8_t r : rsvd) out.put<std::uint8_t>(r);
    out.put<std::uint32_t>(std::uint32_t(m.points.size()));
    for (const auto& p : m.points) {
      out.put<std::uint32_t>(p.offset_time);
      out.put<float>(p.x);
      out.put<float>(p.y);
      out.put<float>(p.z);
      out.put<std::uint8_t>(p.reflectivity);
      out.put<std::uint8_t>(p.tag);
      out.put<std::uint8_t>(p.line);
    }
    return out.b_;
  }
  CdrOut out(64 + m.header.frame_id.size() + 20 * m.points.size());
  cdr_header(out, m.header);
  out.cdr << m.timebase << m.point_num << m.lidar_id;
  out.cdr.serializeArray(rsvd, 3);
  out.cdr << std::uint32_t(m.points.size());
  for (const auto& p : m.points) out.cdr << p.offset_time << p.x << p.y << p.z << p.reflectivity << p.tag << p.line;
  return out.bytes();
}

const Ros1TypeInfo* find_ros1_type(const std::string& datatype) {
  static const Ros1TypeInfo known[] = {ros1_header_type(), ros1_imu_type(), ros1_point_cloud2_type()};
  for (const Ros1TypeInfo& t : known)
    if (datatype == t.datatype) return &t;
  return nullptr;
}

Ros1TypeInfo ros1_header_type() {
  return {"std_msgs/Header", "2176decaecbce78abc3b96ef049fabed",
          "uint32 seq\ntime stamp\nstring frame_id\n"};
}

Ros1TypeInfo ros1_imu_type() {
  return {"sensor_msgs/Imu", "6a62c6daae103f4ff57a132d6f95cec2",
          "Header header\ngeometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\n"
          "geometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\n"
          "geometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance\n"
          "================================================================================\n"
          "MSG: std_msgs/Header\nuint32 seq\ntime stamp\nstring frame_id\n"
          "================================================================================\n"
          "MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n"
          "================================================================================\n"
          "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n"};
}

Ros1TypeInfo ros1_point_cloud2_type() {
  return {"sensor_msgs/PointCloud2", "1158d486dd51d683ce2f1be655c3c181",
          "Header header\nuint32 height\nuint32 width\nPointField[] fields\nbool is_bigendian\n"
          "uint32 point_step\nuint32 row_step\nuint8[] data\nbool is_dense\n"
          "================================================================================\n"
          "MSG: std_msgs/Header\nuint32 seq\ntime stamp\nstring frame_id\n"
          "================================================================================\n"
          "MSG: sensor_msgs/PointField\nuint8 INT8    = 1\nuint8 UINT8   = 2\nuint8 INT16   = 3\n"
          "uint8 UINT16  = 4\nuint8 INT32   = 5\nuint8 UINT32  = 6\nuint8 FLOAT32 = 7\n"
          "uint8 FLOAT64 = 8\nstring name\nuint32 offset\nuint8  datatype\nuint32 count\n"};
}

}  // namespace trail::sensors::bag
