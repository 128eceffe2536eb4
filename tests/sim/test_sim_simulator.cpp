#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "test_data.h"
#include "vinsm/config/estimator_config.h"
#include "vinsm/config/rig_config.h"
#include "vinsm/core/error.h"
#include "vinsm/core/time.h"
#include "vinsm/io/asl.h"
#include "vinsm/sim/scenario.h"
#include "vinsm/sim/simulator.h"

namespace vinsm::sim {
namespace {

namespace fs = std::filesystem;

std::string ReadText(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) out.push_back(line);
  return out;
}

// Every regular file below `dir`, by relative path, with its bytes.
std::map<std::string, std::string> AllFiles(const fs::path& dir) {
  std::map<std::string, std::string> files;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.is_regular_file()) files[fs::relative(e.path(), dir).string()] = ReadText(e.path());
  }
  return files;
}

// Two small cameras; camera "a" flies a fast yaw so that a 30 ms time offset is visible.
const char* kTinyScenario = R"(
name: tiny
seed: 9
scene: {kind: box_room, min_corner: [-4, -4, 0], max_corner: [4, 4, 3], num_obstacles: 0, seed: 3}
imu: {rate_hz: 200}
render: {noise_sigma: 0.0}
cameras:
  - {id: a, type: mono, facing: front, position: [0.1, 0, 0], width: 64, height: 48,
     hfov_deg: 90, rate_hz: 20, phase: 0.003, clock_ppm: 200, t_d: 0.03}
  - {id: b, type: rgbd, facing: down, width: 48, height: 32, hfov_deg: 80, rate_hz: 15,
     phase: 0.011, clock_ppm: -150, t_d: -0.004, jitter: 0.0005, drop_probability: 0.2,
     render: {noise_sigma: 1.0}}
trajectory:
  waypoints:
    - [0.0, 0, 0, 1.0, 0]
    - [1.0, 0.3, 0.1, 1.2, 120]
    - [2.0, 0.5, 0.0, 1.3, 240]
faults:
  - {t: 0.5, camera: a, event: cover}
  - {t: 1.0, camera: a, event: uncover}
  - {t: 0.8, camera: b, event: unplug}
  - {t: 1.4, camera: b, event: plug}
given_rig: {t_d: 0.0, extrinsic_rotation_error_deg: 1.0, extrinsic_translation_error_m: 0.02}
)";

TEST(FrameTimes, FollowRatePhaseClockErrorAndTimeOffset) {
  CameraTiming timing;
  timing.rate_hz = 20.0;
  timing.phase_s = 0.013;
  timing.clock_ppm = 150.0;
  timing.true_t_d = 0.0125;
  const std::int64_t start = 7'000'000'000;
  const double duration = 30.0;
  const std::vector<FrameTime> frames = GenerateFrameTimes(timing, start, duration, 1);
  const double period = 1.0 / (20.0 * (1.0 + 150e-6));
  ASSERT_EQ(frames.size(), static_cast<std::size_t>(std::floor((duration - 0.013) / period)) + 1);
  for (std::size_t k = 0; k < frames.size(); ++k) {
    const double t_exposure = 0.013 + static_cast<double>(k) * period;
    EXPECT_EQ(frames[k].exposure_ns, start + SecToNs(t_exposure));
    // t_imu = t_stamp + t_d: the exposure happened t_d after the stamp.
    EXPECT_EQ(frames[k].exposure_ns - frames[k].stamp_ns, SecToNs(0.0125));
    EXPECT_FALSE(frames[k].dropped);
  }
  // The fast clock gains 150 ppm: after 30 s the last frame is about 4.5 ms early.
  const double nominal = static_cast<double>(frames.size() - 1) / 20.0;
  EXPECT_NEAR(NsToSec(frames.back().exposure_ns - start) - 0.013 - nominal,
              nominal * (1.0 / (1.0 + 150e-6) - 1.0), 1e-9);
  EXPECT_LT(NsToSec(frames.back().exposure_ns - start) - 0.013 - nominal, -0.0044);
}

