// `vinsm run`: the whole estimator on a dataset folder or bag; camera-rate odometry + summary.
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include <fmt/format.h>

#include "commands.h"
#include "timing_summary.h"
#include "vinsm/config/estimator_config.h"
#include "vinsm/config/rig_config.h"
#include "vinsm/core/error.h"
#include "vinsm/core/memory.h"
#include "vinsm/io/asl.h"
#include "vinsm/io/json_writer.h"
#include "vinsm/io/tracks.h"
#include "vinsm/io/trajectory.h"
#include "vinsm/pipeline/realtime_runner.h"
#include "vinsm/pipeline/vio_runner.h"
#ifdef VINSM_HAVE_ROSBAG
#include "vinsm/io_rosbag/rosbag_reader.h"
#endif

namespace vinsm::cli {
namespace {

struct RunArgs {
  std::string dataset;
  std::string rig;
  std::string config;
  std::string out;
  std::string cameras;
  std::string tracks;
  bool no_allocation = false;
  bool no_priority = false;
  bool quiet = false;
  bool realtime = false;
  double realtime_speed = 1.0;
};

bool IsBag(const std::string& path) { return std::filesystem::path(path).extension() == ".bag"; }

// "0,2" or "front,down" -> module indices of the rig.
std::vector<int> ParseCameras(const std::string& text, const RigConfig& rig) {
  std::vector<int> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (item.empty()) continue;
    int index = rig.ModuleIndex(item);
    if (index < 0) {
      const bool numeric = std::all_of(item.begin(), item.end(), ::isdigit);
      if (!numeric) {
        throw Error("--cameras: '" + item + "' is neither a module id nor an index of " +
                    rig.source);
      }
      index = std::stoi(item);
    }
    out.push_back(index);
  }
  return out;
}

// Every output state with velocity and biases: "t, module, p, q_xyzw, v, ba, bg" (SI units).
void WriteStates(const RunResult& r, const std::string& path) {
  std::ofstream out(path);
  if (!out) throw Error(path + ": cannot write");
  out << "# t_s,module,px,py,pz,qx,qy,qz,qw,vx,vy,vz,bax,bay,baz,bgx,bgy,bgz\n";
  for (const backend::FrameEstimate& e : r.states) {
    const ImuState& s = e.state;
    out << fmt::format(
        "{:.9f},{},{:.6f},{:.6f},{:.6f},{:.8f},{:.8f},{:.8f},{:.8f},{:.6f},{:.6f},"
        "{:.6f},{:.6f},{:.6f},{:.6f},{:.7f},{:.7f},{:.7f}\n",
        e.t_ns * 1e-9, r.rig.modules[e.module].id, s.p.x(), s.p.y(), s.p.z(), s.q.x(), s.q.y(),
        s.q.z(), s.q.w(), s.v.x(), s.v.y(), s.v.z(), s.ba.x(), s.ba.y(), s.ba.z(), s.bg.x(),
        s.bg.y(), s.bg.z());
  }
}

// The module's calibration at the end of the run (the online estimate when enabled):
// T_imu_cam as translation + quaternion xyzw, t_d in seconds.
void WriteCalibration(const ModuleCalib& c, JsonWriter* json) {
  const auto pose = [&](const char* key, const Pose3& T) {
    json->Key(key);
    json->BeginObject(true);
    json->Key("p");
    json->DoubleArray(T.p.data(), 3);
    const double q[4] = {T.q.x(), T.q.y(), T.q.z(), T.q.w()};
    json->Key("q_xyzw");
    json->DoubleArray(q, 4);
    json->EndObject();
  };
  pose("T_imu_cam", c.T_imu_cam);
  if (c.T_imu_cam1) pose("T_imu_cam1", *c.T_imu_cam1);
  json->Key("t_d");
  json->Double(c.t_d);
}

void WriteLatency(const char* key, const LatencyStats& l, JsonWriter* json) {
  json->Key(key);
  json->BeginObject(true);
  json->Key("samples");
  json->Int(static_cast<std::int64_t>(l.count));
  json->Key("p50");
  json->Double(l.p50_ms);
  json->Key("p99");
  json->Double(l.p99_ms);
  json->Key("max");
  json->Double(l.max_ms);
  json->EndObject();
}

// `rt`: the real-time playback's stats (null in the sequential mode).
void WriteSummary(const RunResult& r, const TimingSummary& q, const RealtimeStats* rt,
                  const std::string& path) {
  JsonWriter json;
  json.BeginObject();
  json.Key("mode");
  json.String(rt ? "realtime" : "sequential");
  json.Key("sequential");  // the estimator's deterministic mode; forced off in real time
  json.Bool(rt == nullptr);
  if (rt) {
    json.Key("realtime_speed");
    json.Double(rt->speed);
    json.Key("imu_samples");
    json.Int(static_cast<std::int64_t>(rt->imu_samples));
    json.Key("imu_outputs");
    json.Int(static_cast<std::int64_t>(r.imu_rate.size()));
    json.Key("imu_without_estimate");
    json.Int(static_cast<std::int64_t>(rt->imu_without_estimate));
    json.Key("imu_latency_ms");
    json.BeginObject();
    WriteLatency("all", rt->imu_latency, &json);
    WriteLatency("during_solve", rt->imu_latency_during_solve, &json);
    json.Key("during_solve_output_before_solve_end");
    json.Int(static_cast<std::int64_t>(rt->imu_output_before_solve_end));
    json.EndObject();
    json.Key("backend_busy_s");
    json.Double(rt->backend_busy_s);
    json.Key("max_release_late_ms");
    json.Double(rt->max_release_late_ms);
    json.Key("imu_thread_scheduling");
    json.String(rt->imu_thread_priority_granted ? "SCHED_FIFO" : "normal");
  }
  json.Key("initializations");
  json.Int(r.backend.initializations);
  json.Key("resets");
  json.Int(r.backend.resets);
  json.Key("poses");
  json.Int(static_cast<std::int64_t>(r.trajectory.size()));
  json.Key("wall_s");
  json.Double(r.wall_s);
  json.Key("cameras");
  json.BeginObject();
  for (std::size_t i = 0; i < r.modules.size(); ++i) {
    const ModuleRunStats& m = r.modules[i];
    const backend::ModuleBackendStats& b = r.backend.modules[i];
    json.Key(m.id);
    json.BeginObject(true);
    json.Key("frames_received");
    json.Int(m.frames_received);
    json.Key("frames_forwarded");
    json.Int(m.frames_forwarded);
    json.Key("frames_dropped");
    json.Int(m.frames_dropped);
    json.Key("frames_inserted");
    json.Int(b.frames_inserted);
    json.Key("frames_attached");
    json.Int(b.frames_attached);
    json.Key("frames_marginalized");
    json.Int(b.frames_marginalized);
    json.Key("frames_discarded");
    json.Int(b.frames_discarded);
    json.Key("frames_retimed");
    json.Int(b.frames_retimed);
    json.Key("solves_extrinsic_free");
    json.Int(b.solves_extrinsic_free);
    json.Key("solves_td_free");
    json.Int(b.solves_td_free);
    json.Key("mean_features");
    json.Double(m.MeanFeatures());
    if (rt) {
      const ModuleRealtimeStats& o = rt->modules[i];
      json.Key("frames_released");
      json.Int(o.frames_released);
      json.Key("dropped_overload_frontend");
      json.Int(o.dropped_overload_frontend);
      json.Key("dropped_overload_backend");
      json.Int(o.dropped_overload_backend);
    }
    if (i < r.calibration.size()) WriteCalibration(r.calibration[i], &json);
    json.EndObject();
  }
  json.EndObject();
  json.Key("solver_ms");
  json.BeginObject(true);
  json.Key("mean");
  json.Double(q.mean);
  json.Key("p95");
  json.Double(q.p95);
  json.Key("max");
  json.Double(q.max);
  json.EndObject();
  json.EndObject();
  json.SaveToFile(path);
}

int RunRun(const RunArgs& args) {
  const bool bag = IsBag(args.dataset);
  if (bag && args.rig.empty()) throw Error(args.dataset + ": a bag needs --rig rig.yaml");
  const RigConfig rig =
      bag ? LoadRigConfig(args.rig) : ResolveRigForDataset(args.dataset, args.rig);
  std::string config_path = args.config;
  if (config_path.empty() && !bag && std::filesystem::exists(args.dataset + "/estimator.yaml")) {
    config_path = args.dataset + "/estimator.yaml";
  }
  EstimatorConfig config =
      config_path.empty() ? EstimatorConfig{} : LoadEstimatorConfig(config_path);
  if (args.no_allocation) config.coordinator.allocation_enabled = false;
  if (args.no_priority) config.coordinator.priority_enabled = false;

  std::unique_ptr<MeasurementSource> source;
  if (bag) {
#ifdef VINSM_HAVE_ROSBAG
    source = OpenRosbagDataset(args.dataset, rig);
#else
    throw Error(args.dataset + ": this build has no ROS bag support (ROS 1 packages not found)");
#endif
  } else if (!args.tracks.empty()) {
    // Vision comes from the tracks file: the camera folders need no images (nor data.csv).
    RigConfig imu_only = rig;
    imu_only.modules.clear();
    source = OpenAslDataset(args.dataset, imu_only, AslReaderOptions{});
  } else {
    source = OpenAslDataset(args.dataset, rig, AslReaderOptions{});
  }
  Diagnostics tracks_diag;
  const std::vector<FrameMeasurement> tracks = args.tracks.empty()
                                                   ? std::vector<FrameMeasurement>{}
                                                   : ReadTracks(args.tracks, rig, &tracks_diag);
  std::filesystem::create_directories(args.out);

  RunOptions options;
  options.cameras = ParseCameras(args.cameras, rig);
  double next_report = 0.0;
  double first_t = -1.0;
  options.after_frame = [&](const backend::Estimator& e) {
    if (args.quiet) return;
    const auto [oldest, newest] = e.WindowSpan();
    if (first_t < 0.0 && newest > 0.0) first_t = newest;
    if (newest - first_t < next_report) return;
    next_report += 5.0;
    const auto& ms = e.stats().solver_ms;
    std::cerr << fmt::format(
        "t = {:7.2f} s  {:<13} window {:2} frames  {:4} features  last {:6.1f} ms\n",
        newest - first_t, e.initialized() ? "tracking" : "initializing", e.Window().size(),
        e.active_features(), ms.empty() ? 0.0 : ms.back());
  };
  if (args.realtime && !args.tracks.empty()) {
    throw Error("--realtime plays camera images through the front ends; it cannot use --tracks");
  }
  RealtimeRunResult realtime;
  if (args.realtime) {
    RealtimeOptions realtime_options;
    realtime_options.speed = args.realtime_speed;
    realtime = RunVioRealtime(source.get(), rig, config, options, realtime_options);
  }
  const RunResult result = args.realtime ? std::move(realtime.run)
                           : args.tracks.empty()
                               ? RunVio(source.get(), rig, config, options)
                               : RunVioOnTracks(source.get(), tracks, rig, config, options);
  WriteTrajectory(args.out + "/trajectory.tum", result.trajectory, TrajectoryFormat::kTum);
  WriteTrajectory(args.out + "/imu_rate.tum", result.imu_rate, TrajectoryFormat::kTum);
  WriteStates(result, args.out + "/states.csv");
  const TimingSummary q = SummarizeTimes(result.backend.solver_ms);
  WriteSummary(result, q, args.realtime ? &realtime.realtime : nullptr, args.out + "/summary.json");

  std::cout << fmt::format(
      "{} poses, {} initialization(s), {} reset(s), back end {:.1f} ms mean "
      "({:.1f} p95), {:.1f} s wall\n",
      result.trajectory.size(), result.backend.initializations, result.backend.resets, q.mean,
      q.p95, result.wall_s);
  std::cout << fmt::format("{:<10} {:>9} {:>10} {:>8} {:>13} {:>10} {:>14}\n", "module", "received",
                           "forwarded", "dropped", "marginalized", "discarded", "mean_features");
  for (std::size_t i = 0; i < result.modules.size(); ++i) {
    const auto& m = result.modules[i];
    const auto& b = result.backend.modules[i];
    std::cout << fmt::format("{:<10} {:>9} {:>10} {:>8} {:>13} {:>10} {:>14.1f}\n", m.id,
                             m.frames_received, m.frames_forwarded, m.frames_dropped,
                             b.frames_marginalized, b.frames_discarded, m.MeanFeatures());
  }
  if (args.realtime) {
    const RealtimeStats& rt = realtime.realtime;
    std::cout << fmt::format(
        "real time x{}: IMU-rate latency p50 {:.3f} ms, p99 {:.3f} ms, max {:.3f} ms "
        "(during solves p99 {:.3f} ms, max {:.3f} ms)\n",
        rt.speed, rt.imu_latency.p50_ms, rt.imu_latency.p99_ms, rt.imu_latency.max_ms,
        rt.imu_latency_during_solve.p99_ms, rt.imu_latency_during_solve.max_ms);
    for (std::size_t i = 0; i < rt.modules.size(); ++i) {
      std::cout << fmt::format("{:<10} dropped for overload: {} front end, {} back end\n",
                               result.modules[i].id, rt.modules[i].dropped_overload_frontend,
                               rt.modules[i].dropped_overload_backend);
    }
  }
  for (const auto& msg : source->diagnostics().Messages()) std::cerr << "warning: " << msg << "\n";
  for (const auto& msg : tracks_diag.Messages()) std::cerr << "warning: " << msg << "\n";
  return result.backend.initializations > 0 ? 0 : 1;
}

}  // namespace

