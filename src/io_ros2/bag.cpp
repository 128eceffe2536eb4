// Bag: a rosbag2 folder (metadata.yaml + split files), a folder of bare files, or one file.

#include <algorithm>
#include <cctype>
#include <cstring>
#include <filesystem>
#include <fstream>

#include <yaml-cpp/yaml.h>

#include "storage.h"
#include "vinsm/core/error.h"

namespace vinsm::ros2_detail {
namespace fs = std::filesystem;
namespace {

enum class Kind { kNone, kMcap, kSqlite, kRos1 };

Kind KindOf(const fs::path& p) {
  const std::string ext = p.extension().string();
  if (ext == ".mcap") return Kind::kMcap;
  if (ext == ".db3") return Kind::kSqlite;
  if (ext == ".bag") return Kind::kRos1;
  // A bare file under another name: by its first bytes.
  std::ifstream in(p, std::ios::binary);
  char head[16] = {};
  in.read(head, sizeof head);
  if (in.gcount() >= 8 && std::memcmp(head, "\x89MCAP0\r\n", 8) == 0) return Kind::kMcap;
  if (in.gcount() == 16 && std::memcmp(head, "SQLite format 3", 16) == 0) return Kind::kSqlite;
  if (in.gcount() >= 8 && std::memcmp(head, "#ROSBAG ", 8) == 0) return Kind::kRos1;
  return Kind::kNone;
}

// "x_2.db3" before "x_10.db3": rosbag2 numbers split files without padding.
bool NaturalLess(const std::string& a, const std::string& b) {
  std::size_t i = 0;
  std::size_t j = 0;
  while (i < a.size() && j < b.size()) {
    if (std::isdigit(static_cast<unsigned char>(a[i])) &&
        std::isdigit(static_cast<unsigned char>(b[j]))) {
      std::size_t ie = i;
      std::size_t je = j;
      while (ie < a.size() && std::isdigit(static_cast<unsigned char>(a[ie]))) ++ie;
      while (je < b.size() && std::isdigit(static_cast<unsigned char>(b[je]))) ++je;
      const std::string na = a.substr(i, ie - i);
      const std::string nb = b.substr(j, je - j);
      if (na.size() != nb.size()) return na.size() < nb.size();
      if (na != nb) return na < nb;
      i = ie;
      j = je;
    } else {
      if (a[i] != b[j]) return a[i] < b[j];
      ++i;
      ++j;
    }
  }
  return a.size() - i < b.size() - j;
}

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

}  // namespace

Bag::Bag(const std::string& path, const Ros2ReaderOptions& options) : path_(path) {
  std::error_code ec;
  std::vector<fs::path> files;
  if (fs::is_directory(path, ec)) {
    const fs::path meta = fs::path(path) / "metadata.yaml";
    if (fs::exists(meta, ec)) {
      YAML::Node info;
      try {
        info = YAML::LoadFile(meta.string())["rosbag2_bagfile_information"];
      } catch (const YAML::Exception& e) {
        throw Error(meta.string() + ": not a rosbag2 metadata file (" + e.what() + ")");
      }
      if (!info || !info.IsMap()) {
        throw Error(meta.string() + ": rosbag2_bagfile_information: missing");
      }
      try {
        const std::string mode = Lower(info["compression_mode"].as<std::string>(""));
        const std::string format = info["compression_format"].as<std::string>("");
        if (mode == "file") {
          throw Error(meta.string() + ": compression_mode: FILE (whole files compressed with " +
                      format + ") is not supported; run `ros2 bag decompress` first");
        }
        if (!format.empty())
          declared_compression_ = format + (mode.empty() ? "" : " (" + mode + ")");
        if (const YAML::Node rel = info["relative_file_paths"]; rel && rel.IsSequence()) {
          for (const auto& f : rel) {
            fs::path p = fs::path(path) / f.as<std::string>();
            // Early rosbag2 versions wrote the bag folder's name in front of the file name.
            if (!fs::exists(p, ec)) p = fs::path(path) / fs::path(f.as<std::string>()).filename();
            files.push_back(p);
          }
        }
        // rosbag2 converts by the serialization format of metadata.yaml, whatever the files say.
        if (const YAML::Node topics = info["topics_with_message_count"];
            topics && topics.IsSequence()) {
          for (const auto& t : topics) {
            const YAML::Node m = t["topic_metadata"];
            if (m && m["name"] && m["serialization_format"]) {
              declared_serialization_[m["name"].as<std::string>()] =
                  m["serialization_format"].as<std::string>();
            }
          }
        }
        if (const YAML::Node custom = info["custom_data"]; custom && custom.IsMap()) {
          for (const auto& kv : custom) {
            custom_data_[kv.first.as<std::string>()] = kv.second.as<std::string>();
          }
        }
      } catch (const YAML::Exception& e) {
        throw Error(meta.string() + ": rosbag2_bagfile_information: " + e.what());
      }
      for (const auto& f : files) {
        if (!fs::is_regular_file(f, ec)) {
          throw Error(meta.string() + ": relative_file_paths: " + f.string() + " does not exist");
        }
      }
    }
    if (files.empty()) {  // no metadata.yaml (or no files listed): storage from the content
      for (const auto& e : fs::directory_iterator(path, ec)) {
        const Kind kind = e.is_regular_file(ec) ? KindOf(e.path()) : Kind::kNone;
        if ((kind == Kind::kMcap || kind == Kind::kSqlite) &&
            (e.path().extension() == ".mcap" || e.path().extension() == ".db3")) {
          files.push_back(e.path());
        }
      }
      std::sort(files.begin(), files.end(), [](const fs::path& a, const fs::path& b) {
        return NaturalLess(a.filename().string(), b.filename().string());
      });
    }
    if (files.empty()) throw Error(path + ": no rosbag2 metadata.yaml, .mcap or .db3 file here");
  } else if (fs::is_regular_file(path, ec)) {
    files.push_back(path);
  } else {
    throw Error(path + ": no such bag (file or rosbag2 folder)");
  }

  for (const auto& f : files) {
    const Kind kind = KindOf(f);
    if (kind == Kind::kNone) {
      throw Error(f.string() + ": neither an MCAP, a SQLite3 nor a ROS 1 bag file");
    }
    const std::string storage = kind == Kind::kMcap     ? "mcap"
                                : kind == Kind::kSqlite ? "sqlite3"
                                                        : "ros1";
    if (!storage_.empty() && storage != storage_) {
      throw Error(path + ": mixes MCAP and SQLite3 files");
    }
    storage_ = storage;
    const auto index = static_cast<std::uint32_t>(files_open_.size());
    files_.push_back(f.filename().string());
    files_open_.push_back(kind == Kind::kMcap     ? OpenMcapFile(f.string(), index, options)
                          : kind == Kind::kSqlite ? OpenSqliteFile(f.string(), index, options)
                                                  : OpenRos1File(f.string(), index, options));
  }
}

void Bag::Scan(const std::set<std::string>* topics, const ScanFn& fn, Diagnostics* diag) {
  for (auto& f : files_open_) f->Scan(topics, fn, diag);
}

std::map<std::string, std::vector<TopicDecl>> Bag::Declared() {
  std::map<std::string, std::vector<TopicDecl>> all;
  for (auto& f : files_open_) {
    for (const auto& entry : f->Declared()) {
      const TopicDecl& decl = entry.second;
      auto& v = all[entry.first];
      const bool known = std::any_of(v.begin(), v.end(), [&](const TopicDecl& d) {
        return d.type == decl.type && d.serialization == decl.serialization;
      });
      if (!known) v.push_back(decl);
    }
  }
  return all;
}

BagInfo Bag::Info() {
  BagInfo info;
  info.storage = storage_;
  info.files = files_;
  std::map<std::string, std::set<std::string>> types;
  std::map<std::string, std::uint64_t> counts;
  std::set<std::string> compression;
  bool any = false;
  for (auto& f : files_open_) {
    const FileSummary s = f->Summarize();
    for (const auto& [name, decl] : s.topics) types[name].insert(decl.type);
    for (const auto& [name, n] : s.counts) counts[name] += n;
    compression.insert(s.compression.begin(), s.compression.end());
    if (s.messages > 0) {
      info.start_ns = any ? std::min(info.start_ns, s.start_ns) : s.start_ns;
      info.end_ns = any ? std::max(info.end_ns, s.end_ns) : s.end_ns;
      any = true;
    }
    info.messages += s.messages;
  }
  for (const auto& [name, set] : types) {
    std::string type;
    for (const auto& t : set) type += (type.empty() ? "" : "|") + t;
    info.topics.push_back({name, type, counts[name]});
  }
  if (!declared_compression_.empty()) {
    info.compression = declared_compression_;
  } else {
    for (const auto& c : compression)
      info.compression += (info.compression.empty() ? "" : ", ") + c;
    if (info.compression.empty()) info.compression = "none";
  }
  return info;
}

std::map<std::string, std::string> Bag::Metadata() {
  std::map<std::string, std::string> all = custom_data_;
  for (auto& f : files_open_) {
    for (auto& [k, v] : f->Metadata()) all.emplace(k, v);
  }
  return all;
}

void RequireRos1Bag(const std::string& path) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw Error(path + ": no such bag file");
  if (KindOf(path) != Kind::kRos1) {
    throw Error(path + ": not a readable ROS 1 bag (neither named .bag nor starting with #ROSBAG)");
  }
}

void RequireCdr(const Bag& bag, const std::string& topic, const TopicDecl& decl) {
  if (bag.storage() == "ros1") return;
  const auto it = bag.declared_serialization().find(topic);
  const std::string& format =
      it != bag.declared_serialization().end() ? it->second : decl.serialization;
  if (format != "cdr") {
    throw Error(bag.path() + ": topic '" + topic + "' is serialized as '" + format + "'" +
                (it != bag.declared_serialization().end() ? " (metadata.yaml)" : "") +
                "; vinsm reads only CDR (the format of every ROS 2 middleware)");
  }
}

}  // namespace vinsm::ros2_detail
