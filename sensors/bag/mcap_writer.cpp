// MCAP writer (https://mcap.dev/spec): chunked files (zstd, lz4 frames or none) with a
// Message Index per channel after each chunk and a summary of schemas, channels, statistics
// and chunk indexes, for test fixtures and round trips. The reader is mcap_bag.cpp.
#include <lz4frame.h>
#include <zstd.h>

#include <algorithm>
#include <fstream>
#include <map>

#include "sensors/bag/bag_writer.hpp"
#include "sensors/bag/mcap_impl.hpp"

namespace trail::sensors::bag {
namespace {

using namespace mcap;

void put_u16(std::vector<std::uint8_t>* b, std::uint16_t v) {
  for (int i = 0; i < 2; ++i) b->push_back(std::uint8_t(v >> (8 * i)));
}
void put_u32(std::vector<std::uint8_t>* b, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) b->push_back(std::uint8_t(v >> (8 * i)));
}
void put_u64(std::vector<std::uint8_t>* b, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) b->push_back(std::uint8_t(v >> (8 * i)));
}
void put_str(std::vector<std::uint8_t>* b, const std::string& s) {
  put_u32(b, std::uint32_t(s.size()));
  b->insert(b->end(), s.begin(), s.end());
}
/// Appends <op><length><content> to *b.
void put_record(std::vector<std::uint8_t>* b, std::uint8_t op, const std::vector<std::uint8_t>& content) {
  b->push_back(op);
  put_u64(b, content.size());
  b->insert(b->end(), content.begin(), content.end());
}

