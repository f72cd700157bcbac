// ROS 1 bags through rosbag_storage: reading raw message bytes and writing raw bytes.
#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sys/types.h>

#include <cstdio>
#include <cstring>
#include <map>
#include <set>
#include <vector>

#include "sensors/bag/bag_writer.hpp"
#include "sensors/bag/storage.hpp"

namespace trail::sensors::bag {
namespace {

// A message whose bytes are already ROS 1 serialized; rosbag writes it through the traits
// below, the same way it copies a MessageInstance between bags.
struct RawRos1Message {
  std::string datatype, md5sum, definition;
  const std::vector<std::uint8_t>* bytes = nullptr;
};

}  // namespace
}  // namespace trail::sensors::bag

namespace ros {
namespace message_traits {
template <>
struct MD5Sum<trail::sensors::bag::RawRos1Message> {
  static const char* value(const trail::sensors::bag::RawRos1Message& m) { return m.md5sum.c_str(); }
};
template <>
struct DataType<trail::sensors::bag::RawRos1Message> {
  static const char* value(const trail::sensors::bag::RawRos1Message& m) { return m.datatype.c_str(); }
};
template <>
struct Definition<trail::sensors::bag::RawRos1Message> {
  static const char* value(const trail::sensors::bag::RawRos1Message& m) {
    return m.definition.c_str();
  }
};
}  // namespace message_traits
namespace serialization {
template <>
struct Serializer<trail::sensors::bag::RawRos1Message> {
  template <typename Stream>
  static void write(Stream& stream, const trail::sensors::bag::RawRos1Message& m) {
    if (!m.bytes->empty())
      std::memcpy(stream.advance(std::uint32_t(m.bytes->size())), m.bytes->data(), m.bytes->size());
  }
  static std::uint32_t serializedLength(const trail::sensors::bag::RawRos1Message& m) {
    return std::uint32_t(m.bytes->size());
  }
};
}  // namespace serialization
}  // namespace ros

namespace trail::sensors::bag {
namespace {

// Structural check of a ROS 1 bag (format 2.0) before rosbag_storage reads it. rosbag trusts
// every length and offset in the file: a corrupt bag makes it allocate gigabytes, read past
// its buffers or follow a null connection. So every record it will follow is walked here
// first and checked against the file: record and field lengths, the file header, the
// connection and chunk-info records at index_pos, each chunk and the index records after
// it, and (uncompressed chunks) that every index entry points at a message record inside
// its chunk. Compressed chunks are checked up to their declared size only; their contents
// are rosbag's to decode.
class Ros1Check {
 public:
  bool run(const std::string& path, std::string* why) {
    f_ = std::fopen(path.c_str(), "rb");
    if (!f_) return bad(why, "cannot open");
    const bool ok = walk(why);
    std::fclose(f_);
    f_ = nullptr;
    return ok;
  }

 private:
  using Fields = std::map<std::string, std::string>;
  struct Record {
    std::uint64_t pos = 0;       // of the header length
    Fields fields;
    std::uint32_t data_len = 0;
    std::uint64_t data_pos = 0;  // first byte of the data
    std::uint64_t end() const { return data_pos + data_len; }
  };
  static constexpr std::uint64_t kMaxHeaderBytes = 64u << 20;  // definitions are a few kB
  static constexpr std::uint64_t kMaxChunkBytes = 1u << 30;    // rosbag's default is 768 kB

