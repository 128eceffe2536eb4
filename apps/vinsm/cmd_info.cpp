// `vinsm info FILE`: parses a rig.yaml, an estimator.yaml or a dataset folder's rig and prints
// every value back, so a user can check what the estimator will actually use.
// `vinsm info --bag PATH [--json]`: storage, files, compression, time span and topics of a ROS 1
// or ROS 2 bag.

#include <algorithm>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include "bag_input.h"
#include "commands.h"
#include "vinsm/config/estimator_config.h"
#include "vinsm/config/rig_config.h"
#include "vinsm/core/error.h"
#include "vinsm/core/time.h"
#include "vinsm/io/json_writer.h"

namespace vinsm::cli {
namespace {

struct InfoArgs {
  std::string path;
  std::string rig;
  bool estimator = false;
  std::string bag;
  bool json = false;
};

void PrintBagInfo(const std::string& path, bool json) {
  const BagKind kind = DetectBag(path);
  if (kind == BagKind::kNone) {
    throw Error(path +
                ": not a bag (expected a ROS 1 .bag, an .mcap or .db3 file, or a rosbag2 "
                "folder with metadata.yaml)");
  }
  const BagInfo info = ReadBagInfo(path, kind);
  if (json) {
    JsonWriter w;
    w.BeginObject();
    w.Key("storage");
    w.String(info.storage);
    w.Key("files");
    w.BeginArray(true);
    for (const auto& f : info.files) w.String(f);
    w.EndArray();
    w.Key("compression");
    w.String(info.compression);
    w.Key("start_ns");
    w.Int(info.start_ns);
    w.Key("end_ns");
    w.Int(info.end_ns);
    w.Key("messages");
    w.Int(static_cast<std::int64_t>(info.messages));
    w.Key("topics");
    w.BeginArray();
    for (const auto& t : info.topics) {
      w.BeginObject(true);
      w.Key("name");
      w.String(t.name);
      w.Key("type");
      w.String(t.type);
      w.Key("count");
      w.Int(static_cast<std::int64_t>(t.count));
      w.EndObject();
    }
    w.EndArray();
    w.EndObject();
    std::cout << w.str() << "\n";
    return;
  }
  std::size_t width = 0;
  for (const auto& t : info.topics) width = std::max(width, t.name.size());
  std::string files;
  for (const auto& f : info.files) files += (files.empty() ? "" : ", ") + f;
  std::cout << fmt::format("path:        {}\nstorage:     {}\nfiles:       {}\n", path,
                           info.storage, files)
            << fmt::format("compression: {}\n", info.compression)
            << fmt::format("start:       {:.9f} s\nend:         {:.9f} s\nduration:    {:.9f} s\n",
                           NsToSec(info.start_ns), NsToSec(info.end_ns),
                           NsToSec(info.end_ns - info.start_ns))
            << fmt::format("messages:    {}\ntopics:      {}\n", info.messages, info.topics.size());
  for (const auto& t : info.topics) {
    std::cout << fmt::format("  {:<{}}  {:>8}  {}\n", t.name, width, t.count, t.type);
  }
}

enum class FileKind { kRig, kEstimator };

// Tells the two formats apart by their top-level keys (they share none).
FileKind DetectKind(const std::string& path) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    throw Error(path + ": cannot open file");
  } catch (const YAML::Exception&) {
    return FileKind::kRig;  // the rig parser reports the syntax error with its position
  }
  if (root.IsMap()) {
    if (root["imu"] || root["modules"]) return FileKind::kRig;
    if (root["frontend"] || root["coordinator"] || root["backend"] || root["sequential"]) {
      return FileKind::kEstimator;
    }
  }
  throw Error(path +
              ": cannot tell the file kind: expected a rig.yaml (top-level keys imu, modules) or "
              "an estimator.yaml (frontend, coordinator, backend, sequential); pass --estimator "
              "for an estimator file");
}

void RunInfo(const InfoArgs& args) {
  if (!args.bag.empty()) {
    PrintBagInfo(args.bag, args.json);
    return;
  }
  if (args.path.empty()) throw Error("info: give FILE, or --bag PATH");
  if (args.json) throw Error("info: --json is for --bag");
  if (std::filesystem::is_directory(args.path)) {
    PrintRigConfig(ResolveRigForDataset(args.path, args.rig), std::cout);
    return;
  }
  if (args.estimator || DetectKind(args.path) == FileKind::kEstimator) {
    const EstimatorConfig config = LoadEstimatorConfig(args.path);
    if (!args.rig.empty()) {
      const RigConfig rig = LoadRigConfig(args.rig);
      ValidateAgainstRig(config, static_cast<int>(rig.modules.size()));
    }
    PrintEstimatorConfig(config, std::cout);
    return;
  }
  PrintRigConfig(LoadRigConfig(args.path), std::cout);
}

}  // namespace

void RegisterInfo(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<InfoArgs>();
  auto* cmd = app.add_subcommand(
      "info", "Print a parsed rig.yaml, estimator.yaml or dataset rig (every value)");
  cmd->add_option("FILE", args->path, "rig.yaml, estimator.yaml or an ASL/EuRoC dataset folder");
  cmd->add_option("--bag", args->bag,
                  "list a bag instead: ROS 1 .bag, ROS 2 .mcap / .db3 or rosbag2 folder");
  cmd->add_flag("--json", args->json,
                "with --bag: JSON (storage, files, compression, start_ns, end_ns, messages, "
                "topics [{name, type, count}])");
  cmd->add_flag("--estimator", args->estimator, "FILE is an estimator.yaml (default: by content)");
  cmd->add_option("--rig", args->rig,
                  "rig.yaml for a dataset folder; with an estimator file, also check it against "
                  "this rig");
  // vinsm::Error propagates out of CLI11's parse() to main, which prints it as one line.
  cmd->callback([args, exit_code]() {
    RunInfo(*args);
    *exit_code = 0;
  });
}

}  // namespace vinsm::cli
