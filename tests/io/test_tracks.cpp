// Feature-tracks files: exact write/read round trip, the rebuilt front-end fields, bad rows.
#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "io_test_util.h"
#include "test_data.h"
#include "vinsm/camera/camera_model.h"
#include "vinsm/core/error.h"
#include "vinsm/core/time.h"
#include "vinsm/io/tracks.h"

namespace vinsm {
namespace {

CameraIntrinsics Intrinsics(double cx) {
  CameraIntrinsics c;
  c.model = "pinhole-radtan";
  c.width = 640;
  c.height = 480;
  c.fx = 420.0;
  c.fy = 418.0;
  c.cx = cx;
  c.cy = 241.0;
  // Monotonic up to a normalized radius of about 1.14: beyond, points cannot be projected.
  c.distortion = {-0.3, 0.02, 0.0005, -0.0003};
  return c;
}

// Modules "front" (mono), "pair" (stereo), "down" (RGB-D).
RigConfig ThreeModuleRig() {
  RigConfig rig;
  rig.source = "test rig";
  ModuleCalib mono;
  mono.id = "front";
  mono.cam0 = Intrinsics(322.0);
  ModuleCalib stereo = mono;
  stereo.id = "pair";
  stereo.type = ModuleType::kStereo;
  stereo.cam1 = Intrinsics(318.0);
  stereo.T_imu_cam1 = Pose3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.1, 0.0, 0.0));
  ModuleCalib rgbd = mono;
  rgbd.id = "down";
  rgbd.type = ModuleType::kRgbd;
  rig.modules = {mono, stereo, rgbd};
  return rig;
}

const char* const kHead = "# vinsm-tracks 1\nt_ns,module,feature_id,u,v,u_right,v_right,depth_m\n";

// Frames of the three modules with tracks that live a few frames, as a front end gives them:
// pixels drawn at random, xy their exact unprojection (so uv is known), module-local ids.
struct Synthetic {
  std::vector<FrameMeasurement> frames;
  std::vector<std::vector<Eigen::Vector2d>> pixels;  // per frame, per feature: the true uv
};

Synthetic MakeFrames(const RigConfig& rig, std::uint32_t seed) {
  std::mt19937 rng(seed);
  // Inside the distortion's invertible range (the image corners are beyond it).
  std::uniform_real_distribution<double> px(120.0, 520.0), py(90.0, 390.0), z(0.5, 6.0);
  std::uniform_int_distribution<int> lifetime(1, 4);
  const auto cam = [&](int m, bool right) {
    return MakeCameraModel(right ? *rig.modules[m].cam1 : rig.modules[m].cam0);
  };
  Synthetic out;
  std::vector<std::int64_t> next_id(rig.modules.size(), 0);
  std::vector<std::vector<std::pair<std::int64_t, int>>> alive(rig.modules.size());
  for (int k = 0; k < 12; ++k) {
    for (int m = 0; m < static_cast<int>(rig.modules.size()); ++m) {
      FrameMeasurement f;
      f.module = m;
      f.t_ns = 1'000'000'000 + k * 50'000'000 + m * 7'000'000;
      std::vector<Eigen::Vector2d> uvs;
      // Frame 5 of the stereo module is empty (a covered lens): it must survive the file.
      const bool empty = m == 1 && k == 5;
      auto& live = alive[m];
      std::vector<std::pair<std::int64_t, int>> next;
      for (auto [id, left] : live) {
        if (left > 0 && !empty) next.push_back({id, left - 1});
      }
      while (!empty && next.size() < 6) next.push_back({next_id[m]++, lifetime(rng)});
      live = next;
      for (const auto& [id, left] : live) {
        FeatureObservation o;
        o.id = id;
        const Eigen::Vector2d uv(px(rng), py(rng));
        EXPECT_TRUE(cam(m, false)->UnprojectToNormalized(uv, &o.xy));
        if (rig.modules[m].type == ModuleType::kStereo && id % 2 == 0) {
          o.has_right = true;
          const Eigen::Vector2d uv_r(px(rng), py(rng));
          EXPECT_TRUE(cam(m, true)->UnprojectToNormalized(uv_r, &o.xy_right));
          o.uv_right = uv_r;
        }
        if (rig.modules[m].type == ModuleType::kRgbd && id % 3 != 0) o.depth = z(rng);
        o.uv = uv;
        f.features.push_back(o);
        uvs.push_back(uv);
      }
      out.frames.push_back(f);
      out.pixels.push_back(uvs);
    }
  }
  return out;
}

TEST(Tracks, FileIdsAreUniqueAcrossModulesAndKeepTheOrder) {
  EXPECT_EQ(TracksFileFeatureId(0, 0, 3), 0);
  EXPECT_EQ(TracksFileFeatureId(0, 2, 3), 2);
  EXPECT_EQ(TracksFileFeatureId(5, 1, 3), 16);
  EXPECT_LT(TracksFileFeatureId(4, 2, 3), TracksFileFeatureId(5, 2, 3));
  EXPECT_NE(TracksFileFeatureId(1, 0, 2), TracksFileFeatureId(0, 1, 2));
}

