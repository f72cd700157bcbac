// MCAP storage (https://mcap.dev/spec, major version 0): ROS 2's default bag format since
// Iron, and a container some ROS 1 tools write too. Read: the summary section (schemas,
// channels, per-channel message counts) when the file has one, else every chunk once; the
// data section's record headers for where each chunk lies; then the messages, chunks
// decompressed (zstd, lz4 frames, or none) only when their first message is due. Every
// length is checked against its file or chunk before anything is allocated or read; chunk
// CRCs are verified when present. The writer is mcap_writer.cpp.
//
// Message order: by log_time within a file (ties in file order), as the sqlite3 storage's
// ORDER BY timestamp; chunks are merged, so overlapping chunks are fine. Files of a split
// bag one after the other.
#include <lz4frame.h>
#include <zstd.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <queue>
#include <set>
#include <tuple>

#include "sensors/bag/mcap_impl.hpp"
#include "sensors/bag/storage.hpp"

namespace trail::sensors::bag {
namespace {

using namespace mcap;

constexpr std::uint64_t kMaxChunkBytes = std::uint64_t{1} << 30;  // uncompressed; writers use ~1 MB
constexpr std::uint64_t kMaxRecordBytes = std::uint64_t{1} << 32;  // outside chunks
constexpr const char* kCutShort =
    " (no Footer: the recording was cut short? `mcap recover` rewrites what is left)";

/// Bounds-checked little-endian reads over one record's content.
class Cursor {
 public:
  Cursor(const std::uint8_t* p, std::size_t n) : p_(p), n_(n) {}
  bool u16(std::uint16_t* v) { return fixed(v, 2); }
  bool u32(std::uint32_t* v) { return fixed(v, 4); }
  bool u64(std::uint64_t* v) { return fixed(v, 8); }
  bool str(std::string* s) {
    std::uint32_t len;
    if (!u32(&len) || len > n_ - off_) return false;
    s->assign(reinterpret_cast<const char*>(p_ + off_), len);
    off_ += len;
    return true;
  }
  /// A uint32- or uint64-length-prefixed byte range, not copied.
  bool bytes32(const std::uint8_t** b, std::size_t* len) {
    std::uint32_t l;
    return u32(&l) && span(l, b, len);
  }
  bool bytes64(const std::uint8_t** b, std::size_t* len) {
    std::uint64_t l;
    return u64(&l) && span(l, b, len);
  }
  /// A Map (uint32 byte length, then entries): read_entry(Cursor&) reads one entry.
  template <class ReadEntry>
  bool map(const ReadEntry& read_entry) {
    const std::uint8_t* b;
    std::size_t len;
    if (!bytes32(&b, &len)) return false;
    Cursor c(b, len);
    while (c.off_ < c.n_)
      if (!read_entry(c)) return false;
    return true;
  }
  bool map_ss(std::map<std::string, std::string>* m) {
    return map([m](Cursor& c) {
      std::string k, v;
      if (!c.str(&k) || !c.str(&v)) return false;
      (*m)[k] = v;
      return true;
    });
  }
  bool map_u16_u64(std::map<std::uint16_t, std::uint64_t>* m) {
    return map([m](Cursor& c) {
      std::uint16_t k;
      std::uint64_t v;
      if (!c.u16(&k) || !c.u64(&v)) return false;
      (*m)[k] = v;
      return true;
    });
  }
  /// The rest of the content (a Message record's data).
  void rest(const std::uint8_t** b, std::size_t* len) {
    *b = p_ + off_;
    *len = n_ - off_;
    off_ = n_;
  }

