// ROS 1 bag format 2.0 (wiki.ros.org/Bags/Format/2.0), read without librosbag. After the line
// "#ROSBAG V2.0\n" come records <u32 header length><header><u32 data length><data>, little endian;
// a header is a list of <u32 length>"name=value" fields, with "op" naming the record: 0x03 bag
// header, 0x05 chunk (records compressed with none / bz2 / lz4), 0x07 connection, 0x02 message
// data, 0x04 index data (after each chunk: per connection, the time and chunk offset of its
// messages), 0x06 chunk info. Every length is checked against its file, chunk or header before it
// is used, and a chunk's declared size against max_chunk_bytes before it is allocated (librosbag
// trusts them: fuzz_rosbag found a heap overflow and a 4 GB allocation in it).

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <exception>

#include "storage.h"
#include "vinsm/core/error.h"
#include "vinsm/io_ros2/ros1_msg.h"
#include "vinsm/io_rosbag/rosbag_writer.h"

namespace vinsm::ros2_detail {
namespace {

constexpr char kMagic[] = "#ROSBAG V2.0\n";
constexpr std::size_t kMagicSize = sizeof(kMagic) - 1;
constexpr std::uint64_t kIndexEntry = 12;  // index data version 1: u32 sec, u32 nsec, u32 offset

enum Op : std::uint8_t {
  kMessageData = 0x02,
  kBagHeader = 0x03,
  kIndexData = 0x04,
  kChunk = 0x05,
  kConnection = 0x07,  // chunk info records (0x06) repeat what the index records say: not read
};

std::uint32_t Le32(const std::uint8_t* p) {
  return std::uint32_t{p[0]} | std::uint32_t{p[1]} << 8 | std::uint32_t{p[2]} << 16 |
         std::uint32_t{p[3]} << 24;
}

// The "name=value" fields of a record header (or of a connection record's data).
class Fields {
 public:
  // Throws vinsm::Error when a field runs past the header or lacks its '='.
  Fields(const std::uint8_t* data, std::size_t size) {
    std::size_t pos = 0;
    while (pos < size) {
      if (size - pos < 4) throw Error("a header field length runs past its header");
      const std::uint32_t n = Le32(data + pos);
      pos += 4;
      if (n > size - pos) {
        throw Error("header field of " + std::to_string(n) + " bytes runs past its " +
                    std::to_string(size) + "-byte header");
      }
      const auto* begin = reinterpret_cast<const char*>(data + pos);
      const auto* eq = static_cast<const char*>(std::memchr(begin, '=', n));
      if (eq == nullptr) throw Error("header field without '='");
      fields_.emplace_back(std::string(begin, eq), std::string(eq + 1, begin + n));
      pos += n;
    }
  }

  const std::string* Find(const char* name) const {
    for (const auto& [k, v] : fields_) {
      if (k == name) return &v;
    }
    return nullptr;
  }
  const std::string& Get(const char* name) const {
    const std::string* v = Find(name);
    if (v == nullptr) throw Error(std::string("header field '") + name + "' missing");
    return *v;
  }
  std::uint8_t Op() const {
    const std::string& v = Get("op");
    if (v.size() != 1) throw Error("header field 'op' is not one byte");
    return static_cast<std::uint8_t>(v[0]);
  }
  std::uint32_t U32(const char* name) const {
    const std::string& v = Get(name);
    if (v.size() != 4) throw Error(std::string("header field '") + name + "' is not 4 bytes");
    return Le32(reinterpret_cast<const std::uint8_t*>(v.data()));
  }
  std::uint64_t U64(const char* name) const {
    const std::string& v = Get(name);
    if (v.size() != 8) throw Error(std::string("header field '") + name + "' is not 8 bytes");
    const auto* p = reinterpret_cast<const std::uint8_t*>(v.data());
    return std::uint64_t{Le32(p)} | std::uint64_t{Le32(p + 4)} << 32;
  }
  // A ROS time (u32 sec, u32 nsec) in ns.
  std::int64_t TimeNs(const char* name) const {
    const std::uint64_t v = U64(name);
    return static_cast<std::int64_t>(v & 0xffffffffu) * 1000000000 +
           static_cast<std::int64_t>(v >> 32);
  }

