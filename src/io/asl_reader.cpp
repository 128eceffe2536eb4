// Streaming reader of ASL/EuRoC folders: IMU CSV plus any number of camera modules, merged into
// one time-ordered MeasurementSource with lazily decoded images.

#include <filesystem>
#include <string>
#include <system_error>
#include <unordered_set>
#include <utility>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "vinsm/core/error.h"
#include "vinsm/io/asl.h"

namespace vinsm {
namespace {

namespace fs = std::filesystem;

// One image folder (mav0/<name>/): its listed entries whose file exists in data/.
struct ImageFolder {
  std::string csv_path;
  fs::path data_dir;
  std::vector<ImageEntry> entries;
};

std::string ListedAt(const std::string& csv_path, std::size_t line) {
  return csv_path + ":" + std::to_string(line) + ": ";
}

fs::path RequireDir(const fs::path& dir, const std::string& what) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    throw Error("ASL dataset: " + what + " folder '" + dir.string() + "' not found");
  }
  return dir;
}

// Reads mav0/<name>/data.csv and drops rows whose file is not in data/ (one directory listing,
// not a stat per row).
ImageFolder ReadImageFolder(const fs::path& mav0, const std::string& name, Diagnostics* diag) {
  ImageFolder folder;
  const fs::path dir = RequireDir(mav0 / name, "image");
  folder.data_dir = RequireDir(dir / "data", "image data");
  folder.csv_path = (dir / "data.csv").string();
  std::vector<ImageEntry> listed = ReadAslImageList(folder.csv_path, diag);

  std::unordered_set<std::string> present;
  std::error_code ec;
  for (fs::directory_iterator it(folder.data_dir, ec), end; !ec && it != end; it.increment(ec)) {
    present.insert(it->path().filename().string());
  }
  if (ec) {
    throw Error("ASL dataset: cannot list '" + folder.data_dir.string() + "': " + ec.message());
  }
  folder.entries.reserve(listed.size());
  for (ImageEntry& e : listed) {
    if (present.count(e.filename) != 0) {
      folder.entries.push_back(std::move(e));
      continue;
    }
    diag->Warn("missing_image", ListedAt(folder.csv_path, e.line) + "image '" +
                                    (folder.data_dir / e.filename).string() +
                                    "' is listed but does not exist; frame skipped");
  }
  return folder;
}

// A frame to be decoded in Next(): file paths of its images and the data.csv lines that listed
// them (for messages). `partner` is the right image (stereo) or the depth image (RGB-D).
struct PendingFrame {
  std::int64_t t_ns = 0;
  std::string image;
  std::string partner;
  std::size_t line = 0;
  std::size_t partner_line = 0;
};

struct ModuleStream {
  int module = -1;
  ModuleType type = ModuleType::kMono;
  std::string csv_path;
  std::string partner_csv_path;
  std::vector<PendingFrame> frames;
  std::size_t next = 0;
};

PendingFrame MakeFrame(const ImageFolder& folder, const ImageEntry& e) {
  PendingFrame f;
  f.t_ns = e.t_ns;
  f.image = (folder.data_dir / e.filename).string();
  f.line = e.line;
  return f;
}

// Pairs the frames of `main` with those of `partner` by identical stamp (both lists strictly
// increasing: one merge pass); unpaired entries of either folder are warned as `kind`, dropped.
std::vector<PendingFrame> PairFolders(const ImageFolder& main, const ImageFolder& partner,
                                      const char* kind, const std::string& partner_what,
                                      Diagnostics* diag) {
  std::vector<PendingFrame> frames;
  frames.reserve(main.entries.size());
  std::size_t j = 0;
  const auto warn_partner = [&](const ImageEntry& p) {
    diag->Warn(kind, ListedAt(partner.csv_path, p.line) + partner_what + " image " +
                         std::to_string(p.t_ns) + " has no image with that stamp in '" +
                         main.csv_path + "'; skipped");
  };
  for (const ImageEntry& e : main.entries) {
    for (; j < partner.entries.size() && partner.entries[j].t_ns < e.t_ns; ++j) {
      warn_partner(partner.entries[j]);
    }
    if (j == partner.entries.size() || partner.entries[j].t_ns != e.t_ns) {
      diag->Warn(kind, ListedAt(main.csv_path, e.line) + "frame " + std::to_string(e.t_ns) +
                           " has no " + partner_what + " image with that stamp in '" +
                           partner.csv_path + "'; frame skipped");
      continue;
    }
    PendingFrame& f = frames.emplace_back(MakeFrame(main, e));
    f.partner = (partner.data_dir / partner.entries[j].filename).string();
    f.partner_line = partner.entries[j].line;
    ++j;
  }
  for (; j < partner.entries.size(); ++j) warn_partner(partner.entries[j]);
  return frames;
}