class McapWriter final : public BagWriter {
 public:
  McapWriter(Encoding enc, McapCompression compression, std::size_t chunk_bytes)
      : enc_(enc), compression_(compression), chunk_bytes_(chunk_bytes) {}
  ~McapWriter() override {
    std::string ignored;
    if (out_.is_open()) close(&ignored);
  }
  bool open(const std::string& path, std::string* error) {
    path_ = path;
    out_.open(path, std::ios::binary | std::ios::trunc);
    if (!out_) {
      *error = path + ": cannot create MCAP file";
      return false;
    }
    std::vector<std::uint8_t> b(kMagic, kMagic + 8), h;
    put_str(&h, enc_ == Encoding::kRos1 ? "ros1" : "ros2");
    put_str(&h, "trail-odom");
    put_record(&b, kHeader, h);
    return emit(b, error);
  }
  bool write(const std::string& topic, const std::string& type, std::int64_t bag_time_ns,
             const std::vector<std::uint8_t>& bytes, std::string* error) override {
    if (!out_.is_open()) {
      *error = path_ + ": MCAP writer is closed";
      return false;
    }
    auto ch = channel_ids_.find(topic);
    if (ch == channel_ids_.end()) {
      auto sc = schema_ids_.find(type);
      if (sc == schema_ids_.end()) {
        sc = schema_ids_.emplace(type, std::uint16_t(schema_ids_.size() + 1)).first;
        std::vector<std::uint8_t> s;
        put_u16(&s, sc->second);
        put_str(&s, type);
        // ROS 1 schemas carry the known types' definitions; ROS 2 ones only the type name
        // (enough for rosbag2 and this reader; a decoder needing the .msg text cannot use it).
        const Ros1TypeInfo* known = enc_ == Encoding::kRos1 ? find_ros1_type(type) : nullptr;
        const std::string def = known ? known->definition : "";
        put_str(&s, def.empty() ? std::string() : "ros1msg");
        put_u32(&s, std::uint32_t(def.size()));
        s.insert(s.end(), def.begin(), def.end());
        schema_records_.push_back(s);
      }
      const std::uint16_t id = std::uint16_t(channel_ids_.size() + 1);
      ch = channel_ids_.emplace(topic, id).first;
      std::vector<std::uint8_t> c, meta;
      put_u16(&c, id);
      put_u16(&c, sc->second);
      put_str(&c, topic);
      put_str(&c, enc_ == Encoding::kRos1 ? "ros1" : "cdr");
      if (enc_ == Encoding::kCdr) {
        put_str(&meta, "offered_qos_profiles");
        put_str(&meta, "");
      }
      put_u32(&c, std::uint32_t(meta.size()));
      c.insert(c.end(), meta.begin(), meta.end());
      channel_records_.push_back(c);
      // Definitions go into the chunk before their first message (and into the summary).
      put_record(&chunk_, kSchema, schema_records_.back());
      put_record(&chunk_, kChannel, c);
    }
    const std::uint64_t t = std::uint64_t(bag_time_ns);
    index_[ch->second].emplace_back(t, chunk_.size());
    std::vector<std::uint8_t> m;
    put_u16(&m, ch->second);
    put_u32(&m, seq_++);
    put_u64(&m, t);
    put_u64(&m, t);
    m.insert(m.end(), bytes.begin(), bytes.end());
    put_record(&chunk_, kMessage, m);
    chunk_t0_ = chunk_messages_ == 0 ? t : std::min(chunk_t0_, t);
    chunk_t1_ = chunk_messages_ == 0 ? t : std::max(chunk_t1_, t);
    ++chunk_messages_;
    ++counts_[ch->second];
    file_t0_ = messages_ == 0 ? t : std::min(file_t0_, t);
    file_t1_ = messages_ == 0 ? t : std::max(file_t1_, t);
    ++messages_;
    return chunk_.size() < chunk_bytes_ || flush_chunk(error);
  }
  bool close(std::string* error) override {
    if (!out_.is_open()) return true;
    bool ok = flush_chunk(error);
    std::vector<std::uint8_t> b, d;
    put_u32(&d, 0);  // data section CRC not computed
    put_record(&b, kDataEnd, d);
    const std::uint64_t summary_start = pos_ + b.size();
    for (const auto& s : schema_records_) put_record(&b, kSchema, s);
    for (const auto& c : channel_records_) put_record(&b, kChannel, c);
    std::vector<std::uint8_t> st, counts;
    put_u64(&st, messages_);
    put_u16(&st, std::uint16_t(schema_records_.size()));
    put_u32(&st, std::uint32_t(channel_records_.size()));
    put_u32(&st, 0);  // attachments
    put_u32(&st, 0);  // metadata
    put_u32(&st, std::uint32_t(chunk_indexes_.size()));
    put_u64(&st, file_t0_);
    put_u64(&st, file_t1_);
    for (const auto& [id, n] : counts_) {
      put_u16(&counts, id);
      put_u64(&counts, n);
    }
    put_u32(&st, std::uint32_t(counts.size()));
    st.insert(st.end(), counts.begin(), counts.end());
    put_record(&b, kStatistics, st);
    for (const auto& ci : chunk_indexes_) put_record(&b, kChunkIndex, ci);
    std::vector<std::uint8_t> f;
    put_u64(&f, summary_start);
    put_u64(&f, 0);  // no summary offset section
    put_u32(&f, 0);  // summary CRC not computed
    put_record(&b, kFooter, f);
    b.insert(b.end(), kMagic, kMagic + 8);
    ok = emit(b, error) && ok;
    out_.close();
    if (ok && !out_) {
      *error = path_ + ": closing the MCAP file failed";
      ok = false;
    }
    return ok;
  }

