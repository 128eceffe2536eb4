// One window solve and one marginalization of the back end (issue 18, docs/BENCHMARKS.md), with
// backend.solver `ceres` and `structured` in the same run, on a fixed recorded window of each
// workload: the simulator's ideal tracks of a preset (no rendering) and its IMU run through the
// real Estimator up to a fixed frame, which is inserted without a solve (WindowSolve::kDeferred:
// IMU prediction, triangulation, window slide). Every iteration then starts the production
// ProblemBuilder::Solve from that same state, or builds the prior that marginalizing the
// window's oldest frame gives (Marginalizer::OldestFramePrior) after one solve of it. CPU time
// of the process. The long_track workload needs ../shared (real EuRoC motion and IMU) and is
// skipped without it.

#include <benchmark/benchmark.h>

#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <iterator>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "backend/estimator_internals.h"
#include "vinsm/backend/estimator.h"
#include "vinsm/core/error.h"
#include "vinsm/core/time.h"
#include "vinsm/io/asl.h"
#include "vinsm/io/tracks.h"
#include "vinsm/sim/ideal_tracks.h"
#include "vinsm/sim/imu_synth.h"
#include "vinsm/sim/scenario.h"
#include "vinsm/sim/simulator.h"

namespace vinsm {
namespace {

namespace fs = std::filesystem;

struct Workload {
  const char* name;
  const char* preset;
  std::uint64_t seed;
  double duration_s;      ///< simulated data (ideal tracks and IMU)
  const char* motion;     ///< real-motion sequence under ../shared/data/euroc_motion, or ""
  int frames_after_init;  ///< window frames solved after initialization before the recording
};

// mixed_types seed 1 as in the measurements; timing_3cam's three 20 Hz mono cameras;
// the long-track stereo workload (config/scenarios/long_track.yaml) on V2_01_easy.
constexpr Workload kWorkloads[] = {
    {"mixed_types", "mixed_types", 1, 12.0, "", 60},
    {"timing_3cam", "timing_3cam", 6, 12.0, "", 60},
    {"long_track", "long_track", 9, 20.0, "V2_01_easy", 40},
};

fs::path SharedMotion(const char* sequence) {
  return fs::path(VINSM_SOURCE_DIR) / ".." / "shared" / "data" / "euroc_motion" / sequence;
}

// The recorded input of a workload: the IMU and ideal tracks of the preset, and its settings.
struct Input {
  RigConfig rig;
  EstimatorConfig config;
  std::vector<ImuSample> imu;
  std::vector<FrameMeasurement> frames;
};

Input MakeInput(const Workload& w) {
  sim::SimOptions options;
  options.seed = w.seed;
  options.duration_s = w.duration_s;
  if (*w.motion != '\0') options.motion_dir = SharedMotion(w.motion).string();
  sim::Scenario scenario = sim::LoadScenario(w.preset);
  const sim::Scenario original = scenario;
  sim::ApplySimOptions(options, &scenario);
  const std::unique_ptr<sim::MotionModel> motion = sim::BuildMotion(&scenario);

  Input in;
  in.config = scenario.estimator;
  in.rig = sim::GivenRig(scenario);
  if (scenario.motion_dir.empty()) {
    std::vector<GroundTruthState> truth;
    sim::SynthesizeImu(
        *motion, scenario.start_ns, *scenario.duration_s, scenario.rig.imu, scenario.imu,
        sim::DeriveSeed(scenario.seed, sim::kSeedRigWide, sim::kSeedImu), &in.imu, &truth);
  } else {
    in.imu = ReadAslImu((fs::path(scenario.motion_dir) / "mav0" / "imu0" / "data.csv").string(),
                        nullptr);
  }
  const fs::path tracks =
      fs::temp_directory_path() /
      ("vinsm_bench_backend_" + std::string(w.name) + "_" + std::to_string(::getpid()) + ".csv");
  sim::WriteIdealTracks(original, options, sim::IdealTracksOptions{}, tracks.string());
  in.frames = ReadTracks(tracks.string(), in.rig, nullptr);
  fs::remove(tracks);
  return in;
}

// One estimator stopped at the recorded window, with the values to start each solve from and
// those after one solve (the marginalization's linearization point).
struct RecordedWindow {
  std::unique_ptr<backend::Estimator> estimator;
  std::optional<backend::WindowValues> before_solve;
  std::optional<backend::WindowValues> after_solve;
  std::string error;
};

std::unique_ptr<RecordedWindow> Record(const Workload& w, const Input& in,
                                       const std::string& solver) {
  auto out = std::make_unique<RecordedWindow>();
  EstimatorConfig config = in.config;
  config.sequential = true;
  config.backend.solver = solver;
  out->estimator = std::make_unique<backend::Estimator>(in.rig, config);
  backend::Estimator& estimator = *out->estimator;
  FrameDecision insert;
  insert.action = FrameAction::kInsert;
  insert.reason = "ok";

  std::size_t next_imu = 0;
  const auto imu_until = [&](std::int64_t t_ns) {
    while (next_imu < in.imu.size() && in.imu[next_imu].t_ns <= t_ns) {
      estimator.AddImu(in.imu[next_imu++]);
    }
  };
  int solved_after_init = 0;
  for (const FrameMeasurement& frame : in.frames) {
    imu_until(frame.t_ns);
    if (solved_after_init >= w.frames_after_init) {
      // A frame the back end attaches to another camera's state is not a new state: the
      // recording ends with the next one it inserts.
      const int deferred = estimator.stats().deferred_solves;
      estimator.AddFrame(frame, insert, backend::WindowSolve::kDeferred);
      // The IMU past the frame's state time lets the estimator take it (no later frame).
      imu_until(frame.t_ns + SecToNs(0.1));
      if (estimator.stats().deferred_solves > deferred) break;
      continue;
    }
    const bool was_initialized = estimator.initialized();
    estimator.AddFrame(frame, insert, backend::WindowSolve::kNow);
    if (was_initialized) solved_after_init = static_cast<int>(estimator.stats().solver_ms.count());
  }
  backend::EstimatorState& s = backend::EstimatorInternals::State(estimator);
  if (!estimator.initialized() || solved_after_init < w.frames_after_init || !s.prior ||
      estimator.stats().deferred_solves != 1) {
    out->error = std::string(w.name) + ": the estimator did not reach a full window with a prior";
    return out;
  }
  out->before_solve.emplace(s);
  backend::EstimatorInternals::Builder(estimator).Solve();
  out->after_solve.emplace(s);
  return out;
}

// Workloads and their recorded windows, built on first use and owned by main().
class Recordings {
 public:
  const RecordedWindow* Get(std::size_t workload, const std::string& solver,
                            std::string* skip_reason) {
    const Workload& w = kWorkloads[workload];
    if (*w.motion != '\0' && !fs::exists(SharedMotion(w.motion))) {
      *skip_reason = "../shared/data/euroc_motion/" + std::string(w.motion) + " not found";
      return nullptr;
    }
    Slot& slot = slots_[workload];
    std::unique_ptr<RecordedWindow>& rec = solver == "ceres" ? slot.ceres : slot.structured;
    try {
      if (!slot.input) slot.input = std::make_unique<Input>(MakeInput(w));
      if (!rec) rec = Record(w, *slot.input, solver);
    } catch (const Error& e) {
      *skip_reason = std::string(w.name) + ": " + e.what();
      return nullptr;
    }
    if (!rec->error.empty()) {
      *skip_reason = rec->error;
      return nullptr;
    }
    return rec.get();
  }

