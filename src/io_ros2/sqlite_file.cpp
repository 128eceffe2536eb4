// rosbag2 SQLite3 storage: tables topics(id, name, type, serialization_format, ...) and
// messages(id, topic_id, timestamp, data), the columns every schema version from the oldest
// (no offered_qos_profiles) to the newest (schema, metadata, message_definitions tables, type
// description hashes) shares. Messages are read through a query cursor, one row at a time.

#include <sqlite3.h>

#include <algorithm>

#include <yaml-cpp/yaml.h>

#include "storage.h"
#include "vinsm/core/error.h"

namespace vinsm::ros2_detail {
namespace {

// SQLite's URI form of a path: '?', '#' and '%' must be escaped.
std::string FileUri(const std::string& path, bool immutable) {
  std::string uri = "file:";
  for (const char ch : path) {
    if (ch == '?' || ch == '#' || ch == '%') {
      static const char* kHex = "0123456789abcdef";
      uri += '%';
      uri += kHex[(static_cast<unsigned char>(ch) >> 4) & 15];
      uri += kHex[static_cast<unsigned char>(ch) & 15];
    } else {
      uri += ch;
    }
  }
  return uri + (immutable ? "?immutable=1" : "?mode=ro");
}

class Statement {
 public:
  Statement(sqlite3* db, const std::string& sql, const std::string& path) : path_(path) {
    if (sqlite3_prepare_v2(db, sql.c_str(), -1, &stmt_, nullptr) != SQLITE_OK) {
      const std::string msg = sqlite3_errmsg(db);
      sqlite3_finalize(stmt_);
      throw Error(path + ": not a rosbag2 SQLite3 file (" + msg + ")");
    }
  }
  ~Statement() { sqlite3_finalize(stmt_); }
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;
  // True while a row is available.
  bool Step() {
    const int rc = sqlite3_step(stmt_);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    throw Error(path_ + ": SQLite error " + sqlite3_errstr(rc));
  }
  void Reset() { sqlite3_reset(stmt_); }
  std::int64_t Int(int col) const { return sqlite3_column_int64(stmt_, col); }
  std::string Text(int col) const {
    const unsigned char* t = sqlite3_column_text(stmt_, col);
    return t == nullptr ? "" : reinterpret_cast<const char*>(t);
  }
  const std::uint8_t* Blob(int col, std::size_t* size) const {
    const void* p = sqlite3_column_blob(stmt_, col);
    *size = static_cast<std::size_t>(sqlite3_column_bytes(stmt_, col));
    return static_cast<const std::uint8_t*>(p);
  }
  sqlite3_stmt* get() { return stmt_; }

 private:
  std::string path_;
  sqlite3_stmt* stmt_ = nullptr;
};

class SqliteFile : public StorageFile {
 public:
  SqliteFile(const std::string& path, std::uint32_t index, const Ros2ReaderOptions& options)
      : path_(path), index_(index), options_(options) {
    // A bag copied read-only with its -wal / -shm files cannot be opened in WAL mode without
    // write access to -shm: retry as immutable (the WAL of a closed bag is checkpointed).
    for (const bool immutable : {false, true}) {
      sqlite3_close(db_);
      db_ = nullptr;
      const int rc = sqlite3_open_v2(FileUri(path, immutable).c_str(), &db_,
                                     SQLITE_OPEN_READONLY | SQLITE_OPEN_URI, nullptr);
      if (rc == SQLITE_OK && LoadTopics()) return;
    }
    const std::string msg = db_ != nullptr ? sqlite3_errmsg(db_) : "cannot open";
    sqlite3_close(db_);
    throw Error(path + ": not a rosbag2 SQLite3 file (" + msg + ")");
  }
  ~SqliteFile() override {
    read_.reset();  // statements must be finalized before the connection closes
    sqlite3_close(db_);
  }
  SqliteFile(const SqliteFile&) = delete;
  SqliteFile& operator=(const SqliteFile&) = delete;

  void Scan(const std::set<std::string>* topics, const ScanFn& fn, Diagnostics* diag) override {
    std::string sql = "SELECT id, topic_id, timestamp, data FROM messages";
    if (topics != nullptr) {
      std::string ids;
      for (const auto& [id, t] : topics_) {
        if (topics->count(t.name) != 0) ids += (ids.empty() ? "" : ",") + std::to_string(id);
      }
      if (ids.empty()) return;
      sql += " WHERE topic_id IN (" + ids + ")";
    }
    sql += " ORDER BY id";
    Statement q(db_, sql, path_);
    while (q.Step()) {
      const auto it = topics_.find(q.Int(1));
      if (it == topics_.end()) {
        if (diag != nullptr) {
          diag->Warn("damaged_file", path_ + ": message row " + std::to_string(q.Int(0)) +
                                         " has unknown topic_id " + std::to_string(q.Int(1)));
        }
        continue;
      }
      MessageView v;
      v.topic = &it->second.name;
      v.decl = &it->second.decl;
      v.log_time_ns = q.Int(2);
      v.data = q.Blob(3, &v.size);
      v.ref = MessageRef{index_, MessageRef::kNoChunk, static_cast<std::uint64_t>(q.Int(0))};
      if (IsZstdFrame(v.data, v.size)) {  // per-message compression (CDR never starts so)
        try {
          ZstdDecompress(v.data, v.size, options_.max_chunk_bytes, &buffer_);
        } catch (const Error& e) {
          if (diag != nullptr) {
            diag->Warn("bad_message", path_ + ": message row " + std::to_string(q.Int(0)) + " on " +
                                          it->second.name + ": " + e.what());
          }
          continue;
        }
        v.data = buffer_.data();
        v.size = buffer_.size();
      }
      fn(v);
    }
  }