 private:
  std::vector<std::pair<std::string, std::string>> fields_;
};

// One record inside a buffer (a decompressed chunk): header and data as views.
struct Record {
  const std::uint8_t* header = nullptr;
  std::size_t header_size = 0;
  const std::uint8_t* data = nullptr;
  std::size_t data_size = 0;
  std::size_t end = 0;  // offset after the record
};

// The record at `pos` of [buf, buf + size); throws when its lengths run past the buffer.
Record RecordAt(const std::uint8_t* buf, std::size_t size, std::size_t pos) {
  Record r;
  if (pos > size || size - pos < 4) throw Error("a record length runs past the end of its chunk");
  r.header_size = Le32(buf + pos);
  pos += 4;
  if (r.header_size > size - pos || size - pos - r.header_size < 4) {
    throw Error("a record header runs past the end of its chunk");
  }
  r.header = buf + pos;
  pos += r.header_size;
  r.data_size = Le32(buf + pos);
  pos += 4;
  if (r.data_size > size - pos) throw Error("a record's data runs past the end of its chunk");
  r.data = buf + pos;
  r.end = pos + r.data_size;
  return r;
}

// An exception of a Scan callback, carried through the walk's handling of damage.
struct CallbackError {
  std::exception_ptr error;
};

struct Connection {
  std::string topic;
  TopicDecl decl;
};

// What a walk over the file does besides declaring connections.
enum class Mode {
  kScan,   // decompress chunks, deliver messages, check index records
  kIndex,  // read chunk headers and index records only (Summarize from the index)
  kCount,  // decompress chunks and count their messages (Summarize without a sound index)
};

class Ros1File : public StorageFile {
 public:
  Ros1File(const std::string& path, std::uint32_t index, const Ros2ReaderOptions& options)
      : path_(path), index_(index), options_(options) {
    if (!file_) throw Error(path + ": cannot open ROS 1 bag");
    const long size = std::fseek(file_.get(), 0, SEEK_END) == 0 ? std::ftell(file_.get()) : -1;
    if (size < 0) throw Error(path + ": cannot tell its size");
    size_ = static_cast<std::uint64_t>(size);
    std::uint8_t magic[kMagicSize];
    if (!ReadAt(0, magic, kMagicSize) || std::memcmp(magic, kMagic, kMagicSize) != 0) {
      throw Error(path + ": not a readable ROS 1 bag (it does not start with \"#ROSBAG V2.0\")");
    }
    // The first record is the bag header; its data is padding.
    try {
      const Fields header = HeaderAt(kMagicSize, &first_record_);
      if (header.Op() != kBagHeader) throw Error("it is not a bag header (op 0x03)");
    } catch (const Error& e) {
      throw Error(path + ": not a readable ROS 1 bag (" + At(kMagicSize) + ": " + e.what() + ")");
    }
  }

  void Scan(const std::set<std::string>* topics, const ScanFn& fn, Diagnostics* diag) override {
    try {
      Walk(Mode::kScan, topics, &fn, diag, nullptr);
    } catch (const CallbackError& e) {
      std::rethrow_exception(e.error);
    }
  }

  void Read(const MessageRef& ref, std::vector<std::uint8_t>* out) override {
    if (cached_chunk_ != ref.chunk) LoadChunk(ref.chunk);
    const Record r = RecordAt(chunk_.data(), chunk_.size(), static_cast<std::size_t>(ref.offset));
    if (Fields(r.header, r.header_size).Op() != kMessageData) {
      throw Error(path_ + ": no message record at byte " + std::to_string(ref.offset) +
                  " of the chunk " + At(ref.chunk));
    }
    out->assign(r.data, r.data + r.data_size);
  }

  FileSummary Summarize() override {
    FileSummary s;
    sound_index_ = true;
    Walk(Mode::kIndex, nullptr, nullptr, nullptr, &s);
    if (sound_index_) {
      for (const auto& [conn, n] : index_counts_) {
        const auto it = connections_.find(conn);
        if (it == connections_.end()) {
          sound_index_ = false;
          break;
        }
        s.counts[it->second.topic] += n;
      }
    }
    if (!sound_index_) {
      s = FileSummary{};
      Walk(Mode::kCount, nullptr, nullptr, nullptr, &s);
    }
    index_counts_.clear();
    return s;
  }