  static bool bad(std::string* why, const std::string& m) {
    *why = m;
    return false;
  }
  bool read_at(std::uint64_t pos, void* dst, std::size_t n) {
    return pos <= size_ && n <= size_ - pos && fseeko(f_, off_t(pos), SEEK_SET) == 0 &&
           std::fread(dst, 1, n, f_) == n;
  }
  static bool parse_fields(const std::string& b, Fields* out) {
    out->clear();
    std::size_t p = 0;
    while (p < b.size()) {
      if (b.size() - p < 4) return false;
      std::uint32_t len;
      std::memcpy(&len, b.data() + p, 4);
      p += 4;
      if (len > b.size() - p) return false;
      const std::string field = b.substr(p, len);
      p += len;
      const std::size_t eq = field.find('=');
      if (eq == std::string::npos) return false;
      (*out)[field.substr(0, eq)] = field.substr(eq + 1);
    }
    return true;
  }
  // One record at pos, which must end at or before limit.
  bool record(std::uint64_t pos, std::uint64_t limit, const char* what, Record* r,
              std::string* why) {
    const std::string at = std::string(what) + " record at byte " + std::to_string(pos);
    std::uint32_t header_len;
    if (limit > size_ || pos > limit || limit - pos < 4 || !read_at(pos, &header_len, 4))
      return bad(why, at + ": truncated (no header length)");
    if (header_len > kMaxHeaderBytes || header_len > limit - pos - 4)
      return bad(why, at + ": header length " + std::to_string(header_len) +
                          " runs past the end of its " + (limit == size_ ? "file" : "chunk"));
    std::string header(header_len, '\0');
    if (!read_at(pos + 4, &header[0], header_len) || !parse_fields(header, &r->fields))
      return bad(why, at + ": malformed header fields");
    const std::uint64_t dl_pos = pos + 4 + header_len;
    if (limit - dl_pos < 4 || !read_at(dl_pos, &r->data_len, 4))
      return bad(why, at + ": truncated (no data length)");
    if (r->data_len > limit - dl_pos - 4)
      return bad(why, at + ": data length " + std::to_string(r->data_len) + " runs past the end of its " +
                          (limit == size_ ? "file" : "chunk"));
    r->pos = pos;
    r->data_pos = dl_pos + 4;
    return true;
  }
  template <typename T>
  static bool field(const Record& r, const char* name, T* v) {
    const auto it = r.fields.find(name);
    if (it == r.fields.end() || it->second.size() != sizeof(T)) return false;
    std::memcpy(v, it->second.data(), sizeof(T));
    return true;
  }
  static bool op_is(const Record& r, std::uint8_t op) {
    std::uint8_t v;
    return field(r, "op", &v) && v == op;
  }

  bool walk(std::string* why) {
    if (fseeko(f_, 0, SEEK_END) != 0) return bad(why, "cannot seek");
    size_ = std::uint64_t(ftello(f_));
    Record fh;
    if (!record(13, size_, "file header", &fh, why)) return false;
    std::uint64_t index_pos;
    std::uint32_t conn_count, chunk_count;
    if (!op_is(fh, 0x03) || !field(fh, "index_pos", &index_pos) ||
        !field(fh, "conn_count", &conn_count) || !field(fh, "chunk_count", &chunk_count))
      return bad(why, "file header record at byte 13 lacks op/index_pos/conn_count/chunk_count");
    if (index_pos == 0)
      return bad(why, "the bag is not indexed (index_pos 0; was the recording cut off? "
                      "`rosbag reindex` repairs it)");
    if (index_pos < fh.end() || index_pos >= size_)
      return bad(why, "file header: index_pos " + std::to_string(index_pos) +
                      " is outside the file's record area (" + std::to_string(fh.end()) + ".." +
                      std::to_string(size_) + ")");
    // The index: conn_count connection records, then chunk_count chunk-info records.
    std::set<std::uint32_t> conns;
    std::uint64_t pos = index_pos;
    for (std::uint32_t i = 0; i < conn_count; ++i) {
      Record r;
      if (!record(pos, size_, "connection", &r, why)) return false;
      std::uint32_t id;
      Fields conn_header;
      std::string data(r.data_len, '\0');
      if (!op_is(r, 0x07) || !field(r, "conn", &id) || !r.fields.count("topic") ||
          !read_at(r.data_pos, &data[0], r.data_len) || !parse_fields(data, &conn_header))
        return bad(why, "connection record at byte " + std::to_string(pos) + " is malformed");
      conns.insert(id);
      pos = r.end();
    }
    struct ChunkRef {
      std::uint64_t pos;
      std::size_t connections;
    };
    std::vector<ChunkRef> chunks;
    for (std::uint32_t i = 0; i < chunk_count; ++i) {
      Record r;
      if (!record(pos, size_, "chunk info", &r, why)) return false;
      std::uint32_t ver, count;
      std::uint64_t chunk_pos, t;
      const std::string at = "chunk info record at byte " + std::to_string(pos);
      if (!op_is(r, 0x06) || !field(r, "ver", &ver) || ver != 1 || !field(r, "chunk_pos", &chunk_pos) ||
          !field(r, "start_time", &t) || !field(r, "end_time", &t) || !field(r, "count", &count))
        return bad(why, at + " is malformed");
      if (std::uint64_t(count) * 8 != r.data_len)
        return bad(why, at + ": " + std::to_string(count) + " connections need " +
                        std::to_string(std::uint64_t(count) * 8) + " data bytes, it has " +
                        std::to_string(r.data_len));
      std::set<std::uint32_t> ids;
      for (std::uint32_t k = 0; k < count; ++k) {
        std::uint32_t id;
        if (!read_at(r.data_pos + 8 * std::uint64_t(k), &id, 4)) return bad(why, at + ": truncated");
        if (!conns.count(id)) return bad(why, at + ": unknown connection " + std::to_string(id));
        ids.insert(id);
      }
      chunks.push_back({chunk_pos, ids.size()});
      pos = r.end();
    }
    for (const ChunkRef& c : chunks)
      if (!check_chunk(c.pos, c.connections, index_pos, fh.end(), conns, why)) return false;
    return true;
  }

