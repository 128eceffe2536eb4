// Writer of the ASL/EuRoC folder format.

#include <cassert>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <system_error>
#include <vector>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>

#include "vinsm/core/error.h"
#include "vinsm/io/asl.h"

namespace vinsm {
namespace {

namespace fs = std::filesystem;

constexpr const char* kImuHeader =
    "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],"
    "a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]\n";
constexpr const char* kImageHeader = "#timestamp [ns],filename\n";
constexpr const char* kGroundTruthHeader =
    "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], "
    "q_RS_z [], v_RS_R_x [m s^-1], v_RS_R_y [m s^-1], v_RS_R_z [m s^-1], b_w_RS_S_x [rad s^-1], "
    "b_w_RS_S_y [rad s^-1], b_w_RS_S_z [rad s^-1], b_a_RS_S_x [m s^-2], b_a_RS_S_y [m s^-2], "
    "b_a_RS_S_z [m s^-2]\n";
constexpr const char* kGroundTruthFolder = "state_groundtruth_estimate0";

struct FileCloser {
  void operator()(std::FILE* f) const { std::fclose(f); }
};

// One data.csv being written; `failed` remembers a short write until Close() reports it.
struct CsvFile {
  std::string path;
  std::unique_ptr<std::FILE, FileCloser> file;
  bool failed = false;
};

void CreateDirs(const fs::path& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw Error("AslWriter: cannot create folder '" + dir.string() + "': " + ec.message());
}

}  // namespace

struct AslWriter::Impl {
  fs::path mav0;
  AslWriterOptions options;
  std::map<std::string, CsvFile> files;  // by folder under mav0/
  fmt::memory_buffer line;               // reused for every row
  bool closed = false;

  // The data.csv of `folder`, created with `header` (and data/ when `images`) on first use.
  CsvFile& File(const std::string& folder, const char* header, bool images) {
    assert(!closed && "AslWriter used after Close()");
    const auto it = files.find(folder);
    if (it != files.end()) return it->second;
    const fs::path dir = mav0 / folder;
    CreateDirs(images ? dir / "data" : dir);
    CsvFile csv;
    csv.path = (dir / "data.csv").string();
    csv.file.reset(std::fopen(csv.path.c_str(), "wb"));
    if (!csv.file) throw Error("AslWriter: cannot create '" + csv.path + "'");
    CsvFile& added = files.emplace(folder, std::move(csv)).first->second;
    Append(&added, header, std::char_traits<char>::length(header));
    return added;
  }

  static void Append(CsvFile* csv, const char* data, std::size_t size) {
    if (std::fwrite(data, 1, size, csv->file.get()) != size) csv->failed = true;
  }

  void AppendLine(CsvFile* csv) { Append(csv, line.data(), line.size()); }

  void ListImage(const std::string& folder, std::int64_t t_ns) {
    CsvFile& csv = File(folder, kImageHeader, true);
    line.clear();
    fmt::format_to(std::back_inserter(line), "{},{}.png\n", t_ns, t_ns);
    AppendLine(&csv);
  }

  void CloseAll() {
    std::string errors;
    for (auto& [folder, csv] : files) {
      if (std::fflush(csv.file.get()) != 0) csv.failed = true;
      if (std::fclose(csv.file.release()) != 0) csv.failed = true;
      if (csv.failed) errors += (errors.empty() ? "'" : ", '") + csv.path + "'";
    }
    files.clear();
    closed = true;
    if (!errors.empty()) throw Error("AslWriter: write failed for " + errors);
  }
};

AslWriter::AslWriter(const std::string& dataset_dir, const AslWriterOptions& options)
    : impl_(std::make_unique<Impl>()) {
  if (options.png_compression < 0 || options.png_compression > 9) {
    throw Error("AslWriter: png_compression must be in 0..9, got " +
                std::to_string(options.png_compression));
  }
  impl_->mav0 = fs::path(dataset_dir) / "mav0";
  impl_->options = options;
  CreateDirs(impl_->mav0);
}

AslWriter::~AslWriter() {
  if (impl_->closed) return;
  try {
    impl_->CloseAll();
  } catch (const Error&) {
    // A destructor cannot report; callers who care call Close().
  }
}

void AslWriter::WriteImage(const std::string& folder, std::int64_t t_ns, const cv::Mat& image) {
  const int type = image.type();
  if (image.empty() || (type != CV_8UC1 && type != CV_8UC3 && type != CV_16UC1)) {
    throw Error("AslWriter: image for '" + folder + "' at " + std::to_string(t_ns) +
                " ns must be non-empty CV_8UC1, CV_8UC3 or CV_16UC1");
  }
  // Listing first creates data/ on the folder's first use.
  impl_->ListImage(folder, t_ns);
  const std::string path =
      (impl_->mav0 / folder / "data" / (std::to_string(t_ns) + ".png")).string();
  // zlib's run-length strategy at the fast levels: OpenCV switches to the default (filtered)
  // strategy as soon as a level is given, which made level 1 three times slower than OpenCV's
  // own default (level 1 + RLE) for ~2 % smaller files (docs/BENCHMARKS.md, BM_PngEncode).
  const int level = impl_->options.png_compression;
  const std::vector<int> params = {
      cv::IMWRITE_PNG_COMPRESSION, level, cv::IMWRITE_PNG_STRATEGY,
      level <= 3 ? cv::IMWRITE_PNG_STRATEGY_RLE : cv::IMWRITE_PNG_STRATEGY_DEFAULT};
  bool ok = false;
  try {
    ok = cv::imwrite(path, image, params);
  } catch (const cv::Exception& e) {
    throw Error("AslWriter: cannot write '" + path + "': " + e.what());
  }
  if (!ok) throw Error("AslWriter: cannot write '" + path + "'");
}

void AslWriter::ListImage(const std::string& folder, std::int64_t t_ns) {
  impl_->ListImage(folder, t_ns);
}

void AslWriter::WriteImu(const ImuSample& s) {
  CsvFile& csv = impl_->File(impl_->options.imu_folder, kImuHeader, false);
  impl_->line.clear();
  fmt::format_to(std::back_inserter(impl_->line), "{},{},{},{},{},{},{}\n", s.t_ns, s.gyro.x(),
                 s.gyro.y(), s.gyro.z(), s.accel.x(), s.accel.y(), s.accel.z());
  impl_->AppendLine(&csv);
}

void AslWriter::WriteGroundTruth(const GroundTruthState& s) {
  CsvFile& csv = impl_->File(kGroundTruthFolder, kGroundTruthHeader, false);
  const Eigen::Vector3d& p = s.T_w_b.p;
  const Eigen::Quaterniond& q = s.T_w_b.q;
  impl_->line.clear();
  fmt::format_to(std::back_inserter(impl_->line),
                 "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n", s.t_ns, p.x(), p.y(),
                 p.z(), q.w(), q.x(), q.y(), q.z(), s.v_w.x(), s.v_w.y(), s.v_w.z(), s.b_g.x(),
                 s.b_g.y(), s.b_g.z(), s.b_a.x(), s.b_a.y(), s.b_a.z());
  impl_->AppendLine(&csv);
}

void AslWriter::Close() {
  if (!impl_->closed) impl_->CloseAll();
}

}  // namespace vinsm