  std::map<std::string, TopicDecl> Declared() override {
    std::map<std::string, TopicDecl> d;
    for (const auto& [id, c] : connections_) d[c.topic] = c.decl;
    return d;
  }

  std::map<std::string, std::string> Metadata() override {
    // RosbagWriter::SetMetadata: std_msgs/String "NAME\nTEXT" on kRosbagMetadataTopic.
    std::map<std::string, std::string> entries;
    const std::set<std::string> topics{kRosbagMetadataTopic};
    const ScanFn read = [&](const MessageView& m) {
      if (m.decl->type != ros1::kStringType || m.decl->md5sum != ros1::Md5Sum(ros1::kStringType)) {
        return;  // another type on that topic is not ours
      }
      std::string text;
      try {
        text = ros1::DecodeString(m.data, m.size);
      } catch (const Error& e) {
        throw Error(path_ + ": a " + kRosbagMetadataTopic + " message cannot be read (" + e.what() +
                    ")");
      }
      const auto nl = text.find('\n');
      if (nl != std::string::npos) entries[text.substr(0, nl)] = text.substr(nl + 1);
    };
    try {
      Walk(Mode::kScan, &topics, &read, nullptr, nullptr);
    } catch (const CallbackError& e) {
      std::rethrow_exception(e.error);
    }
    return entries;
  }

 private:
  bool ReadAt(std::uint64_t offset, std::uint8_t* out, std::size_t n) {
    if (offset > size_ || n > size_ - offset) return false;
    if (std::fseek(file_.get(), static_cast<long>(offset), SEEK_SET) != 0) return false;
    return std::fread(out, 1, n, file_.get()) == n;
  }

  std::string At(std::uint64_t offset) const { return "record at byte " + std::to_string(offset); }

  void Warn(Diagnostics* diag, const std::string& what) {
    if (diag != nullptr) diag->Warn("damaged_file", path_ + ": " + what);
  }

  // Reads the header of the top-level record at `pos` into header_; sets `*data_at` / the data
  // length. Throws when a length runs past the end of the file or the header is malformed.
  Fields HeaderAt(std::uint64_t pos, std::uint64_t* next, std::uint64_t* data_at = nullptr,
                  std::uint32_t* data_len = nullptr) {
    std::uint8_t len[4];
    if (!ReadAt(pos, len, 4)) throw Error("its header length runs past the end of the file");
    const std::uint32_t header_len = Le32(len);
    if (header_len > size_ - pos - 4 || header_len > options_.max_chunk_bytes) {
      throw Error("its header of " + std::to_string(header_len) +
                  " bytes runs past the end of the file");
    }
    header_.resize(header_len);
    std::uint8_t dlen[4];
    if (!ReadAt(pos + 4, header_.data(), header_len) || !ReadAt(pos + 4 + header_len, dlen, 4)) {
      throw Error("its data length runs past the end of the file");
    }
    const std::uint32_t n = Le32(dlen);
    const std::uint64_t at = pos + 8 + header_len;
    if (n > size_ - at) {
      throw Error("its data of " + std::to_string(n) + " bytes runs past the end of the file");
    }
    *next = at + n;
    if (data_at != nullptr) *data_at = at;
    if (data_len != nullptr) *data_len = n;
    return Fields(header_.data(), header_.size());
  }

  // Decompresses the chunk record at `offset` into chunk_; returns its compression.
  std::string LoadChunk(std::uint64_t offset) {
    std::uint64_t next = 0;
    std::uint64_t data_at = 0;
    std::uint32_t data_len = 0;
    const Fields f = HeaderAt(offset, &next, &data_at, &data_len);
    if (f.Op() != kChunk) throw Error(path_ + ": no chunk " + At(offset));
    const std::string compression = f.Get("compression");
    const std::uint32_t size = f.U32("size");
    if (size > options_.max_chunk_bytes) {
      throw Error("chunk claims " + std::to_string(size) +
                  " bytes uncompressed, more than max_chunk_bytes " +
                  std::to_string(options_.max_chunk_bytes));
    }
    cached_chunk_ = MessageRef::kNoChunk;
    std::vector<std::uint8_t>& raw = compression == "none" ? chunk_ : compressed_;
    raw.resize(data_len);
    if (!ReadAt(data_at, raw.data(), raw.size())) throw Error("chunk cannot be read");
    if (compression == "bz2") {
      Bz2Decompress(compressed_.data(), compressed_.size(), size, &chunk_);
    } else if (compression == "lz4") {
      // roslz4 writes standard LZ4 frames. LZ4 expands at most 255-fold: a larger claim is
      // damage, refused before the output is allocated.
      if (size / 255 > data_len + 64) {
        throw Error("lz4: " + std::to_string(data_len) + " bytes cannot give " +
                    std::to_string(size));
      }
      Lz4Decompress(compressed_.data(), compressed_.size(), size, &chunk_);
    } else if (compression != "none") {
      throw Error("unsupported compression '" + compression + "'");
    }
    if (chunk_.size() != size) {
      throw Error("chunk holds " + std::to_string(chunk_.size()) + " bytes, its header says " +
                  std::to_string(size));
    }
    cached_chunk_ = offset;
    return compression;
  }