TEST(Tracks, RoundTripIsExactAndRebuildsFrontEndFields) {
  const RigConfig rig = ThreeModuleRig();
  const Synthetic in = MakeFrames(rig, 7);
  const std::string path = testing::MakeTempDir("tracks_rt") + "/tracks.csv";
  TracksWriter writer(path, rig);
  for (const FrameMeasurement& f : in.frames) writer.Write(f);
  writer.Close();

  Diagnostics diag;
  const std::vector<FrameMeasurement> out = ReadTracks(path, rig, &diag);
  EXPECT_EQ(diag.Total(), 0u);
  ASSERT_EQ(out.size(), in.frames.size());
  const int n = static_cast<int>(rig.modules.size());
  for (std::size_t k = 0; k < out.size(); ++k) {
    const FrameMeasurement& a = in.frames[k];
    const FrameMeasurement& b = out[k];
    ASSERT_EQ(b.module, a.module) << k;
    ASSERT_EQ(b.t_ns, a.t_ns) << k;
    ASSERT_EQ(b.features.size(), a.features.size()) << k;
    // The previous frame of the same module, for velocities and counts.
    const FrameMeasurement* prev = k >= rig.modules.size() ? &in.frames[k - n] : nullptr;
    int tracked = 0, stereo = 0, depth = 0;
    for (std::size_t i = 0; i < a.features.size(); ++i) {
      const FeatureObservation& fa = a.features[i];
      const FeatureObservation& fb = b.features[i];
      EXPECT_EQ(fb.id, TracksFileFeatureId(fa.id, a.module, n));
      // Bitwise: the shortest round-trip text reads back to the same doubles.
      EXPECT_EQ(fb.xy.x(), fa.xy.x());
      EXPECT_EQ(fb.xy.y(), fa.xy.y());
      EXPECT_EQ(fb.has_right, fa.has_right);
      EXPECT_EQ(fb.depth, fa.depth);
      if (fa.has_right) {
        EXPECT_EQ(fb.xy_right.x(), fa.xy_right.x());
        EXPECT_EQ(fb.xy_right.y(), fa.xy_right.y());
        EXPECT_LT((fb.uv_right - fa.uv_right).norm(), 1e-6);
      }
      EXPECT_LT((fb.uv - in.pixels[k][i]).norm(), 1e-6) << "frame " << k << " feature " << i;
      const FeatureObservation* before = nullptr;
      if (prev) {
        for (const FeatureObservation& p : prev->features) {
          if (p.id == fa.id) before = &p;
        }
      }
      if (before) {
        ++tracked;
        const Eigen::Vector2d v = (fa.xy - before->xy) / NsToSec(a.t_ns - prev->t_ns);
        EXPECT_EQ(fb.velocity, v);
        EXPECT_GT(fb.track_length, 1);
      } else {
        EXPECT_EQ(fb.velocity, Eigen::Vector2d::Zero());
        EXPECT_EQ(fb.track_length, 1);
      }
      stereo += fa.has_right;
      depth += fa.depth > 0.0;
    }
    EXPECT_EQ(b.tracked, tracked) << k;
    EXPECT_EQ(b.stereo_matched, stereo);
    EXPECT_EQ(b.with_depth, depth);
    if (prev) {
      EXPECT_EQ(b.rejected, static_cast<int>(prev->features.size()) - tracked) << k;
    }
  }
}

TEST(Tracks, FramesOfModulesInterleavedAnyhowComeOutInStreamOrder) {
  const RigConfig rig = ThreeModuleRig();
  const std::string path = testing::MakeTempDir("tracks_order") + "/tracks.csv";
  // A parallel front end finishes frames out of global time order; each module stays ordered,
  // and the rows of one frame need not be contiguous.
  testing::WriteText(path, std::string(kHead) +
                               "200,pair,1,0.1,0.1,,,\n"
                               "100,front,0,0.1,0.2,,,\n"
                               "200,pair,4,0.1,0.2,,,\n"
                               "100,front,6,0.3,0.2,,,\n"
                               "300,front,3,0.1,0.2,,,\n"
                               "300,down,,,,,,\n"
                               "300,pair,7,0.2,0.2,,,\n"
                               "300,front,9,0.2,0.3,,,\n");
  Diagnostics diag;
  const std::vector<FrameMeasurement> out = ReadTracks(path, rig, &diag);
  EXPECT_EQ(diag.Total(), 0u);
  ASSERT_EQ(out.size(), 5u);
  const std::vector<std::pair<std::int64_t, int>> expected = {
      {100, 0}, {200, 1}, {300, 0}, {300, 1}, {300, 2}};
  for (std::size_t k = 0; k < out.size(); ++k) {
    EXPECT_EQ(out[k].t_ns, expected[k].first);
    EXPECT_EQ(out[k].module, expected[k].second);
  }
  EXPECT_EQ(out[0].features.size(), 2u);
  EXPECT_EQ(out[1].features.size(), 2u);
  EXPECT_EQ(out[2].features.size(), 2u);
  EXPECT_EQ(out[3].features.size(), 1u);
  EXPECT_TRUE(out[4].features.empty());
}