TEST(FrameTimes, JitterAndDropsFollowTheirModels) {
  CameraTiming timing;
  timing.rate_hz = 30.0;
  timing.jitter_s = 0.001;
  timing.drop_probability = 0.1;
  const std::vector<FrameTime> frames = GenerateFrameTimes(timing, 0, 600.0, 77);
  double sum2 = 0.0, max_abs = 0.0;
  std::size_t drops = 0;
  for (std::size_t k = 0; k < frames.size(); ++k) {
    const double e = NsToSec(frames[k].stamp_ns - frames[k].exposure_ns);
    sum2 += e * e;
    max_abs = std::max(max_abs, std::abs(e));
    drops += frames[k].dropped ? 1 : 0;
    if (k > 0) {
      EXPECT_GT(frames[k].stamp_ns, frames[k - 1].stamp_ns);
    }
  }
  const double n = static_cast<double>(frames.size());
  EXPECT_NEAR(std::sqrt(sum2 / n), 0.001, 0.00005);
  EXPECT_LE(max_abs, 0.003 + 1e-9);
  EXPECT_NEAR(static_cast<double>(drops) / n, 0.1, 0.01);
  // Same seed, same slots; another seed, other jitter.
  const std::vector<FrameTime> again = GenerateFrameTimes(timing, 0, 600.0, 77);
  const std::vector<FrameTime> other = GenerateFrameTimes(timing, 0, 600.0, 78);
  EXPECT_EQ(again[100].stamp_ns, frames[100].stamp_ns);
  EXPECT_NE(other[100].stamp_ns, frames[100].stamp_ns);
}

TEST(Faults, StateFollowsTheScriptPerModule) {
  const std::vector<FaultEvent> faults = {{0.0, 1, FaultKind::kUnplug},
                                          {2.0, 0, FaultKind::kCover},
                                          {3.0, 0, FaultKind::kUncover},
                                          {4.0, 1, FaultKind::kPlug}};
  EXPECT_TRUE(FaultStateAt(faults, 1, 0.0).unplugged);
  EXPECT_TRUE(FaultStateAt(faults, 1, 3.99).unplugged);
  EXPECT_FALSE(FaultStateAt(faults, 1, 4.0).unplugged);
  EXPECT_FALSE(FaultStateAt(faults, 0, 1.99).covered);
  EXPECT_TRUE(FaultStateAt(faults, 0, 2.5).covered);
  EXPECT_FALSE(FaultStateAt(faults, 0, 2.5).unplugged);
  EXPECT_FALSE(FaultStateAt(faults, 0, 3.0).covered);
}

TEST(Scenario, ParsesTheCompactRig) {
  const Scenario s = ParseScenario(kTinyScenario, "tiny.yaml", "");
  ASSERT_EQ(s.rig.modules.size(), 2u);
  EXPECT_EQ(s.rig.modules[0].folder, "cam0");
  EXPECT_EQ(s.rig.modules[1].folder, "cam1");
  EXPECT_EQ(s.rig.modules[1].depth_folder, "depth0");
  EXPECT_EQ(s.rig.modules[1].type, ModuleType::kRgbd);
  // Facing front: the optical axis is body +x, image x is body -y.
  const Eigen::Matrix3d R = s.rig.modules[0].T_imu_cam.R();
  EXPECT_LT((R.col(2) - Eigen::Vector3d::UnitX()).norm(), 1e-12);
  EXPECT_LT((R.col(0) + Eigen::Vector3d::UnitY()).norm(), 1e-12);
  EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
  EXPECT_DOUBLE_EQ(s.timing[0].true_t_d, 0.03);
  EXPECT_DOUBLE_EQ(s.rig.modules[0].t_d, 0.03);
  EXPECT_DOUBLE_EQ(s.render[1].noise_sigma, 1.0);
  EXPECT_DOUBLE_EQ(s.render[0].noise_sigma, 0.0);
  ASSERT_EQ(s.faults.size(), 4u);
  EXPECT_DOUBLE_EQ(s.faults[1].t, 0.8);  // sorted by time
  EXPECT_EQ(s.faults[1].module, 1);
}