 private:
  bool emit(const std::vector<std::uint8_t>& b, std::string* error) {
    out_.write(reinterpret_cast<const char*>(b.data()), std::streamsize(b.size()));
    pos_ += b.size();
    if (!out_) {
      *error = path_ + ": writing the MCAP file failed";
      return false;
    }
    return true;
  }
  bool flush_chunk(std::string* error) {
    if (chunk_.empty()) return true;
    std::vector<std::uint8_t> packed;
    std::string name;
    if (compression_ == McapCompression::kZstd) {
      name = "zstd";
      packed.resize(ZSTD_compressBound(chunk_.size()));
      const std::size_t n = ZSTD_compress(packed.data(), packed.size(), chunk_.data(), chunk_.size(), 3);
      if (ZSTD_isError(n)) {
        *error = path_ + ": zstd: " + ZSTD_getErrorName(n);
        return false;
      }
      packed.resize(n);
    } else if (compression_ == McapCompression::kLz4) {
      name = "lz4";
      packed.resize(LZ4F_compressFrameBound(chunk_.size(), nullptr));
      const std::size_t n = LZ4F_compressFrame(packed.data(), packed.size(), chunk_.data(), chunk_.size(), nullptr);
      if (LZ4F_isError(n)) {
        *error = path_ + ": lz4: " + LZ4F_getErrorName(n);
        return false;
      }
      packed.resize(n);
    } else {
      packed = chunk_;
    }
    std::vector<std::uint8_t> c;
    put_u64(&c, chunk_messages_ ? chunk_t0_ : 0);
    put_u64(&c, chunk_messages_ ? chunk_t1_ : 0);
    put_u64(&c, chunk_.size());
    put_u32(&c, crc32(chunk_.data(), chunk_.size()));
    put_str(&c, name);
    put_u64(&c, packed.size());
    c.insert(c.end(), packed.begin(), packed.end());
    std::vector<std::uint8_t> b;
    put_record(&b, kChunk, c);
    const std::uint64_t chunk_pos = pos_, chunk_len = b.size();
    // One Message Index per channel of the chunk: (log_time, offset in the uncompressed records).
    std::vector<std::uint8_t> offsets;
    for (const auto& [id, entries] : index_) {
      put_u16(&offsets, id);
      put_u64(&offsets, pos_ + b.size());
      std::vector<std::uint8_t> mi;
      put_u16(&mi, id);
      put_u32(&mi, std::uint32_t(entries.size() * 16));
      for (const auto& [t, off] : entries) {
        put_u64(&mi, t);
        put_u64(&mi, off);
      }
      put_record(&b, kMessageIndex, mi);
    }
    std::vector<std::uint8_t> ci;
    put_u64(&ci, chunk_messages_ ? chunk_t0_ : 0);
    put_u64(&ci, chunk_messages_ ? chunk_t1_ : 0);
    put_u64(&ci, chunk_pos);
    put_u64(&ci, chunk_len);
    put_u32(&ci, std::uint32_t(offsets.size()));
    ci.insert(ci.end(), offsets.begin(), offsets.end());
    put_u64(&ci, b.size() - chunk_len);
    put_str(&ci, name);
    put_u64(&ci, packed.size());
    put_u64(&ci, chunk_.size());
    chunk_indexes_.push_back(ci);
    chunk_.clear();
    index_.clear();
    chunk_messages_ = 0;
    return emit(b, error);
  }

  Encoding enc_;
  McapCompression compression_;
  std::size_t chunk_bytes_;
  std::string path_;
  std::ofstream out_;
  std::uint64_t pos_ = 0;
  std::map<std::string, std::uint16_t> schema_ids_, channel_ids_;
  std::vector<std::vector<std::uint8_t>> schema_records_, channel_records_, chunk_indexes_;
  std::vector<std::uint8_t> chunk_;
  std::map<std::uint16_t, std::vector<std::pair<std::uint64_t, std::uint64_t>>> index_;
  std::map<std::uint16_t, std::uint64_t> counts_;
  std::uint64_t chunk_t0_ = 0, chunk_t1_ = 0, file_t0_ = 0, file_t1_ = 0, chunk_messages_ = 0, messages_ = 0;
  std::uint32_t seq_ = 0;
};

}  // namespace

std::unique_ptr<BagWriter> BagWriter::create_mcap(const std::string& path, Encoding encoding,
                                                  McapCompression compression, std::string* error,
                                                  std::size_t chunk_bytes) {
  auto w = std::make_unique<McapWriter>(encoding, compression, chunk_bytes);
  if (!w->open(path, error)) return nullptr;
  return w;
}

}  // namespace trail::sensors::bag
