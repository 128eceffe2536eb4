#include <iostream>
#include <memory>
#include <string>

#include <fmt/format.h>

#include "commands.h"
#include "vinsm/core/error.h"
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
  bool overwrite = false;
  bool list = false;
  bool print = false;
};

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
  cmd->add_flag("--overwrite", args->overwrite, "replace an earlier run's files in --out");
  cmd->add_flag("--list", args->list, "list the built-in presets");
  cmd->add_flag("--print", args->print, "print the YAML of the preset named by --scenario");
  cmd->callback([args, cmd, exit_code]() { RunSim(*args, cmd, exit_code); });
}

}  // namespace vinsm::cli