TEST(Scenario, ErrorsNameTheKey) {
  const auto message = [](const std::string& text) {
    try {
      ParseScenario(text, "bad.yaml", "");
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  std::string text = kTinyScenario;
  EXPECT_NE(message(text + "bogus: 1\n").find("bogus"), std::string::npos);
  std::string bad_camera = text;
  bad_camera.replace(bad_camera.find("camera: b, event: plug"), 22, "camera: z, event: plug");
  EXPECT_NE(message(bad_camera).find("no module with id 'z'"), std::string::npos);
  std::string bad_event = text;
  bad_event.replace(bad_event.find("event: plug"), 11, "event: smash");
  EXPECT_NE(message(bad_event).find("smash"), std::string::npos);
  std::string bad_facing = text;
  bad_facing.replace(bad_facing.find("facing: down"), 12, "facing: sky!");
  EXPECT_NE(message(bad_facing).find("cameras[1].facing"), std::string::npos);
}

TEST(Scenario, GivenRigIsPerturbedAsSpecified) {
  const Scenario s = ParseScenario(kTinyScenario, "tiny.yaml", "");
  const RigConfig given = GivenRig(s);
  for (std::size_t m = 0; m < s.rig.modules.size(); ++m) {
    EXPECT_EQ(given.modules[m].t_d, 0.0);
    const Pose3 err = s.rig.modules[m].T_imu_cam.Inverse() * given.modules[m].T_imu_cam;
    EXPECT_NEAR(LogSO3(err.q).norm(), 1.0 * 3.14159265358979323846 / 180.0, 1e-9);
    EXPECT_NEAR(err.p.norm(), 0.02, 1e-9);
  }
}

TEST(Scenario, EveryPresetLoads) {
  const std::vector<std::string> names = PresetNames();
  for (const char* expected :
       {"calibration", "demo", "euroc_3cam", "euroc_async", "euroc_stereo", "failure_recovery",
        "long_track", "mixed_types", "rest_move", "timing_3cam", "vent_pipe", "wall_inspection"}) {
    EXPECT_TRUE(std::find(names.begin(), names.end(), expected) != names.end()) << expected;
  }
  for (const std::string& name : names) {
    SCOPED_TRACE(name);
    Scenario s = LoadScenario(name);
    EXPECT_EQ(s.name, name);
    EXPECT_EQ(s.timing.size(), s.rig.modules.size());
    if (s.waypoints.empty()) continue;  // real-motion presets need --motion
    const std::unique_ptr<MotionModel> motion = BuildMotion(&s);
    // The synthetic flights stay inside their scene, off every obstacle.
    const std::unique_ptr<Scene> scene = BuildScene(ResolveSceneSpec(s, *motion));
    double min_clearance = 1e9;
    for (double t = 0.0; t <= *s.duration_s; t += 0.05) {
      min_clearance = std::min(min_clearance, scene->Clearance(motion->Evaluate(t).T_w_b.p));
    }
    EXPECT_GT(min_clearance, 0.1);
  }
}

class TinyRun : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = std::make_unique<std::string>(testing::MakeTempDir("sim_tiny"));
    SimOptions options;
    options.out_dir = *dir_ + "/run1";
    options.threads = 2;
    report_ = std::make_unique<SimReport>(
        RunSimulation(ParseScenario(kTinyScenario, "tiny.yaml", ""), options));
  }
  static void TearDownTestSuite() {
    report_.reset();
    dir_.reset();
  }
  static std::unique_ptr<std::string> dir_;
  static std::unique_ptr<SimReport> report_;
};
std::unique_ptr<std::string> TinyRun::dir_;
std::unique_ptr<SimReport> TinyRun::report_;

