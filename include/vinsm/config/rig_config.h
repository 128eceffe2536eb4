#pragma once

#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include "vinsm/camera/camera_model.h"
#include "vinsm/core/geometry.h"

namespace vinsm {

/// IMU calibration (continuous-time noise densities, as in Kalibr's imu.yaml and EuRoC's
/// sensor.yaml).
struct ImuCalib {
  double rate_hz = 200.0;
  double gyro_noise_density = 1.6968e-4;    ///< rad/s/sqrt(Hz)
  double gyro_random_walk = 1.9393e-5;      ///< rad/s^2/sqrt(Hz)
  double accel_noise_density = 2.0e-3;      ///< m/s^2/sqrt(Hz)
  double accel_random_walk = 3.0e-3;        ///< m/s^3/sqrt(Hz)
  double gravity_magnitude = 9.81;          ///< m/s^2
  std::string topic = "/imu0";              ///< ROS topic (bags, node)
  std::string folder = "imu0";              ///< ASL folder under mav0/
};

enum class ModuleType { kMono, kStereo, kRgbd };
const char* ToString(ModuleType t);

/// Depth sensor parameters of an RGB-D module.
struct DepthParams {
  double scale = 0.001;   ///< metres per raw 16-bit unit (0.001: millimetres)
  double min_m = 0.1;     ///< readings closer than this are invalid
  double max_m = 10.0;    ///< readings farther than this are invalid
  double noise_sigma_m = 0.01;  ///< depth noise at 1 m; grows with z^2 (structured-light model)
};

/// One camera module: a monocular camera, a stereo pair, or a colour camera with aligned depth.
/// Frames of one module share a timestamp; modules are not synchronised with each other.
struct ModuleCalib {
  std::string id;                           ///< unique, e.g. "front"
  ModuleType type = ModuleType::kMono;
  CameraIntrinsics cam0;                    ///< left / only / colour camera
  std::optional<CameraIntrinsics> cam1;     ///< right camera (stereo only)
  Pose3 T_imu_cam;                          ///< cam0 -> IMU
  std::optional<Pose3> T_imu_cam1;          ///< cam1 -> IMU (stereo only)
  double t_d = 0.0;                         ///< initial time offset (s): t_imu = t_stamp + t_d
  double rate_hz = 20.0;                    ///< nominal frame rate
  DepthParams depth;                        ///< RGB-D only
  // Where the module's data lives in an ASL folder (under mav0/) and in a bag.
  std::string folder = "cam0";              ///< left / only image folder
  std::string folder_right;                 ///< stereo right image folder, e.g. "cam1"
  std::string depth_folder;                 ///< RGB-D depth folder, e.g. "depth0"
  std::string image_topic;
  std::string image_topic_right;
  std::string depth_topic;
};

/// The sensor rig: one IMU (the body frame) and any number of camera modules of any types.
struct RigConfig {
  ImuCalib imu;
  std::vector<ModuleCalib> modules;
  std::string source;  ///< file (or folder) it was loaded from, used in messages

  /// Index of the module with this id, or -1.
  int ModuleIndex(const std::string& id) const;
};

/// Loads and validates rig.yaml. Throws vinsm::Error naming the file, the key and the
/// expectation on unknown keys, wrong types, non-rotation matrices, negative noise, duplicate
/// module ids or inconsistent module types.
RigConfig LoadRigConfig(const std::string& path);
/// Parses rig YAML text; `source` names it in error messages.
RigConfig ParseRigConfig(const std::string& yaml_text, const std::string& source);
/// Checks invariants of an in-memory rig (same rules as loading). Throws vinsm::Error.
void ValidateRigConfig(const RigConfig& rig);
/// Writes the rig as rig.yaml text that LoadRigConfig reads back identically.
std::string RigConfigToYaml(const RigConfig& rig);
/// Human-readable dump of every value (used by `vinsm info`).
void PrintRigConfig(const RigConfig& rig, std::ostream& os);

/// Imports EuRoC/ASL calibration: `mav0_dir` holds `camN/sensor.yaml` and `imu0/sensor.yaml`.
/// cam0 + cam1 become one stereo module named "cam0"; a folder with only cam0 gives a mono
/// module "cam0". Throws vinsm::Error if no camera sensor.yaml is found.
RigConfig ImportEurocRig(const std::string& mav0_dir);
/// Imports a Kalibr camchain-imucam.yaml (T_cam_imu, inverted to T_imu_cam; `timeshift_cam_imu`
/// becomes t_d) and imu.yaml. Two cameras with a T_cn_cnm1 chain form a stereo module; others
/// are monocular modules.
RigConfig ImportKalibrRig(const std::string& camchain_path, const std::string& imu_path);

/// Resolves the rig for a dataset folder: `rig_path` if non-empty, else DIR/rig.yaml, else the
/// EuRoC sensor.yaml files under DIR/mav0. Throws vinsm::Error if none works.
RigConfig ResolveRigForDataset(const std::string& dataset_dir, const std::string& rig_path);

}  // namespace vinsm
