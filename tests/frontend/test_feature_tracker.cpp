#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "test_images.h"
#include "vinsm/frontend/feature_tracker.h"

namespace vinsm {
namespace {

constexpr int kW = 640;
constexpr int kH = 480;
constexpr double kF = 400.0;

// A view of `big` shifted by (dx, dy) pixels (sub-pixel, bilinear).
cv::Mat Shifted(const cv::Mat& big, double dx, double dy) {
  cv::Mat M = (cv::Mat_<double>(2, 3) << 1, 0, -dx - 40, 0, 1, -dy - 40);
  cv::Mat out;
  cv::warpAffine(big, out, M, cv::Size(kW, kH), cv::INTER_LINEAR, cv::BORDER_REFLECT);
  return out;
}

ModuleCalib Mono() {
  ModuleCalib m;
  m.id = "mono";
  m.type = ModuleType::kMono;
  m.cam0.model = "pinhole-radtan";
  m.cam0.width = kW;
  m.cam0.height = kH;
  m.cam0.fx = m.cam0.fy = kF;
  m.cam0.cx = 319.5;
  m.cam0.cy = 239.5;
  return m;
}

CameraFrame Frame(const cv::Mat& img, double t) {
  CameraFrame f;
  f.module = 0;
  f.t_ns = static_cast<std::int64_t>(std::llround(t * 1e9));
  f.image = img;
  return f;
}

TEST(FeatureTracker, TracksAKnownShiftWithVelocityAndRespectsBudget) {
  const cv::Mat big = testing::RandomTexture(kW + 80, kH + 80, 1);
  FeatureTracker tracker(0, Mono(), FrontendOptions{});
  FrameMeasurement first = tracker.Process(Frame(Shifted(big, 0, 0), 0.0), 150);
  EXPECT_EQ(first.tracked, 0);
  EXPECT_GE(first.detected, 140);
  EXPECT_LE(static_cast<int>(first.features.size()), 150);
  const double dx = 3.3, dy = -1.7, dt = 0.05;
  FrameMeasurement second = tracker.Process(Frame(Shifted(big, dx, dy), dt), 150);
  EXPECT_GE(second.tracked, 130);
  EXPECT_LE(static_cast<int>(second.features.size()), 150);
  // Image content moves by (-dx, -dy) when the view window shifts by (dx, dy): velocity errors
  // in pixels per frame, small for almost every track (bilinear resampling blurs a few).
  std::vector<double> err_px;
  for (const FeatureObservation& f : second.features) {
    if (f.track_length < 2) continue;
    const Eigen::Vector2d expected(-dx / kF / dt, -dy / kF / dt);
    err_px.push_back((f.velocity - expected).norm() * kF * dt);
  }
  ASSERT_EQ(static_cast<int>(err_px.size()), second.tracked);
  std::sort(err_px.begin(), err_px.end());
  EXPECT_LT(err_px[err_px.size() / 2], 0.05);
  EXPECT_LT(err_px[err_px.size() * 95 / 100], 0.3);
  // A smaller budget caps tracking (tfn_i <= fn_i) and detection.
  FrameMeasurement third = tracker.Process(Frame(Shifted(big, 2 * dx, 2 * dy), 2 * dt), 60);
  EXPECT_LE(static_cast<int>(third.features.size()), 60);
  EXPECT_EQ(third.tracked, 60);
  EXPECT_EQ(third.detected, 0);
}

TEST(FeatureTracker, IdsPersistAlongTracks) {
  const cv::Mat big = testing::RandomTexture(kW + 80, kH + 80, 2);
  FeatureTracker tracker(0, Mono(), FrontendOptions{});
  const FrameMeasurement a = tracker.Process(Frame(Shifted(big, 0, 0), 0.0), 100);
  const FrameMeasurement b = tracker.Process(Frame(Shifted(big, 1, 1), 0.05), 100);
  int same = 0;
  for (const auto& fb : b.features) {
    for (const auto& fa : a.features) {
      if (fa.id != fb.id) continue;
      ++same;
      EXPECT_NEAR(fb.uv.x(), fa.uv.x() - 1.0, 0.1);
      EXPECT_NEAR(fb.uv.y(), fa.uv.y() - 1.0, 0.1);
      EXPECT_EQ(fb.track_length, 2);
    }
  }
  EXPECT_EQ(same, b.tracked);
}

TEST(FeatureTracker, ProbeCountsSpareCornersWithoutKeepingThem) {
  const cv::Mat big = testing::RandomTexture(kW + 80, kH + 80, 3);
  FeatureTracker tracker(0, Mono(), FrontendOptions{});
  const FrameMeasurement m = tracker.Process(Frame(Shifted(big, 0, 0), 0.0), 50, 30);
  EXPECT_EQ(static_cast<int>(m.features.size()), 50);
  EXPECT_EQ(m.spare, 30);
  const cv::Mat black(kH, kW, CV_8U, cv::Scalar(5));
  const FrameMeasurement dark = tracker.Process(Frame(black, 0.05), 50, 30);
  EXPECT_EQ(dark.spare, 0);
}

TEST(FeatureTracker, CoveredLensGivesZeroAndRecovers) {
  const cv::Mat big = testing::RandomTexture(kW + 80, kH + 80, 4);
  FeatureTracker tracker(0, Mono(), FrontendOptions{});
  tracker.Process(Frame(Shifted(big, 0, 0), 0.0), 150);
  // Covered: near-uniform dark image with sensor noise.
  cv::Mat covered(kH, kW, CV_8U);
  cv::RNG rng(9);
  rng.fill(covered, cv::RNG::NORMAL, 6.0, 1.5);
  for (int k = 1; k <= 5; ++k) {
    const FrameMeasurement m = tracker.Process(Frame(covered, 0.05 * k), 150);
    EXPECT_EQ(m.tracked, 0) << "frame " << k;
    EXPECT_EQ(m.detected, 0) << "no corners in sensor noise";
  }
  // Empty image (camera sent nothing decodable): no crash, zero features.
  EXPECT_TRUE(tracker.Process(Frame(cv::Mat(), 0.30), 150).features.empty());
  tracker.Process(Frame(Shifted(big, 0, 0), 0.35), 150);
  const FrameMeasurement back = tracker.Process(Frame(Shifted(big, 0.5, 0), 0.40), 150);
  EXPECT_GE(back.tracked, 130);
}

TEST(FeatureTracker, StereoMatchesAFrontoParallelPlane) {
  // Rectified pair, baseline 0.1 m along x, plane at 4 m: disparity f b / z = 10 px.
  ModuleCalib m = Mono();
  m.type = ModuleType::kStereo;
  m.cam1 = m.cam0;
  m.T_imu_cam1 = m.T_imu_cam * Pose3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.1, 0, 0));
  const cv::Mat big = testing::RandomTexture(kW + 80, kH + 80, 5);
  FeatureTracker tracker(0, m, FrontendOptions{});
  CameraFrame f = Frame(Shifted(big, 0, 0), 0.0);
  f.image_right = Shifted(big, 10.0, 0.0);
  const FrameMeasurement out = tracker.Process(f, 150);
  EXPECT_GE(out.stereo_matched, 0.9 * out.features.size());
  for (const auto& obs : out.features) {
    if (!obs.has_right) continue;
    EXPECT_NEAR(obs.uv.x() - obs.uv_right.x(), 10.0, 0.1);
    EXPECT_NEAR(obs.uv.y(), obs.uv_right.y(), 0.1);
  }
  // Negative disparity (a point "behind" the baseline) is rejected.
  f.image_right = Shifted(big, -10.0, 0.0);
  FeatureTracker tracker2(0, m, FrontendOptions{});
  EXPECT_EQ(tracker2.Process(f, 150).stereo_matched, 0);
}

