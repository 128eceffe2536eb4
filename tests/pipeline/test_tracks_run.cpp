// The back end on feature tracks instead of images (docs/TRACKS.md): tracks exported from a
// sequential run reproduce the image run exactly, and ideal monocular tracks of a real EuRoC
// flight initialize and track.
#include <sys/wait.h>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "test_data.h"
#include "vinsm/config/estimator_config.h"
#include "vinsm/config/rig_config.h"
#include "vinsm/eval/evaluate.h"
#include "vinsm/io/asl.h"
#include "vinsm/io/tracks.h"
#include "vinsm/io/trajectory.h"
#include "vinsm/pipeline/frontend_stage.h"
#include "vinsm/pipeline/vio_runner.h"
#include "vinsm/sim/ideal_tracks.h"
#include "vinsm/sim/scenario.h"
#include "vinsm/sim/simulator.h"

namespace vinsm {
namespace {

namespace fs = std::filesystem;

const std::string kVinsm = std::string(VINSM_BINARY_DIR) + "/bin/vinsm";

std::string ReadFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

int RunVinsm(const std::string& args, const std::string& log) {
  const int status = std::system((kVinsm + " " + args + " > " + log + " 2>&1").c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

void WriteText(const std::string& path, const std::string& text) {
  std::ofstream out(path);
  out << text;
  ASSERT_TRUE(out.good()) << path;
}

std::unique_ptr<MeasurementSource> OpenImuOnly(const std::string& dir, RigConfig rig) {
  rig.modules.clear();
  return OpenAslDataset(dir, rig);
}

class TracksRoundTrip : public ::testing::Test {
 protected:
  // 8 s of the demo (mono, stereo and RGB-D cameras; rest, take-off, the first turn), and an
  // estimator.yaml whose coordinator does not use the front ends' spare-corner counts
  // (exploration_features 0): a tracks file does not carry them (docs/TRACKS.md).
  static void SetUpTestSuite() {
    Dir() = testing::MakeTempDir("tracks_round_trip");
    sim::SimOptions options;
    options.out_dir = Dir() + "/data";
    options.duration_s = 8.0;
    options.overwrite = true;
    sim::RunSimulation(sim::LoadScenario("demo"), options);
    EstimatorConfig config = LoadEstimatorConfig(Dir() + "/data/estimator.yaml");
    config.coordinator.exploration_features = 0;
    WriteText(Dir() + "/estimator.yaml", EstimatorConfigToYaml(config));
  }
  static std::string& Dir() {
    static std::string dir;
    return dir;
  }
};

// In process: what SequentialFrontend produced, through the file, into RunVioOnTracks gives
// the image run's states bit for bit.
TEST_F(TracksRoundTrip, ExportedTracksGiveTheImageRunStatesBitForBit) {
  const std::string data = Dir() + "/data";
  const RigConfig rig = ResolveRigForDataset(data, "");
  const EstimatorConfig config = LoadEstimatorConfig(Dir() + "/estimator.yaml");
  const std::string tracks_path = Dir() + "/in_process.csv";
  {
    SequentialFrontend frontend(rig, config);
    TracksWriter writer(tracks_path, rig);
    auto source = OpenAslDataset(data, rig);
    while (auto m = source->Next()) {
      if (const auto* frame = std::get_if<CameraFrame>(&*m)) {
        writer.Write(frontend.Process(*frame).measurement);
      }
    }
    writer.Close();
  }
  auto images = OpenAslDataset(data, rig);
  const RunResult from_images = RunVio(images.get(), rig, config);
  Diagnostics diag;
  const std::vector<FrameMeasurement> tracks = ReadTracks(tracks_path, rig, &diag);
  EXPECT_EQ(diag.Total(), 0u);
  auto imu = OpenImuOnly(data, rig);
  const RunResult from_tracks = RunVioOnTracks(imu.get(), tracks, rig, config);

  ASSERT_EQ(from_images.backend.initializations, 1);
  ASSERT_GT(from_images.states.size(), 100u);
  ASSERT_EQ(from_tracks.states.size(), from_images.states.size());
  for (std::size_t i = 0; i < from_images.states.size(); ++i) {
    const backend::FrameEstimate& a = from_images.states[i];
    const backend::FrameEstimate& b = from_tracks.states[i];
    ASSERT_EQ(b.t_ns, a.t_ns) << "row " << i;
    ASSERT_EQ(b.module, a.module) << "row " << i;
    ASSERT_TRUE(b.state.p == a.state.p && b.state.q.coeffs() == a.state.q.coeffs() &&
                b.state.v == a.state.v && b.state.ba == a.state.ba && b.state.bg == a.state.bg)
        << "row " << i << ": p " << a.state.p.transpose() << " vs " << b.state.p.transpose();
  }
  ASSERT_EQ(from_tracks.imu_rate.size(), from_images.imu_rate.size());
  for (std::size_t i = 0; i < from_images.imu_rate.size(); ++i) {
    ASSERT_TRUE(from_tracks.imu_rate[i].T_w_b.p == from_images.imu_rate[i].T_w_b.p) << i;
  }
  for (std::size_t m = 0; m < rig.modules.size(); ++m) {
    EXPECT_EQ(from_tracks.modules[m].frames_received, from_images.modules[m].frames_received);
    EXPECT_EQ(from_tracks.modules[m].frames_dropped, from_images.modules[m].frames_dropped);
    EXPECT_EQ(from_tracks.modules[m].features_sum, from_images.modules[m].features_sum);
  }
}

// As a user runs it: `vinsm track --export-tracks`, then `vinsm run --tracks` writes the same
// files as `vinsm run` on the images.
TEST_F(TracksRoundTrip, CliRunOnExportedTracksWritesTheImageRunFiles) {
  const std::string data = Dir() + "/data";
  const std::string config = " --config " + Dir() + "/estimator.yaml";
  const std::string tracks = Dir() + "/cli.csv";
  ASSERT_EQ(RunVinsm("track --dataset " + data + config + " --out " + Dir() + "/track.json" +
                         " --export-tracks " + tracks,
                     Dir() + "/track.log"),
            0)
      << ReadFile(Dir() + "/track.log");
  ASSERT_EQ(RunVinsm("run --quiet --dataset " + data + config + " --out " + Dir() + "/images",
                     Dir() + "/images.log"),
            0)
      << ReadFile(Dir() + "/images.log");
  ASSERT_EQ(RunVinsm("run --quiet --dataset " + data + config + " --tracks " + tracks + " --out " +
                         Dir() + "/tracks",
                     Dir() + "/tracks.log"),
            0)
      << ReadFile(Dir() + "/tracks.log");
  for (const char* file : {"/trajectory.tum", "/imu_rate.tum", "/states.csv"}) {
    const std::string a = ReadFile(Dir() + "/images" + file);
    const std::string b = ReadFile(Dir() + "/tracks" + file);
    EXPECT_GT(a.size(), 1000u) << file;
    EXPECT_TRUE(a == b) << file << " differs";
  }
  EXPECT_EQ(ReadFile(Dir() + "/tracks.log").find("warning"), std::string::npos)
      << ReadFile(Dir() + "/tracks.log");
}

// Ideal monocular tracks (25 per frame, 20 Hz, the EuRoC cam0 calibration) along the first
// 30 s of the real V1_02_medium flight, with its real IMU, through `vinsm run --tracks` on an
// EuRoC folder that holds only calibration files and the IMU: the rig comes from
// cam0/sensor.yaml (one monocular module "cam0"). Measured: initialized 20.9 s after the start
// (the flight moves from 3 s on), then ATE 0.048 m over the 9 s tracked of a 30 s cut.
TEST(TracksRun, MonocularIdealTracksOfARealFlightInitializeAndTrack) {
  VINSM_REQUIRE_SHARED_DATA(shared);
  const std::string motion = shared + "/euroc_motion/V1_02_medium";
  const std::string calib = shared + "/euroc_motion/calibration";
  const std::string dir = testing::MakeTempDir("tracks_mono");

  sim::Scenario scenario = sim::LoadScenario("euroc_async");
  ASSERT_EQ(scenario.rig.modules.front().id, "cam0");
  scenario.rig.modules.resize(1);
  scenario.timing.resize(1);
  scenario.render.resize(1);
  sim::SimOptions sim_options;
  sim_options.motion_dir = motion;
  sim_options.duration_s = 30.0;
  sim::IdealTracksOptions ideal;
  ideal.features_per_frame = 25;
  const sim::IdealTracksReport report =
      sim::WriteIdealTracks(scenario, sim_options, ideal, dir + "/tracks.csv");
  ASSERT_EQ(report.frames.size(), 1u);
  EXPECT_GE(report.frames[0], 595);
  EXPECT_GT(report.mean_features[0], 24.0);

  const fs::path mav0 = fs::path(dir) / "data" / "mav0";
  fs::create_directories(mav0 / "cam0");
  fs::create_directories(mav0 / "imu0");
  fs::copy_file(calib + "/cam0.yaml", mav0 / "cam0" / "sensor.yaml");
  fs::copy_file(calib + "/imu0.yaml", mav0 / "imu0" / "sensor.yaml");
  fs::create_symlink(motion + "/mav0/imu0/data.csv", mav0 / "imu0" / "data.csv");
  const RigConfig rig = ResolveRigForDataset(dir + "/data", "");
  ASSERT_EQ(rig.modules.size(), 1u);
  EXPECT_EQ(rig.modules[0].id, "cam0");
  EXPECT_EQ(rig.modules[0].type, ModuleType::kMono);

  EstimatorConfig config = scenario.estimator;
  config.coordinator.total_features = 25;
  config.coordinator.min_features_per_camera = 25;
  WriteText(dir + "/data/estimator.yaml", EstimatorConfigToYaml(config));
  ASSERT_EQ(RunVinsm("run --quiet --dataset " + dir + "/data --tracks " + dir +
                         "/tracks.csv --out " + dir + "/out",
                     dir + "/run.log"),
            0)
      << ReadFile(dir + "/run.log");

  Diagnostics diag;
  const Trajectory estimate =
      ReadTrajectory(dir + "/out/trajectory.tum", TrajectoryFormat::kTum, &diag);
  const Trajectory truth = ReadTrajectory(motion + "/mav0/state_groundtruth_estimate0/data.csv",
                                          TrajectoryFormat::kEuroc, &diag);
  ASSERT_GT(estimate.size(), 150u);
  EvalOptions eval;
  eval.alignment = AlignmentType::kPosYaw;
  const Evaluation evaluation = EvaluateTrajectories(truth, estimate, eval);
  const double ate = evaluation.ape.stats.rmse;
  EXPECT_LT(ate, 0.15);
  // The platform rests for the first ~4.5 s of the IMU (3.5 s of the ground truth): the static
  // initialization starts at once, before the motion (issue 19; until then the first pose came
  // 20.9 s into the data, 17 s after the motion onset).
  const StartTimes& start = evaluation.start;
  EXPECT_LT(start.FirstPoseFromMotion(), 1.0);
  EXPECT_LT(start.FirstPoseFromStart(), 1.5);
  const std::string summary = ReadFile(dir + "/out/summary.json");
  EXPECT_NE(summary.find("\"initializations\": 1"), std::string::npos) << summary;
  EXPECT_NE(summary.find("\"resets\": 0"), std::string::npos) << summary;
  EXPECT_NE(summary.find("\"path\": \"static\""), std::string::npos) << summary;
  std::cout << "V1_02_medium 30 s, ideal mono tracks (25/frame): " << estimate.size()
            << " poses, ATE " << ate << " m, first pose " << start.FirstPoseFromStart()
            << " s after the data start, " << start.FirstPoseFromMotion()
            << " s from the motion onset\n";
}

}  // namespace
}  // namespace vinsm
