// `vinsm eval`: trajectory accuracy (APE/RPE with evo semantics), see docs/EVALUATION.md.

#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "bag_input.h"
#include "commands.h"
#include "vinsm/core/error.h"
#include "vinsm/eval/evaluate.h"
#include "vinsm/io/json_writer.h"
#include "vinsm/io/trajectory.h"

extern char** environ;

namespace vinsm::cli {
namespace {

namespace fs = std::filesystem;

struct EvalArgs {
  std::string gt;
  std::string est;
  std::string gt_format;
  std::string est_format;
  std::string gt_times;
  std::string est_times;
  std::string align = "se3";
  double max_diff = 0.01;
  double t_offset = 0.0;
  double rpe_delta = 1.0;
  std::string rpe_unit = "f";
  bool rpe_all_pairs = false;
  bool rpe_pairs_from_ref = false;
  double motion_onset_m = EvalOptions().motion_onset_m;
  double motion_onset_deg = EvalOptions().motion_onset_deg;
  std::string json;
  std::string plot;
  std::string aligned_out;
};

/// A usage problem (missing input file, bad option value): exit code 2.
struct UsageError : Error {
  using Error::Error;
};

// Warns about skipped poses/lines on stderr: counts, then the first messages.
void PrintSkipped(const std::string& path, const Diagnostics& diag) {
  if (diag.Total() == 0) return;
  std::string counts;
  for (const auto& [kind, n] : diag.Counts()) {
    counts += fmt::format("{}{} {}", counts.empty() ? "" : ", ", n, kind);
  }
  std::cerr << fmt::format("warning: {}: skipped {}\n", path, counts);
  const std::size_t shown = std::min<std::size_t>(diag.Messages().size(), 3);
  for (std::size_t i = 0; i < shown; ++i) std::cerr << "  " << diag.Messages()[i] << "\n";
}

// A bag given as PATH (its only pose topic) or PATH:TOPIC; nullopt for a trajectory file.
std::optional<Trajectory> LoadFromBag(const std::string& arg, const std::string& format_name,
                                      const std::string& times_path) {
  std::string path = arg;
  std::string topic;
  BagKind kind = DetectBag(arg);
  if (const auto colon = arg.rfind(':'); kind == BagKind::kNone && colon != std::string::npos) {
    kind = DetectBag(arg.substr(0, colon));
    path = arg.substr(0, colon);
    topic = arg.substr(colon + 1);
  }
  if (kind == BagKind::kNone) return std::nullopt;
  if (!format_name.empty() || !times_path.empty()) {
    throw UsageError(fmt::format("{}: a bag takes no trajectory format or times file", arg));
  }
  if (topic.empty()) topic = OnlyPoseTopic(path, kind);
  Diagnostics diag;
  Trajectory trajectory = ReadBagPoses(path, kind, topic, &diag);
  PrintSkipped(arg, diag);
  if (trajectory.empty()) throw Error(fmt::format("{}: no valid poses on {}", path, topic));
  return trajectory;
}

Trajectory Load(const std::string& path, const std::string& format_name,
                const std::string& times_path, const char* role) {
  if (auto from_bag = LoadFromBag(path, format_name, times_path)) return std::move(*from_bag);
  if (!fs::is_regular_file(path))
    throw UsageError(fmt::format("{} file not found: {}", role, path));
  TrajectoryFormat format = TrajectoryFormat::kTum;
  try {
    format = format_name.empty() ? GuessTrajectoryFormat(path) : ParseTrajectoryFormat(format_name);
  } catch (const Error& e) {
    throw UsageError(e.what());
  }
  Diagnostics diag;
  Trajectory trajectory;
  if (!times_path.empty()) {
    if (format != TrajectoryFormat::kKitti) {
      throw UsageError(fmt::format("{}: a times file is only used with the kitti format", path));
    }
    if (!fs::is_regular_file(times_path)) {
      throw UsageError(fmt::format("{} times file not found: {}", role, times_path));
    }
    trajectory = ReadKittiTrajectory(path, times_path, &diag);
  } else {
    trajectory = ReadTrajectory(path, format, &diag);
  }
  if (diag.Total() > 0) {
    std::cerr << fmt::format(
        "warning: {}: {} malformed line(s) skipped, {} non-increasing stamp(s)\n", path,
        diag.Count("trajectory_bad_line"), diag.Count("trajectory_unsorted"));
    const std::size_t shown = std::min<std::size_t>(diag.Messages().size(), 3);
    for (std::size_t i = 0; i < shown; ++i) std::cerr << "  " << diag.Messages()[i] << "\n";
  }
  if (trajectory.empty()) throw Error(fmt::format("{}: no valid poses", path));
  return trajectory;
}

/// The plot script: $VINSM_PLOT_SCRIPT, else next to an installed or in-tree build binary.
std::string FindPlotScript() {
  if (const char* env = std::getenv("VINSM_PLOT_SCRIPT")) return env;
  std::error_code ec;
  const fs::path exe_dir = fs::read_symlink("/proc/self/exe", ec).parent_path();
  for (const char* rel : {"../share/vinsm/plot_trajectory.py", "../../scripts/plot_trajectory.py",
                          "../scripts/plot_trajectory.py"}) {
    const fs::path candidate = exe_dir / rel;
    if (fs::is_regular_file(candidate, ec)) return fs::weakly_canonical(candidate, ec).string();
  }
  throw Error("plot script plot_trajectory.py not found (set VINSM_PLOT_SCRIPT)");
}

/// Runs the Debian python3 (the one with matplotlib) on the plot script, without a shell.
void RunPlotScript(const std::string& json_path, const std::string& png_path) {
  const std::string script = FindPlotScript();
  const std::string python = fs::exists("/usr/bin/python3") ? "/usr/bin/python3" : "python3";
  std::vector<std::string> args = {python, script, json_path, png_path};
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  if (posix_spawnp(&pid, python.c_str(), nullptr, nullptr, argv.data(), environ) != 0) {
    throw Error("cannot start " + python + " for plotting");
  }
  int status = 0;
  if (waitpid(pid, &status, 0) != pid || !WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    throw Error(fmt::format("plot script {} failed for {}", script, png_path));
  }
}

std::string Cell(double v) {
  return std::isfinite(v) ? fmt::format("{:>14.6f}", v) : fmt::format("{:>14}", "-");
}

void PrintReport(const EvalArgs& args, const Evaluation& ev, const EvalOptions& options) {
  std::cout << fmt::format("reference {} ({} poses), estimate {} ({} poses)\n", args.gt,
                           ev.ref_poses, args.est, ev.est_poses);
  std::cout << fmt::format("associated {} pairs (max diff {} s, estimate offset {} s)\n",
                           ev.pairs.size(), options.max_diff, options.est_offset);
  const Eigen::Vector3d& t = ev.alignment.t;
  const double angle = Eigen::AngleAxisd(ev.alignment.R).angle() * 180.0 / M_PI;
  std::cout << fmt::format(
      "alignment {}: scale {:.6f}, rotation {:.4f} deg, translation ({:.4f}, {:.4f}, {:.4f}) m\n",
      AlignmentTypeName(options.alignment), ev.alignment.scale, angle, t.x(), t.y(), t.z());
  std::cout << fmt::format("RPE delta {} {}, {} pairs from the {}\n\n", options.rpe.delta,
                           DeltaUnitName(options.rpe.unit),
                           options.rpe.all_pairs ? "all" : "consecutive",
                           options.rpe.pairs_from_reference ? "reference" : "estimate");
  std::cout << fmt::format("{:<8}{:>14}{:>14}{:>14}\n", "", "APE [m]", "RPE [m]", "RPE [deg]");
  const ErrorStats* cols[] = {&ev.ape.stats, &ev.rpe.trans, &ev.rpe.rot_deg};
  const auto row = [&](const char* name, double ErrorStats::*field) {
    std::cout << fmt::format("{:<8}", name);
    for (const ErrorStats* s : cols) std::cout << Cell(s->*field);
    std::cout << "\n";
  };
  row("rmse", &ErrorStats::rmse);
  row("mean", &ErrorStats::mean);
  row("median", &ErrorStats::median);
  row("std", &ErrorStats::std);
  row("min", &ErrorStats::min);
  row("max", &ErrorStats::max);
  row("sse", &ErrorStats::sse);
  std::cout << fmt::format("{:<8}", "pairs");
  for (const ErrorStats* s : cols) std::cout << fmt::format("{:>14}", s->count);
  std::cout << "\n\n";

  const StartTimes& start = ev.start;
  std::cout << fmt::format("first pose {:.3f} s after the data start (first reference stamp)\n",
                           start.FirstPoseFromStart());
  if (std::isnan(start.motion_onset)) {
    std::cout << fmt::format(
        "motion onset: none (the reference never moves more than {} m or {} deg from its first "
        "pose)\n",
        options.motion_onset_m, options.motion_onset_deg);
  } else {
    std::cout << fmt::format(
        "motion onset {:.3f} s after the data start ({} m / {} deg); first pose {:.3f} s from "
        "the motion onset\n",
        start.MotionOnsetFromStart(), options.motion_onset_m, options.motion_onset_deg,
        start.FirstPoseFromMotion());
  }
}

EvalOptions ParseOptions(const EvalArgs& args) {
  EvalOptions options;
  try {
    options.alignment = ParseAlignmentType(args.align);
    options.rpe.unit = ParseDeltaUnit(args.rpe_unit);
  } catch (const Error& e) {
    throw UsageError(e.what());
  }
  options.max_diff = args.max_diff;
  options.est_offset = args.t_offset;
  options.rpe.delta = args.rpe_delta;
  options.rpe.all_pairs = args.rpe_all_pairs;
  options.rpe.pairs_from_reference = args.rpe_pairs_from_ref;
  options.motion_onset_m = args.motion_onset_m;
  options.motion_onset_deg = args.motion_onset_deg;
  if (!(options.max_diff >= 0.0)) throw UsageError("--max-diff must be >= 0");
  if (!(options.motion_onset_m > 0.0)) throw UsageError("--motion-onset-m must be > 0");
  if (!(options.motion_onset_deg > 0.0)) throw UsageError("--motion-onset-deg must be > 0");
  if (!(options.rpe.delta > 0.0)) throw UsageError("--rpe-delta must be > 0");
  if (options.rpe.unit == DeltaUnit::kFrames &&
      options.rpe.delta != std::floor(options.rpe.delta)) {
    throw UsageError("--rpe-delta must be an integer with --rpe-unit f");
  }
  return options;
}

int RunEval(const EvalArgs& args) {
  const EvalOptions options = ParseOptions(args);

  const Trajectory gt = Load(args.gt, args.gt_format, args.gt_times, "reference");
  const Trajectory est = Load(args.est, args.est_format, args.est_times, "estimate");
  const Evaluation ev = EvaluateTrajectories(gt, est, options);
  PrintReport(args, ev, options);
  if (ev.rpe.pairs.empty()) {
    std::cerr << fmt::format("warning: RPE delta {} {} selects no pose pair\n", options.rpe.delta,
                             DeltaUnitName(options.rpe.unit));
  }

  if (!args.json.empty() || !args.plot.empty()) {
    JsonWriter json;
    WriteEvaluationJson(ev, options, &json);
    if (!args.json.empty()) json.SaveToFile(args.json);
    if (!args.plot.empty()) {
      std::string json_path = args.json;
      if (json_path.empty()) {
        json_path =
            (fs::temp_directory_path() / fmt::format("vinsm_eval_{}.json", getpid())).string();
        json.SaveToFile(json_path);
      }
      struct RemoveOnExit {
        std::string path;
        ~RemoveOnExit() {
          if (!path.empty()) {
            std::error_code ec;
            fs::remove(path, ec);
          }
        }
      } cleanup{args.json.empty() ? json_path : std::string()};
      RunPlotScript(json_path, args.plot);
    }
  }
  if (!args.aligned_out.empty()) {
    Trajectory aligned = est;
    TransformTrajectory(ev.alignment, &aligned);
    TrajectoryFormat format = TrajectoryFormat::kTum;
    try {
      format = GuessTrajectoryFormat(args.aligned_out);
    } catch (const Error& e) {
      throw UsageError(e.what());
    }
    WriteTrajectory(args.aligned_out, aligned, format);
  }
  return 0;
}

}  // namespace

void RegisterEval(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<EvalArgs>();
  auto* cmd = app.add_subcommand(
      "eval",
      "Trajectory accuracy: APE and RPE of an estimate against a reference (evo semantics)");
  cmd->add_option("--gt", args->gt,
                  "reference trajectory file, or a bag as BAG or BAG:TOPIC (pose/odometry topic)")
      ->required();
  cmd->add_option("--est", args->est, "estimated trajectory file, or BAG / BAG:TOPIC")->required();
  cmd->add_option("--gt-format", args->gt_format,
                  "tum|euroc|kitti (default: from extension, .tum/.txt tum, .csv euroc)");
  cmd->add_option("--est-format", args->est_format, "tum|euroc|kitti (default: from extension)");
  cmd->add_option("--gt-times", args->gt_times,
                  "KITTI times file for --gt (default: stamp = line)");
  cmd->add_option("--est-times", args->est_times, "KITTI times file for --est");
  cmd->add_option("--align", args->align, "se3|sim3|posyaw|none (estimate onto reference)")
      ->capture_default_str();
  cmd->add_option("--max-diff", args->max_diff, "max stamp difference for association [s]")
      ->capture_default_str();
  cmd->add_option("--t-offset", args->t_offset, "offset added to estimate stamps [s]")
      ->capture_default_str();
  cmd->add_option("--rpe-delta", args->rpe_delta, "RPE pair distance")->capture_default_str();
  cmd->add_option("--rpe-unit", args->rpe_unit, "m (path length) | f (frames) | s (seconds)")
      ->capture_default_str();
  cmd->add_flag("--rpe-all-pairs", args->rpe_all_pairs, "use all pairs, not consecutive ones");
  cmd->add_flag("--rpe-pairs-from-ref", args->rpe_pairs_from_ref,
                "select RPE pairs on the reference instead of the aligned estimate");
  cmd->add_option("--motion-onset-m", args->motion_onset_m,
                  "motion onset: reference moved this far from its first position [m]")
      ->capture_default_str();
  cmd->add_option("--motion-onset-deg", args->motion_onset_deg,
                  "motion onset: or rotated this much from its first orientation [deg]")
      ->capture_default_str();
  cmd->add_option("--json", args->json, "write results (summary and per-pose detail) as JSON");
  cmd->add_option("--plot", args->plot, "write a PNG plot (runs scripts/plot_trajectory.py)");
  cmd->add_option("--aligned-out", args->aligned_out,
                  "write the whole aligned estimate (format from extension)");
  cmd->callback([args, exit_code]() {
    try {
      *exit_code = RunEval(*args);
    } catch (const UsageError& e) {
      std::cerr << "vinsm eval: error: " << e.what() << "\n";
      *exit_code = 2;
    } catch (const Error& e) {
      std::cerr << "vinsm eval: error: " << e.what() << "\n";
      *exit_code = 1;
    }
  });
}

}  // namespace vinsm::cli