TEST_F(TinyRun, WritesTheDatasetLayout) {
  const fs::path out = *dir_ + "/run1";
  for (const char* f : {"mav0/cam0/data.csv", "mav0/cam1/data.csv", "mav0/depth0/data.csv",
                        "mav0/imu0/data.csv", "mav0/state_groundtruth_estimate0/data.csv",
                        "rig.yaml", "rig_true.yaml", "estimator.yaml", "events.csv"}) {
    EXPECT_TRUE(fs::exists(out / f)) << f;
  }
  // rig.yaml is what the estimator is given, rig_true.yaml the truth; both load.
  const RigConfig given = LoadRigConfig((out / "rig.yaml").string());
  const RigConfig truth = LoadRigConfig((out / "rig_true.yaml").string());
  ASSERT_EQ(truth.modules.size(), 2u);
  EXPECT_DOUBLE_EQ(truth.modules[0].t_d, 0.03);
  EXPECT_DOUBLE_EQ(given.modules[0].t_d, 0.0);
  EXPECT_EQ(truth.modules[1].depth_folder, "depth0");
  LoadEstimatorConfig((out / "estimator.yaml").string());

  Diagnostics diag;
  const std::vector<ImuSample> imu = ReadAslImu((out / "mav0/imu0/data.csv").string(), &diag);
  const std::vector<GroundTruthState> gt =
      ReadAslGroundTruth((out / "mav0/state_groundtruth_estimate0/data.csv").string(), &diag);
  EXPECT_EQ(diag.Total(), 0u);
  EXPECT_EQ(imu.size(), 401u);  // 2 s at 200 Hz
  ASSERT_EQ(gt.size(), imu.size());
  EXPECT_EQ(imu.front().t_ns, gt.front().t_ns);
  EXPECT_EQ(report_->imu_rows, imu.size());
}

TEST_F(TinyRun, FrameStampsFollowTimingAndFaults) {
  const fs::path out = *dir_ + "/run1";
  Scenario s = ParseScenario(kTinyScenario, "tiny.yaml", "");
  Diagnostics diag;
  const std::vector<std::string> folders = {"cam0", "cam1"};
  std::vector<std::string> expected_events;
  for (int m = 0; m < 2; ++m) {
    const std::vector<FrameTime> slots =
        GenerateFrameTimes(s.timing[static_cast<std::size_t>(m)], s.start_ns, 2.0,
                           DeriveSeed(s.seed, static_cast<std::uint64_t>(m), kSeedTiming));
    std::vector<std::int64_t> expected;
    for (const FrameTime& f : slots) {
      const double t = NsToSec(f.exposure_ns - s.start_ns);
      if (m == 1 && t >= 0.8 && t < 1.4) continue;  // unplugged: absent
      if (f.dropped) continue;
      expected.push_back(f.stamp_ns);
    }
    std::vector<std::int64_t> written;
    for (const ImageEntry& e : ReadAslImageList(
             (out / "mav0" / folders[static_cast<std::size_t>(m)] / "data.csv").string(), &diag)) {
      written.push_back(e.t_ns);
    }
    EXPECT_EQ(written, expected) << "module " << m;
    EXPECT_EQ(report_->frames_written[static_cast<std::size_t>(m)],
              static_cast<int>(expected.size()));
  }
  EXPECT_GT(report_->frames_dropped[1], 0);
  EXPECT_EQ(report_->frames_dropped[0], 0);
  EXPECT_GT(report_->frames_unplugged[1], 5);
  // Depth frames pair with the colour frames.
  const auto depth = ReadAslImageList((out / "mav0/depth0/data.csv").string(), &diag);
  EXPECT_EQ(static_cast<int>(depth.size()), report_->frames_written[1]);

  // events.csv: the four scripted events with their IMU times, and one row per dropped frame.
  const std::vector<std::string> rows = Lines(ReadText(out / "events.csv"));
  ASSERT_FALSE(rows.empty());
  EXPECT_EQ(rows[0], "#t_ns,camera,event");
  std::vector<std::string> scripted;
  int drops = 0;
  for (std::size_t i = 1; i < rows.size(); ++i) {
    if (rows[i].find(",drop") != std::string::npos) {
      ++drops;
    } else {
      scripted.push_back(rows[i]);
    }
  }
  const auto row = [&](double t, const char* cam, const char* ev) {
    return std::to_string(s.start_ns + SecToNs(t)) + "," + cam + "," + ev;
  };
  EXPECT_EQ(scripted, (std::vector<std::string>{row(0.5, "a", "cover"), row(0.8, "b", "unplug"),
                                                row(1.0, "a", "uncover"), row(1.4, "b", "plug")}));
  EXPECT_EQ(drops, report_->frames_dropped[1]);
}

