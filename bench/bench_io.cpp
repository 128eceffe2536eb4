// Reader throughput on the real EuRoC clip (skips when ../shared is absent).

#include <filesystem>
#include <string>

#include <benchmark/benchmark.h>

#include "vinsm/io/asl.h"

namespace {

std::string EurocMicro() {
  const std::filesystem::path p =
      std::filesystem::path(VINSM_SOURCE_DIR) / ".." / "shared" / "data" / "euroc_micro";
  return std::filesystem::is_directory(p) ? p.string() : "";
}

void BM_ReadAslImu(benchmark::State& state) {
  const std::string dir = EurocMicro();
  if (dir.empty()) {
    state.SkipWithError("../shared/data/euroc_micro not found");
    return;
  }
  const std::string csv = dir + "/mav0/imu0/data.csv";
  std::size_t rows = 0;
  for (auto _ : state) {
    vinsm::Diagnostics diag;
    const auto samples = vinsm::ReadAslImu(csv, &diag);
    rows = samples.size();
    benchmark::DoNotOptimize(samples.data());
  }
  state.counters["rows"] = static_cast<double>(rows);
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * rows));
}
BENCHMARK(BM_ReadAslImu)->Unit(benchmark::kMillisecond);

// Open + stream the whole stereo clip; Arg(1) decodes the PNGs, Arg(0) only lists them.
void BM_StreamEurocMicro(benchmark::State& state) {
  const std::string dir = EurocMicro();
  if (dir.empty()) {
    state.SkipWithError("../shared/data/euroc_micro not found");
    return;
  }
  vinsm::RigConfig rig;
  vinsm::ModuleCalib m;
  m.id = "cam0";
  m.type = vinsm::ModuleType::kStereo;
  m.folder = "cam0";
  m.folder_right = "cam1";
  rig.modules = {m};
  vinsm::AslReaderOptions options;
  options.load_images = state.range(0) != 0;
  std::size_t items = 0;
  for (auto _ : state) {
    auto source = vinsm::OpenAslDataset(dir, rig, options);
    items = 0;
    while (auto item = source->Next()) ++items;
  }
  state.counters["items"] = static_cast<double>(items);
}
BENCHMARK(BM_StreamEurocMicro)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
