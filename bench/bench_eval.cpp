// Cost of a full fr2_desk evaluation (read both TUM files, associate, se3-align, APE, RPE) and of
// its stages. Needs ../shared/data (or $VINSM_SHARED_DIR/data); skips otherwise.

#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <string>

#include "vinsm/eval/evaluate.h"
#include "vinsm/io/trajectory.h"

namespace {

std::string DeskDir() {
  namespace fs = std::filesystem;
  fs::path data = fs::path(VINSM_SOURCE_DIR) / ".." / "shared" / "data";
  if (const char* env = std::getenv("VINSM_SHARED_DIR")) data = fs::path(env) / "data";
  const fs::path dir = data / "trajectories" / "tum_fr2_desk";
  return fs::is_directory(dir) ? dir.string() + "/" : std::string();
}

void BM_EvalFr2DeskEndToEnd(benchmark::State& state) {
  const std::string dir = DeskDir();
  if (dir.empty()) {
    state.SkipWithError("shared data not found: ../shared/data/trajectories/tum_fr2_desk");
    return;
  }
  vinsm::EvalOptions options;
  options.rpe.unit = vinsm::DeltaUnit::kMeters;
  options.rpe.delta = 0.1;
  for (auto _ : state) {
    vinsm::Diagnostics diag;
    const auto gt =
        vinsm::ReadTrajectory(dir + "groundtruth.txt", vinsm::TrajectoryFormat::kTum, &diag);
    const auto est =
        vinsm::ReadTrajectory(dir + "estimate_orb.txt", vinsm::TrajectoryFormat::kTum, &diag);
    const vinsm::Evaluation ev = vinsm::EvaluateTrajectories(gt, est, options);
    vinsm::JsonWriter json;
    vinsm::WriteEvaluationJson(ev, options, &json);
    benchmark::DoNotOptimize(json.str().data());
  }
}
BENCHMARK(BM_EvalFr2DeskEndToEnd)->Unit(benchmark::kMillisecond);

void BM_ReadFr2DeskGroundTruth(benchmark::State& state) {
  const std::string dir = DeskDir();
  if (dir.empty()) {
    state.SkipWithError("shared data not found");
    return;
  }
  for (auto _ : state) {
    vinsm::Diagnostics diag;
    benchmark::DoNotOptimize(
        vinsm::ReadTrajectory(dir + "groundtruth.txt", vinsm::TrajectoryFormat::kTum, &diag)
            .data());
  }
}
BENCHMARK(BM_ReadFr2DeskGroundTruth)->Unit(benchmark::kMillisecond);

void BM_EvaluateFr2DeskInMemory(benchmark::State& state) {
  const std::string dir = DeskDir();
  if (dir.empty()) {
    state.SkipWithError("shared data not found");
    return;
  }
  vinsm::Diagnostics diag;
  const auto gt =
      vinsm::ReadTrajectory(dir + "groundtruth.txt", vinsm::TrajectoryFormat::kTum, &diag);
  const auto est =
      vinsm::ReadTrajectory(dir + "estimate_orb.txt", vinsm::TrajectoryFormat::kTum, &diag);
  vinsm::EvalOptions options;
  options.rpe.unit = vinsm::DeltaUnit::kMeters;
  options.rpe.delta = 0.1;
  options.rpe.all_pairs = state.range(0) != 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(vinsm::EvaluateTrajectories(gt, est, options).ape.stats.rmse);
  }
}
BENCHMARK(BM_EvaluateFr2DeskInMemory)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
