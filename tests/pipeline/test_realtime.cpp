// Real-time playback through the concurrent pipeline (docs/REALTIME.md): every frame and IMU
// sample accounted for, one IMU-rate output per sample once an estimate exists, the IMU-rate
// path answering while the back end solves, accuracy close to the sequential run. Label `tsan`.
#include <cstdint>
#include <fstream>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <thread>

#include <gtest/gtest.h>

#include "test_data.h"
#include "vinsm/config/estimator_config.h"
#include "vinsm/config/rig_config.h"
#include "vinsm/core/error.h"
#include "vinsm/core/time.h"
#include "vinsm/eval/evaluate.h"
#include "vinsm/io/asl.h"
#include "vinsm/io/trajectory.h"
#include "vinsm/pipeline/bounded_queue.h"
#include "vinsm/pipeline/realtime_runner.h"
#include "vinsm/pipeline/vio_pipeline.h"
#include "vinsm/pipeline/vio_runner.h"
#include "vinsm/sim/scenario.h"
#include "vinsm/sim/simulator.h"

namespace vinsm {
namespace {

// The first 12 s of ci_flight: rest (initialization), take-off and the first turns. Played at
// sensor rate, the run takes as long.
constexpr double kDurationS = 12.0;

double PosYawAte(const Trajectory& ref, const Trajectory& est) {
  EvalOptions options;
  options.alignment = AlignmentType::kPosYaw;
  return EvaluateTrajectories(ref, est, options).ape.stats.rmse;
}

int CountRows(const std::string& csv) {
  std::ifstream in(csv);
  std::string line;
  int rows = 0;
  while (std::getline(in, line)) rows += !line.empty() && line[0] != '#';
  return rows;
}

TEST(BoundedQueue, DropOldestHandsBackWhatItDropped) {
  BoundedQueue<int> q(2);
  std::optional<int> evicted;
  EXPECT_TRUE(q.PushOrDropOldest(1, &evicted));
  EXPECT_FALSE(evicted);
  EXPECT_TRUE(q.PushOrDropOldest(2, &evicted));
  EXPECT_TRUE(q.PushOrDropOldest(3, &evicted));
  ASSERT_TRUE(evicted);
  EXPECT_EQ(*evicted, 1);
  EXPECT_EQ(q.Dropped(), 1u);
  EXPECT_EQ(q.HighWater(), 2u);
  EXPECT_EQ(*q.Pop(), 2);
  EXPECT_EQ(q.HighWater(), 2u);  // the most it held, not its size
  q.Shutdown();
  EXPECT_FALSE(q.PushOrDropOldest(4, &evicted));
  EXPECT_EQ(*q.Pop(), 3);  // drained after shutdown
  EXPECT_FALSE(q.Pop());
}

TEST(BoundedQueue, ShutdownWakesABlockedConsumer) {
  BoundedQueue<int> q(1);
  std::optional<int> got = 0;
  std::thread consumer([&] { got = q.Pop(); });
  q.Shutdown();
  consumer.join();
  EXPECT_FALSE(got);
}

class Realtime : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    Dir() = testing::MakeTempDir("realtime");
    sim::SimOptions options;
    options.out_dir = Dir();
    options.overwrite = true;
    options.duration_s = kDurationS;
    sim::RunSimulation(sim::LoadScenario("ci_flight"), options);
  }
  static std::string& Dir() {
    static std::string dir;
    return dir;
  }
};

