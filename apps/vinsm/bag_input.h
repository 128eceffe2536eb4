#pragma once

// Datasets given as bags (ROS 1 .bag, ROS 2 MCAP / SQLite3) for the CLI commands, and the one
// rule for where a run's rig and estimator config come from.

#include <memory>
#include <ostream>
#include <string>

#include "vinsm/config/estimator_config.h"
#include "vinsm/config/rig_config.h"
#include "vinsm/core/diagnostics.h"
#include "vinsm/io/bag_info.h"
#include "vinsm/io/measurement_source.h"
#include "vinsm/io/trajectory.h"

namespace vinsm::cli {

enum class BagKind { kNone, kRos1, kRos2 };

/// kRos1 for a .bag file, kRos2 for an .mcap / .db3 file or a rosbag2 folder, else kNone.
BagKind DetectBag(const std::string& path);

/// The rig and estimator config of a run and where each came from.
struct RunInputs {
  RigConfig rig;
  EstimatorConfig config;
  std::string rig_from;  ///< "given by --rig", "found in the dataset folder", "stored in the bag"
  std::string config_from;  ///< the same, or "built-in defaults"
};

/// One rule for folders and bags: --rig / --config when given; else the dataset's own (a folder's
/// rig.yaml or EuRoC sensor.yaml and estimator.yaml; the rig.yaml and estimator.yaml a bag stores,
/// as `vinsm sim --bag` writes them); else the built-in estimator defaults (a rig is required:
/// vinsm::Error). The config is validated against the rig.
RunInputs ResolveRunInputs(const std::string& dataset, const std::string& rig_path,
                           const std::string& config_path);

/// "rig: SOURCE (stored in the bag); config: SOURCE (given by --config)"; a bag's entries are
/// named BAG:rig.yaml, BAG:estimator.yaml.
void PrintRunInputs(const RunInputs& inputs, std::ostream& os);

/// The measurement stream of a bag (OpenRosbagDataset / OpenRos2Dataset).
std::unique_ptr<MeasurementSource> OpenBagDataset(const std::string& path, BagKind kind,
                                                  const RigConfig& rig);

/// Poses of one topic of a bag (ReadRosbagPoses / ReadRos2Poses).
Trajectory ReadBagPoses(const std::string& path, BagKind kind, const std::string& topic,
                        Diagnostics* diag);

/// The pose topic of a bag when the caller names none: the only topic of a pose type
/// (PoseStamped, PoseWithCovarianceStamped, TransformStamped, Odometry). Throws vinsm::Error
/// listing the candidates when there are none or several.
std::string OnlyPoseTopic(const std::string& path, BagKind kind);

/// `vinsm info --bag` data for either kind.
BagInfo ReadBagInfo(const std::string& path, BagKind kind);

}  // namespace vinsm::cli
