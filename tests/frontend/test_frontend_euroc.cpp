// Front end on the real EuRoC images of ../shared/data/euroc_micro (vehicle at rest).
#include <algorithm>
#include <cmath>
#include <map>

#include <gtest/gtest.h>

#include "test_data.h"
#include "vinsm/config/rig_config.h"
#include "vinsm/io/asl.h"
#include "vinsm/pipeline/frontend_stage.h"

namespace vinsm {
namespace {

struct EurocRun {
  std::vector<TrackedFrame> frames;
  RigConfig rig;
  StereoMatchStats stereo;
};

EurocRun RunMicro(const std::string& data, const EstimatorConfig& config) {
  EurocRun run;
  run.rig = ResolveRigForDataset(data + "/euroc_micro", "");
  auto source = OpenAslDataset(data + "/euroc_micro", run.rig);
  SequentialFrontend frontend(run.rig, config);
  while (auto m = source->Next()) {
    if (auto* f = std::get_if<CameraFrame>(&*m)) run.frames.push_back(frontend.Process(*f));
  }
  run.stereo = frontend.tracker(0).stereo_stats();
  return run;
}

EstimatorConfig MicroConfig() {
  EstimatorConfig config;
  config.coordinator.total_features = 150;
  config.frontend.clahe = true;  // as VINS-Fusion's EuRoC settings: low-contrast walls
  return config;
}

TEST(FrontendEuroc, TracksStereoMatchesAndDoesNotDriftAtRest) {
  VINSM_REQUIRE_SHARED_DATA(data);
  const EurocRun run = RunMicro(data, MicroConfig());
  ASSERT_EQ(run.rig.modules.size(), 1u);
  ASSERT_EQ(run.rig.modules[0].type, ModuleType::kStereo);
  ASSERT_GE(run.frames.size(), 90u);

  const ModuleCalib& m = run.rig.modules[0];
  const Pose3 T_c0_c1 = m.T_imu_cam.Inverse() * *m.T_imu_cam1;
  const Eigen::Matrix3d E = Skew(T_c0_c1.p) * T_c0_c1.R();
  const double f = 0.5 * (m.cam0.fx + m.cam0.fy);

  int min_tracked = 1000;
  double matched = 0, features = 0, epi_ok = 0, epi_sum = 0;
  double drift_sum = 0;
  std::vector<double> drifts;
  int drift_n = 0;
  std::map<std::int64_t, Eigen::Vector2d> prev;
  // Net displacement of each track from its first observation: jitter averages out, a drifting
  // tracker (or a moving vehicle) does not.
  std::map<std::int64_t, std::pair<Eigen::Vector2d, int>> first_seen;
  std::map<std::int64_t, std::pair<Eigen::Vector2d, int>> last_seen;
  for (std::size_t k = 0; k < run.frames.size(); ++k) {
    const FrameMeasurement& fm = run.frames[k].measurement;
    if (k > 0) min_tracked = std::min(min_tracked, fm.tracked);
    std::map<std::int64_t, Eigen::Vector2d> cur;
    for (const FeatureObservation& o : fm.features) {
      cur[o.id] = o.uv;
      first_seen.emplace(o.id, std::make_pair(o.uv, static_cast<int>(k)));
      last_seen[o.id] = std::make_pair(o.uv, static_cast<int>(k));
      auto it = prev.find(o.id);
      if (it != prev.end()) {
        drift_sum += (o.uv - it->second).norm();
        drifts.push_back((o.uv - it->second).norm());
        ++drift_n;
      }
      ++features;
      if (!o.has_right) continue;
      ++matched;
      const Eigen::Vector3d line = E * o.xy_right.homogeneous();
      const double err = f * std::abs(o.xy.homogeneous().dot(line)) / line.head<2>().norm();
      epi_sum += err;
      if (err < 1.0) ++epi_ok;
    }
    prev = std::move(cur);
  }
  const double drift = drift_sum / std::max(1, drift_n);
  std::sort(drifts.begin(), drifts.end());
  std::vector<double> net;
  for (const auto& [id, first] : first_seen) {
    const auto& last = last_seen.at(id);
    const int frames = last.second - first.second;
    if (frames >= 10) net.push_back((last.first - first.first).norm() / frames);
  }
  std::sort(net.begin(), net.end());
  const double net_median = net.empty() ? 0.0 : net[net.size() / 2];
  const double drift_median = drifts.empty() ? 0.0 : drifts[drifts.size() / 2];
  const double drift_p90 = drifts.empty() ? 0.0 : drifts[drifts.size() * 9 / 10];
  RecordProperty("min_tracked", min_tracked);
  RecordProperty("stereo_fraction", std::to_string(matched / features));
  RecordProperty("epipolar_under_1px", std::to_string(epi_ok / matched));
  RecordProperty("drift_px_per_frame", std::to_string(drift));
  std::printf(
      "euroc_micro: frames %zu, min tracked %d, stereo %.1f%%, epipolar<1px %.1f%% "
      "(mean %.3f px), drift mean %.4f median %.4f p90 %.4f px/frame; net track drift median %.4f "
      "px/frame over %zu tracks\n",
      run.frames.size(), min_tracked, 100.0 * matched / features, 100.0 * epi_ok / matched,
      epi_sum / matched, drift, drift_median, drift_p90, net_median, net.size());
  const StereoMatchStats& s = run.stereo;
  std::printf(
      "stereo stages over %lld feature-frames: matched %lld (%lld of them by the epipolar "
      "search), KLT lost %lld, outside %lld, right-left check %lld, unproject %lld, epipolar %lld, "
      "depth %lld, search seed moved %lld; searched %lld, no search candidate %lld\n",
      static_cast<long long>(s.attempted), static_cast<long long>(s.matched),
      static_cast<long long>(s.matched_by_search), static_cast<long long>(s.klt_lost),
      static_cast<long long>(s.outside), static_cast<long long>(s.right_left),
      static_cast<long long>(s.unproject), static_cast<long long>(s.epipolar),
      static_cast<long long>(s.depth), static_cast<long long>(s.seed_moved),
      static_cast<long long>(s.searched), static_cast<long long>(s.search_no_candidate));
  // The tracker's own stage counts cover exactly the features it emitted.
  EXPECT_EQ(s.attempted, static_cast<std::int64_t>(features));
  EXPECT_EQ(s.matched, static_cast<std::int64_t>(matched));
  EXPECT_EQ(s.matched + s.klt_lost + s.outside + s.right_left + s.unproject + s.epipolar + s.depth +
                s.seed_moved,
            s.attempted);
  // Issue targets: >= 120 tracked and drift at rest < 0.1 px per frame (net displacement of a
  // track from its first observation; frame-to-frame jitter is ~0.12 px median and averages
  // out). Stereo: most features matched, >= 90 % of the matches under 1 px epipolar error (the
  // front end itself rejects above stereo_max_epipolar_px = 1.5 px). About a quarter of the
  // features lie on the floor strip the right camera sees behind a close occluder at the bottom
  // of its image, and the rest of the floor is so oblique (cameras a few cm above it) that a
  // 21x21 window shears by several pixels between the views. 51 % matched without the epipolar
  // search, ~66 % with it; the floor below catches a regression of either attempt.
  EXPECT_GE(min_tracked, 120);
  EXPECT_LT(net_median, 0.1);
  EXPECT_LT(drift_median, 0.15);
  EXPECT_GE(matched / features, 0.62);
  EXPECT_GE(epi_ok / matched, 0.90);
  EXPECT_GT(s.matched_by_search, 0);
}

TEST(FrontendEuroc, SequentialModeIsDeterministic) {
  VINSM_REQUIRE_SHARED_DATA(data);
  const EurocRun a = RunMicro(data, MicroConfig());
  const EurocRun b = RunMicro(data, MicroConfig());
  ASSERT_EQ(a.frames.size(), b.frames.size());
  for (std::size_t k = 0; k < a.frames.size(); ++k) {
    const auto& fa = a.frames[k].measurement.features;
    const auto& fb = b.frames[k].measurement.features;
    ASSERT_EQ(fa.size(), fb.size());
    for (std::size_t i = 0; i < fa.size(); ++i) {
      EXPECT_EQ(fa[i].id, fb[i].id);
      EXPECT_EQ(fa[i].uv, fb[i].uv);
    }
  }
}

}  // namespace
}  // namespace vinsm
