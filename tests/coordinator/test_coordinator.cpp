#include <cmath>
#include <numeric>

#include <gtest/gtest.h>

#include "vinsm/coordinator/coordinator.h"
#include "vinsm/core/time.h"

namespace vinsm {
namespace {

FrameMeasurement Frame(int module, double t, int tracked, int spare = 0) {
  FrameMeasurement m;
  m.module = module;
  m.t_ns = SecToNs(t);
  m.tracked = tracked;
  m.spare = spare;
  return m;
}

CoordinatorOptions Options() {
  CoordinatorOptions o;
  o.total_features = 300;
  o.min_features_per_camera = 30;
  o.exploration_features = 30;
  o.priority_k = 20.0;
  return o;
}

int Sum(const std::vector<int>& v) { return std::accumulate(v.begin(), v.end(), 0); }

TEST(Coordinator, AllocationFollowsTrackedFeaturesAndKeepsTotal) {
  CoordinatorOptions o = Options();
  o.exploration_features = 0;  // plain eq. 1 with a floor
  Coordinator c(o, {0.0, 0.0, 0.0});
  EXPECT_EQ(c.Budgets(), (std::vector<int>{100, 100, 100}));  // nothing seen: floors + even split
  c.OnFrame(Frame(0, 0.00, 100));
  c.OnFrame(Frame(1, 0.01, 50));
  c.OnFrame(Frame(2, 0.02, 150));
  // fn_i = tfn_i / sum * FN: 100/300*300, 50/300*300, 150/300*300
  EXPECT_EQ(c.Budgets(), (std::vector<int>{100, 50, 150}));
  // A camera that tracks almost nothing is held at the floor; the others share the rest.
  c.OnFrame(Frame(1, 0.06, 3));
  const auto& b = c.Budgets();
  EXPECT_EQ(b[1], 30);
  EXPECT_EQ(Sum(b), 300);
  EXPECT_NEAR(b[2] / static_cast<double>(b[0]), 1.5, 0.02);
}

TEST(Coordinator, RoundingAlwaysSumsToTotal) {
  CoordinatorOptions o = Options();
  o.total_features = 301;
  Coordinator c(o, {0.0, 0.0, 0.0, 0.0});
  for (int k = 0; k < 200; ++k) {
    c.OnFrame(Frame(k % 4, 0.01 * k, (k * 37) % 113, (k * 11) % 40));
    EXPECT_EQ(Sum(c.Budgets()), 301);
    for (int b : c.Budgets()) EXPECT_GE(b, 30);
  }
}

TEST(Coordinator, DeadCameraFallsBackToFloorAndNewCameraStartsAtFloor) {
  Coordinator c(Options(), {0.0, 0.0, 0.0});
  // Cameras 0 and 1 run at 20 Hz; camera 2 has never been seen.
  for (int k = 0; k < 20; ++k) {
    c.OnFrame(Frame(0, 0.05 * k, c.Budget(0)));
    c.OnFrame(Frame(1, 0.05 * k + 0.02, c.Budget(1)));
  }
  EXPECT_EQ(c.Budget(2), 30);
  EXPECT_EQ(c.Budget(0) + c.Budget(1), 270);
  // Camera 1 dies: after the silence limit (1 s) it is back to the floor.
  for (int k = 20; k < 60; ++k) c.OnFrame(Frame(0, 0.05 * k, c.Budget(0), 30));
  EXPECT_EQ(c.Budget(1), 30);
  EXPECT_EQ(c.Budget(0), 240);
  // Camera 2 appears mid-run: it starts with the floor and grows as it tracks.
  int prev = c.Budget(2);
  for (int k = 60; k < 100; ++k) {
    c.OnFrame(Frame(0, 0.05 * k, c.Budget(0), 30));
    c.OnFrame(Frame(2, 0.05 * k + 0.025, c.Budget(2), 30));
  }
  EXPECT_GT(c.Budget(2), prev + 60);
  EXPECT_NEAR(c.Budget(0), c.Budget(2), 15);
}

TEST(Coordinator, ExplorationLetsARecoveredCameraRegainItsShare) {
  // Eq. 1 alone: a camera that was starved stays starved because it never tracks more than its
  // budget. With the exploration term it regains an even share within about a second.
  for (int explore : {0, 30}) {
    CoordinatorOptions o = Options();
    o.exploration_features = explore;
    Coordinator c(o, {0.0, 0.0, 0.0});
    double t = 0.0;
    for (int k = 0; k < 40; ++k, t += 0.05) {  // camera 0 faces a black wall
      c.OnFrame(Frame(0, t, 0, 0));
      c.OnFrame(Frame(1, t + 0.01, c.Budget(1), 30));
      c.OnFrame(Frame(2, t + 0.02, c.Budget(2), 30));
    }
    EXPECT_EQ(c.Budget(0), 30);
    for (int k = 0; k < 20; ++k, t += 0.05) {  // 1 s of rich view: every camera saturated
      c.OnFrame(Frame(0, t, c.Budget(0), 30));
      c.OnFrame(Frame(1, t + 0.01, c.Budget(1), 30));
      c.OnFrame(Frame(2, t + 0.02, c.Budget(2), 30));
    }
    if (explore == 0) {
      EXPECT_LE(c.Budget(0), 31) << "eq. 1 alone cannot recover (documented)";
    } else {
      EXPECT_GE(c.Budget(0), 85) << "exploration: share regained within a second";
    }
  }
}

TEST(Coordinator, AllocationOffSplitsEvenly) {
  CoordinatorOptions o = Options();
  o.allocation_enabled = false;
  Coordinator c(o, {0.0, 0.0});
  c.OnFrame(Frame(0, 0.0, 200));
  c.OnFrame(Frame(1, 0.01, 0));
  EXPECT_EQ(c.Budgets(), (std::vector<int>{150, 150}));
  EXPECT_EQ(c.ProbeCount(), 0);
}

TEST(Coordinator, DominatedFrameIsDroppedAndRecoveredCameraIsReadmitted) {
  Coordinator c(Options(), {0.0, 0.0});
  double t = 0.0;
  for (int k = 0; k < 10; ++k, t += 0.05) {
    EXPECT_NE(c.OnFrame(Frame(0, t, 200)).action, FrameAction::kDrop);
    const auto d = c.OnFrame(Frame(1, t + 0.025, 60));
    if (k > 0) {
      EXPECT_EQ(d.action, FrameAction::kInsert) << "same rate: not dominated";
    }
  }
  // Camera 1 unplugged for 2 s.
  for (int k = 0; k < 40; ++k, t += 0.05) c.OnFrame(Frame(0, t, 200));
  const FrameDecision first = c.OnFrame(Frame(1, t + 0.025, 0));
  EXPECT_EQ(first.action, FrameAction::kDrop);
  EXPECT_EQ(first.reason, "dominated");
  EXPECT_EQ(first.dominated_by, 0);
  EXPECT_LT(first.p_t, 1e-10);
  c.OnFrame(Frame(0, t + 0.05, 200));
  const FrameDecision second = c.OnFrame(Frame(1, t + 0.075, 20));
  EXPECT_EQ(second.action, FrameAction::kInsert) << "regular again: readmitted";
  EXPECT_NEAR(second.p_t, std::exp(-20.0 * 0.05), 1e-6);
}

TEST(Coordinator, JitterAloneDoesNotDecide) {
  Coordinator c(Options(), {0.0, 0.0});
  const double jitter[] = {0.002, -0.003, 0.001, 0.004, -0.002};
  int dropped = 0;
  for (int k = 0; k < 50; ++k) {
    c.OnFrame(Frame(0, 0.05 * k, 200));
    const auto d = c.OnFrame(Frame(1, 0.05 * k + 0.02 + jitter[k % 5], 50));
    if (k > 1 && d.action == FrameAction::kDrop) ++dropped;
  }
  EXPECT_EQ(dropped, 0);
}

TEST(Coordinator, StarvedCameraIsForwardedAtLeastEveryStarvationPeriod) {
  CoordinatorOptions o = Options();
  o.max_starvation_s = 0.5;
  Coordinator c(o, {0.0, 0.0});
  int forwarded = 0;
  for (int k = 0; k < 100; ++k) {  // camera 0 at 20 Hz rich, camera 1 at 10 Hz poor, 5 s
    c.OnFrame(Frame(0, 0.05 * k, 250));
    if (k % 2 == 1) {
      if (c.OnFrame(Frame(1, 0.05 * k + 0.01, 30)).action != FrameAction::kDrop) ++forwarded;
    }
  }
  EXPECT_GE(forwarded, 8);   // ~ every 0.5-0.6 s over 5 s
  EXPECT_LE(forwarded, 12);  // but not every frame: it is dominated
}

TEST(Coordinator, PriorityOffForwardsEverything) {
  CoordinatorOptions o = Options();
  o.priority_enabled = false;
  Coordinator c(o, {0.0, 0.0});
  for (int k = 0; k < 40; ++k) {
    c.OnFrame(Frame(0, 0.05 * k, 250));
    if (k % 2 == 1) {
      EXPECT_NE(c.OnFrame(Frame(1, 0.05 * k + 0.01, 30)).action, FrameAction::kDrop);
    }
  }
}

TEST(Coordinator, InPhaseCamerasBothContributeByAttaching) {
  Coordinator c(Options(), {0.0, 0.0});
  int inserted[2] = {0, 0};
  int attached[2] = {0, 0};
  for (int k = 0; k < 40; ++k) {  // two cameras 1 ms apart for 2 s
    for (int cam = 0; cam < 2; ++cam) {
      const auto d = c.OnFrame(Frame(cam, 0.05 * k + 0.001 * cam, 150));
      if (d.action == FrameAction::kInsert) ++inserted[cam];
      if (d.action == FrameAction::kAttach) {
        ++attached[cam];
        EXPECT_NEAR(d.attach_to_t, 0.05 * k, 1e-9);
      }
    }
  }
  EXPECT_EQ(inserted[0], 40);
  EXPECT_EQ(attached[1], 40);
}

TEST(Coordinator, TimeOffsetShiftsFrameTimeAndWindowDropsOldFrames) {
  Coordinator c(Options(), {0.0, 0.010});
  c.OnFrame(Frame(0, 1.000, 100));
  // Camera 1's stamp 0.992 + t_d 0.010 = 1.002: near-simultaneous with camera 0's 1.000.
  EXPECT_EQ(c.OnFrame(Frame(1, 0.992, 100)).action, FrameAction::kAttach);
  c.SetWindowSpan(2.0, 3.0);
  const auto d = c.OnFrame(Frame(0, 1.5, 100));
  EXPECT_EQ(d.action, FrameAction::kDrop);
  EXPECT_EQ(d.reason, "older_than_window");
}

}  // namespace
}  // namespace vinsm