class AslDatasetSource final : public MeasurementSource {
 public:
  AslDatasetSource(const std::string& dataset_dir, const RigConfig& rig,
                   const AslReaderOptions& options)
      : options_(options) {
    const fs::path mav0 = RequireDir(fs::path(dataset_dir) / "mav0", "mav0");
    const fs::path imu_dir = RequireDir(mav0 / rig.imu.folder, "IMU");
    imu_ = ReadAslImu((imu_dir / "data.csv").string(), &diagnostics_);
    size_hint_ = imu_.size();

    modules_.reserve(rig.modules.size());
    for (std::size_t m = 0; m < rig.modules.size(); ++m) {
      modules_.push_back(OpenModule(mav0, rig, static_cast<int>(m)));
      size_hint_ += modules_.back().frames.size();
    }
  }

  std::size_t SizeHint() const override { return size_hint_; }

  std::optional<Measurement> Next() override {
    while (true) {
      // The module with the earliest pending frame; ties go to the lower index.
      ModuleStream* earliest = nullptr;
      for (ModuleStream& s : modules_) {
        if (s.next < s.frames.size() &&
            (!earliest || s.frames[s.next].t_ns < earliest->frames[earliest->next].t_ns)) {
          earliest = &s;
        }
      }
      if (next_imu_ < imu_.size() &&
          (!earliest || imu_[next_imu_].t_ns <= earliest->frames[earliest->next].t_ns)) {
        return Measurement(imu_[next_imu_++]);
      }
      if (!earliest) return std::nullopt;
      const PendingFrame& pending = earliest->frames[earliest->next++];
      CameraFrame frame;
      frame.module = earliest->module;
      frame.t_ns = pending.t_ns;
      if (!options_.load_images || Load(*earliest, pending, &frame)) {
        return Measurement(std::move(frame));
      }
    }
  }

 private:
  ModuleStream OpenModule(const fs::path& mav0, const RigConfig& rig, int m) {
    const ModuleCalib& calib = rig.modules[static_cast<std::size_t>(m)];
    const std::string where = "ASL dataset: module " + std::to_string(m) + " ('" + calib.id + "')";
    ModuleStream stream;
    stream.module = m;
    stream.type = calib.type;
    const ImageFolder main = ReadImageFolder(mav0, calib.folder, &diagnostics_);
    stream.csv_path = main.csv_path;
    switch (calib.type) {
      case ModuleType::kMono:
        stream.frames.reserve(main.entries.size());
        for (const ImageEntry& e : main.entries) stream.frames.push_back(MakeFrame(main, e));
        break;
      case ModuleType::kStereo: {
        if (calib.folder_right.empty()) throw Error(where + ": stereo module without folder_right");
        const ImageFolder right = ReadImageFolder(mav0, calib.folder_right, &diagnostics_);
        stream.partner_csv_path = right.csv_path;
        stream.frames = PairFolders(main, right, "unmatched_stereo", "right", &diagnostics_);
        break;
      }
      case ModuleType::kRgbd: {
        if (calib.depth_folder.empty()) throw Error(where + ": RGB-D module without depth_folder");
        const ImageFolder depth = ReadImageFolder(mav0, calib.depth_folder, &diagnostics_);
        stream.partner_csv_path = depth.csv_path;
        stream.frames = PairFolders(main, depth, "unmatched_depth", "depth", &diagnostics_);
        break;
      }
    }
    return stream;
  }

  // Decodes one image file; warns and returns false if it is unreadable or (for depth) not
  // CV_16UC1.
  bool Decode(const std::string& path, const std::string& listed_at, bool depth, std::int64_t t_ns,
              cv::Mat* out) {
    const int flags = depth             ? cv::IMREAD_UNCHANGED
                      : options_.colour ? cv::IMREAD_COLOR
                                        : cv::IMREAD_GRAYSCALE;
    *out = cv::imread(path, flags);
    if (out->empty()) {
      diagnostics_.Warn("corrupt_image", listed_at + "cannot decode image '" + path + "'; frame " +
                                             std::to_string(t_ns) + " skipped");
      return false;
    }
    if (depth && out->type() != CV_16UC1) {
      diagnostics_.Warn("wrong_image_type", listed_at + "depth image '" + path + "' is " +
                                                cv::typeToString(out->type()) +
                                                ", expected CV_16UC1; frame " +
                                                std::to_string(t_ns) + " skipped");
      return false;
    }
    return true;
  }

  bool Load(const ModuleStream& s, const PendingFrame& p, CameraFrame* frame) {
    if (!Decode(p.image, ListedAt(s.csv_path, p.line), false, p.t_ns, &frame->image)) return false;
    if (s.type == ModuleType::kMono) return true;
    const bool depth = s.type == ModuleType::kRgbd;
    return Decode(p.partner, ListedAt(s.partner_csv_path, p.partner_line), depth, p.t_ns,
                  depth ? &frame->depth : &frame->image_right);
  }

  AslReaderOptions options_;
  std::vector<ImuSample> imu_;
  std::size_t next_imu_ = 0;
  std::vector<ModuleStream> modules_;
  std::size_t size_hint_ = 0;
};

}  // namespace

std::unique_ptr<MeasurementSource> OpenAslDataset(const std::string& dataset_dir,
                                                  const RigConfig& rig,
                                                  const AslReaderOptions& options) {
  return std::make_unique<AslDatasetSource>(dataset_dir, rig, options);
}

}  // namespace vinsm
