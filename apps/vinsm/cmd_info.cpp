// `vinsm info FILE`: parses a rig.yaml, an estimator.yaml or a dataset folder's rig and prints
// every value back, so a user can check what the estimator will actually use.

#include <filesystem>
#include <iostream>
#include <memory>
#include <string>

#include <yaml-cpp/yaml.h>

#include "commands.h"
#include "vinsm/config/estimator_config.h"
#include "vinsm/config/rig_config.h"
#include "vinsm/core/error.h"

namespace vinsm::cli {
namespace {

struct InfoArgs {
  std::string path;
  std::string rig;
  bool estimator = false;
};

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
  cmd->add_option("FILE", args->path, "rig.yaml, estimator.yaml or an ASL/EuRoC dataset folder")
      ->required();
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