  bool check_chunk(std::uint64_t chunk_pos, std::size_t connections, std::uint64_t index_pos,
                   std::uint64_t first, const std::set<std::uint32_t>& conns, std::string* why) {
    const std::string at = "chunk at byte " + std::to_string(chunk_pos);
    if (chunk_pos < first || chunk_pos >= index_pos)
      return bad(why, at + ": outside the chunk area (" + std::to_string(first) + ".." +
                      std::to_string(index_pos) + ")");
    Record c;
    if (!record(chunk_pos, index_pos, "chunk", &c, why)) return false;
    std::uint32_t size;
    const auto comp = c.fields.find("compression");
    if (!op_is(c, 0x05) || comp == c.fields.end() || !field(c, "size", &size))
      return bad(why, at + ": not a chunk record (op/compression/size)");
    const bool raw = comp->second == "none";
    if (!raw && comp->second != "bz2" && comp->second != "lz4")
      return bad(why, at + ": unknown compression '" + comp->second + "'");
    if (raw && size != c.data_len)
      return bad(why, at + ": uncompressed chunk of " + std::to_string(c.data_len) +
                      " bytes claims size " + std::to_string(size));
    if (size > kMaxChunkBytes)
      return bad(why, at + ": chunk size " + std::to_string(size) + " bytes is implausible");
    // Message records inside an uncompressed chunk, by offset from its data start.
    std::set<std::uint32_t> messages;
    if (raw) {
      for (std::uint64_t p = c.data_pos; p < c.end();) {
        Record m;
        if (!record(p, c.end(), "chunk entry", &m, why)) return false;
        std::uint8_t op = 0;
        field(m, "op", &op);
        if (op == 0x02) {
          std::uint32_t id;
          std::uint64_t t;
          if (!field(m, "conn", &id) || !field(m, "time", &t))
            return bad(why, "message record at byte " + std::to_string(p) + " lacks conn/time");
          messages.insert(std::uint32_t(p - c.data_pos));
        } else if (op != 0x07 && op != 0x01) {
          return bad(why, "record at byte " + std::to_string(p) + " in " + at + " has op " +
                          std::to_string(op));
        }
        p = m.end();
      }
    }
    // rosbag reads one index record per connection of the chunk right after it.
    std::uint64_t pos = c.end();
    for (std::size_t i = 0; i < connections; ++i) {
      Record r;
      if (!record(pos, index_pos, "index data", &r, why)) return false;
      std::uint32_t ver, id, count;
      const std::string ri = "index data record at byte " + std::to_string(pos);
      if (!op_is(r, 0x04) || !field(r, "ver", &ver) || ver != 1 || !field(r, "conn", &id) ||
          !field(r, "count", &count))
        return bad(why, ri + " is malformed");
      if (!conns.count(id)) return bad(why, ri + ": unknown connection " + std::to_string(id));
      if (std::uint64_t(count) * 12 != r.data_len)
        return bad(why, ri + ": " + std::to_string(count) + " entries need " +
                        std::to_string(std::uint64_t(count) * 12) + " data bytes, it has " +
                        std::to_string(r.data_len));
      std::vector<std::uint32_t> e(3 * std::size_t(count));
      if (count > 0 && !read_at(r.data_pos, e.data(), 12 * std::size_t(count)))
        return bad(why, ri + ": truncated");
      for (std::uint32_t k = 0; k < count; ++k) {
        const std::uint32_t offset = e[3 * k + 2];
        if (raw ? !messages.count(offset) : offset >= size)
          return bad(why, ri + ": entry " + std::to_string(k) + " points at offset " +
                          std::to_string(offset) + ", not at a message record of its chunk");
      }
      pos = r.end();
    }
    return true;
  }

