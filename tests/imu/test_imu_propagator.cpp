#include "vinsm/imu/imu_propagator.h"

#include <gtest/gtest.h>

#include "imu_test_utils.h"
#include "vinsm/core/geometry.h"
#include "vinsm/core/time.h"
#include "vinsm/imu/preintegration.h"

namespace vinsm {
namespace {

using testing::SmoothTrajectory;

TEST(ImuPropagator, TracksGroundTruthAndAgreesWithPreintegration) {
  const SmoothTrajectory traj;
  const Eigen::Vector3d ba(0.1, -0.2, 0.05);
  const Eigen::Vector3d bg(0.01, -0.01, 0.02);
  const std::int64_t t0 = SecToNs(1.0);
  const std::int64_t t1 = SecToNs(1.5);
  const auto samples = traj.Samples(t0, t1, SecToNs(0.005), ba, bg);
  ImuPropagator prop;
  prop.Reset(traj.State(1.0, ba, bg), samples.front());
  for (const auto& s : samples) prop.Propagate(s);
  EXPECT_EQ(prop.TimeNs(), t1);
  const ImuState& end = prop.State();
  EXPECT_LT((end.p - traj.Position(1.5)).norm(), 1e-3);
  EXPECT_LT((end.v - traj.Velocity(1.5)).norm(), 2e-3);
  EXPECT_LT(LogSO3(end.q.conjugate() * traj.Rotation(1.5)).norm(), 1e-2 * testing::kPi / 180.0);
  EXPECT_EQ((end.ba - ba).norm(), 0.0);

  // Same midpoint rule: identical to predicting with the preintegrated deltas.
  const Preintegration pre = Preintegration::FromSamples(samples, t0, t1, ba, bg, ImuNoise{});
  const ImuState pred = pre.Predict(traj.State(1.0, ba, bg));
  EXPECT_LT((end.p - pred.p).norm(), 1e-10);
  EXPECT_LT((end.v - pred.v).norm(), 1e-10);
  EXPECT_LT(LogSO3(end.q.conjugate() * pred.q).norm(), 1e-10);

  // A stale sample does not move the state.
  const ImuState before = prop.State();
  prop.Propagate(samples[3]);
  EXPECT_EQ((prop.State().p - before.p).norm(), 0.0);
}

// Rebase interpolates the measurement at the state time between two kept samples; a state
// time before the first kept sample has no left neighbour (the samples after it are gone), so
// Rebase refuses it instead of integrating the hole in one step.
TEST(ImuPropagator, RebaseRefusesAStateOlderThanTheFirstSample) {
  const SmoothTrajectory traj;
  const auto samples = traj.Samples(SecToNs(2.0), SecToNs(4.0), SecToNs(0.0025));
  ImuPropagator prop;
  const double t_state = 2.5013;  // between two samples
  ASSERT_TRUE(prop.Rebase(traj.State(t_state), SecToNs(t_state), samples));
  EXPECT_EQ(prop.TimeNs(), samples.back().t_ns);
  EXPECT_LT((prop.State().p - traj.Position(4.0)).norm(), 1e-3);

  const ImuState before = prop.State();
  EXPECT_FALSE(prop.Rebase(traj.State(1.0), SecToNs(1.0), samples));  // before the first
  EXPECT_FALSE(prop.Rebase(traj.State(4.5), SecToNs(4.5), samples));  // after the last
  EXPECT_EQ((prop.State().p - before.p).norm(), 0.0);
  EXPECT_EQ(prop.TimeNs(), samples.back().t_ns);
  // A state exactly at the first sample needs no interpolation.
  ASSERT_TRUE(prop.Rebase(traj.State(2.0), SecToNs(2.0), samples));
  EXPECT_LT((prop.State().p - traj.Position(4.0)).norm(), 1e-3);
}

}  // namespace
}  // namespace vinsm