// One file per bad-row kind: a good frame, then the bad row on line 4, then a good row. The bad
// row is skipped with exactly one warning of its kind naming the file and line.
struct BadRowCase {
  const char* kind;
  const char* row;
};

class TracksBadRow : public ::testing::TestWithParam<BadRowCase> {};

TEST_P(TracksBadRow, IsSkippedWithACountedWarningNamingTheLine) {
  const RigConfig rig = ThreeModuleRig();
  const std::string path = testing::MakeTempDir("tracks_bad") + "/tracks.csv";
  testing::WriteText(path, std::string(kHead) + "200,front,0,0.1,0.2,,,\n" + GetParam().row +
                               "\n300,front,0,0.12,0.2,,,\n");
  Diagnostics diag;
  const std::vector<FrameMeasurement> out = ReadTracks(path, rig, &diag);
  EXPECT_EQ(diag.Count(GetParam().kind), 1u) << GetParam().row;
  EXPECT_EQ(diag.Total(), 1u);
  EXPECT_EQ(testing::CountMessages(diag, GetParam().kind, {path + ":4:", "row skipped"}), 1)
      << (diag.Messages().empty() ? "" : diag.Messages().front());
  // The good rows around it are intact: two frames of "front", the second tracking id 0.
  std::size_t front_frames = 0;
  for (const FrameMeasurement& m : out) {
    if (m.module != 0) continue;
    ++front_frames;
    if (m.t_ns == 300) {
      ASSERT_EQ(m.features.size(), 1u);
      EXPECT_EQ(m.tracked, 1);
      EXPECT_NEAR(m.features[0].velocity.x(), 0.02 / 0.0000001, 1e-3);
    }
  }
  EXPECT_EQ(front_frames, 2u);
}

INSTANTIATE_TEST_SUITE_P(
    Kinds, TracksBadRow,
    ::testing::Values(BadRowCase{"unknown_module", "250,rear,5,0.1,0.2,,,"},
                      BadRowCase{"non_finite", "250,pair,5,nan,0.2,,,"},
                      BadRowCase{"non_finite", "250,pair,5,0.1,inf,,,"},
                      BadRowCase{"non_monotonic_time", "150,front,5,0.1,0.2,,,"},
                      BadRowCase{"feature_id_reused", "250,pair,0,0.1,0.2,,,"},
                      BadRowCase{"duplicate_feature", "200,front,0,0.3,0.2,,,"},
                      BadRowCase{"truncated_row", "250,pair,5,0.1,0.2"},
                      BadRowCase{"extra_fields", "250,pair,5,0.1,0.2,,,,"},
                      BadRowCase{"bad_number", "250,pair,x5,0.1,0.2,,,"},
                      BadRowCase{"bad_number", "250,pair,5,0.1,0.2,0.3,,"},
                      BadRowCase{"bad_number", "250,down,5,0.1,0.2,,,-1"},
                      BadRowCase{"wrong_module_type", "250,front,5,0.1,0.2,0.3,0.2,"},
                      BadRowCase{"wrong_module_type", "250,pair,5,0.1,0.2,,,2.0"},
                      BadRowCase{"bad_projection", "250,pair,5,50,40,,,"}),
    // Case names: the warning kind and the case's position (kinds repeat).
    [](const ::testing::TestParamInfo<BadRowCase>& param_info) {
      return std::string(param_info.param.kind) + "_" + std::to_string(param_info.index);
    });

TEST(Tracks, WrongFirstLineOrHeaderIsAnError) {
  const RigConfig rig = ThreeModuleRig();
  const std::string dir = testing::MakeTempDir("tracks_header");
  testing::WriteText(dir + "/v2.csv",
                     "# vinsm-tracks 2\nt_ns,module,feature_id,u,v,u_right,"
                     "v_right,depth_m\n");
  testing::WriteText(dir + "/cols.csv", "# vinsm-tracks 1\nt_ns,module,id,u,v\n");
  for (const char* name : {"/v2.csv", "/cols.csv", "/missing.csv"}) {
    try {
      ReadTracks(dir + name, rig, nullptr);
      ADD_FAILURE() << name << " was accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(dir + name), std::string::npos) << e.what();
    }
  }
}

TEST(Tracks, WriterRejectsModuleIdsWithCommas) {
  RigConfig rig = ThreeModuleRig();
  rig.modules[1].id = "left,right";
  const std::string dir = testing::MakeTempDir("tracks_comma");
  EXPECT_THROW(TracksWriter(dir + "/t.csv", rig), Error);
}

}  // namespace
}  // namespace vinsm