TEST_F(TinyRun, CoveredFramesAreDarkAndOthersTextured) {
  const fs::path out = *dir_ + "/run1";
  Scenario s = ParseScenario(kTinyScenario, "tiny.yaml", "");
  Diagnostics diag;
  int covered = 0, open = 0;
  for (const ImageEntry& e : ReadAslImageList((out / "mav0/cam0/data.csv").string(), &diag)) {
    const cv::Mat img =
        cv::imread((out / "mav0/cam0/data" / e.filename).string(), cv::IMREAD_UNCHANGED);
    ASSERT_FALSE(img.empty());
    cv::Scalar mean, stddev;
    cv::meanStdDev(img, mean, stddev);
    const double t = NsToSec(e.t_ns + SecToNs(0.03) - s.start_ns);
    if (t >= 0.5 && t < 1.0) {
      ++covered;
      EXPECT_LT(mean[0], 15.0) << e.filename;
      EXPECT_LT(stddev[0], 3.0) << e.filename;
    } else {
      ++open;
      EXPECT_GT(stddev[0], 8.0) << e.filename;  // texture, not a blank
    }
  }
  EXPECT_EQ(covered, report_->frames_covered[0]);
  EXPECT_GE(covered, 9);
  EXPECT_GE(open, 20);
}

TEST_F(TinyRun, ImagesAreRenderedAtStampPlusTimeOffset) {
  const fs::path out = *dir_ + "/run1";
  Scenario s = ParseScenario(kTinyScenario, "tiny.yaml", "");
  const std::unique_ptr<MotionModel> motion = BuildMotion(&s);
  const std::unique_ptr<Scene> scene = BuildScene(ResolveSceneSpec(s, *motion));
  const std::unique_ptr<CameraModel> cam = MakeCameraModel(s.rig.modules[0].cam0);
  Diagnostics diag;
  int checked = 0, differs_without_td = 0;
  cv::Mat at_td, at_stamp;
  for (const ImageEntry& e : ReadAslImageList((out / "mav0/cam0/data.csv").string(), &diag)) {
    const double t_stamp = NsToSec(e.t_ns - s.start_ns);
    const double t_exposure = t_stamp + 0.03;
    if (t_exposure >= 0.5 && t_exposure < 1.0) continue;  // covered
    if (t_stamp < 0.0) continue;
    const cv::Mat written =
        cv::imread((out / "mav0/cam0/data" / e.filename).string(), cv::IMREAD_UNCHANGED);
    const Pose3 T_imu_cam = s.rig.modules[0].T_imu_cam;
    scene->Render(*cam, motion->Evaluate(t_exposure).T_w_b * T_imu_cam, s.render[0], 0, &at_td,
                  nullptr);
    scene->Render(*cam, motion->Evaluate(t_stamp).T_w_b * T_imu_cam, s.render[0], 0, &at_stamp,
                  nullptr);
    EXPECT_EQ(cv::norm(written, at_td, cv::NORM_INF), 0.0) << e.filename;
    if (cv::norm(written, at_stamp, cv::NORM_INF) > 0.0) ++differs_without_td;
    ++checked;
  }
  EXPECT_GE(checked, 20);
  EXPECT_GT(differs_without_td, checked / 2);  // the 30 ms offset is visible
}