  void Read(const MessageRef& ref, std::vector<std::uint8_t>* out) override {
    if (!read_)
      read_ = std::make_unique<Statement>(db_, "SELECT data FROM messages WHERE id = ?", path_);
    read_->Reset();
    sqlite3_bind_int64(read_->get(), 1, static_cast<sqlite3_int64>(ref.offset));
    if (!read_->Step()) throw Error(path_ + ": no message row " + std::to_string(ref.offset));
    std::size_t size = 0;
    const std::uint8_t* data = read_->Blob(0, &size);
    if (IsZstdFrame(data, size)) {
      ZstdDecompress(data, size, options_.max_chunk_bytes, out);
    } else {
      out->assign(data, data + size);
    }
    read_->Reset();
  }

  FileSummary Summarize() override {
    FileSummary s;
    for (const auto& [id, t] : topics_) {
      s.topics[t.name] = t.decl;
      s.counts[t.name] += 0;
    }
    Statement q(db_,
                "SELECT topic_id, COUNT(*), MIN(timestamp), MAX(timestamp) FROM messages "
                "GROUP BY topic_id",
                path_);
    while (q.Step()) {
      const auto it = topics_.find(q.Int(0));
      if (it == topics_.end()) continue;  // rows of an undeclared topic cannot be read either
      const auto n = static_cast<std::uint64_t>(q.Int(1));
      const bool first = s.messages == 0;
      s.counts[it->second.name] += n;
      s.messages += n;
      s.start_ns = first ? q.Int(2) : std::min(s.start_ns, q.Int(2));
      s.end_ns = first ? q.Int(3) : std::max(s.end_ns, q.Int(3));
    }
    Statement one(db_, "SELECT data FROM messages LIMIT 1", path_);
    if (one.Step()) {
      std::size_t size = 0;
      const std::uint8_t* data = one.Blob(0, &size);
      s.compression.insert(IsZstdFrame(data, size) ? "zstd (message)" : "none");
    }
    return s;
  }

  // custom_data of the metadata YAML that newer writers store in a `metadata` table.
  std::map<std::string, std::string> Metadata() override {
    std::map<std::string, std::string> m;
    sqlite3_stmt* stmt = nullptr;
    if (sqlite3_prepare_v2(db_, "SELECT metadata FROM metadata ORDER BY id DESC LIMIT 1", -1, &stmt,
                           nullptr) == SQLITE_OK &&
        sqlite3_step(stmt) == SQLITE_ROW) {
      const unsigned char* text = sqlite3_column_text(stmt, 0);
      try {
        const YAML::Node custom =
            YAML::Load(text ? reinterpret_cast<const char*>(text)
                            : "")["rosbag2_bagfile_information"]["custom_data"];
        if (custom && custom.IsMap()) {
          for (const auto& kv : custom) m[kv.first.as<std::string>()] = kv.second.as<std::string>();
        }
      } catch (const YAML::Exception&) {  // unreadable metadata: the bag has no stored entries
      }
    }
    sqlite3_finalize(stmt);
    return m;
  }

  std::map<std::string, TopicDecl> Declared() override {
    std::map<std::string, TopicDecl> d;
    for (const auto& [id, t] : topics_) d[t.name] = t.decl;
    return d;
  }

 private:
  struct Topic {
    std::string name;
    TopicDecl decl;
  };

  bool LoadTopics() {
    topics_.clear();
    sqlite3_stmt* stmt = nullptr;
    if (sqlite3_prepare_v2(db_, "SELECT id, name, type, serialization_format FROM topics", -1,
                           &stmt, nullptr) != SQLITE_OK) {
      sqlite3_finalize(stmt);
      return false;
    }
    int rc = 0;
    while ((rc = sqlite3_step(stmt)) == SQLITE_ROW) {
      const auto text = [&](int col) {
        const unsigned char* t = sqlite3_column_text(stmt, col);
        return t == nullptr ? std::string() : std::string(reinterpret_cast<const char*>(t));
      };
      topics_[sqlite3_column_int64(stmt, 0)] = Topic{text(1), TopicDecl{text(2), text(3), ""}};
    }
    sqlite3_finalize(stmt);
    return rc == SQLITE_DONE;
  }

  std::string path_;
  std::uint32_t index_;
  Ros2ReaderOptions options_;
  sqlite3* db_ = nullptr;
  std::map<std::int64_t, Topic> topics_;
  std::unique_ptr<Statement> read_;
  std::vector<std::uint8_t> buffer_;
};

}  // namespace

std::unique_ptr<StorageFile> OpenSqliteFile(const std::string& path, std::uint32_t index,
                                            const Ros2ReaderOptions& options) {
  return std::make_unique<SqliteFile>(path, index, options);
}

}  // namespace vinsm::ros2_detail
