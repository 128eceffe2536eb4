// MCAP reading (../shared/data/ros2bags/mcap_spec/index.md): records are <opcode u8><length u64>
// <content>, little endian. The data section is walked record by record, chunks decompressed one
// at a time, so memory is bounded by the largest chunk whatever the file size. The summary section
// (Statistics, Channel, Chunk Index records) gives `info` without decompressing; when it is absent
// or damaged the walk counts instead.

#include <cstdio>
#include <cstring>

#include "storage.h"
#include "vinsm/core/error.h"

namespace vinsm::ros2_detail {
namespace {

constexpr std::uint8_t kMagic[8] = {0x89, 'M', 'C', 'A', 'P', 0x30, '\r', '\n'};
constexpr std::size_t kRecordPrefix = 9;  // opcode + length
constexpr std::uint64_t kFooterRecord = kRecordPrefix + 20;

enum Op : std::uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kChunk = 0x06,
  kChunkIndex = 0x08,
  kStatistics = 0x0B,
  kMetadata = 0x0C,
  kDataEnd = 0x0F,
};

// Bounds-checked little-endian reader over one record's content.
class Cursor {
 public:
  Cursor(const std::uint8_t* data, std::size_t size) : data_(data), size_(size) {}
  template <class T>
  T Get() {
    Need(sizeof(T));
    T v = 0;
    for (std::size_t i = 0; i < sizeof(T); ++i) v |= static_cast<T>(T{data_[pos_ + i]} << (8 * i));
    pos_ += sizeof(T);
    return v;
  }
  std::string String() {
    const auto n = Get<std::uint32_t>();
    Need(n);
    std::string s(reinterpret_cast<const char*>(data_ + pos_), n);
    pos_ += n;
    return s;
  }
  void Skip(std::uint64_t n) {
    Need(n);
    pos_ += static_cast<std::size_t>(n);
  }
  std::map<std::string, std::string> StringMap() {
    const auto bytes = Get<std::uint32_t>();
    Need(bytes);
    Cursor inner(data_ + pos_, bytes);
    pos_ += bytes;
    std::map<std::string, std::string> m;
    while (!inner.AtEnd()) {
      std::string k = inner.String();
      m[k] = inner.String();
    }
    return m;
  }
  std::map<std::uint16_t, std::uint64_t> IdMap() {
    const auto bytes = Get<std::uint32_t>();
    Need(bytes);
    Cursor inner(data_ + pos_, bytes);
    pos_ += bytes;
    std::map<std::uint16_t, std::uint64_t> m;
    while (!inner.AtEnd()) {
      const auto k = inner.Get<std::uint16_t>();
      m[k] = inner.Get<std::uint64_t>();
    }
    return m;
  }
  bool AtEnd() const { return pos_ == size_; }
  std::size_t pos() const { return pos_; }
  const std::uint8_t* here() const { return data_ + pos_; }
  std::size_t left() const { return size_ - pos_; }

 private:
  void Need(std::uint64_t n) const {
    if (n > size_ - pos_) throw Error("record field runs past the end of its record");
  }
  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t pos_ = 0;
};

struct Channel {
  std::string topic;
  TopicDecl decl;
};

class McapFile : public StorageFile {
 public:
  McapFile(const std::string& path, std::uint32_t index, const Ros2ReaderOptions& options)
      : path_(path), index_(index), options_(options) {
    if (!file_) throw Error(path + ": cannot open MCAP file");
    // long is 64 bits on the LP64 hosts vinsm builds for, so fseek/ftell reach any offset.
    const long size = std::fseek(file_.get(), 0, SEEK_END) == 0 ? std::ftell(file_.get()) : -1;
    if (size < 0) throw Error(path + ": cannot tell its size");
    size_ = static_cast<std::uint64_t>(size);
    std::uint8_t magic[8];
    if (size_ < 8 || !ReadAt(0, magic, 8) || std::memcmp(magic, kMagic, 8) != 0) {
      throw Error(path + ": not an MCAP file (no MCAP magic at its start)");
    }
  }

  void Scan(const std::set<std::string>* topics, const ScanFn& fn, Diagnostics* diag) override {
    Walk(true, topics, &fn, diag, nullptr);
  }

