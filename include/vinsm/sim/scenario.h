#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "vinsm/config/estimator_config.h"
#include "vinsm/config/rig_config.h"
#include "vinsm/sim/imu_synth.h"
#include "vinsm/sim/scene.h"
#include "vinsm/sim/trajectory.h"

namespace vinsm::sim {

/// Timing of one camera module. The module's clock runs (1 + clock_ppm * 1e-6) times fast, so
/// its true frame period is 1 / (rate_hz * (1 + ppm 1e-6)) and unsynchronised cameras drift in
/// and out of phase. Frame k is exposed at IMU time t_k = phase_s + k * period (from the run
/// start) and stamped s_k = t_k - true_t_d + jitter_k, so that t_imu = t_stamp + t_d holds with
/// the true offset (the project's convention) up to the stamping jitter.
struct CameraTiming {
  double rate_hz = 20.0;
  double phase_s = 0.0;           ///< first exposure after the run start, >= 0
  double clock_ppm = 0.0;         ///< clock-rate error, parts per million
  double jitter_s = 0.0;          ///< stamping noise sigma (Gaussian), < 0.1 period
  double true_t_d = 0.0;          ///< true time offset (s)
  double drop_probability = 0.0;  ///< each frame independently lost with this probability
};

/// Scripted camera faults.
enum class FaultKind {
  kCover,  ///< lens blocked: near-uniform dark image (and invalid depth)
  kUncover,
  kUnplug,  ///< no frames at all
  kPlug,    ///< frames resume
};
const char* ToString(FaultKind kind);

struct FaultEvent {
  double t = 0.0;   ///< seconds from the run start (IMU time)
  int module = -1;  ///< index into the rig's modules
  FaultKind kind = FaultKind::kCover;
};

/// Per-module state at an instant, from the fault script.
struct FaultState {
  bool covered = false;
  bool unplugged = false;
};

/// State of `module` at time t (seconds): the effect of every event with event.t <= t, in order.
FaultState FaultStateAt(const std::vector<FaultEvent>& faults, int module, double t);

/// Everything that defines a simulated dataset (a scenario file, see docs/SIMULATOR.md).
struct Scenario {
  std::string name;
  std::string source;  ///< file (or "preset NAME") it came from, for messages
  /// Length of the run; nullopt: the whole flight (waypoints) or recording (motion).
  std::optional<double> duration_s;
  std::uint64_t seed = 1;
  std::int64_t start_ns = 1'000'000'000'000;  ///< IMU time of the run start

  SceneSpec scene;
  /// Scene bounds from the trajectory (positions bounds + margin) instead of scene.min/max.
  bool scene_auto_bounds = false;
  Eigen::Vector3d scene_margin_m{2.0, 2.0, 1.0};  ///< x, y, z margin of the automatic bounds

  RigConfig rig;                      ///< TRUE calibration (true t_d per module)
  std::vector<CameraTiming> timing;   ///< one per rig module
  std::vector<RenderOptions> render;  ///< one per rig module

  std::vector<Waypoint> waypoints;  ///< synthetic flight (when motion_dir is empty)
  std::string motion_dir;  ///< real-motion sequence: SEQDIR/mav0/{imu0,state_groundtruth_estimate0}

  ImuSynthOptions imu;  ///< synthetic IMU corruption

  std::vector<FaultEvent> faults;  ///< ordered by time

  /// What the emitted rig.yaml tells the estimator (the truth goes to rig_true.yaml): the given
  /// t_d of every module (nullopt: the true one) and a deterministic extrinsic perturbation.
  std::optional<double> given_t_d;
  double extrinsic_rotation_error_deg = 0.0;
  double extrinsic_translation_error_m = 0.0;

  EstimatorConfig estimator;  ///< estimator.yaml to emit
};

/// Parses scenario YAML text. Relative paths (rig_file, motion) resolve against `base_dir`.
/// Throws vinsm::Error naming `source`, the key and the expectation.
Scenario ParseScenario(const std::string& yaml_text, const std::string& source,
                       const std::string& base_dir);
/// Loads a scenario: NAME of a built-in preset (config/scenarios/NAME.yaml, embedded in the
/// library) or a path to a .yaml file.
Scenario LoadScenario(const std::string& name_or_path);
/// Names of the built-in presets, sorted.
std::vector<std::string> PresetNames();
/// YAML text of a built-in preset, or nullopt.
std::optional<std::string> PresetText(const std::string& name);

}  // namespace vinsm::sim