 private:
  template <class T>
  bool fixed(T* v, std::size_t w) {
    if (n_ - off_ < w) return false;
    T x = 0;
    for (std::size_t i = 0; i < w; ++i) x = T(x | (T(p_[off_ + i]) << (8 * i)));
    *v = x;
    off_ += w;
    return true;
  }
  bool span(std::uint64_t l, const std::uint8_t** b, std::size_t* len) {
    if (l > n_ - off_) return false;
    *b = p_ + off_;
    *len = std::size_t(l);
    off_ += std::size_t(l);
    return true;
  }
  const std::uint8_t* p_;
  std::size_t n_, off_ = 0;
};

struct Channel {
  std::uint16_t schema_id = 0;
  std::string topic, message_encoding;
};

/// One MCAP file. open() checks the magic; index() learns the schemas, channels and message
/// counts (from the summary when it has them, else by reading every chunk once) and where
/// each chunk and each unchunked message lies with its first log_time; for_each() then merges
/// them by log_time, decompressing a chunk only when its first message is due.
class McapFile {
 public:
  bool open(const std::string& path, std::string* error) {
    path_ = path;
    std::error_code ec;
    size_ = std::filesystem::file_size(path, ec);
    in_.open(path, std::ios::binary);
    if (ec || !in_) return fail(error, "cannot open");
    std::uint8_t head[8] = {};
    if (size_ < 8 || !read_at(0, head, 8) || std::memcmp(head, kMagic, 8) != 0)
      return fail(error, size_ >= 8 && std::memcmp(head, kMagic, 5) == 0
                             ? "MCAP major version '" + std::string(1, char(head[5])) + "' is not supported (only '0')"
                             : "not an MCAP file (no leading magic)");
    std::uint8_t tail[8];
    has_footer_ = size_ >= 8 + 9 + kFooterRecordBytes + 8 && read_at(size_ - 8, tail, 8) &&
                  std::memcmp(tail, kMagic, 8) == 0;
    data_end_ = has_footer_ ? size_ - 8 - kFooterRecordBytes : size_;
    return true;
  }

  bool index(std::string* error) {
    entries_.clear();
    bool summary_ok = false;
    if (!read_summary(&summary_ok, error)) return false;
    if (!summary_ok) {
      schemas_.clear();
      channels_.clear();
      counts_.clear();
    }
    std::uint8_t op;
    std::uint64_t len;
    std::uint64_t pos = 8;
    if (!record_header(pos, data_end_, &op, &len, error)) return false;
    if (op != kHeader) return fail(error, "the first record is not a Header (op " + std::to_string(op) + ")");
    pos += 9 + len;
    bool data_end = false;
    while (pos < data_end_ && !data_end) {
      if (!record_header(pos, data_end_, &op, &len, error)) return cut_short(error);
      std::uint8_t head[14];
      if (op == kChunk || op == kMessage) {
        // The first log_time: a chunk's message_start_time, a message's log_time.
        const std::size_t need = op == kChunk ? 8 : 14;
        if (len < need || !read_at(pos + 9, head, need))
          return fail(error, std::string(op == kChunk ? "Chunk" : "Message") + " record at byte " +
                                 std::to_string(pos) + " is too short");
        std::uint64_t t;
        Cursor(op == kChunk ? head : head + 6, 8).u64(&t);
        entries_.push_back({pos, t, std::uint32_t(entries_.size())});
      } else if (op == kSchema || op == kChannel) {
        std::vector<std::uint8_t> content;
        if (!record_at(pos, data_end_, &op, &content, error) || !parse_definition(op, content, pos, error))
          return false;
      } else if (op == kDataEnd || op == kFooter) {
        data_end = true;
      }
      pos += 9 + len;
    }
    if (!data_end && pos >= data_end_) {
      if (has_footer_) return fail(error, "no Data End record before the Footer");
      *error = path_ + ": ends after byte " + std::to_string(pos) + " without Data End, Footer or trailing magic";
      return cut_short(error);
    }
    if (summary_ok) return true;
    // No summary to count from: read every chunk once (also for its Schema and Channel records).
    for (const Entry& e : entries_) {
      Loaded l;
      if (!load(e, [](std::uint16_t) { return true; }, &l, error)) return false;
      for (const Msg& m : l.messages) ++counts_[m.channel];
    }
    return true;
  }

  const std::map<std::uint16_t, std::string>& schemas() const { return schemas_; }
  const std::map<std::uint16_t, Channel>& channels() const { return channels_; }
  const std::map<std::uint16_t, std::uint64_t>& counts() const { return counts_; }