TEST_F(Realtime, EveryMeasurementAccountedForAndAccuracyCloseToSequential) {
  const std::string dir = Dir();
  const RigConfig rig = ResolveRigForDataset(dir, "");
  const EstimatorConfig config = LoadEstimatorConfig(dir + "/estimator.yaml");
  Diagnostics diag;
  const Trajectory gt = ReadTrajectory(dir + "/mav0/state_groundtruth_estimate0/data.csv",
                                       TrajectoryFormat::kEuroc, &diag);
  const std::vector<ImuSample> imu = ReadAslImu(dir + "/mav0/imu0/data.csv", &diag);

  auto sequential_source = OpenAslDataset(dir, rig);
  const RunResult sequential = RunVio(sequential_source.get(), rig, config);
  ASSERT_GT(sequential.trajectory.size(), 50u);

  auto source = OpenAslDataset(dir, rig);
  const std::thread::id caller = std::this_thread::get_id();
  std::size_t imu_callbacks = 0;
  bool callbacks_off_caller = true;
  RealtimeOptions realtime;
  realtime.imu_output = [&](std::int64_t, const ImuState&) {
    ++imu_callbacks;  // propagation thread only; read after the run
    callbacks_off_caller = callbacks_off_caller && std::this_thread::get_id() != caller;
  };
  const RealtimeRunResult out = RunVioRealtime(source.get(), rig, config, {}, realtime);
  const RunResult& r = out.run;
  const RealtimeStats& rt = out.realtime;
  EXPECT_GE(r.wall_s, 0.9 * kDurationS) << "played faster than sensor rate";

  // No frame lost without being counted, per camera.
  ASSERT_EQ(rt.modules.size(), rig.modules.size());
  for (std::size_t m = 0; m < rig.modules.size(); ++m) {
    const ModuleRealtimeStats& o = rt.modules[m];
    const ModuleRunStats& s = r.modules[m];
    SCOPED_TRACE(rig.modules[m].id);
    EXPECT_EQ(o.frames_released, CountRows(dir + "/mav0/" + rig.modules[m].folder + "/data.csv"));
    EXPECT_EQ(o.frames_released, s.frames_received + o.dropped_overload_frontend);
    EXPECT_EQ(s.frames_received, s.frames_forwarded + s.frames_dropped);
    EXPECT_EQ(s.frames_forwarded, o.frames_to_backend + o.dropped_overload_backend);
    EXPECT_GT(o.frames_to_backend, 0);
    std::cout << rig.modules[m].id << ": " << o.frames_released << " released, "
              << o.dropped_overload_frontend << " + " << o.dropped_overload_backend
              << " dropped for overload (front end + back end)\n";
  }
  ASSERT_GE(r.backend.initializations, 1);
  // How many frames become states depends on the machine's speed, as the accuracy below does:
  // Release keeps up with most frames; ThreadSanitizer runs 5-15x slower and drops most for
  // overload (counted above), and gave 14-20 states on the 2-core CI machine.
#ifndef __SANITIZE_THREAD__
  constexpr std::size_t kMinStates = 20;
#else
  constexpr std::size_t kMinStates = 5;
#endif
  ASSERT_GT(r.states.size(), kMinStates);

  // One IMU-rate output per IMU sample from the first one after an estimate was available:
  // the outputs are exactly the tail of the IMU stream, no sample skipped or repeated.
  ASSERT_EQ(rt.imu_samples, imu.size());
  ASSERT_EQ(r.imu_rate.size() + rt.imu_without_estimate, imu.size());
  ASSERT_GT(r.imu_rate.size(), imu.size() / 2);
  for (std::size_t k = 0; k < r.imu_rate.size(); ++k) {
    ASSERT_EQ(SecToNs(r.imu_rate[k].t), imu[rt.imu_without_estimate + k].t_ns) << "row " << k;
  }
  // The first output follows the first estimate by the pipeline latency, not by seconds.
  EXPECT_LT(r.imu_rate.front().t - NsToSec(r.states.front().t_ns), 0.5);
  EXPECT_EQ(imu_callbacks, r.imu_rate.size());
  EXPECT_TRUE(callbacks_off_caller);

  // Every queue stayed within its bound; no IMU sample was dropped on either path, and every
  // estimate the IMU-rate output received was re-based (none older than the kept samples).
  for (const QueueStats* q :
       {&rt.read_ahead, &rt.imu_output, &rt.backend_imu, &rt.backend_frames}) {
    EXPECT_GT(q->high_water, 0u);
    EXPECT_LE(q->high_water, q->capacity);
  }
  EXPECT_EQ(rt.imu_output.dropped, 0u);
  EXPECT_EQ(rt.backend_imu.dropped, 0u);
  int dropped_backend = 0;
  for (const ModuleRealtimeStats& o : rt.modules) dropped_backend += o.dropped_overload_backend;
  EXPECT_EQ(rt.backend_frames.dropped, static_cast<std::size_t>(dropped_backend));
  EXPECT_EQ(rt.imu_rate.stale_estimates, 0u);
  EXPECT_GE(rt.imu_rate.rebased, 1u);
  EXPECT_LT(rt.imu_rate.max_estimate_lag_s,
            NsToSec(imu[ImuRateOutput::kRecentSamples].t_ns - imu[0].t_ns));

  // The IMU-rate path does not wait for the optimizer: samples released during a solve are
  // answered before that solve ends. (A path that took a lock held during solves would answer
  // none of them; the fraction leaves room for a loaded machine.)
  EXPECT_EQ(rt.imu_latency.count, r.imu_rate.size());
  ASSERT_GT(rt.imu_latency_during_solve.count, 20u);
  EXPECT_GT(static_cast<double>(rt.imu_output_before_solve_end),
            0.5 * static_cast<double>(rt.imu_latency_during_solve.count));

  // Accuracy: frames dropped for overload and the wall-clock solver budget make the real-time
  // estimate differ from the sequential one; on this short cut both are centimetre-level, so
  // the bound is 3x the sequential ATE with a 5 cm floor (CI machines are loaded: more drops).
  const double ate_sequential = PosYawAte(gt, sequential.trajectory);
  const double ate = PosYawAte(gt, r.trajectory);
  const double ate_imu_rate = PosYawAte(gt, r.imu_rate);
#ifndef __SANITIZE_THREAD__
  EXPECT_LT(ate, std::max(3.0 * ate_sequential, 0.05));
  EXPECT_LT(ate_imu_rate, std::max(3.0 * ate_sequential, 0.05));
#else
  // ThreadSanitizer runs the pipeline 5-15x slower than real time, so most frames are dropped
  // for overload, as they should be; accuracy is checked by the Release build of this test.
  std::cout << "ThreadSanitizer build: accuracy not checked\n";
#endif

  // Latency is reported, not asserted: shared CI machines are loaded and the 1 ms target
  // (docs/REALTIME.md) is a property of the machine as much as of the code.
  std::cout << "ATE sequential " << ate_sequential << " m, real time " << ate << " m, IMU rate "
            << ate_imu_rate << " m\n"
            << "IMU-rate latency p50 " << rt.imu_latency.p50_ms << " ms, p99 "
            << rt.imu_latency.p99_ms << " ms, max " << rt.imu_latency.max_ms << " ms ("
            << rt.imu_latency.count << " samples); during solves p50 "
            << rt.imu_latency_during_solve.p50_ms << " ms, p99 "
            << rt.imu_latency_during_solve.p99_ms << " ms, max "
            << rt.imu_latency_during_solve.max_ms << " ms (" << rt.imu_latency_during_solve.count
            << " samples, " << rt.imu_output_before_solve_end
            << " answered before the solve ended)\n"
            << "back end busy " << rt.backend_busy_s << " s in " << rt.backend_calls
            << " calls, player at most " << rt.max_release_late_ms << " ms late, "
            << (rt.imu_thread_priority_granted ? "SCHED_FIFO" : "normal scheduling") << "\n";
  RecordProperty("imu_latency_p99_ms", std::to_string(rt.imu_latency.p99_ms));
  RecordProperty("imu_latency_during_solve_p99_ms",
                 std::to_string(rt.imu_latency_during_solve.p99_ms));
}

