// Soak run (issue 9, docs/BENCHMARKS.md, "Soak", driven by scripts/soak.sh): the sequential
// pipeline (image decode, input guard, front ends, coordinator, back end, IMU-rate output) over a
// long dataset, sampling the process's resident memory and the estimator's buffers every SAMPLE_S
// seconds of sensor time. Not a Google Benchmark: one run, a CSV and a summary.
//
//   bench_soak run|stream|realtime DATASET_DIR OUT.csv [SAMPLE_S (10)]
//
// run: RunVio, as `vinsm run` does; it returns every pose, state and IMU-rate row, so its memory
// grows with the run by design. stream: RunVio with RunOptions::keep_rows off and the outputs
// streamed to callbacks, as a deployment consumes them. realtime: the same through
// RunVioRealtime at sensor rate (the threads and bounded queues of `vinsm run --realtime`), with
// its queue high-water marks, drops and IMU-rate latency.
//
// CSV columns: sensor_s (since the first estimate), wall_s, rss_mb, hwm_mb (peak), the
// estimator's window_frames, features, imu_samples and pending_frames, frames_processed.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <fstream>
#include <iostream>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <fmt/format.h>

#include "vinsm/config/estimator_config.h"
#include "vinsm/config/rig_config.h"
#include "vinsm/core/error.h"
#include "vinsm/core/time.h"
#include "vinsm/eval/evaluate.h"
#include "vinsm/io/asl.h"
#include "vinsm/io/trajectory.h"
#include "vinsm/pipeline/realtime_runner.h"
#include "vinsm/pipeline/vio_runner.h"

namespace {

// VmRSS and VmHWM of this process (MB), from /proc/self/status.
std::pair<double, double> ResidentMb() {
  std::ifstream in("/proc/self/status");
  std::string key;
  double rss = 0.0;
  double hwm = 0.0;
  while (in >> key) {
    double kb = 0.0;
    if (key == "VmRSS:" && in >> kb) rss = kb / 1024.0;
    if (key == "VmHWM:" && in >> kb) hwm = kb / 1024.0;
  }
  return {rss, hwm};
}

struct Sample {
  double sensor_s, wall_s, rss_mb, hwm_mb;
  vinsm::backend::Estimator::BufferSizes buffers;
  std::size_t frames_processed;
};

// Samples memory and buffers after each processed frame, every `period_s` of sensor time.
class Sampler {
 public:
  explicit Sampler(double period_s) : period_s_(period_s) {}
  void AfterFrame(const vinsm::backend::Estimator& e) {
    if (!e.initialized()) return;
    ++frames_;
    const double t = e.WindowSpan().second;
    if (t0_ < 0.0) t0_ = t;
    if (!samples_.empty() && t - t0_ < static_cast<double>(samples_.size()) * period_s_) return;
    const auto [rss, hwm] = ResidentMb();
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    samples_.push_back({t - t0_, wall, rss, hwm, e.buffer_sizes(), frames_});
  }
  const std::vector<Sample>& samples() const { return samples_; }