  void Read(const MessageRef& ref, std::vector<std::uint8_t>* out) override {
    const std::uint8_t* content = nullptr;
    std::size_t size = 0;
    if (ref.chunk == MessageRef::kNoChunk) {
      std::uint8_t prefix[kRecordPrefix];
      if (!ReadAt(ref.offset, prefix, kRecordPrefix)) throw Error(path_ + ": cannot read message");
      const std::uint64_t len = Le64(prefix + 1);
      if (prefix[0] != kMessage || len > size_ - ref.offset - kRecordPrefix) {
        throw Error(path_ + ": no message record at offset " + std::to_string(ref.offset));
      }
      record_.resize(static_cast<std::size_t>(len));
      if (!ReadAt(ref.offset + kRecordPrefix, record_.data(), record_.size())) {
        throw Error(path_ + ": cannot read message");
      }
      content = record_.data();
      size = record_.size();
    } else {
      if (cached_chunk_ != ref.chunk) LoadChunk(ref.chunk, nullptr);
      Cursor c(chunk_.data(), chunk_.size());
      c.Skip(ref.offset);
      if (c.Get<std::uint8_t>() != kMessage) throw Error(path_ + ": no message record in chunk");
      const auto len = c.Get<std::uint64_t>();
      if (len > c.left()) throw Error(path_ + ": message runs past its chunk");
      content = c.here();
      size = static_cast<std::size_t>(len);
    }
    if (size < 22) throw Error(path_ + ": message record too short");
    out->assign(content + 22, content + size);
  }

  FileSummary Summarize() override {
    FileSummary s;
    if (ReadSummary(&s)) return s;
    s = FileSummary{};
    Walk(true, nullptr, nullptr, nullptr, &s);
    return s;
  }

  std::map<std::string, TopicDecl> Declared() override {
    std::map<std::string, TopicDecl> d;
    for (const auto& [id, ch] : channels_) d[ch.topic] = ch.decl;
    return d;
  }

  std::map<std::string, std::string> Metadata() override {
    metadata_.clear();
    Walk(false, nullptr, nullptr, nullptr, nullptr);
    return metadata_;
  }

 private:
  static std::uint64_t Le64(const std::uint8_t* p) {
    std::uint64_t v = 0;
    for (int i = 0; i < 8; ++i) v |= std::uint64_t{p[i]} << (8 * i);
    return v;
  }

  bool ReadAt(std::uint64_t offset, std::uint8_t* out, std::size_t n) {
    if (offset > size_ || n > size_ - offset) return false;
    if (std::fseek(file_.get(), static_cast<long>(offset), SEEK_SET) != 0) return false;
    return std::fread(out, 1, n, file_.get()) == n;
  }

  void Warn(Diagnostics* diag, const std::string& what) {
    if (diag != nullptr) diag->Warn("damaged_file", path_ + ": " + what);
  }

  std::string At(std::uint64_t offset) const { return "record at byte " + std::to_string(offset); }

  // Handles a schema, channel, message or metadata record (in a chunk or not).
  void Record(std::uint8_t op, Cursor c, const MessageRef& ref, const std::set<std::string>* topics,
              const ScanFn* fn, Diagnostics* diag, FileSummary* summary) {
    switch (op) {
      case kSchema: {
        const auto id = c.Get<std::uint16_t>();
        schemas_[id] = c.String();
        break;
      }
      case kChannel: {
        const auto id = c.Get<std::uint16_t>();
        const auto schema = c.Get<std::uint16_t>();
        Channel ch;
        ch.topic = c.String();
        ch.decl.serialization = c.String();
        const auto it = schemas_.find(schema);
        ch.decl.type = it == schemas_.end() ? "" : it->second;
        if (summary != nullptr) {
          summary->topics[ch.topic] = ch.decl;
          summary->counts[ch.topic] += 0;
        }
        channels_[id] = std::move(ch);
        break;
      }
      case kMessage: {
        const auto channel = c.Get<std::uint16_t>();
        c.Get<std::uint32_t>();  // sequence
        const auto log_time = static_cast<std::int64_t>(c.Get<std::uint64_t>());
        c.Get<std::uint64_t>();  // publish time
        const auto it = channels_.find(channel);
        if (it == channels_.end()) {
          Warn(diag, "message on undeclared channel " + std::to_string(channel) + " skipped");
          break;
        }
        if (summary != nullptr) {
          const bool first = summary->messages == 0;
          ++summary->messages;
          ++summary->counts[it->second.topic];
          summary->start_ns = first ? log_time : std::min(summary->start_ns, log_time);
          summary->end_ns = first ? log_time : std::max(summary->end_ns, log_time);
        }
        if (fn == nullptr || (topics != nullptr && topics->count(it->second.topic) == 0)) break;
        MessageView v;
        v.topic = &it->second.topic;
        v.decl = &it->second.decl;
        v.log_time_ns = log_time;
        v.data = c.here();
        v.size = c.left();
        v.ref = ref;
        (*fn)(v);
        break;
      }
      case kMetadata: {
        const std::string name = c.String();
        if (name == "vinsm") {
          for (auto& [k, v] : c.StringMap()) metadata_[k] = v;
        }
        break;
      }
      default:
        break;
    }
  }