  std::FILE* f_ = nullptr;
  std::uint64_t size_ = 0;
};

class Ros1Storage final : public Storage {
 public:
  bool open(const std::string& path, std::string* error) {
    path_ = path;
    std::string why;
    if (!Ros1Check().run(path, &why)) {
      *error = path + ": corrupt ROS 1 bag: " + why;
      return false;
    }
    try {
      bag_.open(path, rosbag::bagmode::Read);
      rosbag::View all(bag_);
      std::map<std::string, std::size_t> index;
      for (const rosbag::ConnectionInfo* c : all.getConnections()) {
        if (index.count(c->topic)) continue;
        index[c->topic] = topics_.size();
        topics_.push_back({c->topic, c->datatype, 0});
      }
      for (auto& t : topics_) t.count = std::int64_t(rosbag::View(bag_, rosbag::TopicQuery(t.name)).size());
    } catch (const std::exception& e) {
      *error = path + ": cannot read ROS 1 bag: " + e.what();
      return false;
    }
    return true;
  }
  Encoding encoding() const override { return Encoding::kRos1; }
  const std::vector<TopicInfo>& topics() const override { return topics_; }

  bool for_each(const std::vector<std::string>& topics,
                const std::function<bool(const RawMessage&)>& visit, std::string* error) override {
    try {
      rosbag::View view(bag_, rosbag::TopicQuery(topics));
      std::vector<std::uint8_t> buf;
      for (const rosbag::MessageInstance& m : view) {
        const std::string& topic = m.getTopic();
        buf.resize(m.size());
        ros::serialization::OStream s(buf.data(), std::uint32_t(buf.size()));
        m.write(s);
        RawMessage raw;
        raw.topic = &topic;
        raw.bag_time_ns = std::int64_t(m.getTime().toNSec());
        raw.data = buf.data();
        raw.size = buf.size();
        if (!visit(raw)) return false;
      }
    } catch (const std::exception& e) {
      *error = path_ + ": reading ROS 1 bag failed: " + e.what();
      return false;
    }
    return true;
  }

 private:
  std::string path_;
  rosbag::Bag bag_;
  std::vector<TopicInfo> topics_;
};

class Ros1Writer final : public BagWriter {
 public:
  bool open(const std::string& path, std::string* error) {
    path_ = path;
    try {
      bag_.open(path, rosbag::bagmode::Write);
    } catch (const std::exception& e) {
      *error = path + ": cannot create ROS 1 bag: " + e.what();
      return false;
    }
    return true;
  }
  bool write(const std::string& topic, const std::string& type, std::int64_t bag_time_ns,
             const std::vector<std::uint8_t>& bytes, std::string* error) override {
    RawRos1Message m;
    m.datatype = type;
    m.md5sum = "*";
    if (const Ros1TypeInfo* info = find_ros1_type(type)) {
      m.md5sum = info->md5sum;
      m.definition = info->definition;
    }
    m.bytes = &bytes;
    try {
      ros::Time t;
      t.fromNSec(std::uint64_t(bag_time_ns));
      bag_.write(topic, t, m);
    } catch (const std::exception& e) {
      *error = path_ + ": writing " + topic + " failed: " + e.what();
      return false;
    }
    return true;
  }
  bool close(std::string* error) override {
    try {
      bag_.close();
    } catch (const std::exception& e) {
      *error = path_ + ": closing failed: " + e.what();
      return false;
    }
    return true;
  }

 private:
  std::string path_;
  rosbag::Bag bag_;
};

}  // namespace

std::unique_ptr<Storage> open_ros1_storage(const std::string& path, std::string* error) {
  auto s = std::make_unique<Ros1Storage>();
  if (!s->open(path, error)) return nullptr;
  return s;
}

std::unique_ptr<BagWriter> create_ros1_writer(const std::string& path, std::string* error) {
  auto w = std::make_unique<Ros1Writer>();
  if (!w->open(path, error)) return nullptr;
  return w;
}

}  // namespace trail::sensors::bag