 private:
  double period_s_;
  std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
  std::vector<Sample> samples_;
  double t0_ = -1.0;
  std::size_t frames_ = 0;
};

// What a run produced, as far as the summary needs it.
struct Outcome {
  vinsm::backend::EstimatorStats backend;
  vinsm::Trajectory trajectory;
  std::size_t imu_rate_rows = 0;
  std::size_t guard_warnings = 0;
  double wall_s = 0.0;
  std::size_t kept_bytes = 0;  // rows the run returns (capacity)
  std::optional<vinsm::RealtimeStats> realtime;
};

Outcome RunVioMode(vinsm::MeasurementSource* source, const vinsm::RigConfig& rig,
                   const vinsm::EstimatorConfig& config, Sampler* sampler) {
  vinsm::RunOptions options;
  options.after_frame = [&](const vinsm::backend::Estimator& e) { sampler->AfterFrame(e); };
  vinsm::RunResult r = vinsm::RunVio(source, rig, config, options);
  Outcome out{r.backend, r.trajectory, r.imu_rate.size(), r.input.Total(), r.wall_s, 0, {}};
  out.kept_bytes = (r.trajectory.capacity() + r.imu_rate.capacity()) * sizeof(vinsm::StampedPose) +
                   r.states.capacity() * sizeof(vinsm::backend::FrameEstimate);
  return out;
}

// keep_rows off: the outputs are streamed to callbacks, of which only the camera-rate poses are
// kept in `out` (for the ATE, 64 B per frame). In real time on_estimate and after_frame run on
// the back-end thread, on_imu_rate on the IMU-propagation thread; both are joined before the
// run returns.
vinsm::RunOptions StreamingOptions(Outcome* out, Sampler* sampler) {
  vinsm::RunOptions options;
  options.keep_rows = false;
  options.after_frame = [sampler](const vinsm::backend::Estimator& e) { sampler->AfterFrame(e); };
  options.on_estimate = [out](const vinsm::backend::FrameEstimate& e) {
    out->trajectory.push_back({vinsm::NsToSec(e.t_ns), vinsm::Pose3(e.state.q, e.state.p)});
  };
  options.on_imu_rate = [out](const vinsm::StampedPose&) { ++out->imu_rate_rows; };
  return options;
}

// The outcome of a streamed run, from its RunResult.
void Finish(const vinsm::RunResult& r, Outcome* out) {
  out->backend = r.backend;
  out->guard_warnings = r.input.Total();
  out->wall_s = r.wall_s;
  out->kept_bytes = out->trajectory.capacity() * sizeof(vinsm::StampedPose);
}

// RunVio, streamed.
Outcome StreamMode(vinsm::MeasurementSource* source, const vinsm::RigConfig& rig,
                   const vinsm::EstimatorConfig& config, Sampler* sampler) {
  Outcome out;
  Finish(vinsm::RunVio(source, rig, config, StreamingOptions(&out, sampler)), &out);
  return out;
}

// The same through the real-time driver at sensor rate.
Outcome RealtimeMode(vinsm::MeasurementSource* source, const vinsm::RigConfig& rig,
                     const vinsm::EstimatorConfig& config, Sampler* sampler) {
  Outcome out;
  const vinsm::RealtimeRunResult r =
      vinsm::RunVioRealtime(source, rig, config, StreamingOptions(&out, sampler));
  Finish(r.run, &out);
  out.realtime = r.realtime;
  return out;
}

// The real-time driver's queues, drops and latency (RealtimeStats).
void PrintRealtime(const vinsm::RealtimeStats& rt, const vinsm::RigConfig& rig) {
  const auto queue = [](const char* name, const vinsm::QueueStats& q) {
    std::cout << fmt::format("queue {}: most held {} of {}, dropped {}\n", name, q.high_water,
                             q.capacity, q.dropped);
  };
  queue("read_ahead", rt.read_ahead);
  queue("imu_output", rt.imu_output);
  queue("backend_imu", rt.backend_imu);
  queue("backend_frames", rt.backend_frames);
  for (std::size_t m = 0; m < rt.modules.size(); ++m) {
    const vinsm::ModuleRealtimeStats& c = rt.modules[m];
    std::cout << fmt::format(
        "camera {}: released {}, dropped behind its front end {}, behind the back end {}, "
        "to the back end {}\n",
        rig.modules[m].id, c.frames_released, c.dropped_overload_frontend,
        c.dropped_overload_backend, c.frames_to_backend);
  }
  std::cout << fmt::format(
      "IMU samples {}, without estimate {}; IMU-rate latency p50 {:.3f} ms, p99 {:.3f} ms, max "
      "{:.3f} ms; stale estimates {}, estimate lag up to {:.3f} s; back end busy {:.0f} s in {} "
      "calls; player late up to {:.1f} ms\n",
      rt.imu_samples, rt.imu_without_estimate, rt.imu_latency.p50_ms, rt.imu_latency.p99_ms,
      rt.imu_latency.max_ms, rt.imu_rate.stale_estimates, rt.imu_rate.max_estimate_lag_s,
      rt.backend_busy_s, rt.backend_calls, rt.max_release_late_ms);
}

int Run(int argc, char** argv) {
  const std::string mode = argc > 1 ? argv[1] : "";
  if (argc < 4 || (mode != "run" && mode != "stream" && mode != "realtime")) {
    std::cerr << "usage: bench_soak run|stream|realtime DATASET_DIR OUT.csv [SAMPLE_S]\n";
    return 2;
  }
  const std::string dir = argv[2];
  const double sample_s = argc > 4 ? std::atof(argv[4]) : 10.0;
  if (!(sample_s > 0.0)) throw vinsm::Error("bench_soak: SAMPLE_S must be > 0");
  const vinsm::RigConfig rig = vinsm::ResolveRigForDataset(dir, "");
  const vinsm::EstimatorConfig config = vinsm::LoadEstimatorConfig(dir + "/estimator.yaml");
  auto source = vinsm::OpenAslDataset(dir, rig);

  Sampler sampler(sample_s);
  const Outcome r = mode == "stream"     ? StreamMode(source.get(), rig, config, &sampler)
                    : mode == "realtime" ? RealtimeMode(source.get(), rig, config, &sampler)
                                         : RunVioMode(source.get(), rig, config, &sampler);
  const auto [rss_end, hwm_end] = ResidentMb();
  const std::vector<Sample>& samples = sampler.samples();
  if (samples.empty()) throw vinsm::Error("bench_soak: the estimator never initialized");

  std::ofstream csv(argv[3]);
  csv << "sensor_s,wall_s,rss_mb,hwm_mb,window_frames,features,imu_samples,pending_frames,"
         "frames_processed\n";
  for (const Sample& s : samples) {
    csv << fmt::format("{:.1f},{:.1f},{:.1f},{:.1f},{},{},{},{},{}\n", s.sensor_s, s.wall_s,
                       s.rss_mb, s.hwm_mb, s.buffers.window_frames, s.buffers.features,
                       s.buffers.imu_samples, s.buffers.pending_frames, s.frames_processed);
  }
  if (!csv) throw vinsm::Error(std::string("bench_soak: cannot write ") + argv[3]);

  // The estimator's statistics: a fixed size whatever the run length (RunningStats).
  const vinsm::backend::EstimatorStats& b = r.backend;
  const std::size_t stats_bytes = sizeof(b) + b.HeapBytes();

  vinsm::Diagnostics diag;
  const vinsm::Trajectory gt = vinsm::ReadTrajectory(
      dir + "/mav0/state_groundtruth_estimate0/data.csv", vinsm::TrajectoryFormat::kEuroc, &diag);
  vinsm::EvalOptions eval;
  eval.alignment = vinsm::AlignmentType::kPosYaw;
  const double ate = vinsm::EvaluateTrajectories(gt, r.trajectory, eval).ape.stats.rmse;

  const Sample* at2 = &samples.back();
  for (const Sample& s : samples) {
    if (s.sensor_s >= 120.0) {
      at2 = &s;
      break;
    }
  }
  const Sample& last = samples.back();
  std::cout << fmt::format("mode {}: wall {:.1f} s, initializations {}, resets {}\n", argv[1],
                           r.wall_s, b.initializations, b.resets);
  std::cout << fmt::format("poses {}, IMU-rate rows {}, posyaw ATE {:.3f} m\n", r.trajectory.size(),
                           r.imu_rate_rows, ate);
  std::cout << fmt::format("input guard warnings {}, source warnings {}\n", r.guard_warnings,
                           source->diagnostics().Total());
  std::cout << fmt::format(
      "RSS at {:.0f} s of flight {:.1f} MB, at {:.0f} s {:.1f} MB ({:+.1f} %), peak {:.1f} MB\n",
      at2->sensor_s, at2->rss_mb, last.sensor_s, last.rss_mb,
      100.0 * (last.rss_mb - at2->rss_mb) / at2->rss_mb, last.hwm_mb);
  std::cout << fmt::format(
      "RSS after the run {:.1f} MB; rows the run returns {:.1f} MB, estimator statistics "
      "{:.1f} KB (fixed size)\n",
      rss_end, static_cast<double>(r.kept_bytes) / (1024.0 * 1024.0),
      static_cast<double>(stats_bytes) / 1024.0);
  std::size_t max_window = 0, max_features = 0, max_imu = 0, max_pending = 0;
  for (const Sample& s : samples) {
    max_window = std::max(max_window, s.buffers.window_frames);
    max_features = std::max(max_features, s.buffers.features);
    max_imu = std::max(max_imu, s.buffers.imu_samples);
    max_pending = std::max(max_pending, s.buffers.pending_frames);
  }
  std::cout << fmt::format(
      "max over {} samples: window {} frames, {} landmarks, IMU buffer {} samples, {} pending "
      "frames\n",
      samples.size(), max_window, max_features, max_imu, max_pending);
  if (r.realtime) PrintRealtime(*r.realtime, rig);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return Run(argc, argv);
  } catch (const std::exception& e) {
    std::cerr << "bench_soak: " << e.what() << "\n";
    return 1;
  }
}
