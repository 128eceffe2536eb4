// The concurrent front end: one worker per module, bounded queues, every frame accounted for.
#include <atomic>
#include <chrono>
#include <mutex>
#include <thread>

#include <gtest/gtest.h>

#include "test_images.h"
#include "vinsm/pipeline/frontend_stage.h"

namespace vinsm {
namespace {

ModuleCalib Mono(const std::string& id) {
  ModuleCalib m;
  m.id = id;
  m.folder = id;
  m.cam0.width = 320;
  m.cam0.height = 240;
  m.cam0.fx = m.cam0.fy = 250.0;
  m.cam0.cx = 159.5;
  m.cam0.cy = 119.5;
  return m;
}

TEST(ParallelFrontend, EveryFrameIsProcessedOrCountedAsDropped) {
  RigConfig rig;
  rig.modules = {Mono("a"), Mono("b")};
  EstimatorConfig config;
  config.coordinator.total_features = 200;
  const cv::Mat big = testing::RandomTexture(480, 300, 11);
  std::mutex mutex;
  std::vector<int> processed(2, 0);
  std::vector<int> budget_sums_ok(2, 0);
  constexpr int kFrames = 40;
  std::vector<std::size_t> dropped;
  {
    ParallelFrontend frontend(
        rig, config,
        [&](TrackedFrame&& tf) {
          std::lock_guard<std::mutex> lock(mutex);
          ++processed[tf.measurement.module];
          int sum = 0;
          for (int b : tf.budgets) sum += b;
          if (sum == config.coordinator.total_features) ++budget_sums_ok[tf.measurement.module];
        },
        /*queue_capacity=*/2);
    for (int k = 0; k < kFrames; ++k) {
      for (int m = 0; m < 2; ++m) {
        CameraFrame f;
        f.module = m;
        f.t_ns = 50'000'000LL * k + 20'000'000LL * m;
        f.image = big(cv::Rect(20 + k, 20 + m * 10, 320, 240)).clone();
        frontend.Submit(std::move(f));
      }
    }
    frontend.Finish();
    dropped = frontend.DroppedForOverload();
  }
  for (int m = 0; m < 2; ++m) {
    EXPECT_EQ(processed[m] + static_cast<int>(dropped[m]), kFrames) << "module " << m;
    EXPECT_GT(processed[m], 0);
    EXPECT_EQ(budget_sums_ok[m], processed[m]);
  }
}

TEST(ParallelFrontend, FinishWithNothingSubmittedReturns) {
  RigConfig rig;
  rig.modules = {Mono("a")};
  ParallelFrontend frontend(rig, EstimatorConfig{}, [](TrackedFrame&&) {});
  frontend.Finish();
  frontend.Finish();  // idempotent
  SUCCEED();
}

}  // namespace
}  // namespace vinsm