// The first `duration_s` of a source.
class CutSource : public MeasurementSource {
 public:
  CutSource(std::unique_ptr<MeasurementSource> source, double duration_s)
      : source_(std::move(source)), duration_ns_(SecToNs(duration_s)) {}
  std::optional<Measurement> Next() override {
    std::optional<Measurement> m = source_->Next();
    if (!m) return m;
    const std::int64_t t = MeasurementTime(*m);
    if (!start_) start_ = t;
    if (t - *start_ >= duration_ns_) return std::nullopt;
    return m;
  }

 private:
  std::unique_ptr<MeasurementSource> source_;
  std::int64_t duration_ns_;
  std::optional<std::int64_t> start_;
};

// The first 4 s of ci_flight (initialized after about 1 s): a third of the Realtime fixture's
// rendering, which dominates under ThreadSanitizer.
class RealtimeShort : public ::testing::Test {
 protected:
  static constexpr double kShortS = 4.0;
  static void SetUpTestSuite() {
    Dir() = testing::MakeTempDir("realtime_short");
    sim::SimOptions options;
    options.out_dir = Dir();
    options.overwrite = true;
    options.duration_s = kShortS;
    sim::RunSimulation(sim::LoadScenario("ci_flight"), options);
  }
  static std::string& Dir() {
    static std::string dir;
    return dir;
  }
};