  // Decompresses the chunk record at `offset` into chunk_; returns its compression name.
  std::string LoadChunk(std::uint64_t offset, std::string* compression_only) {
    std::uint8_t prefix[kRecordPrefix];
    if (!ReadAt(offset, prefix, kRecordPrefix) || prefix[0] != kChunk) {
      throw Error("no chunk " + At(offset));
    }
    const std::uint64_t len = Le64(prefix + 1);
    if (len > size_ - offset - kRecordPrefix) throw Error("chunk " + At(offset) + " is truncated");
    // Header: 3 x u64, u32 crc, compression (u32 length + name), u64 records length: 40 + name.
    constexpr std::uint64_t kFixed = 40;
    std::uint8_t head[32];
    if (len < kFixed || !ReadAt(offset + kRecordPrefix, head, 32)) {
      throw Error("chunk " + At(offset) + " is too short");
    }
    const std::uint64_t uncompressed = Le64(head + 16);
    const std::uint32_t name_len = static_cast<std::uint32_t>(Le64(head + 24) >> 32);
    if (name_len > len - kFixed) {
      throw Error("chunk " + At(offset) + " has a bad compression field");
    }
    std::string compression(name_len, '\0');
    ReadAt(offset + kRecordPrefix + 32, reinterpret_cast<std::uint8_t*>(compression.data()),
           name_len);
    if (compression_only != nullptr) {
      *compression_only = compression;
      return compression;
    }
    std::uint8_t size_bytes[8];
    const std::uint64_t records_at = offset + kRecordPrefix + 32 + name_len + 8;
    ReadAt(records_at - 8, size_bytes, 8);
    const std::uint64_t records = Le64(size_bytes);
    if (records > len - kFixed - name_len) throw Error("chunk " + At(offset) + " is truncated");
    if (uncompressed > options_.max_chunk_bytes) {
      throw Error("chunk " + At(offset) + " claims " + std::to_string(uncompressed) +
                  " bytes uncompressed, more than max_chunk_bytes " +
                  std::to_string(options_.max_chunk_bytes));
    }
    cached_chunk_ = MessageRef::kNoChunk;
    std::vector<std::uint8_t>& raw = compression.empty() ? chunk_ : compressed_;
    raw.resize(static_cast<std::size_t>(records));
    if (!ReadAt(records_at, raw.data(), raw.size())) {
      throw Error("chunk " + At(offset) + " cannot be read");
    }
    if (compression == "zstd") {
      ZstdDecompress(compressed_.data(), compressed_.size(), options_.max_chunk_bytes, &chunk_);
    } else if (compression == "lz4") {
      Lz4Decompress(compressed_.data(), compressed_.size(), static_cast<std::size_t>(uncompressed),
                    &chunk_);
    } else if (!compression.empty()) {
      throw Error("chunk " + At(offset) + " has unsupported compression '" + compression + "'");
    }
    if (chunk_.size() != uncompressed) {
      throw Error("chunk " + At(offset) + " holds " + std::to_string(chunk_.size()) +
                  " bytes, its header says " + std::to_string(uncompressed));
    }
    cached_chunk_ = offset;
    return compression.empty() ? "none" : compression;
  }

  // Walks the data section. With `into_chunks`, chunks are decompressed and their records
  // handled; otherwise only top-level records are (chunks are skipped by seeking).
  void Walk(bool into_chunks, const std::set<std::string>* topics, const ScanFn* fn,
            Diagnostics* diag, FileSummary* summary) {
    std::uint64_t pos = 8;
    while (pos < size_) {
      std::uint8_t prefix[kRecordPrefix];
      if (!ReadAt(pos, prefix, kRecordPrefix)) {
        Warn(diag, At(pos) + " is truncated; the rest of the file is ignored");
        return;
      }
      const std::uint8_t op = prefix[0];
      const std::uint64_t len = Le64(prefix + 1);
      if (len > size_ - pos - kRecordPrefix) {
        Warn(diag, At(pos) + " claims " + std::to_string(len) +
                       " bytes past the end of the file; the rest is ignored");
        return;
      }
      if (op == kFooter || op == kDataEnd) return;
      try {
        if (op == kChunk) {
          if (into_chunks) {
            const std::string compression = LoadChunk(pos, nullptr);
            if (summary != nullptr) summary->compression.insert(compression);
            Cursor c(chunk_.data(), chunk_.size());
            while (!c.AtEnd()) {
              const std::size_t at = c.pos();
              const auto inner_op = c.Get<std::uint8_t>();
              const auto inner_len = c.Get<std::uint64_t>();
              if (inner_len > c.left()) throw Error("a record runs past the end of its chunk");
              Record(inner_op, Cursor(c.here(), static_cast<std::size_t>(inner_len)),
                     MessageRef{index_, pos, at}, topics, fn, diag, summary);
              c.Skip(inner_len);
            }
          } else if (summary != nullptr) {
            std::string compression;
            LoadChunk(pos, &compression);
            summary->compression.insert(compression.empty() ? "none" : compression);
          }
        } else if (op == kSchema || op == kChannel || op == kMessage || op == kMetadata) {
          record_.resize(static_cast<std::size_t>(len));
          if (!ReadAt(pos + kRecordPrefix, record_.data(), record_.size())) {
            throw Error("cannot be read");
          }
          Record(op, Cursor(record_.data(), record_.size()),
                 MessageRef{index_, MessageRef::kNoChunk, pos}, topics, fn, diag, summary);
        }
      } catch (const Error& e) {
        Warn(diag, At(pos) + " (opcode " + std::to_string(op) + ") skipped: " + e.what());
      }
      pos += kRecordPrefix + len;
    }
  }