  /// The messages on channels want(id) accepts, by log_time (ties in file order), to
  /// visit(channel, log_time, data, size); false from visit stops (*stopped = true).
  template <class Want, class Visit>
  bool for_each(const Want& want, const Visit& visit, bool* stopped, std::string* error) {
    *stopped = false;
    std::vector<const Entry*> order;
    for (const Entry& e : entries_) order.push_back(&e);
    std::stable_sort(order.begin(), order.end(), [](const Entry* a, const Entry* b) { return a->t_first < b->t_first; });
    // Loaded chunks, each freed once its last message has gone out; in a file written in
    // time order one or two are alive at a time.
    std::map<std::uint32_t, Loaded> loaded;
    struct Pending {
      std::uint64_t t;
      std::uint32_t load, idx;
      bool operator>(const Pending& o) const { return std::tie(t, load, idx) > std::tie(o.t, o.load, o.idx); }
    };
    std::priority_queue<Pending, std::vector<Pending>, std::greater<Pending>> heap;
    std::size_t next = 0;
    std::uint32_t loads = 0;
    while (next < order.size() || !heap.empty()) {
      if (next < order.size() && (heap.empty() || order[next]->t_first <= heap.top().t)) {
        Loaded l;
        if (!load(*order[next++], want, &l, error)) return false;
        if (l.messages.empty()) continue;
        for (std::uint32_t i = 0; i < l.messages.size(); ++i) heap.push({l.messages[i].log_time, loads, i});
        l.remaining = l.messages.size();
        loaded.emplace(loads++, std::move(l));
        continue;
      }
      const Pending p = heap.top();
      heap.pop();
      auto it = loaded.find(p.load);
      const Msg& m = it->second.messages[p.idx];
      if (!visit(m.channel, m.log_time, m.data, m.size)) {
        *stopped = true;
        return true;
      }
      if (--it->second.remaining == 0) loaded.erase(it);
    }
    return true;
  }

 private:
  struct Entry {
    std::uint64_t pos;      ///< of the Chunk or Message record
    std::uint64_t t_first;  ///< its earliest log_time (a chunk's message_start_time)
    std::uint32_t file_order;
  };
  struct Msg {
    std::uint16_t channel = 0;
    std::uint64_t log_time = 0;
    const std::uint8_t* data = nullptr;
    std::size_t size = 0;
  };
  /// A record read back: its bytes (and decompressed records) and its wanted messages,
  /// which point into them.
  struct Loaded {
    std::vector<std::uint8_t> content, records;
    std::vector<Msg> messages;
    std::size_t remaining = 0;
  };

  bool fail(std::string* error, const std::string& what) const {
    *error = path_ + ": " + what;
    return false;
  }
  bool cut_short(std::string* error) const {
    if (!has_footer_) *error += kCutShort;
    return false;
  }
  bool read_at(std::uint64_t pos, void* dst, std::size_t n) {
    if (pos > size_ || n > size_ - pos) return false;
    in_.clear();
    in_.seekg(std::streamoff(pos));
    in_.read(static_cast<char*>(dst), std::streamsize(n));
    return bool(in_);
  }
  // Opcode and content length of the record at pos, which must end at or before limit.
  bool record_header(std::uint64_t pos, std::uint64_t limit, std::uint8_t* op, std::uint64_t* len,
                     std::string* error) {
    std::uint8_t h[9];
    const std::string at = "record at byte " + std::to_string(pos);
    if (limit < pos || limit - pos < 9 || !read_at(pos, h, 9))
      return fail(error, at + ": truncated (no opcode and length)");
    Cursor(h + 1, 8).u64(len);
    if (*len > limit - pos - 9)
      return fail(error, at + " (op " + std::to_string(h[0]) + "): length " + std::to_string(*len) +
                             " runs past byte " + std::to_string(limit) + ", the end of its section");
    if (*len > kMaxRecordBytes) return fail(error, at + ": length " + std::to_string(*len) + " is implausible");
    *op = h[0];
    return true;
  }
  bool record_at(std::uint64_t pos, std::uint64_t limit, std::uint8_t* op, std::vector<std::uint8_t>* content,
                 std::string* error) {
    std::uint64_t len;
    if (!record_header(pos, limit, op, &len, error)) return false;
    content->resize(std::size_t(len));
    if (len > 0 && !read_at(pos + 9, content->data(), std::size_t(len)))
      return fail(error, "record at byte " + std::to_string(pos) + ": read failed");
    return true;
  }

