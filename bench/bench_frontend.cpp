// Front-end cost per 640x480 frame (detect + track + reject), mono and stereo, 150 features.
// Images: a multi-scale random texture viewed through a window moving ~2 px per frame.
#include <string>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "test_images.h"
#include "vinsm/core/memory.h"
#include "vinsm/frontend/feature_tracker.h"

namespace {

constexpr int kW = 640;
constexpr int kH = 480;

vinsm::ModuleCalib Calib(bool stereo) {
  vinsm::ModuleCalib m;
  m.id = stereo ? "stereo" : "mono";
  m.type = stereo ? vinsm::ModuleType::kStereo : vinsm::ModuleType::kMono;
  m.cam0.model = "pinhole-radtan";
  m.cam0.width = kW;
  m.cam0.height = kH;
  m.cam0.fx = m.cam0.fy = 400.0;
  m.cam0.cx = 319.5;
  m.cam0.cy = 239.5;
  m.cam0.distortion = {-0.28, 0.07, 2e-4, 2e-5};
  if (stereo) {
    m.cam1 = m.cam0;
    m.T_imu_cam1 = vinsm::Pose3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.11, 0, 0));
  }
  return m;
}

void BM_FrontendFrame(benchmark::State& state) {
  const bool stereo = state.range(0) != 0;
  cv::setNumThreads(1);
  const cv::Mat big = vinsm::testing::RandomTexture(kW + 400, kH + 100, 7);
  // Pre-cut a loop of frames so the benchmark times the front end, not the warps.
  std::vector<cv::Mat> left, right;
  for (int k = 0; k < 64; ++k) {
    const int x = k < 32 ? 2 * k : 2 * (64 - k);
    left.push_back(big(cv::Rect(50 + x, 50, kW, kH)).clone());
    right.push_back(big(cv::Rect(50 + x + 12, 50, kW, kH)).clone());
  }
  vinsm::FeatureTracker tracker(0, Calib(stereo), vinsm::FrontendOptions{});
  std::int64_t t_ns = 0;
  std::size_t k = 0;
  double tracked = 0;
  for (auto _ : state) {
    vinsm::CameraFrame f;
    f.module = 0;
    f.t_ns = t_ns += 50'000'000;
    f.image = left[k % left.size()];
    if (stereo) f.image_right = right[k % right.size()];
    ++k;
    const vinsm::FrameMeasurement m = tracker.Process(f, 150);
    tracked += m.tracked;
    benchmark::DoNotOptimize(m.features.data());
  }
  state.counters["tracked"] = benchmark::Counter(tracked, benchmark::Counter::kAvgIterations);
}
BENCHMARK(BM_FrontendFrame)->Arg(0)->Arg(1)->ArgNames({"stereo"})->Unit(benchmark::kMillisecond);

}  // namespace

// Measured both ways: glibc's default allocator (faults large buffers in every frame) and the
// tuning the vinsm executables apply at start-up.
int main(int argc, char** argv) {
  bool default_allocator = false;
  for (int i = 1; i < argc; ++i) {
    if (std::string(argv[i]) == "--default-allocator") default_allocator = true;
  }
  if (!default_allocator) vinsm::TuneAllocatorForLargeBuffers();
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
