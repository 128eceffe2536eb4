#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>
#include <variant>

#include <fmt/format.h>

#include "commands.h"
#include "vinsm/config/rig_config.h"
#include "vinsm/core/error.h"
#include "vinsm/io/asl.h"
#include "vinsm/io_ros2/ros2_writer.h"
#ifdef VINSM_HAVE_ROSBAG
#include "vinsm/io_rosbag/rosbag_writer.h"
#endif
#include "vinsm/sim/ideal_tracks.h"
#include "vinsm/sim/scenario.h"
#include "vinsm/sim/simulator.h"

namespace vinsm::cli {
namespace {

struct SimArgs {
  std::string scenario;
  std::string out;
  std::uint64_t seed = 0;
  double duration = 0.0;
  std::string motion;
  int threads = 2;
  std::string tracks_out;
  sim::IdealTracksOptions tracks;
  std::string bag;
  std::string bag_format;
  bool overwrite = false;
  bool list = false;
  bool print = false;
};

// Reads a whole small text file (the dataset's rig.yaml / estimator.yaml).
std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw Error(path + ": cannot read");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The dataset just written, as a bag (docs/ROS.md): it is read back through the ASL reader
// (lossless PNG, shortest round-trip numbers), so `vinsm run` gives the same input either way.
// IMU on rig.imu.topic (frame "imu"), images on each module's topics (mono8 / 16UC1; frames
// "<id>_cam0", "<id>_cam1"), ground truth as nav_msgs/Odometry on /ground_truth (frame
// "world_gt": the simulator's world, not the estimator's). Receive time = stamp. The dataset's
// rig.yaml and estimator.yaml are stored in the bag, so that `vinsm run` on it needs neither.
// Writer: RosbagWriter or Ros2BagWriter (the same interface).
template <class Writer>
void WriteSimBag(const std::string& dataset_dir, const std::string& bag_path, Writer* writer) {
  const RigConfig rig = LoadRigConfig(dataset_dir + "/rig.yaml");
  writer->SetMetadata({{"rig.yaml", ReadText(dataset_dir + "/rig.yaml")},
                       {"estimator.yaml", ReadText(dataset_dir + "/estimator.yaml")}});
  auto source = OpenAslDataset(dataset_dir, rig);
  std::size_t imu = 0, frames = 0;
  while (auto m = source->Next()) {
    if (const auto* s = std::get_if<ImuSample>(&*m)) {
      writer->WriteImu(rig.imu.topic, *s, "imu");
      ++imu;
      continue;
    }
    const auto& f = std::get<CameraFrame>(*m);
    const ModuleCalib& mod = rig.modules[static_cast<std::size_t>(f.module)];
    writer->WriteImage(mod.image_topic, f.t_ns, f.image, mod.id + "_cam0");
    if (!f.image_right.empty()) {
      writer->WriteImage(mod.image_topic_right, f.t_ns, f.image_right, mod.id + "_cam1");
    }
    if (!f.depth.empty()) writer->WriteImage(mod.depth_topic, f.t_ns, f.depth, mod.id + "_cam0");
    ++frames;
  }
  Diagnostics diag;
  const std::vector<GroundTruthState> truth =
      ReadAslGroundTruth(dataset_dir + "/mav0/state_groundtruth_estimate0/data.csv", &diag);
  for (const GroundTruthState& g : truth) {
    writer->WriteOdometry("/ground_truth", g.t_ns, g.T_w_b, g.v_w, "world_gt", "imu_gt");
  }
  writer->Close();
  if (source->diagnostics().Total() + diag.Total() > 0) {
    throw Error(bag_path + ": the simulator output did not read back cleanly (" +
                std::to_string(source->diagnostics().Total() + diag.Total()) + " warnings)");
  }
  std::cout << fmt::format("sim: bag -> {} ({} IMU messages, {} frames, {} ground-truth poses)\n",
                           bag_path, imu, frames, truth.size());
}

// --bag PATH with --bag-format: ros1 (.bag), mcap (.mcap) or sqlite3 (a rosbag2 folder); the
// default is by PATH: .bag ROS 1, otherwise MCAP.
void WriteBag(const std::string& dataset_dir, const std::string& bag_path,
              const std::string& format_arg) {
  const std::string ext = std::filesystem::path(bag_path).extension().string();
  const std::string format = !format_arg.empty() ? format_arg : ext == ".bag" ? "ros1" : "mcap";
  if (format == "ros1") {
#ifdef VINSM_HAVE_ROSBAG
    RosbagWriter writer(bag_path);
    WriteSimBag(dataset_dir, bag_path, &writer);
#else
    throw Error("sim: --bag " + bag_path +
                ": this build has no ROS 1 bag writer (ROS 1 "
                "packages not found); write .mcap or --bag-format sqlite3 instead");
#endif
    return;
  }
  Ros2WriterOptions options;
  if (format == "sqlite3") {
    options.storage = Ros2Storage::kSqlite3;
  } else if (format != "mcap") {
    throw Error("sim: --bag-format '" + format + "': expected ros1, mcap or sqlite3");
  }
  Ros2BagWriter writer(bag_path, options);
  WriteSimBag(dataset_dir, bag_path, &writer);
}

void RunSim(const SimArgs& args, CLI::App* cmd, int* exit_code) {
  if (args.list) {
    for (const std::string& name : sim::PresetNames()) std::cout << name << "\n";
    *exit_code = 0;
    return;
  }
  if (args.scenario.empty()) throw Error("sim: --scenario NAME|FILE.yaml is required");
  if (args.print) {
    const std::optional<std::string> text = sim::PresetText(args.scenario);
    if (!text) throw Error("sim: --print: no preset named '" + args.scenario + "'");
    std::cout << *text;
    *exit_code = 0;
    return;
  }
  if (args.out.empty()) throw Error("sim: --out DIR is required");
  const sim::Scenario scenario = sim::LoadScenario(args.scenario);
  sim::SimOptions options;
  options.out_dir = args.out;
  if (cmd->count("--seed") > 0) options.seed = args.seed;
  if (cmd->count("--duration") > 0) options.duration_s = args.duration;
  options.motion_dir = args.motion;
  options.threads = args.threads;
  options.overwrite = args.overwrite;
  if (scenario.waypoints.empty() && scenario.motion_dir.empty() && options.motion_dir.empty()) {
    throw Error(
        fmt::format("sim: scenario '{}' replays a real flight: give --motion SEQDIR "
                    "(an EuRoC sequence with mav0/imu0 and "
                    "mav0/state_groundtruth_estimate0, e.g. "
                    "../shared/data/euroc_motion/V1_02_medium)",
                    scenario.name));
  }
  const sim::SimReport report = sim::RunSimulation(scenario, options, &std::cerr);
  std::cout << fmt::format("sim: scenario {} -> {} ({:.2f} s)\n", scenario.name, args.out,
                           report.duration_s);
  for (std::size_t m = 0; m < report.module_ids.size(); ++m) {
    std::cout << fmt::format(
        "  {:<10} {:5d} frames written, {:4d} covered, {:4d} dropped, "
        "{:4d} while unplugged\n",
        report.module_ids[m], report.frames_written[m], report.frames_covered[m],
        report.frames_dropped[m], report.frames_unplugged[m]);
  }
  std::cout << fmt::format("  imu rows {}, ground-truth rows {}, events {}\n", report.imu_rows,
                           report.ground_truth_rows, report.events);
  if (!args.bag.empty()) WriteBag(args.out, args.bag, args.bag_format);
  if (!args.tracks_out.empty()) {
    const sim::IdealTracksReport tracks =
        sim::WriteIdealTracks(scenario, options, args.tracks, args.tracks_out);
    std::cout << fmt::format("sim: ideal tracks -> {} ({} landmarks)\n", args.tracks_out,
                             tracks.landmarks);
    for (std::size_t m = 0; m < tracks.module_ids.size(); ++m) {
      std::cout << fmt::format("  {:<10} {:5d} frames, {:6.1f} features per frame\n",
                               tracks.module_ids[m], tracks.frames[m], tracks.mean_features[m]);
    }
  }
  *exit_code = 0;
}

}  // namespace

void RegisterSim(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<SimArgs>();
  CLI::App* cmd = app.add_subcommand(
      "sim",
      "Simulate a dataset: rendered camera images, IMU and exact ground truth (ASL/EuRoC "
      "folder + rig.yaml + estimator.yaml + events.csv)");
  cmd->add_option("--scenario", args->scenario, "preset name (see --list) or scenario .yaml file");
  cmd->add_option("--out", args->out, "output dataset folder");
  cmd->add_option("--seed", args->seed, "random seed (default: the scenario's)");
  cmd->add_option("--duration", args->duration, "seconds to simulate (cuts real-motion rows)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--motion", args->motion,
                  "real-motion sequence folder (EuRoC ground truth + IMU) replacing the flight");
  cmd->add_option("--threads", args->threads, "render threads (output does not depend on it)")
      ->check(CLI::Range(1, 64));
  cmd->add_option("--tracks-out", args->tracks_out,
                  "also write ideal feature tracks (landmark projections, docs/TRACKS.md)");
  cmd->add_option("--tracks-noise", args->tracks.pixel_noise_px,
                  "pixel noise sigma of the ideal tracks (default 0.5)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--tracks-features", args->tracks.features_per_frame,
                  "ideal-track features per frame and camera (default: FN / cameras)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--bag", args->bag,
                  "also write the dataset as a bag with its rig and config (sensor_msgs Imu, "
                  "Image; .bag: ROS 1, else ROS 2 MCAP; docs/ROS.md)");
  cmd->add_option("--bag-format", args->bag_format,
                  "ros1, mcap or sqlite3 (a rosbag2 folder; default: by the --bag extension)");
  cmd->add_flag("--overwrite", args->overwrite, "replace an earlier run's files in --out");
  cmd->add_flag("--list", args->list, "list the built-in presets");
  cmd->add_flag("--print", args->print, "print the YAML of the preset named by --scenario");
  cmd->callback([args, cmd, exit_code]() { RunSim(*args, cmd, exit_code); });
}

}  // namespace vinsm::cli
