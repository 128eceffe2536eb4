#include "bag_input.h"

#include <algorithm>
#include <filesystem>

#include "vinsm/core/error.h"
#include "vinsm/io_ros2/cdr.h"
#include "vinsm/io_ros2/ros2_bag.h"
#include "vinsm/io_rosbag/rosbag_reader.h"

namespace vinsm::cli {
namespace {

// Text entries the bag's writer stored (rig.yaml, estimator.yaml).
std::map<std::string, std::string> StoredEntries(const std::string& path, BagKind kind) {
  if (kind == BagKind::kRos2) return ReadRos2BagMetadata(path);
  return ReadRosbagMetadata(path);
}

}  // namespace

BagKind DetectBag(const std::string& path) {
  if (std::filesystem::path(path).extension() == ".bag") return BagKind::kRos1;
  return IsRos2Bag(path) ? BagKind::kRos2 : BagKind::kNone;
}

RunInputs ResolveRunInputs(const std::string& dataset, const std::string& rig_path,
                           const std::string& config_path) {
  RunInputs in;
  const BagKind kind = DetectBag(dataset);
  std::map<std::string, std::string> stored;
  if (kind != BagKind::kNone && (rig_path.empty() || config_path.empty())) {
    try {
      stored = StoredEntries(dataset, kind);
    } catch (const Error& e) {
      if (!rig_path.empty()) throw;
      throw Error(std::string(e.what()) + " (and no --rig rig.yaml given)");
    }
  }
  if (!rig_path.empty()) {
    in.rig = LoadRigConfig(rig_path);
    in.rig_from = "given by --rig";
  } else if (kind == BagKind::kNone) {
    in.rig = ResolveRigForDataset(dataset, "");
    in.rig_from = "found in the dataset folder";
  } else if (const auto it = stored.find("rig.yaml"); it != stored.end()) {
    in.rig = ParseRigConfig(it->second, dataset + ":rig.yaml");
    in.rig_from = "stored in the bag";
  } else {
    throw Error(dataset +
                ": the bag stores no rig.yaml (only bags written by `vinsm sim --bag` "
                "do): give --rig rig.yaml");
  }
  if (!config_path.empty()) {
    in.config = LoadEstimatorConfig(config_path);
    in.config_from = "given by --config";
  } else if (kind == BagKind::kNone && std::filesystem::exists(dataset + "/estimator.yaml")) {
    in.config = LoadEstimatorConfig(dataset + "/estimator.yaml");
    in.config_from = "found in the dataset folder";
  } else if (const auto it = stored.find("estimator.yaml"); it != stored.end()) {
    in.config = ParseEstimatorConfig(it->second, dataset + ":estimator.yaml");
    in.config_from = "stored in the bag";
  } else {
    in.config_from = "built-in defaults";
  }
  ValidateAgainstRig(in.config, static_cast<int>(in.rig.modules.size()));
  return in;
}

void PrintRunInputs(const RunInputs& in, std::ostream& os) {
  os << "rig: " << in.rig.source << " (" << in.rig_from << "); config: " << in.config.source << " ("
     << in.config_from << ")\n";
}

std::unique_ptr<MeasurementSource> OpenBagDataset(const std::string& path, BagKind kind,
                                                  const RigConfig& rig) {
  if (kind == BagKind::kRos2) return OpenRos2Dataset(path, rig);
  return OpenRosbagDataset(path, rig);
}

Trajectory ReadBagPoses(const std::string& path, BagKind kind, const std::string& topic,
                        Diagnostics* diag) {
  if (kind == BagKind::kRos2) return ReadRos2Poses(path, topic, diag);
  return ReadRosbagPoses(path, topic, diag);
}

std::string OnlyPoseTopic(const std::string& path, BagKind kind) {
  const BagInfo info = ReadBagInfo(path, kind);
  std::vector<std::string> candidates;
  for (const BagTopicInfo& t : info.topics) {
    const auto& types = cdr::PoseTypes();
    const bool pose = std::any_of(types.begin(), types.end(), [&](const std::string& p) {
      return cdr::SameType(t.type, p);  // ROS 1 spells them without "/msg/"
    });
    if (pose) candidates.push_back(t.name);
  }
  if (candidates.size() == 1) return candidates[0];
  std::string list;
  for (const auto& c : candidates) list += (list.empty() ? "" : ", ") + c;
  throw Error(path + ": " +
              (candidates.empty() ? std::string("no pose topic in the bag")
                                  : "several pose topics (" + list + ")") +
              ": name one as PATH:TOPIC");
}

BagInfo ReadBagInfo(const std::string& path, BagKind kind) {
  if (kind == BagKind::kRos2) return ReadRos2BagInfo(path);
  return ReadRosbagInfo(path);
}

}  // namespace vinsm::cli
