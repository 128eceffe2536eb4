#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include "vinsm/sim/scenario.h"
#include "vinsm/sim/trajectory.h"

namespace vinsm::sim {

/// One frame slot of a camera: when it was exposed (true IMU time) and what it is stamped.
struct FrameTime {
  int index = 0;                 ///< k, counting every slot (dropped ones too)
  std::int64_t exposure_ns = 0;  ///< true IMU time of the exposure
  std::int64_t stamp_ns = 0;     ///< camera stamp = exposure - t_d + jitter
  bool dropped = false;          ///< lost by the random frame-drop model
};

/// Frame slots of a camera whose exposure lies in [start_ns, start_ns + duration_s]
/// (see CameraTiming). Deterministic in `seed`.
std::vector<FrameTime> GenerateFrameTimes(const CameraTiming& timing, std::int64_t start_ns,
                                          double duration_s, std::uint64_t seed);

/// Independent random streams of a run, per module (DeriveSeed's `stream`).
enum SeedStream : std::uint64_t {
  kSeedTiming = 1,     ///< GenerateFrameTimes (jitter, drops)
  kSeedImu = 2,        ///< SynthesizeImu (module kSeedRigWide)
  kSeedExtrinsic = 3,  ///< GivenRig perturbation
  kSeedRender = 16,    ///< + 4 * frame index (+0 left, +1 right, +2/+3 covered noise)
};
/// `module` value of streams that belong to the whole rig.
constexpr std::uint64_t kSeedRigWide = 1000;

/// Sub-seed of stream `stream` of `module` for a run seed (stable across platforms).
std::uint64_t DeriveSeed(std::uint64_t seed, std::uint64_t module, std::uint64_t stream);

/// Overrides from the command line, applied on top of the scenario.
struct SimOptions {
  std::string out_dir;
  std::optional<std::uint64_t> seed;
  std::optional<double> duration_s;  ///< cut the run (real motion: cut the copied rows too)
  std::string motion_dir;            ///< replaces the scenario's trajectory by real motion
  int threads = 2;                   ///< render threads (output does not depend on it)
  bool overwrite = false;            ///< replace the files of an earlier run in out_dir
};

/// Applies `options` to `scenario` (seed, duration, motion).
void ApplySimOptions(const SimOptions& options, Scenario* scenario);

/// The body trajectory of a scenario: the waypoint flight, or the recorded ground truth of
/// scenario.motion_dir (then scenario.start_ns is the first recorded row). Sets
/// scenario.duration_s to the run length (the requested one, at most the whole motion).
/// Throws vinsm::Error for missing files or too short recordings.
std::unique_ptr<MotionModel> BuildMotion(Scenario* scenario);

/// Scene spec of the run: scenario.scene, with automatic bounds (trajectory + margin) when
/// scenario.scene_auto_bounds or real motion.
SceneSpec ResolveSceneSpec(const Scenario& scenario, const MotionModel& motion);

/// The rig.yaml given to the estimator: the true rig with scenario.given_t_d and the extrinsic
/// perturbation applied (deterministic in the seed).
RigConfig GivenRig(const Scenario& scenario);

/// What a run produced.
struct SimReport {
  std::vector<std::string> module_ids;
  std::vector<int> frames_written;    ///< per module
  std::vector<int> frames_dropped;    ///< random drops
  std::vector<int> frames_unplugged;  ///< slots while unplugged
  std::vector<int> frames_covered;    ///< dark frames written
  std::size_t imu_rows = 0;
  std::size_t ground_truth_rows = 0;
  std::size_t events = 0;
  double duration_s = 0.0;
};

/// Writes the dataset of `scenario` to options.out_dir: mav0/camN (+ depthN) images rendered
/// along the trajectory (frames of all cameras rendered on options.threads threads, written in
/// a fixed order), mav0/imu0 and mav0/state_groundtruth_estimate0 (synthetic, or the recorded
/// rows copied byte for byte in real-motion mode), rig.yaml, rig_true.yaml, estimator.yaml,
/// events.csv. Same scenario and seed => byte-identical files. `log` receives progress lines.
SimReport RunSimulation(Scenario scenario, const SimOptions& options, std::ostream* log = nullptr);

}  // namespace vinsm::sim