void RegisterRun(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<RunArgs>();
  auto* cmd = app.add_subcommand("run", "Run the estimator on a dataset folder or a ROS bag");
  cmd->add_option("--dataset", args->dataset, "ASL/EuRoC dataset folder or .bag")->required();
  cmd->add_option("--rig", args->rig, "rig.yaml (default: DIR/rig.yaml or EuRoC sensor.yaml)");
  cmd->add_option("--config", args->config, "estimator.yaml (default: DIR/estimator.yaml)");
  cmd->add_option("--out", args->out,
                  "output folder (trajectory.tum, imu_rate.tum, states.csv, summary.json)")
      ->required();
  cmd->add_option("--cameras", args->cameras, "modules to use, e.g. 0,2 or front,down");
  cmd->add_option("--tracks", args->tracks,
                  "feature tracks file (docs/TRACKS.md) instead of images; IMU from --dataset");
  cmd->add_flag("--no-allocation", args->no_allocation, "equal feature budgets (ablation)");
  cmd->add_flag("--no-priority", args->no_priority, "forward every frame (ablation)");
  cmd->add_flag("--quiet", args->quiet, "no progress lines");
  cmd->add_flag("--realtime", args->realtime,
                "play the dataset at sensor rate through the concurrent pipeline "
                "(docs/REALTIME.md); default: sequential, as fast as possible");
  cmd->add_option("--realtime-speed", args->realtime_speed,
                  "with --realtime: sensor seconds per wall-clock second")
      ->check(CLI::PositiveNumber);
  cmd->callback([args, exit_code]() { *exit_code = RunRun(*args); });
}

}  // namespace vinsm::cli