TEST(FeatureTracker, DepthLookupRejectsHolesEdgesAndRange) {
  ModuleCalib m = Mono();
  m.type = ModuleType::kRgbd;
  m.depth.scale = 0.001;
  m.depth.min_m = 0.3;
  m.depth.max_m = 5.0;
  const cv::Mat big = testing::RandomTexture(kW + 80, kH + 80, 6);
  CameraFrame f = Frame(Shifted(big, 0, 0), 0.0);
  f.depth = cv::Mat(kH, kW, CV_16U, cv::Scalar(2000));       // 2 m
  f.depth(cv::Rect(0, 0, kW / 4, kH)).setTo(0);              // hole on the left
  f.depth(cv::Rect(kW / 2, 0, kW / 4, kH)).setTo(3000);      // step edge at kW/2
  f.depth(cv::Rect(3 * kW / 4, 0, kW / 4, kH)).setTo(9000);  // beyond max range
  FeatureTracker tracker(0, m, FrontendOptions{});
  const FrameMeasurement out = tracker.Process(f, 200);
  EXPECT_GT(out.with_depth, 20);
  for (const auto& obs : out.features) {
    const double u = obs.uv.x();
    if (u < kW / 4 - 2 || u > 3 * kW / 4 - 2) {
      EXPECT_LE(obs.depth, 0.0) << "hole or out of range at u=" << u;
    }
    if (std::abs(u - kW / 2) < 1.5) {
      EXPECT_LE(obs.depth, 0.0) << "edge at u=" << u;
    }
    if (obs.depth > 0.0) {
      EXPECT_TRUE(std::abs(obs.depth - 2.0) < 1e-9 || std::abs(obs.depth - 3.0) < 1e-9);
    }
  }
}

}  // namespace
}  // namespace vinsm