  // A connection record (top level or in a chunk): conn and topic in the header, the
  // connection header (type, md5sum, ...) as fields in the data.
  void Declare(const Fields& header, const std::uint8_t* data, std::size_t size,
               FileSummary* summary) {
    const std::uint32_t conn = header.U32("conn");
    const Fields info(data, size);
    Connection c;
    c.topic = header.Get("topic");
    c.decl.type = info.Get("type");
    c.decl.serialization = "ros1";
    c.decl.md5sum = info.Get("md5sum");
    if (summary != nullptr) {
      summary->topics[c.topic] = c.decl;
      summary->counts[c.topic] += 0;
    }
    connections_[conn] = std::move(c);
  }

  // Walks the records of chunk_ (the chunk at `chunk_at`).
  void WalkChunk(std::uint64_t chunk_at, const std::set<std::string>* topics, const ScanFn* fn,
                 Diagnostics* diag, FileSummary* summary) {
    std::size_t pos = 0;
    while (pos < chunk_.size()) {
      const Record r = RecordAt(chunk_.data(), chunk_.size(), pos);
      const Fields f(r.header, r.header_size);
      const std::uint8_t op = f.Op();
      if (op == kConnection) {
        Declare(f, r.data, r.data_size, summary);
      } else if (op == kMessageData) {
        const std::uint32_t conn = f.U32("conn");
        const std::int64_t t_ns = f.TimeNs("time");
        const auto it = connections_.find(conn);
        if (it == connections_.end()) {
          Warn(diag, At(chunk_at) + " (chunk): message at byte " + std::to_string(pos) +
                         " of the chunk on unknown connection " + std::to_string(conn) +
                         " skipped");
        } else {
          if (summary != nullptr) {
            const bool first = summary->messages == 0;
            ++summary->messages;
            ++summary->counts[it->second.topic];
            summary->start_ns = first ? t_ns : std::min(summary->start_ns, t_ns);
            summary->end_ns = first ? t_ns : std::max(summary->end_ns, t_ns);
          }
          if (fn != nullptr && (topics == nullptr || topics->count(it->second.topic) != 0)) {
            MessageView v;
            v.topic = &it->second.topic;
            v.decl = &it->second.decl;
            v.log_time_ns = t_ns;
            v.data = r.data;
            v.size = r.data_size;
            v.ref = MessageRef{index_, chunk_at, pos};
            try {
              (*fn)(v);
            } catch (...) {  // not damage of the file: out of Walk, to the caller of Scan
              throw CallbackError{std::current_exception()};
            }
          }
        }
      }
      pos = r.end;
    }
  }

