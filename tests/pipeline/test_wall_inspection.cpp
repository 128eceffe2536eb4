// The coordinator on the simulator's wall_inspection preset: while the front camera faces the
// black wall its budget drops to the floor and the textured cameras' grow; the total stays FN;
// after the wall the front camera regains its share within about a second.
#include <cstdlib>
#include <numeric>

#include <gtest/gtest.h>

#include "test_data.h"
#include "vinsm/config/estimator_config.h"
#include "vinsm/config/rig_config.h"
#include "vinsm/io/asl.h"
#include "vinsm/pipeline/frontend_stage.h"

namespace vinsm {
namespace {

TEST(WallInspection, AllocationFollowsTheViewAndRecovers) {
  const std::string dir = testing::MakeTempDir("wall_inspection");
  const std::string cmd = std::string(VINSM_BINARY_DIR) + "/bin/vinsm sim --scenario " +
                          "wall_inspection --duration 14 --overwrite --out " + dir + " > /dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  const RigConfig rig = ResolveRigForDataset(dir, "");
  const EstimatorConfig config = LoadEstimatorConfig(dir + "/estimator.yaml");
  const int front = rig.ModuleIndex("front");
  ASSERT_GE(front, 0);
  ASSERT_EQ(rig.modules.size(), 3u);
  const int fn = config.coordinator.total_features;
  const int floor = config.coordinator.min_features_per_camera;

  auto source = OpenAslDataset(dir, rig);
  SequentialFrontend frontend(rig, config);
  double t0 = -1.0;
  int wall_frames = 0, recovered_frames = 0;
  int min_front_after = fn;
  while (auto m = source->Next()) {
    auto* frame = std::get_if<CameraFrame>(&*m);
    if (!frame) continue;
    const TrackedFrame tf = frontend.Process(*frame);
    const double t = frame->t_ns * 1e-9;
    if (t0 < 0) t0 = t;
    const double rel = t - t0;
    EXPECT_EQ(std::accumulate(tf.budgets.begin(), tf.budgets.end(), 0), fn);
    // The preset faces the wall from about 3 s to 11 s (docs/SIMULATOR.md).
    if (rel > 4.0 && rel < 10.0) {
      ++wall_frames;
      EXPECT_EQ(tf.budgets[front], floor) << "t=" << rel;
    }
    if (rel > 12.5) {
      ++recovered_frames;
      min_front_after = std::min(min_front_after, tf.budgets[front]);
    }
  }
  EXPECT_GT(wall_frames, 100);
  EXPECT_GT(recovered_frames, 40);
  EXPECT_GE(min_front_after, 70) << "front camera regains its share after the wall";
}

}  // namespace
}  // namespace vinsm