  // Schemas, channels and message counts from the summary section. *ok false (no error) when
  // the file has none, or no channel message counts, or counts for channels it lacks.
  bool read_summary(bool* ok, std::string* error) {
    *ok = false;
    if (!has_footer_) return true;
    std::vector<std::uint8_t> footer;
    std::uint8_t op;
    if (!record_at(data_end_, size_ - 8, &op, &footer, error)) return false;
    if (op != kFooter) return fail(error, "the record before the trailing magic is not a Footer");
    std::uint64_t start;
    if (!Cursor(footer.data(), footer.size()).u64(&start)) return fail(error, "short Footer record");
    if (start == 0) return true;
    if (start < 8 || start > data_end_)
      return fail(error, "Footer's summary_start " + std::to_string(start) + " lies outside the file");
    bool have_counts = false;
    std::vector<std::uint8_t> content;
    for (std::uint64_t pos = start; pos < data_end_; pos += 9 + content.size()) {
      if (!record_at(pos, data_end_, &op, &content, error)) return false;
      if (op == kSchema || op == kChannel) {
        if (!parse_definition(op, content, pos, error)) return false;
      } else if (op == kStatistics) {
        Cursor s(content.data(), content.size());
        std::uint64_t message_count, t;
        std::uint32_t u32;
        std::uint16_t u16;
        if (!s.u64(&message_count) || !s.u16(&u16) || !s.u32(&u32) || !s.u32(&u32) || !s.u32(&u32) ||
            !s.u32(&u32) || !s.u64(&t) || !s.u64(&t) || !s.map_u16_u64(&counts_))
          return fail(error, "malformed Statistics record at byte " + std::to_string(pos));
        // An empty map means "not available", unless the file has no messages at all.
        have_counts = !counts_.empty() || message_count == 0;
      }
    }
    *ok = have_counts;
    for (const auto& kv : counts_)
      if (!channels_.count(kv.first)) *ok = false;
    return true;
  }

  bool parse_definition(std::uint8_t op, const std::vector<std::uint8_t>& content, std::uint64_t at,
                        std::string* error) {
    Cursor c(content.data(), content.size());
    std::uint16_t id;
    if (op == kSchema) {
      std::string name, encoding;
      if (!c.u16(&id) || !c.str(&name) || !c.str(&encoding))
        return fail(error, "malformed Schema record at byte " + std::to_string(at));
      if (id != 0) schemas_[id] = name;  // id 0 is invalid and ignored (spec)
      return true;
    }
    Channel ch;
    std::map<std::string, std::string> meta;
    if (!c.u16(&id) || !c.u16(&ch.schema_id) || !c.str(&ch.topic) || !c.str(&ch.message_encoding) ||
        !c.map_ss(&meta))
      return fail(error, "malformed Channel record at byte " + std::to_string(at));
    channels_[id] = ch;
    return true;
  }
  bool parse_message(const std::uint8_t* p, std::size_t n, const std::string& at, Msg* m, std::string* error) const {
    Cursor c(p, n);
    std::uint32_t seq;
    std::uint64_t publish_time;
    if (!c.u16(&m->channel) || !c.u32(&seq) || !c.u64(&m->log_time) || !c.u64(&publish_time))
      return fail(error, "malformed Message record " + at);
    if (!channels_.count(m->channel))
      return fail(error, "Message record " + at + " is on channel " + std::to_string(m->channel) +
                             ", which no Channel record defines");
    c.rest(&m->data, &m->size);
    return true;
  }

