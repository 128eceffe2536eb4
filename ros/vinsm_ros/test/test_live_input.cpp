// The node's input stage without ROS: stamp order as the dataset readers give it, stereo and
// depth pairing, late and duplicate messages.
#include <algorithm>
#include <random>
#include <variant>

#include <gtest/gtest.h>

#include "live_input.h"

namespace vinsm::ros_node {
namespace {

constexpr std::int64_t kMs = 1'000'000;

RigConfig MixedRig() {
  RigConfig rig;
  for (auto [id, type] : {std::pair{"mono", ModuleType::kMono},
                          {"stereo", ModuleType::kStereo},
                          {"rgbd", ModuleType::kRgbd}}) {
    ModuleCalib m;
    m.id = id;
    m.type = type;
    rig.modules.push_back(m);
  }
  return rig;
}

ImuSample Imu(std::int64_t t_ns) {
  ImuSample s;
  s.t_ns = t_ns;
  return s;
}

cv::Mat Image(int value) { return cv::Mat(2, 2, CV_8UC1, cv::Scalar(value)); }

// (stamp, module or -1 for IMU) of every released item.
std::vector<std::pair<std::int64_t, int>> Keys(const std::vector<Measurement>& out) {
  std::vector<std::pair<std::int64_t, int>> keys;
  for (const Measurement& m : out) {
    const auto* f = std::get_if<CameraFrame>(&m);
    keys.emplace_back(MeasurementTime(m), f ? f->module : -1);
  }
  return keys;
}

TEST(LiveInput, ReleasesInDatasetOrderWhateverTheArrivalOrder) {
  const RigConfig rig = MixedRig();
  LiveInputOptions options;
  options.reorder_delay_s = 0.05;
  LiveInput input(rig, options);
  // Mono frames every 10 ms arriving up to 30 ms late and shuffled, IMU every 5 ms on time.
  std::mt19937 rng(7);
  std::vector<std::int64_t> pending;
  std::vector<Measurement> out;
  for (std::int64_t t = 0; t <= 400 * kMs; t += 5 * kMs) {
    input.AddImu(Imu(t));
    if (t % (10 * kMs) == 0) pending.push_back(t);
    std::shuffle(pending.begin(), pending.end(), rng);
    std::vector<std::int64_t> waiting;
    for (std::int64_t t_frame : pending) {
      if (t_frame <= t - 30 * kMs || rng() % 2 == 0) {
        input.AddImage(0, ImageRole::kImage, t_frame, Image(1));
      } else {
        waiting.push_back(t_frame);
      }
    }
    pending = waiting;
    input.Release(false, &out);
  }
  for (std::int64_t t : pending) input.AddImage(0, ImageRole::kImage, t, Image(1));
  input.Release(true, &out);
  const auto keys = Keys(out);
  ASSERT_EQ(keys.size(), 81u + 41u);
  for (std::size_t i = 1; i < keys.size(); ++i) {
    // Non-decreasing stamps, IMU (-1) first at equal stamps.
    EXPECT_LT(keys[i - 1], keys[i]) << i;
  }
  EXPECT_EQ(input.diagnostics().Total(), 0u);
}

TEST(LiveInput, HoldsBackWhatTheImuHasNotPassedByTheDelay) {
  LiveInputOptions options;
  options.reorder_delay_s = 0.05;
  LiveInput input(MixedRig(), options);
  input.AddImage(0, ImageRole::kImage, 100 * kMs, Image(1));
  std::vector<Measurement> out;
  input.AddImu(Imu(140 * kMs));
  input.Release(false, &out);
  EXPECT_TRUE(out.empty());  // 140 - 50 < 100
  input.AddImu(Imu(150 * kMs));
  input.Release(false, &out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(MeasurementTime(out[0]), 100 * kMs);
  input.Release(true, &out);
  EXPECT_EQ(out.size(), 3u);
}

TEST(LiveInput, PairsStereoAndDepthHalvesInEitherOrder) {
  LiveInputOptions options;
  options.stereo_tolerance_s = 0.001;
  options.depth_tolerance_s = 0.02;
  LiveInput input(MixedRig(), options);
  input.AddImage(1, ImageRole::kRight, 100 * kMs, Image(2));  // right before left
  input.AddImage(1, ImageRole::kImage, 100 * kMs, Image(1));
  input.AddImage(2, ImageRole::kDepth, 208 * kMs, Image(3));  // depth 8 ms after colour
  input.AddImage(2, ImageRole::kDepth, 230 * kMs, Image(4));  // 30 ms: out of tolerance
  input.AddImage(2, ImageRole::kImage, 200 * kMs, Image(5));
  std::vector<Measurement> out;
  input.Release(true, &out);
  ASSERT_EQ(out.size(), 2u);
  const auto& stereo = std::get<CameraFrame>(out[0]);
  EXPECT_EQ(stereo.module, 1);
  EXPECT_EQ(stereo.t_ns, 100 * kMs);
  EXPECT_EQ(stereo.image.at<std::uint8_t>(0, 0), 1);
  EXPECT_EQ(stereo.image_right.at<std::uint8_t>(0, 0), 2);
  const auto& rgbd = std::get<CameraFrame>(out[1]);
  EXPECT_EQ(rgbd.t_ns, 200 * kMs);  // the colour image's stamp
  EXPECT_EQ(rgbd.image.at<std::uint8_t>(0, 0), 5);
  EXPECT_EQ(rgbd.depth.at<std::uint8_t>(0, 0), 3);
  // The unpaired depth image expires after the pairing timeout, with a warning.
  input.AddImu(Imu(230 * kMs + 1'000 * kMs + 1));
  EXPECT_EQ(input.diagnostics().Count("unmatched_depth"), 1u);
  // A stereo left image 2 ms from its right one is not its partner.
  input.AddImage(1, ImageRole::kImage, 1300 * kMs, Image(1));
  input.AddImage(1, ImageRole::kRight, 1302 * kMs, Image(2));
  input.AddImu(Imu(2400 * kMs));
  EXPECT_EQ(input.diagnostics().Count("unmatched_stereo"), 2u);
}

TEST(LiveInput, SkipsLateFramesDuplicatesAndOldImuWithWarnings) {
  LiveInputOptions options;
  options.reorder_delay_s = 0.01;
  LiveInput input(MixedRig(), options);
  std::vector<Measurement> out;
  input.AddImu(Imu(100 * kMs));
  input.AddImu(Imu(100 * kMs));  // not after the previous sample
  input.AddImu(Imu(90 * kMs));
  EXPECT_EQ(input.diagnostics().Count("non_monotonic_time"), 2u);
  input.AddImage(0, ImageRole::kImage, 50 * kMs, Image(1));
  input.AddImage(0, ImageRole::kImage, 50 * kMs, Image(1));
  EXPECT_EQ(input.diagnostics().Count("duplicate_stamp"), 1u);
  input.Release(false, &out);
  EXPECT_EQ(Keys(out), (std::vector<std::pair<std::int64_t, int>>{{50 * kMs, 0}}));
  input.AddImu(Imu(200 * kMs));
  input.Release(false, &out);
  input.AddImage(0, ImageRole::kImage, 60 * kMs, Image(1));  // the stream is past 100 ms
  EXPECT_EQ(input.diagnostics().Count("late_frame"), 1u);
  input.Release(true, &out);
  EXPECT_EQ(out.size(), 3u);
  // Reset forgets the clock: older data is accepted again (a bag played from the start).
  input.Reset();
  input.AddImu(Imu(10 * kMs));
  input.AddImage(0, ImageRole::kImage, 5 * kMs, Image(1));
  input.Release(true, &out);
  EXPECT_EQ(out.size(), 5u);
  EXPECT_EQ(input.diagnostics().Count("late_frame"), 1u);
}

// The buffers are bounded: images without IMU (a dead IMU topic) and IMU the release thread
// does not take keep at most max_buffered_* items; the oldest go, each counted.
TEST(LiveInput, BuffersAreBoundedAndDropTheOldestWithCounts) {
  const RigConfig rig = MixedRig();
  LiveInputOptions options;
  options.max_buffered_frames = 5;
  options.max_buffered_imu = 8;
  LiveInput input(rig, options);
  for (int k = 0; k < 12; ++k) {
    input.AddImage(0, ImageRole::kImage, (100 + k) * kMs, Image(k));
    input.AddImage(1, ImageRole::kImage, (100 + k) * kMs, Image(k));  // stereo left, no right
  }
  EXPECT_EQ(input.buffered_frames(), 5u);
  EXPECT_EQ(input.max_frames_held(), 6u);
  EXPECT_EQ(input.diagnostics().Count("overload_frame"), 7u);
  EXPECT_EQ(input.diagnostics().Count("unmatched_stereo"), 7u);
  for (int k = 0; k < 20; ++k) input.AddImu(Imu(k * kMs));
  EXPECT_EQ(input.diagnostics().Count("overload_imu"), 12u);
  EXPECT_EQ(input.max_imu_held(), 9u);
  // What is left is the newest: IMU 12..19 ms, then the mono frames 107..111 ms on flush.
  std::vector<Measurement> out;
  input.Release(true, &out);
  const auto keys = Keys(out);
  ASSERT_EQ(keys.size(), 13u);
  EXPECT_EQ(keys.front(), std::make_pair(12 * kMs, -1));
  EXPECT_EQ(keys[8], std::make_pair(107 * kMs, 0));
  EXPECT_EQ(keys.back(), std::make_pair(111 * kMs, 0));
}

}  // namespace
}  // namespace vinsm::ros_node
