// `vinsm track`: front ends + coordinator only, on a dataset folder; per-frame JSON report.
#include <algorithm>
#include <filesystem>
#include <iostream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <fmt/format.h>

#include "bag_input.h"
#include "commands.h"
#include "timing_summary.h"
#include "vinsm/config/estimator_config.h"
#include "vinsm/config/rig_config.h"
#include "vinsm/core/error.h"
#include "vinsm/io/asl.h"
#include "vinsm/io/json_writer.h"
#include "vinsm/io/tracks.h"
#include "vinsm/pipeline/frontend_stage.h"

namespace vinsm::cli {
namespace {

struct TrackArgs {
  std::string dataset;
  std::string rig;
  std::string config;
  std::string out;
  std::string viz;
  std::string export_tracks;
  bool parallel = false;
};

struct ModuleStats {
  int frames = 0;
  double tracked_sum = 0.0;
  double track_length_sum = 0.0;
  double features_sum = 0.0;
  std::vector<double> ms;
};

// Tracks coloured by length, blue (new) to red (>= 20 frames), budget in the corner: the look of
// the paper's feature figures.
void DrawTracks(const CameraFrame& frame, const TrackedFrame& tf, const std::string& module_id,
                const std::string& dir) {
  cv::Mat vis;
  if (frame.image.channels() == 1) {
    cv::cvtColor(frame.image, vis, cv::COLOR_GRAY2BGR);
  } else {
    vis = frame.image.clone();
  }
  for (const FeatureObservation& f : tf.measurement.features) {
    const double a = std::min(1.0, (f.track_length - 1) / 19.0);
    const cv::Scalar colour(255 * (1.0 - a), 0, 255 * a);
    cv::circle(vis, cv::Point2d(f.uv.x(), f.uv.y()), 2, colour, cv::FILLED, cv::LINE_AA);
  }
  const std::string text = fmt::format("{} fn={} tracked={} {}", module_id, tf.measurement.budget,
                                       tf.measurement.tracked, ToString(tf.decision.action));
  cv::putText(vis, text, cv::Point(5, 15), cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 255, 0), 1,
              cv::LINE_AA);
  cv::imwrite(fmt::format("{}/{}_{}.png", dir, module_id, frame.t_ns), vis);
}

void WriteFrame(const TrackedFrame& tf, const RigConfig& rig, JsonWriter* json) {
  const FrameMeasurement& m = tf.measurement;
  json->BeginObject(true);
  json->Key("module");
  json->String(rig.modules[m.module].id);
  json->Key("t");
  json->Double(m.t_ns * 1e-9);
  json->Key("fn");
  json->Int(m.budget);
  json->Key("tfn");
  json->Int(m.tracked);
  json->Key("detected");
  json->Int(m.detected);
  json->Key("tracked");
  json->Int(static_cast<int>(m.features.size()));
  json->Key("rejected");
  json->Int(m.rejected);
  json->Key("spare");
  json->Int(m.spare);
  json->Key("stereo_matched");
  json->Int(m.stereo_matched);
  json->Key("with_depth");
  json->Int(m.with_depth);
  json->Key("forwarded");
  json->Bool(tf.decision.action != FrameAction::kDrop);
  json->Key("action");
  json->String(ToString(tf.decision.action));
  json->Key("reason");
  json->String(tf.decision.reason);
  json->Key("p_f");
  json->Double(tf.decision.p_f);
  json->Key("p_t");
  json->Double(tf.decision.p_t);
  json->Key("ms");
  json->Double(m.ms);
  json->EndObject();
}

int RunTrack(const TrackArgs& args) {
  const BagKind bag = DetectBag(args.dataset);
  const RunInputs inputs = ResolveRunInputs(args.dataset, args.rig, args.config);
  PrintRunInputs(inputs, std::cerr);
  const RigConfig& rig = inputs.rig;
  const EstimatorConfig& config = inputs.config;
  if (!args.viz.empty()) std::filesystem::create_directories(args.viz);
  if (config.sequential) cv::setNumThreads(1);

  auto source = bag != BagKind::kNone ? OpenBagDataset(args.dataset, bag, rig)
                                      : OpenAslDataset(args.dataset, rig, AslReaderOptions{});

  std::vector<TrackedFrame> results;
  auto keep = [&](TrackedFrame&& tf) { results.push_back(std::move(tf)); };
  if (args.parallel) {
    ParallelFrontend frontend(rig, config, keep);
    while (auto m = source->Next()) {
      if (auto* frame = std::get_if<CameraFrame>(&*m)) frontend.Submit(std::move(*frame));
    }
    frontend.Finish();
  } else {
    SequentialFrontend frontend(rig, config);
    while (auto m = source->Next()) {
      auto* frame = std::get_if<CameraFrame>(&*m);
      if (!frame) continue;
      TrackedFrame tf = frontend.Process(*frame);
      if (!args.viz.empty()) DrawTracks(*frame, tf, rig.modules[frame->module].id, args.viz);
      keep(std::move(tf));
    }
  }

  if (!args.export_tracks.empty()) {
    TracksWriter writer(args.export_tracks, rig);
    for (const TrackedFrame& tf : results) writer.Write(tf.measurement);
    writer.Close();
  }

  std::vector<ModuleStats> stats(rig.modules.size());
  JsonWriter json;
  json.BeginObject();
  json.Key("frames");
  json.BeginArray();
  for (const TrackedFrame& tf : results) {
    WriteFrame(tf, rig, &json);
    ModuleStats& s = stats[tf.measurement.module];
    ++s.frames;
    s.tracked_sum += tf.measurement.tracked;
    s.features_sum += static_cast<double>(tf.measurement.features.size());
    for (const auto& f : tf.measurement.features) s.track_length_sum += f.track_length;
    s.ms.push_back(tf.measurement.ms);
  }
  json.EndArray();
  json.Key("summary");
  json.BeginObject();
  std::cout << fmt::format("{:<12} {:>7} {:>13} {:>17} {:>8} {:>8}\n", "module", "frames",
                           "mean_tracked", "mean_track_length", "mean_ms", "p95_ms");
  for (std::size_t i = 0; i < stats.size(); ++i) {
    ModuleStats& s = stats[i];
    const double n = std::max(1, s.frames);
    const TimingSummary times = SummarizeTimes(s.ms);
    const double mean_ms = times.mean;
    const double p95 = times.p95;
    const double mean_len = s.features_sum > 0 ? s.track_length_sum / s.features_sum : 0.0;
    json.Key(rig.modules[i].id);
    json.BeginObject(true);
    json.Key("frames");
    json.Int(s.frames);
    json.Key("mean_tracked");
    json.Double(s.tracked_sum / n);
    json.Key("mean_track_length");
    json.Double(mean_len);
    json.Key("mean_ms");
    json.Double(mean_ms);
    json.Key("p95_ms");
    json.Double(p95);
    json.EndObject();
    std::cout << fmt::format("{:<12} {:>7} {:>13.1f} {:>17.2f} {:>8.2f} {:>8.2f}\n",
                             rig.modules[i].id, s.frames, s.tracked_sum / n, mean_len, mean_ms,
                             p95);
  }
  json.EndObject();
  json.Key("warnings");
  json.Int(static_cast<std::int64_t>(source->diagnostics().Total()));
  json.EndObject();
  json.SaveToFile(args.out);
  for (const auto& msg : source->diagnostics().Messages()) std::cerr << "warning: " << msg << "\n";
  return 0;
}

}  // namespace

void RegisterTrack(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<TrackArgs>();
  auto* cmd = app.add_subcommand("track", "Run the front ends and the coordinator on a dataset");
  cmd->add_option(
         "--dataset", args->dataset,
         "ASL/EuRoC dataset folder, ROS 1 .bag, or ROS 2 bag (rosbag2 folder, .mcap, .db3)")
      ->required();
  cmd->add_option("--rig", args->rig, "rig.yaml (default: DIR/rig.yaml or EuRoC sensor.yaml)");
  cmd->add_option("--config", args->config, "estimator.yaml (default: DIR/estimator.yaml)");
  cmd->add_option("--out", args->out, "output JSON")->required();
  cmd->add_option("--viz", args->viz, "write track images to this folder (sequential mode)");
  cmd->add_option("--export-tracks", args->export_tracks,
                  "also write every processed frame's features as a tracks file (docs/TRACKS.md)");
  cmd->add_flag("--parallel", args->parallel, "one thread per front end (not deterministic)");
  cmd->callback([args, exit_code]() { *exit_code = RunTrack(*args); });
}

}  // namespace vinsm::cli