  // Reads the entry's record: an unchunked message, or a chunk decompressed (its CRC checked)
  // with its Schema and Channel records parsed. Keeps the messages want(channel) accepts.
  template <class Want>
  bool load(const Entry& e, const Want& want, Loaded* l, std::string* error) {
    std::uint8_t op;
    if (!record_at(e.pos, data_end_, &op, &l->content, error)) return false;
    const std::string rec_at = "at byte " + std::to_string(e.pos);
    if (op == kMessage) {
      Msg m;
      if (!parse_message(l->content.data(), l->content.size(), rec_at, &m, error)) return false;
      if (want(m.channel)) l->messages.push_back(m);
      return true;
    }
    const std::string chunk_at = "Chunk record " + rec_at;
    Cursor c(l->content.data(), l->content.size());
    std::uint64_t t0, t1, usize;
    std::uint32_t ucrc;
    std::string compression;
    const std::uint8_t* rec;
    std::size_t rec_len;
    if (!c.u64(&t0) || !c.u64(&t1) || !c.u64(&usize) || !c.u32(&ucrc) || !c.str(&compression) ||
        !c.bytes64(&rec, &rec_len))
      return fail(error, "malformed " + chunk_at);
    // A claim beyond any writer's chunk size, or a large one a thousand times its compressed
    // bytes, is corruption: refused before the buffer is allocated.
    if (usize > kMaxChunkBytes || (usize > (std::uint64_t{64} << 20) && usize / 1024 > rec_len))
      return fail(error, chunk_at + ": uncompressed size " + std::to_string(usize) + " is implausible for " +
                             std::to_string(rec_len) + " stored bytes");
    const std::uint8_t* data = rec;
    if (compression.empty()) {
      if (usize != rec_len)
        return fail(error, chunk_at + ": uncompressed chunk of " + std::to_string(rec_len) + " bytes claims " +
                               std::to_string(usize));
    } else {
      if (!decompress(compression, rec, rec_len, std::size_t(usize), chunk_at, &l->records, error)) return false;
      data = l->records.data();
    }
    if (ucrc != 0 && crc32(data, std::size_t(usize)) != ucrc)
      return fail(error, chunk_at + ": CRC mismatch (corrupt data)");
    for (std::size_t off = 0; off < usize;) {
      const std::string at = "at offset " + std::to_string(off) + " inside the " + chunk_at;
      if (usize - off < 9) return fail(error, "record " + at + ": truncated");
      const std::uint8_t rop = data[off];
      std::uint64_t len;
      Cursor(data + off + 1, 8).u64(&len);
      if (len > usize - off - 9)
        return fail(error, "record " + at + ": length " + std::to_string(len) + " runs past the chunk's end");
      const std::uint8_t* body = data + off + 9;
      if (rop == kSchema || rop == kChannel) {
        if (!parse_definition(rop, std::vector<std::uint8_t>(body, body + len), e.pos, error)) return false;
      } else if (rop == kMessage) {
        Msg m;
        if (!parse_message(body, std::size_t(len), at, &m, error)) return false;
        if (want(m.channel)) l->messages.push_back(m);
      }
      off += 9 + std::size_t(len);
    }
    return true;
  }

  bool decompress(const std::string& compression, const std::uint8_t* src, std::size_t n, std::size_t usize,
                  const std::string& chunk_at, std::vector<std::uint8_t>* out, std::string* error) const {
    out->resize(usize);
    if (compression == "zstd") {
      const std::size_t got = ZSTD_decompress(out->data(), usize, src, n);
      if (ZSTD_isError(got)) return fail(error, chunk_at + ": zstd: " + ZSTD_getErrorName(got));
      if (got != usize)
        return fail(error, chunk_at + ": zstd gave " + std::to_string(got) + " bytes, the chunk claims " +
                               std::to_string(usize));
      return true;
    }
    if (compression == "lz4") {
      LZ4F_dctx* ctx = nullptr;
      if (LZ4F_isError(LZ4F_createDecompressionContext(&ctx, LZ4F_VERSION)))
        return fail(error, chunk_at + ": lz4: cannot create a context");
      std::size_t in_off = 0, out_off = 0, hint = 1;
      std::string why;
      while (hint != 0 && why.empty()) {
        std::size_t in_n = n - in_off, out_n = usize - out_off;
        hint = LZ4F_decompress(ctx, out->data() + out_off, &out_n, src + in_off, &in_n, nullptr);
        if (LZ4F_isError(hint)) {
          why = std::string("lz4: ") + LZ4F_getErrorName(hint);
        } else {
          in_off += in_n;
          out_off += out_n;
          if (hint != 0 && in_n == 0 && out_n == 0)
            why = in_off == n ? "lz4: the data end inside the frame (truncated)" : "lz4: more data than the chunk claims";
        }
      }
      LZ4F_freeDecompressionContext(ctx);
      if (!why.empty()) return fail(error, chunk_at + ": " + why);
      if (out_off != usize)
        return fail(error, chunk_at + ": lz4 gave " + std::to_string(out_off) + " bytes, the chunk claims " +
                               std::to_string(usize));
      return true;
    }
    return fail(error, chunk_at + ": unknown compression '" + compression + "' (zstd, lz4 or none)");
  }

