// Issue 23 ("Hours on a robot"): the run statistics have a fixed size, so a run 10x longer
// leaves their memory unchanged while their counts grow.
#include <cstddef>
#include <cstdint>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "vinsm/config/estimator_config.h"
#include "vinsm/config/rig_config.h"
#include "vinsm/io/tracks.h"
#include "vinsm/pipeline/vio_runner.h"
#include "vinsm/sim/ideal_tracks.h"
#include "vinsm/sim/imu_synth.h"
#include "vinsm/sim/scenario.h"
#include "vinsm/sim/simulator.h"

namespace vinsm {
namespace {

class ImuSource : public MeasurementSource {
 public:
  explicit ImuSource(std::vector<ImuSample> imu) : imu_(std::move(imu)) {}
  std::optional<Measurement> Next() override {
    if (next_ >= imu_.size()) return std::nullopt;
    return Measurement(imu_[next_++]);
  }

 private:
  std::vector<ImuSample> imu_;
  std::size_t next_ = 0;
};

// Bytes of the run's statistics: the objects themselves and the heap memory they own.
std::size_t StatsBytes(const RunResult& r) {
  std::size_t bytes = sizeof(r.backend) + r.backend.HeapBytes();
  for (const ModuleRunStats& m : r.modules) bytes += sizeof(m) + m.HeapBytes();
  return bytes;
}

// `duration_s` of the timing_3cam preset's first camera (20 Hz mono, ideal tracks, no images)
// through RunVioOnTracks without rows (a long or live run), with a window of 10 frames and two
// solver iterations: the 15 s run takes about 4 s.
RunResult RunIdealTracks(double duration_s) {
  sim::SimOptions options;
  options.seed = 6;
  options.duration_s = duration_s;
  const sim::Scenario original = sim::LoadScenario("timing_3cam");
  sim::Scenario scenario = original;
  sim::ApplySimOptions(options, &scenario);
  const std::unique_ptr<sim::MotionModel> motion = sim::BuildMotion(&scenario);
  std::vector<ImuSample> imu;
  std::vector<GroundTruthState> truth;
  sim::SynthesizeImu(*motion, scenario.start_ns, *scenario.duration_s, scenario.rig.imu,
                     scenario.imu, sim::DeriveSeed(scenario.seed, sim::kSeedRigWide, sim::kSeedImu),
                     &imu, &truth);
  const std::string tracks = testing::TempDir() + "/bounded_stats_tracks.csv";
  sim::IdealTracksOptions ideal;
  sim::WriteIdealTracks(original, options, ideal, tracks);
  const RigConfig rig = sim::GivenRig(scenario);
  const std::vector<FrameMeasurement> frames = ReadTracks(tracks, rig, nullptr);
  ImuSource source(std::move(imu));
  RunOptions run;
  run.keep_rows = false;
  run.cameras = {0};
  EstimatorConfig config = scenario.estimator;
  config.backend.window_size = 10;
  config.backend.max_solver_iterations = 2;
  return RunVioOnTracks(&source, frames, rig, config, run);
}

TEST(BoundedStats, TenTimesLongerRunKeepsTheStatisticsSize) {
  const RunResult short_run = RunIdealTracks(1.5);
  const RunResult long_run = RunIdealTracks(15.0);
  ASSERT_EQ(long_run.modules.size(), 1u);
  EXPECT_EQ(StatsBytes(long_run), StatsBytes(short_run));
  // ... while they saw 10x as much: every frame, every solve.
  for (std::size_t m = 0; m < long_run.modules.size(); ++m) {
    const ModuleRunStats& s = short_run.modules[m];
    const ModuleRunStats& l = long_run.modules[m];
    EXPECT_EQ(l.coordinator_ms.count(), static_cast<std::uint64_t>(l.frames_received));
    EXPECT_GE(l.coordinator_ms.count(), 9 * s.coordinator_ms.count()) << l.id;
  }
  const backend::EstimatorStats& s = short_run.backend;
  const backend::EstimatorStats& l = long_run.backend;
  std::cout << "solves: " << s.solver_ms.count() << " in 1.5 s, " << l.solver_ms.count()
            << " in 15 s; " << StatsBytes(long_run) << " bytes of statistics\n";
  // Initialized after about 2 s: the short run has not solved yet, the long one solves.
  EXPECT_EQ(l.initializations, 1);
  EXPECT_GT(l.solver_ms.count(), 200u);
  EXPECT_GT(l.solver_ms.count(), 9 * s.solver_ms.count());
  EXPECT_GT(l.ceres_ms.count(), 9 * s.ceres_ms.count());
  EXPECT_GT(l.marginalization_ms.count(), 0u);
  // Much less than the vectors they replace (8 B per value): 4 + 3 x 2 series.
  EXPECT_LT(StatsBytes(long_run), 100u * 1024u);
}

}  // namespace
}  // namespace vinsm