  // Reads Statistics, Channel, Schema and Chunk Index records of the summary section. False when
  // there is no summary with statistics, or it cannot be parsed.
  bool ReadSummary(FileSummary* s) {
    if (size_ < 8 + kFooterRecord + 8) return false;
    const std::uint64_t footer = size_ - 8 - kFooterRecord;
    std::uint8_t f[kFooterRecord + 8];
    if (!ReadAt(footer, f, sizeof f) || f[0] != kFooter || Le64(f + 1) != 20 ||
        std::memcmp(f + kFooterRecord, kMagic, 8) != 0) {
      return false;
    }
    const std::uint64_t start = Le64(f + kRecordPrefix);
    if (start < 8 || start >= footer) return false;
    std::vector<std::uint8_t> section(static_cast<std::size_t>(footer - start));
    if (!ReadAt(start, section.data(), section.size())) return false;
    bool statistics = false;
    std::map<std::uint16_t, std::uint64_t> counts;
    std::uint32_t chunk_count = 0;
    try {
      Cursor c(section.data(), section.size());
      while (!c.AtEnd()) {
        const auto op = c.Get<std::uint8_t>();
        const auto len = c.Get<std::uint64_t>();
        if (len > c.left()) return false;
        Cursor r(c.here(), static_cast<std::size_t>(len));
        if (op == kSchema || op == kChannel) {
          Record(op, r, MessageRef{}, nullptr, nullptr, nullptr, s);
        } else if (op == kStatistics) {
          statistics = true;
          s->messages = r.Get<std::uint64_t>();
          r.Skip(2 + 4 + 4 + 4);
          chunk_count = r.Get<std::uint32_t>();
          s->start_ns = static_cast<std::int64_t>(r.Get<std::uint64_t>());
          s->end_ns = static_cast<std::int64_t>(r.Get<std::uint64_t>());
          counts = r.IdMap();
        } else if (op == kChunkIndex) {
          r.Skip(8 * 4);
          r.IdMap();
          r.Skip(8);
          const std::string compression = r.String();
          s->compression.insert(compression.empty() ? "none" : compression);
        }
        c.Skip(len);
      }
    } catch (const Error&) {
      return false;
    }
    // Statistics without per-channel counts (allowed by the spec) cannot give the topic counts.
    if (!statistics || (counts.empty() && s->messages != 0)) return false;
    std::uint64_t total = 0;
    for (const auto& [id, n] : counts) {
      const auto it = channels_.find(id);
      if (it == channels_.end()) return false;
      s->counts[it->second.topic] += n;
      total += n;
    }
    if (total != s->messages) return false;
    if (chunk_count > 0 && s->compression.empty()) {  // no chunk indexes: read chunk headers
      FileSummary walked;
      Walk(false, nullptr, nullptr, nullptr, &walked);
      s->compression = walked.compression;
    }
    return true;
  }

  std::string path_;
  std::uint32_t index_;
  Ros2ReaderOptions options_;
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> file_{std::fopen(path_.c_str(), "rb"),
                                                        &std::fclose};
  std::uint64_t size_ = 0;
  std::map<std::uint16_t, std::string> schemas_;
  std::map<std::uint16_t, Channel> channels_;
  std::map<std::string, std::string> metadata_;
  std::vector<std::uint8_t> record_;
  std::vector<std::uint8_t> compressed_;
  std::vector<std::uint8_t> chunk_;  // the decompressed chunk at cached_chunk_
  std::uint64_t cached_chunk_ = MessageRef::kNoChunk;
};

}  // namespace

std::unique_ptr<StorageFile> OpenMcapFile(const std::string& path, std::uint32_t index,
                                          const Ros2ReaderOptions& options) {
  return std::make_unique<McapFile>(path, index, options);
}

}  // namespace vinsm::ros2_detail