  std::string path_;
  std::uint64_t size_ = 0, data_end_ = 0;
  std::ifstream in_;
  bool has_footer_ = false;
  std::map<std::uint16_t, std::string> schemas_;
  std::map<std::uint16_t, Channel> channels_;
  std::map<std::uint16_t, std::uint64_t> counts_;
  std::vector<Entry> entries_;
};

/// The bag's type name for a channel: its schema's name, with a foreign encoding named so a
/// type check against a ROS type fails with it in the message.
std::string channel_type(const Channel& ch, const std::map<std::uint16_t, std::string>& schemas) {
  const auto s = schemas.find(ch.schema_id);
  std::string type = s == schemas.end() ? std::string("(no schema)") : s->second;
  if (ch.message_encoding != "cdr" && ch.message_encoding != "ros1") type += " [" + ch.message_encoding + " encoding]";
  return type;
}

class McapStorage final : public Storage {
 public:
  bool open(const std::vector<std::string>& files, std::string* error) {
    if (files.empty()) {
      *error = "MCAP bag: no .mcap file";
      return false;
    }
    std::map<std::string, std::size_t> index;
    std::set<std::string> encodings;
    for (const std::string& f : files) {
      auto file = std::make_unique<McapFile>();
      if (!file->open(f, error) || !file->index(error)) return false;
      for (const auto& [id, ch] : file->channels()) {
        if (ch.message_encoding == "cdr" || ch.message_encoding == "ros1") encodings.insert(ch.message_encoding);
        const std::string type = channel_type(ch, file->schemas());
        const auto n = file->counts().find(id);
        const std::int64_t count = n == file->counts().end() ? 0 : std::int64_t(n->second);
        auto it = index.find(ch.topic);
        if (it == index.end()) {
          index[ch.topic] = topics_.size();
          topics_.push_back({ch.topic, type, count});
        } else {
          TopicInfo& t = topics_[it->second];
          if (t.type != type) {
            *error = f + ": topic " + ch.topic + " has channels of types " + t.type + " and " + type;
            return false;
          }
          t.count += count;
        }
      }
      files_.push_back(std::move(file));
    }
    if (encodings.size() > 1) {
      *error = files.front() + ": MCAP channels in both ROS 1 and CDR message encodings";
      return false;
    }
    if (encodings.empty() && !topics_.empty()) {
      *error = files.front() + ": no MCAP channel in a ROS message encoding (cdr or ros1); channels:";
      for (const TopicInfo& t : topics_) *error += "\n  " + t.name + " [" + t.type + "]";
      return false;
    }
    encoding_ = encodings.count("ros1") ? Encoding::kRos1 : Encoding::kCdr;
    return true;
  }
  Encoding encoding() const override { return encoding_; }
  const std::vector<TopicInfo>& topics() const override { return topics_; }

  bool for_each(const std::vector<std::string>& topics, const std::function<bool(const RawMessage&)>& visit,
                std::string* error) override {
    const std::set<std::string> wanted(topics.begin(), topics.end());
    for (const auto& file : files_) {
      const auto& channels = file->channels();
      const auto want = [&](std::uint16_t ch) { return wanted.count(channels.at(ch).topic) > 0; };
      const auto on = [&](std::uint16_t ch, std::uint64_t t, const std::uint8_t* data, std::size_t size) {
        RawMessage raw;
        raw.topic = &channels.at(ch).topic;
        raw.bag_time_ns = std::int64_t(t);
        raw.data = data;
        raw.size = size;
        return visit(raw);
      };
      bool stopped;
      if (!file->for_each(want, on, &stopped, error)) return false;
      if (stopped) return false;
    }
    return true;
  }

 private:
  std::vector<std::unique_ptr<McapFile>> files_;
  std::vector<TopicInfo> topics_;
  Encoding encoding_ = Encoding::kCdr;
};

}  // namespace

std::unique_ptr<Storage> open_mcap_storage(const std::vector<std::string>& files, std::string* error) {
  auto s = std::make_unique<McapStorage>();
  if (!s->open(files, error)) return nullptr;
  return s;
}

}  // namespace trail::sensors::bag
