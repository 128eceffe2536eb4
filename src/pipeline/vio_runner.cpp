#include "vinsm/pipeline/vio_runner.h"

#include <chrono>
#include <variant>

#include <opencv2/core/utility.hpp>

#include "vinsm/core/error.h"
#include "vinsm/core/time.h"
#include "vinsm/pipeline/frontend_stage.h"

namespace vinsm {

RigConfig SelectModules(const RigConfig& rig, const std::vector<int>& cameras) {
  RigConfig out = rig;
  out.modules.clear();
  std::vector<bool> used(rig.modules.size(), false);
  for (int c : cameras) {
    if (c < 0 || c >= static_cast<int>(rig.modules.size())) {
      throw Error(rig.source + ": camera index " + std::to_string(c) + " is not in the rig (" +
                  std::to_string(rig.modules.size()) + " modules)");
    }
    if (used[c]) throw Error(rig.source + ": camera index " + std::to_string(c) + " given twice");
    used[c] = true;
    out.modules.push_back(rig.modules[c]);
  }
  return out;
}

RunResult RunVio(MeasurementSource* source, const RigConfig& rig, const EstimatorConfig& config,
                 const RunOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  std::vector<int> cameras = options.cameras;
  if (cameras.empty()) {
    for (std::size_t i = 0; i < rig.modules.size(); ++i) cameras.push_back(static_cast<int>(i));
  }
  RunResult result;
  result.rig = SelectModules(rig, cameras);
  ValidateAgainstRig(config, static_cast<int>(result.rig.modules.size()));
  // Dataset module index -> index in the selected rig (-1: skipped).
  std::vector<int> to_selected(rig.modules.size(), -1);
  for (std::size_t i = 0; i < cameras.size(); ++i) to_selected[cameras[i]] = static_cast<int>(i);
  if (config.sequential) cv::setNumThreads(1);

  SequentialFrontend frontend(result.rig, config);
  backend::Estimator estimator(result.rig, config);
  for (const ModuleCalib& m : result.rig.modules) result.modules.push_back({m.id});
  estimator.SetOutputCallback([&](const backend::FrameEstimate& e) {
    result.trajectory.push_back({NsToSec(e.t_ns), Pose3(e.state.q, e.state.p)});
    result.states.push_back(e);
  });

  while (auto m = source->Next()) {
    if (const auto* imu = std::get_if<ImuSample>(&*m)) {
      estimator.AddImu(*imu);
      continue;
    }
    auto& frame = std::get<CameraFrame>(*m);
    if (frame.module < 0 || frame.module >= static_cast<int>(to_selected.size()) ||
        to_selected[frame.module] < 0) {
      continue;
    }
    frame.module = to_selected[frame.module];
    const TrackedFrame tf = frontend.Process(frame);
    ModuleRunStats& s = result.modules[frame.module];
    ++s.frames_received;
    s.features_sum += static_cast<double>(tf.measurement.features.size());
    if (tf.decision.action == FrameAction::kDrop) {
      ++s.frames_dropped;
    } else {
      ++s.frames_forwarded;
    }
    estimator.AddFrame(tf.measurement, tf.decision);
    const auto [oldest, newest] = estimator.WindowSpan();
    frontend.coordinator().SetWindowSpan(oldest, newest);
    if (options.after_frame) options.after_frame(estimator);
  }
  estimator.Finish();
  result.backend = estimator.stats();
  result.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

}  // namespace vinsm