TEST_F(TinyRun, SameSeedGivesByteIdenticalOutput) {
  SimOptions options;
  options.out_dir = *dir_ + "/run2";
  options.threads = 1;  // the thread count must not matter either
  RunSimulation(ParseScenario(kTinyScenario, "tiny.yaml", ""), options);
  const auto a = AllFiles(*dir_ + "/run1");
  const auto b = AllFiles(*dir_ + "/run2");
  ASSERT_EQ(a.size(), b.size());
  for (const auto& [name, bytes] : a) {
    ASSERT_TRUE(b.count(name)) << name;
    EXPECT_TRUE(bytes == b.at(name)) << name << " differs";
  }
  // Another seed changes the data (the check above could not pass by accident).
  options.out_dir = *dir_ + "/run3";
  options.seed = 10;
  RunSimulation(ParseScenario(kTinyScenario, "tiny.yaml", ""), options);
  EXPECT_NE(ReadText(*dir_ + "/run1/mav0/imu0/data.csv"),
            ReadText(*dir_ + "/run3/mav0/imu0/data.csv"));
  // A second run into the same folder is refused unless asked to overwrite.
  EXPECT_THROW(RunSimulation(ParseScenario(kTinyScenario, "tiny.yaml", ""), options), Error);
  options.overwrite = true;
  options.seed = 9;
  RunSimulation(ParseScenario(kTinyScenario, "tiny.yaml", ""), options);
  EXPECT_EQ(AllFiles(*dir_ + "/run3"), a);
}

TEST(RealMotion, CopiesTheRecordedRowsUnchanged) {
  VINSM_REQUIRE_SHARED_DATA(data);
  const fs::path seq = fs::path(data) / "euroc_motion" / "V1_02_medium";
  const std::string text = R"(
name: tiny_real
scene: {kind: box_room, auto_bounds: true, margin: [2, 2, 1], num_obstacles: 0}
cameras:
  - {id: a, type: mono, facing: front, width: 48, height: 32, hfov_deg: 90, rate_hz: 20}
  - {id: b, type: mono, facing: top, width: 48, height: 32, hfov_deg: 90, rate_hz: 13,
     phase: 0.02}
)";
  const std::string dir = testing::MakeTempDir("sim_real");
  SimOptions options;
  options.out_dir = dir;
  options.motion_dir = seq.string();
  options.duration_s = 1.5;
  const SimReport report = RunSimulation(ParseScenario(text, "tiny_real.yaml", ""), options);

  for (const char* rel : {"mav0/imu0/data.csv", "mav0/state_groundtruth_estimate0/data.csv"}) {
    SCOPED_TRACE(rel);
    const std::string in = ReadText(seq / rel);
    const std::string outp = ReadText(fs::path(dir) / rel);
    ASSERT_FALSE(outp.empty());
    // Every output byte is the input's: the output is a prefix, cut after whole rows ...
    EXPECT_EQ(in.compare(0, outp.size(), outp), 0);
    EXPECT_EQ(outp.back(), '\n');
    // ... and the cut is at the requested duration after the first ground-truth row.
    const std::vector<std::string> gt_rows =
        Lines(ReadText(seq / "mav0/state_groundtruth_estimate0/data.csv"));
    const std::int64_t t0 = std::stoll(gt_rows[1].substr(0, gt_rows[1].find(',')));
    const std::vector<std::string> out_rows = Lines(outp);
    const std::int64_t last = std::stoll(out_rows.back().substr(0, out_rows.back().find(',')));
    EXPECT_LE(last, t0 + SecToNs(1.5));
    EXPECT_GT(last, t0 + SecToNs(1.5) - 10'000'000);
    if (outp.size() < in.size()) {
      const std::string next_row = in.substr(outp.size(), in.find('\n', outp.size()) - outp.size());
      EXPECT_GT(std::stoll(next_row.substr(0, next_row.find(','))), t0 + SecToNs(1.5));
    }
  }
  EXPECT_EQ(report.frames_written[0], 31);  // 1.5 s at 20 Hz, both ends included
  EXPECT_EQ(report.frames_written[1], 20);
  const RigConfig rig = LoadRigConfig(dir + "/rig.yaml");
  EXPECT_DOUBLE_EQ(rig.imu.rate_hz, 200.0);

  // Frames are stamped on the recording's clock.
  Diagnostics diag;
  const auto gt =
      ReadAslGroundTruth((seq / "mav0/state_groundtruth_estimate0/data.csv").string(), &diag);
  const auto frames = ReadAslImageList(dir + "/mav0/cam0/data.csv", &diag);
  ASSERT_FALSE(frames.empty());
  EXPECT_EQ(frames.front().t_ns, gt.front().t_ns);
}

}  // namespace
}  // namespace vinsm::sim