 private:
  struct Slot {
    std::unique_ptr<Input> input;
    std::unique_ptr<RecordedWindow> ceres;
    std::unique_ptr<RecordedWindow> structured;
  };
  Slot slots_[std::size(kWorkloads)];
};

// Residual blocks and rows of the window problem (the factors ProblemBuilder::Solve builds).
std::pair<int, int> ProblemSize(backend::EstimatorState& s) {
  std::vector<backend::FactorSpec> specs;
  int blocks = 0, rows = 0;
  for (std::size_t i = 0; i + 1 < s.window.size(); ++i) {
    if (s.window[i]->to_next->SumDt() > s.config.backend.max_imu_interval_s) continue;
    ++blocks;
    rows += 15;
  }
  for (auto& entry : s.features) {
    const backend::Feature& feature = entry.second;
    if (!feature.active) continue;
    specs.clear();
    backend::FeatureFactors(feature, *s.modules[feature.module], &s.pose_manifold,
                            s.config.backend.depth_gate_m, &specs);
    for (const backend::FactorSpec& spec : specs) {
      ++blocks;
      rows += spec.cost->num_residuals();
    }
  }
  if (s.prior) {
    ++blocks;
    rows += s.prior->tangent_size();
  }
  return {blocks, rows};
}

// The recorded window of `workload` with `solver`, or null after marking the benchmark skipped
// with the reason its setup failed.
const RecordedWindow* RecordedOrSkip(benchmark::State& state, Recordings* recordings,
                                     std::size_t workload, const std::string& solver) {
  std::string skip;
  const RecordedWindow* rec = recordings->Get(workload, solver, &skip);
  if (!rec) state.SkipWithError(skip.c_str());
  return rec;
}

void WindowSolve(benchmark::State& state, Recordings* recordings, std::size_t workload,
                 const std::string& solver) {
  const RecordedWindow* rec = RecordedOrSkip(state, recordings, workload, solver);
  if (!rec) return;
  backend::Estimator& estimator = *rec->estimator;
  backend::EstimatorState& s = backend::EstimatorInternals::State(estimator);
  backend::ProblemBuilder& builder = backend::EstimatorInternals::Builder(estimator);
  double iterations = 0.0;
  for (auto _ : state) {
    state.PauseTiming();
    rec->before_solve->Restore(&s);
    state.ResumeTiming();
    const double before = s.stats.solver_iterations.sum();
    builder.Solve();
    iterations += s.stats.solver_iterations.sum() - before;
  }
  const auto [blocks, rows] = ProblemSize(s);
  rec->before_solve->Restore(&s);
  state.counters["frames"] = static_cast<double>(s.window.size());
  state.counters["landmarks"] = s.last_active_features;
  state.counters["residual_blocks"] = blocks;
  state.counters["residuals"] = rows;
  state.counters["tangent_dim"] =
      static_cast<double>(15 * s.window.size()) + static_cast<double>(s.last_active_features);
  state.counters["iterations"] = iterations / static_cast<double>(state.iterations());
}

void Marginalization(benchmark::State& state, Recordings* recordings, std::size_t workload,
                     const std::string& solver) {
  const RecordedWindow* rec = RecordedOrSkip(state, recordings, workload, solver);
  if (!rec) return;
  backend::Estimator& estimator = *rec->estimator;
  backend::EstimatorState& s = backend::EstimatorInternals::State(estimator);
  rec->after_solve->Restore(&s);
  const backend::Marginalizer& marginalizer = backend::EstimatorInternals::Slider(estimator);
  std::shared_ptr<const backend::MarginalizationPrior> prior;
  for (auto _ : state) {
    prior = marginalizer.OldestFramePrior();
    benchmark::DoNotOptimize(prior.get());
  }
  if (!prior) {
    state.SkipWithError("the marginalization failed");
    return;
  }
  const backend::Frame& oldest = *s.window.front();
  int landmarks = 0;
  for (const auto& key : oldest.keys) {
    const auto it = s.features.find(key);
    if (it != s.features.end() && it->second.active && it->second.obs.front().frame == &oldest) {
      ++landmarks;
    }
  }
  state.counters["marginalized_landmarks"] = landmarks;
  state.counters["prior_in_dim"] = s.prior->tangent_size();
  state.counters["prior_out_dim"] = prior->tangent_size();
}

}  // namespace
}  // namespace vinsm

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  vinsm::Recordings recordings;
  for (std::size_t w = 0; w < std::size(vinsm::kWorkloads); ++w) {
    for (const char* solver : {"ceres", "structured"}) {
      const std::string suffix = std::string(vinsm::kWorkloads[w].name) + "/" + solver;
      benchmark::RegisterBenchmark(("BM_WindowSolve/" + suffix).c_str(), vinsm::WindowSolve,
                                   &recordings, w, std::string(solver))
          ->Unit(benchmark::kMillisecond)
          ->MeasureProcessCPUTime();
      benchmark::RegisterBenchmark(("BM_Marginalization/" + suffix).c_str(), vinsm::Marginalization,
                                   &recordings, w, std::string(solver))
          ->Unit(benchmark::kMillisecond)
          ->MeasureProcessCPUTime();
    }
  }
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