// Issue 23: the real-time statistics (latencies, busy intervals) are kept online in a fixed
// size: playing 10x more data leaves their memory unchanged. At 6x speed (under a second).
TEST_F(RealtimeShort, TenTimesLongerPlaybackKeepsTheStatisticsSize) {
  const RigConfig rig = ResolveRigForDataset(Dir(), "");
  const EstimatorConfig config = LoadEstimatorConfig(Dir() + "/estimator.yaml");
  RealtimeOptions realtime;
  realtime.speed = 6.0;
  RunOptions options;
  options.keep_rows = false;
  const auto play = [&](double duration_s) {
    CutSource source(OpenAslDataset(Dir(), rig), duration_s);
    return RunVioRealtime(&source, rig, config, options, realtime);
  };
  const auto bytes = [](const RealtimeRunResult& r) {
    std::size_t n = sizeof(r.realtime) + r.realtime.HeapBytes() + sizeof(r.run.backend) +
                    r.run.backend.HeapBytes();
    for (const ModuleRunStats& m : r.run.modules) n += sizeof(m) + m.HeapBytes();
    return n;
  };
  const RealtimeRunResult short_run = play(0.1 * kShortS);
  const RealtimeRunResult long_run = play(kShortS);
  EXPECT_EQ(bytes(long_run), bytes(short_run));
  EXPECT_TRUE(long_run.run.imu_rate.empty());
  const RealtimeStats& s = short_run.realtime;
  const RealtimeStats& l = long_run.realtime;
  EXPECT_NEAR(static_cast<double>(l.imu_samples), 10.0 * static_cast<double>(s.imu_samples), 10.0);
  EXPECT_GT(l.backend_calls, s.backend_calls);  // how many depends on the machine (overload)
  EXPECT_EQ(l.imu_latency.count + l.imu_without_estimate, l.imu_samples);
  EXPECT_LE(l.imu_latency_during_solve.count, l.imu_latency.count);
  EXPECT_LE(l.imu_output_before_solve_end, l.imu_latency_during_solve.count);
  std::cout << "IMU samples " << s.imu_samples << " and " << l.imu_samples << ", back-end calls "
            << s.backend_calls << " and " << l.backend_calls << ", outputs " << s.imu_latency.count
            << " and " << l.imu_latency.count << ", during a solve "
            << l.imu_latency_during_solve.count << "; " << bytes(long_run) << " bytes\n";
}

// A source that fails part-way: the error reaches the caller and every thread stops.
class FailingSource : public MeasurementSource {
 public:
  std::optional<Measurement> Next() override {
    if (++count_ > 50) throw Error("failing source: row " + std::to_string(count_));
    ImuSample s;
    s.t_ns = count_ * 5'000'000LL;
    s.accel = -GravityW();
    return Measurement(s);
  }

 private:
  int count_ = 0;
};

TEST(RealtimeErrors, SourceErrorIsRethrownAfterAllThreadsStop) {
  const RigConfig rig = LoadRigConfig(std::string(VINSM_SOURCE_DIR) + "/config/euroc/rig.yaml");
  FailingSource source;
  RealtimeOptions realtime;
  realtime.speed = 10.0;
  EXPECT_THROW(RunVioRealtime(&source, rig, EstimatorConfig{}, {}, realtime), Error);
}

TEST(RealtimeErrors, NonPositiveSpeedIsRejected) {
  FailingSource source;
  RealtimeOptions realtime;
  realtime.speed = 0.0;
  EXPECT_THROW(RunVioRealtime(&source, RigConfig{}, EstimatorConfig{}, {}, realtime), Error);
}

}  // namespace
}  // namespace vinsm