  // An index data record: the messages of one connection in the chunk before it. Offsets
  // outside that chunk are damage (Scan warns; Summarize then counts by decompressing).
  void Index(const Fields& f, std::uint64_t data_at, std::uint32_t data_len, std::uint64_t chunk_at,
             std::uint32_t chunk_size, FileSummary* summary) {
    if (f.U32("ver") != 1) throw Error("index data version is not 1");
    const std::uint32_t conn = f.U32("conn");
    const std::uint32_t count = f.U32("count");
    if (std::uint64_t{count} * kIndexEntry != data_len) {
      throw Error("index data of " + std::to_string(data_len) + " bytes for " +
                  std::to_string(count) + " messages");
    }
    if (chunk_at == MessageRef::kNoChunk) throw Error("index data before any chunk");
    index_data_.resize(data_len);
    if (!ReadAt(data_at, index_data_.data(), data_len)) throw Error("index cannot be read");
    for (std::uint32_t i = 0; i < count; ++i) {
      const std::uint8_t* e = index_data_.data() + i * kIndexEntry;
      const std::uint32_t offset = Le32(e + 8);
      if (offset >= chunk_size) {
        throw Error("message offset " + std::to_string(offset) + " lies outside its chunk (" +
                    At(chunk_at) + ", " + std::to_string(chunk_size) + " bytes)");
      }
      if (summary != nullptr) {
        const std::int64_t t_ns = std::int64_t{Le32(e)} * 1000000000 + std::int64_t{Le32(e + 4)};
        const bool first = summary->messages == 0;
        ++summary->messages;
        summary->start_ns = first ? t_ns : std::min(summary->start_ns, t_ns);
        summary->end_ns = first ? t_ns : std::max(summary->end_ns, t_ns);
      }
    }
    if (summary != nullptr) index_counts_[conn] += count;
  }

  void Walk(Mode mode, const std::set<std::string>* topics, const ScanFn* fn, Diagnostics* diag,
            FileSummary* summary) {
    std::uint64_t pos = first_record_;
    std::uint64_t chunk_at = MessageRef::kNoChunk;
    std::uint32_t chunk_size = 0;
    bool chunk_indexed = true;
    while (pos < size_) {
      std::uint64_t next = 0;
      std::uint64_t data_at = 0;
      std::uint32_t data_len = 0;
      std::uint8_t op = 0;
      try {
        const Fields f = HeaderAt(pos, &next, &data_at, &data_len);
        op = f.Op();
        if (op == kChunk) {
          if (!chunk_indexed) sound_index_ = false;
          const std::string compression = f.Get("compression");
          chunk_at = pos;
          chunk_size = f.U32("size");
          chunk_indexed = false;
          if (summary != nullptr) summary->compression.insert(compression);
          if (mode != Mode::kIndex) {
            LoadChunk(pos);
            WalkChunk(pos, topics, fn, diag, mode == Mode::kCount ? summary : nullptr);
          }
        } else if (op == kIndexData) {
          chunk_indexed = true;
          if (mode != Mode::kCount) {
            Index(f, data_at, data_len, chunk_at, chunk_size,
                  mode == Mode::kIndex ? summary : nullptr);
          }
        } else if (op == kConnection) {
          record_.resize(data_len);
          if (!ReadAt(data_at, record_.data(), data_len)) throw Error("cannot be read");
          Declare(f, record_.data(), record_.size(), summary);
        }
      } catch (const Error& e) {
        sound_index_ = false;  // Summarize counts by decompressing instead
        if (next == 0) {       // the lengths themselves are broken: nothing after can be found
          Warn(diag, At(pos) + ": " + e.what() + "; the rest of the file is ignored");
          return;
        }
        Warn(diag, At(pos) + " (op " + std::to_string(op) + ") skipped: " + e.what());
      }
      pos = next;
    }
    if (!chunk_indexed) sound_index_ = false;
  }

  std::string path_;
  std::uint32_t index_;
  Ros2ReaderOptions options_;
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> file_{std::fopen(path_.c_str(), "rb"),
                                                        &std::fclose};
  std::uint64_t size_ = 0;
  std::uint64_t first_record_ = 0;  // after the bag header record
  std::map<std::uint32_t, Connection> connections_;
  std::map<std::uint32_t, std::uint64_t> index_counts_;  // Summarize: messages per connection
  bool sound_index_ = true;
  std::vector<std::uint8_t> header_;
  std::vector<std::uint8_t> record_;
  std::vector<std::uint8_t> index_data_;
  std::vector<std::uint8_t> compressed_;
  std::vector<std::uint8_t> chunk_;  // the decompressed chunk at cached_chunk_
  std::uint64_t cached_chunk_ = MessageRef::kNoChunk;
};

}  // namespace

std::unique_ptr<StorageFile> OpenRos1File(const std::string& path, std::uint32_t index,
                                          const Ros2ReaderOptions& options) {
  return std::make_unique<Ros1File>(path, index, options);
}

}  // namespace vinsm::ros2_detail
