// The IMU-rate output when an estimate is older than the samples it keeps (issue 23): such an
// estimate cannot be re-based and is skipped and counted; the output goes on from the previous
// one instead of integrating the missing samples in one step.
#include <gtest/gtest.h>

#include "imu/imu_test_utils.h"
#include "vinsm/core/time.h"
#include "vinsm/pipeline/vio_pipeline.h"

namespace vinsm {
namespace {

using testing::SmoothTrajectory;

constexpr std::int64_t kPeriodNs = 2'500'000;  // 400 Hz

backend::FrameEstimate EstimateAt(const SmoothTrajectory& traj, std::int64_t t_ns) {
  backend::FrameEstimate e;
  e.module = 0;
  e.stamp_ns = t_ns;
  e.t_ns = t_ns;
  e.state = traj.State(NsToSec(t_ns));
  return e;
}

TEST(ImuRateOutput, EstimateOlderThanTheKeptSamplesIsSkippedAndCounted) {
  const SmoothTrajectory traj;
  ImuRateOutput out(GravityW());
  const std::int64_t t0 = SecToNs(1.0);
  std::int64_t t = t0;
  const auto add = [&]() {
    const ImuState* s = out.Add(traj.Measure(t));
    t += kPeriodNs;
    return s;
  };
  // The first estimate is older than every kept sample: no output until a usable one.
  for (std::size_t i = 0; i < ImuRateOutput::kRecentSamples + 200; ++i) ASSERT_EQ(add(), nullptr);
  out.SetEstimate(EstimateAt(traj, t0 + 50 * kPeriodNs));
  EXPECT_EQ(add(), nullptr);
  EXPECT_EQ(out.counts().stale_estimates, 1u);
  EXPECT_EQ(out.counts().rebased, 0u);

  // An estimate 1.2 s behind the newest sample (inside the kept samples): re-based.
  const std::int64_t t_good = t - SecToNs(1.2) + 1'000'000;  // between two samples
  out.SetEstimate(EstimateAt(traj, t_good));
  const ImuState* s = add();
  ASSERT_NE(s, nullptr);
  EXPECT_EQ(out.counts().rebased, 1u);
  EXPECT_NEAR(out.counts().max_estimate_lag_s, NsToSec(t - kPeriodNs - t_good), 1e-9);
  EXPECT_LT((s->p - traj.Position(NsToSec(t - kPeriodNs))).norm(), 1e-3);

  // 8 s later a second stale estimate (12 s old, beyond the 5 s kept) with a wrong state: it
  // is skipped, the output keeps one state per sample, propagated from the good estimate.
  for (int i = 0; i < 3200; ++i) ASSERT_NE(add(), nullptr);
  backend::FrameEstimate stale = EstimateAt(traj, t - SecToNs(12.0));
  stale.state.p += Eigen::Vector3d(5.0, 0.0, 0.0);
  out.SetEstimate(stale);
  const ImuState* after = add();
  ASSERT_NE(after, nullptr);
  EXPECT_EQ(out.counts().stale_estimates, 2u);
  EXPECT_EQ(out.counts().rebased, 1u);
  // Exact IMU and an exact start: dead reckoning over ~9 s stays within centimetres (the
  // stale estimate integrated across its 7 s hole would be metres off, and 5 m by its state).
  EXPECT_LT((after->p - traj.Position(NsToSec(t - kPeriodNs))).norm(), 0.05);
}

}  // namespace
}  // namespace vinsm
