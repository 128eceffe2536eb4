#include "vinsm/pipeline/vio_runner.h"

#include <algorithm>
#include <chrono>
#include <limits>
#include <optional>
#include <variant>

#include "vinsm/core/error.h"
#include "vinsm/core/time.h"
#include "vinsm/pipeline/input_guard.h"
#include "vinsm/pipeline/vio_pipeline.h"

namespace vinsm {

void ModuleRunStats::Count(const FrameMeasurement& m, FrameAction action) {
  ++frames_received;
  features_sum += static_cast<double>(m.features.size());
  if (action == FrameAction::kDrop) {
    ++frames_dropped;
  } else {
    ++frames_forwarded;
  }
}

FrameRecord FrameRecord::Of(const FrameMeasurement& m, const FrameDecision& decision) {
  return {m.t_ns,          m.module,    m.budget, m.tracked, static_cast<int>(m.features.size()),
          decision.action, decision.t_d};
}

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
  VioPipeline pipeline(rig, config, options, FrontendKind::kImages);
  std::optional<std::int64_t> first_ns;
  std::int64_t last_ns = 0;
  InputGuard guard(source, rig);
  while (auto m = guard.Next()) {
    last_ns = MeasurementTime(*m);
    if (!first_ns) first_ns = last_ns;
    if (const auto* imu = std::get_if<ImuSample>(&*m)) {
      pipeline.AddImu(*imu);
      continue;
    }
    auto& frame = std::get<CameraFrame>(*m);
    if (pipeline.Select(&frame.module)) pipeline.AddImage(frame);
  }
  RunResult result = pipeline.TakeResult();
  result.input = guard.diagnostics();
  if (first_ns) result.data_span_s = NsToSec(last_ns - *first_ns);
  result.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

RunResult RunVioOnTracks(MeasurementSource* imu, const std::vector<FrameMeasurement>& frames,
                         const RigConfig& rig, const EstimatorConfig& config,
                         const RunOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  VioPipeline pipeline(rig, config, options, FrontendKind::kTracks);
  InputGuard guard(imu, rig);
  std::optional<Measurement> pending = guard.Next();
  std::int64_t first_ns = std::numeric_limits<std::int64_t>::max();
  std::int64_t last_ns = std::numeric_limits<std::int64_t>::min();
  const auto span = [&](std::int64_t t_ns) {
    first_ns = std::min(first_ns, t_ns);
    last_ns = std::max(last_ns, t_ns);
  };
  // Feeds the IMU samples stamped up to `t_ns` (all of them for the maximum).
  const auto feed_imu = [&](std::int64_t t_ns) {
    for (; pending && MeasurementTime(*pending) <= t_ns; pending = guard.Next()) {
      span(MeasurementTime(*pending));
      if (const auto* sample = std::get_if<ImuSample>(&*pending)) pipeline.AddImu(*sample);
    }
  };
  FrameMeasurement m;  // reused: copy-assignment keeps the feature buffer
  for (const FrameMeasurement& in : frames) {
    m = in;
    if (!pipeline.Select(&m.module)) continue;
    feed_imu(in.t_ns);
    span(in.t_ns);
    pipeline.AddTracks(m);
  }
  feed_imu(std::numeric_limits<std::int64_t>::max());
  RunResult result = pipeline.TakeResult();
  result.input = guard.diagnostics();
  if (first_ns <= last_ns) result.data_span_s = NsToSec(last_ns - first_ns);
  result.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

}  // namespace vinsm
