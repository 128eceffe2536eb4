// Fault injection (issue 9, docs/RELIABILITY.md "Fault injection"): FaultInjectingSource injects
// each kind as configured (seeded, counted), InputGuard drops and counts what the pipeline must
// not see, and every kind injected into a simulated flight is survived: the run ends in bounded
// time, the guard counts the faults, and the estimate is within its bound after them (or the
// failure is reported as a reset).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <limits>
#include <memory>
#include <set>
#include <sstream>
#include <string>
#include <variant>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "test_data.h"
#include "vinsm/config/estimator_config.h"
#include "vinsm/config/rig_config.h"
#include "vinsm/core/error.h"
#include "vinsm/core/time.h"
#include "vinsm/eval/evaluate.h"
#include "vinsm/io/asl.h"
#include "vinsm/io/fault_injection.h"
#include "vinsm/io/trajectory.h"
#include "vinsm/pipeline/input_guard.h"
#include "vinsm/pipeline/vio_runner.h"
#include "vinsm/sim/scenario.h"
#include "vinsm/sim/simulator.h"

namespace vinsm {
namespace {

namespace fs = std::filesystem;

constexpr std::int64_t kT0 = 1'000'000'000'000;
constexpr std::int64_t kImuPeriodNs = 5'000'000;  // 200 Hz

class VectorSource : public MeasurementSource {
 public:
  explicit VectorSource(std::vector<Measurement> items) : items_(std::move(items)) {}
  std::optional<Measurement> Next() override {
    if (next_ >= items_.size()) return std::nullopt;
    return items_[next_++];
  }
  std::size_t SizeHint() const override { return items_.size(); }

 private:
  std::vector<Measurement> items_;
  std::size_t next_ = 0;
};

constexpr int kWidth = 32;
constexpr int kHeight = 24;

// Module 0: mono 20 Hz; module 1: RGB-D 10 Hz (depth 1.5 m in mm); images kWidth x kHeight.
RigConfig TestRig() {
  RigConfig rig;
  rig.source = "test rig";
  for (const char* id : {"cam", "rgbd"}) {
    ModuleCalib m;
    m.id = id;
    m.cam0.width = kWidth;
    m.cam0.height = kHeight;
    rig.modules.push_back(m);
  }
  rig.modules[0].rate_hz = 20.0;
  rig.modules[1].type = ModuleType::kRgbd;
  rig.modules[1].rate_hz = 10.0;
  return rig;
}

// `duration_s` of IMU at 200 Hz and the two modules' frames (textured random images), in
// stream order (IMU first at equal stamps).
std::vector<Measurement> SyntheticStream(double duration_s) {
  std::vector<Measurement> out;
  cv::RNG rng(7);
  const std::int64_t end = kT0 + SecToNs(duration_s);
  std::int64_t next_frame[2] = {kT0 + 1'000'000, kT0 + 3'000'000};
  const std::int64_t frame_period[2] = {50'000'000, 100'000'000};
  for (std::int64_t t = kT0; t < end; t += kImuPeriodNs) {
    ImuSample s;
    s.t_ns = t;
    s.gyro = Eigen::Vector3d(0.01, -0.02, 0.03);
    s.accel = Eigen::Vector3d(0.1, 0.0, 9.81);
    out.push_back(s);
    for (int m = 0; m < 2; ++m) {
      if (next_frame[m] >= t + kImuPeriodNs) continue;
      CameraFrame f;
      f.module = m;
      f.t_ns = next_frame[m];
      f.image = cv::Mat(kHeight, kWidth, CV_8UC1);
      rng.fill(f.image, cv::RNG::UNIFORM, 20, 230);
      if (m == 1) f.depth = cv::Mat(kHeight, kWidth, CV_16UC1, cv::Scalar(1500));
      out.push_back(f);
      next_frame[m] += frame_period[m];
    }
  }
  return out;
}

std::vector<Measurement> Drain(MeasurementSource* source) {
  std::vector<Measurement> out;
  while (auto m = source->Next()) out.push_back(std::move(*m));
  return out;
}

// The synthetic stream through an injector with `options`; *keep (if given) points to the
// injector for its counts, valid until the next call.
std::vector<Measurement> Inject(const FaultInjectionOptions& options, double duration_s = 10.0,
                                FaultInjectingSource** keep = nullptr) {
  static std::unique_ptr<FaultInjectingSource> last;
  last = std::make_unique<FaultInjectingSource>(
      std::make_unique<VectorSource>(SyntheticStream(duration_s)), options);
  std::vector<Measurement> out = Drain(last.get());
  if (keep) *keep = last.get();
  return out;
}

std::vector<ImuSample> ImuOf(const std::vector<Measurement>& items) {
  std::vector<ImuSample> out;
  for (const Measurement& m : items) {
    if (const auto* s = std::get_if<ImuSample>(&m)) out.push_back(*s);
  }
  return out;
}

std::vector<CameraFrame> FramesOf(const std::vector<Measurement>& items, int module = -1) {
  std::vector<CameraFrame> out;
  for (const Measurement& m : items) {
    const auto* f = std::get_if<CameraFrame>(&m);
    if (f && (module < 0 || f->module == module)) out.push_back(*f);
  }
  return out;
}

bool Uniform(const cv::Mat& image, double value) {
  double lo = 0.0;
  double hi = 0.0;
  cv::minMaxLoc(image, &lo, &hi);
  return lo == value && hi == value;
}

double InvalidFraction(const cv::Mat& depth) {
  return 1.0 - static_cast<double>(cv::countNonZero(depth)) / static_cast<double>(depth.total());
}

// ---- the wrapper -------------------------------------------------------------------------------

TEST(FaultInjectingSource, OffPassesTheStreamThroughUnchanged) {
  const std::vector<Measurement> in = SyntheticStream(3.0);
  FaultInjectingSource source(std::make_unique<VectorSource>(in), {});
  const std::vector<Measurement> out = Drain(&source);
  ASSERT_EQ(out.size(), in.size());
  for (std::size_t i = 0; i < in.size(); ++i) {
    ASSERT_EQ(MeasurementTime(out[i]), MeasurementTime(in[i])) << i;
    ASSERT_EQ(out[i].index(), in[i].index()) << i;
  }
  for (std::size_t k = 0; k < kNumInjectedFaults; ++k) {
    EXPECT_EQ(source.injected(static_cast<InjectedFault>(k)), 0u);
  }
}

TEST(FaultInjectingSource, DroppedImuSamplesAreCounted) {
  FaultInjectionOptions o;
  o.imu_drop_probability = 0.1;
  FaultInjectingSource* source = nullptr;
  const std::vector<Measurement> out = Inject(o, 10.0, &source);
  const std::size_t in_imu = ImuOf(SyntheticStream(10.0)).size();
  const std::size_t n = source->injected(InjectedFault::kImuDrop);
  EXPECT_EQ(ImuOf(out).size(), in_imu - n);
  EXPECT_NEAR(static_cast<double>(n), 0.1 * in_imu, 0.025 * in_imu);  // > 5 sigma
  EXPECT_EQ(FramesOf(out).size(), FramesOf(SyntheticStream(10.0)).size());
}

TEST(FaultInjectingSource, DuplicatedImuSamplesFollowTheirOriginal) {
  FaultInjectionOptions o;
  o.imu_duplicate_probability = 0.05;
  FaultInjectingSource* source = nullptr;
  const std::vector<ImuSample> imu = ImuOf(Inject(o, 10.0, &source));
  std::size_t pairs = 0;
  for (std::size_t i = 1; i < imu.size(); ++i) {
    if (imu[i].t_ns == imu[i - 1].t_ns) {
      ++pairs;
      EXPECT_EQ(imu[i].gyro, imu[i - 1].gyro);
    }
  }
  const std::size_t n = source->injected(InjectedFault::kImuDuplicate);
  EXPECT_GT(n, 50u);
  EXPECT_EQ(pairs, n);
  EXPECT_EQ(imu.size(), ImuOf(SyntheticStream(10.0)).size() + n);
}

TEST(FaultInjectingSource, NonFiniteValuesReplaceOneComponent) {
  FaultInjectionOptions o;
  o.imu_non_finite_probability = 0.05;
  FaultInjectingSource* source = nullptr;
  const std::vector<ImuSample> imu = ImuOf(Inject(o, 10.0, &source));
  std::size_t bad = 0;
  std::set<std::string> seen;
  for (const ImuSample& s : imu) {
    int non_finite = 0;
    for (int i = 0; i < 3; ++i) {
      for (const double v : {s.gyro[i], s.accel[i]}) {
        if (std::isfinite(v)) continue;
        ++non_finite;
        seen.insert(std::isnan(v) ? "nan" : v > 0 ? "+inf" : "-inf");
      }
    }
    EXPECT_LE(non_finite, 1);
    bad += non_finite > 0;
  }
  EXPECT_GT(bad, 50u);
  EXPECT_EQ(bad, source->injected(InjectedFault::kImuNonFinite));
  EXPECT_EQ(seen.size(), 3u);
}

TEST(FaultInjectingSource, ImuGapsLastTheirConfiguredLength) {
  FaultInjectionOptions o;
  o.imu_gap_rate_hz = 0.5;
  o.stop_s = 28.0;  // every gap ends before the stream does
  FaultInjectingSource* source = nullptr;
  const std::vector<Measurement> out = Inject(o, 30.0, &source);
  const std::vector<ImuSample> imu = ImuOf(out);
  std::size_t gaps = 0;
  for (std::size_t i = 1; i < imu.size(); ++i) {
    const double dt = NsToSec(imu[i].t_ns - imu[i - 1].t_ns);
    if (dt <= NsToSec(kImuPeriodNs) + 1e-9) continue;
    ++gaps;
    EXPECT_GE(dt, o.imu_gap_min_s);
    EXPECT_LE(dt, o.imu_gap_max_s + NsToSec(kImuPeriodNs) + 1e-9);
  }
  EXPECT_GE(gaps, 5u);
  EXPECT_EQ(gaps, source->injected(InjectedFault::kImuGap));
  EXPECT_EQ(imu.size() + source->imu_removed_in_gaps(), ImuOf(SyntheticStream(30.0)).size());
  EXPECT_EQ(FramesOf(out).size(), FramesOf(SyntheticStream(30.0)).size());
}

TEST(FaultInjectingSource, CameraDropoutsRemoveWindowsOfOneModule) {
  FaultInjectionOptions o;
  o.dropout_rate_hz = 0.3;
  o.dropout_min_s = 0.3;
  o.dropout_max_s = 1.5;
  o.stop_s = 28.0;
  FaultInjectingSource* source = nullptr;
  const std::vector<Measurement> out = Inject(o, 30.0, &source);
  std::size_t windows = 0;
  const double period_s[2] = {0.05, 0.1};
  for (int m = 0; m < 2; ++m) {
    const std::vector<CameraFrame> frames = FramesOf(out, m);
    for (std::size_t i = 1; i < frames.size(); ++i) {
      const double dt = NsToSec(frames[i].t_ns - frames[i - 1].t_ns);
      if (dt < 1.5 * period_s[m]) continue;
      ++windows;
      EXPECT_GE(dt, o.dropout_min_s) << "module " << m;
      EXPECT_LE(dt, o.dropout_max_s + period_s[m] + 1e-9) << "module " << m;
    }
  }
  EXPECT_GE(windows, 8u);
  EXPECT_EQ(windows, source->injected(InjectedFault::kCameraDropout));
  EXPECT_EQ(FramesOf(out).size() + source->frames_removed(),
            FramesOf(SyntheticStream(30.0)).size());
  EXPECT_EQ(ImuOf(out).size(), ImuOf(SyntheticStream(30.0)).size());
}

TEST(FaultInjectingSource, JitteredStampsStayInStreamOrder) {
  FaultInjectionOptions o;
  o.jitter_probability = 0.2;
  o.jitter_min_s = 0.004;
  o.jitter_max_s = 0.02;
  FaultInjectingSource* source = nullptr;
  const std::vector<Measurement> out = Inject(o, 10.0, &source);
  for (std::size_t i = 1; i < out.size(); ++i) {
    ASSERT_GE(MeasurementTime(out[i]), MeasurementTime(out[i - 1])) << i;
  }
  const std::vector<CameraFrame> in = FramesOf(SyntheticStream(10.0));
  std::vector<CameraFrame> frames = FramesOf(out);
  ASSERT_EQ(frames.size(), in.size());
  // Jitter moves a frame by at most 20 ms, less than half a period: sort back per module.
  std::stable_sort(frames.begin(), frames.end(),
                   [](const CameraFrame& a, const CameraFrame& b) { return a.module < b.module; });
  std::vector<CameraFrame> ref = in;
  std::stable_sort(ref.begin(), ref.end(),
                   [](const CameraFrame& a, const CameraFrame& b) { return a.module < b.module; });
  std::size_t moved = 0;
  bool both_signs[2] = {false, false};
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const double d = NsToSec(frames[i].t_ns - ref[i].t_ns);
    if (d == 0.0) continue;
    ++moved;
    both_signs[d > 0.0] = true;
    EXPECT_GE(std::abs(d), o.jitter_min_s - 1e-9);
    EXPECT_LE(std::abs(d), o.jitter_max_s + 1e-9);
  }
  EXPECT_GT(moved, 20u);
  EXPECT_EQ(moved, source->injected(InjectedFault::kFrameJitter));
  EXPECT_TRUE(both_signs[0] && both_signs[1]);
}

TEST(FaultInjectingSource, ReorderedItemsArriveLateAndNothingIsLost) {
  FaultInjectionOptions o;
  o.reorder_probability = 0.02;
  o.stop_s = 9.0;  // every delayed item has later ones to overtake
  FaultInjectingSource* source = nullptr;
  const std::vector<Measurement> out = Inject(o, 10.0, &source);
  std::size_t late = 0;
  std::int64_t newest = std::numeric_limits<std::int64_t>::min();
  std::multiset<std::int64_t> stamps;
  for (const Measurement& m : out) {
    const std::int64_t t = MeasurementTime(m);
    stamps.insert(t);
    if (t < newest) {
      ++late;
      EXPECT_LE(NsToSec(newest - t), o.reorder_max_delay_s + 1e-9);
    }
    newest = std::max(newest, t);
  }
  EXPECT_GT(late, 20u);
  EXPECT_EQ(late, source->injected(InjectedFault::kReorder));
  std::multiset<std::int64_t> expected;
  for (const Measurement& m : SyntheticStream(10.0)) expected.insert(MeasurementTime(m));
  EXPECT_EQ(stamps, expected);
}

TEST(FaultInjectingSource, SaturatedBlackAndHoledImagesAreNewBuffers) {
  const std::vector<Measurement> in = SyntheticStream(10.0);
  FaultInjectionOptions o;
  o.saturated_probability = 0.1;
  o.black_probability = 0.1;
  o.depth_holes_probability = 0.3;
  FaultInjectingSource source(std::make_unique<VectorSource>(in), o);
  const std::vector<CameraFrame> frames = FramesOf(Drain(&source));
  std::size_t saturated = 0;
  std::size_t black = 0;
  std::size_t holed = 0;
  for (const CameraFrame& f : frames) {
    saturated += Uniform(f.image, 255.0);
    black += Uniform(f.image, 0.0);
    if (f.depth.empty() || cv::countNonZero(f.depth) == static_cast<int>(f.depth.total())) continue;
    ++holed;
    // Two holes of 40 % x 40 %, possibly overlapping.
    EXPECT_GE(InvalidFraction(f.depth), 0.12);
    EXPECT_LE(InvalidFraction(f.depth), 0.33);
  }
  EXPECT_GT(saturated, 5u);
  EXPECT_GT(black, 5u);
  EXPECT_GT(holed, 5u);
  EXPECT_EQ(saturated, source.injected(InjectedFault::kFrameSaturated));
  EXPECT_EQ(black, source.injected(InjectedFault::kFrameBlack));
  EXPECT_EQ(holed, source.injected(InjectedFault::kDepthHoles));
  // The wrapped source's pixels are untouched.
  for (const CameraFrame& f : FramesOf(in)) {
    EXPECT_FALSE(Uniform(f.image, 255.0) || Uniform(f.image, 0.0));
    if (!f.depth.empty()) {
      EXPECT_EQ(cv::countNonZero(f.depth), static_cast<int>(f.depth.total()));
    }
  }
}

FaultInjectionOptions Everything(std::uint64_t seed) {
  FaultInjectionOptions o;
  o.seed = seed;
  o.dropout_rate_hz = 0.2;
  o.jitter_probability = 0.1;
  o.reorder_probability = 0.01;
  o.imu_duplicate_probability = 0.02;
  o.imu_drop_probability = 0.02;
  o.imu_gap_rate_hz = 0.2;
  o.imu_non_finite_probability = 0.02;
  o.saturated_probability = 0.05;
  o.black_probability = 0.05;
  o.depth_holes_probability = 0.2;
  return o;
}

std::string Fingerprint(const std::vector<Measurement>& items) {
  std::ostringstream os;
  for (const Measurement& m : items) {
    os << MeasurementTime(m);
    if (const auto* s = std::get_if<ImuSample>(&m)) {
      os << "i" << s->gyro.sum() << "," << s->accel.sum();
    } else {
      const auto& f = std::get<CameraFrame>(m);
      os << "f" << f.module << "," << cv::sum(f.image)[0] << ","
         << (f.depth.empty() ? 0.0 : cv::sum(f.depth)[0]);
    }
    os << ";";
  }
  return os.str();
}

TEST(FaultInjectingSource, SameSeedSameFaultsOtherSeedOthers) {
  const std::string a = Fingerprint(Inject(Everything(5), 10.0));
  EXPECT_EQ(a, Fingerprint(Inject(Everything(5), 10.0)));
  EXPECT_NE(a, Fingerprint(Inject(Everything(6), 10.0)));
}

TEST(FaultInjectingSource, KindsDrawFromIndependentStreams) {
  FaultInjectionOptions only_jitter;
  only_jitter.jitter_probability = 0.1;
  FaultInjectionOptions with_drops = only_jitter;
  with_drops.imu_drop_probability = 0.2;
  const auto frames = [](const FaultInjectionOptions& o) {
    std::vector<Measurement> out;
    for (const CameraFrame& f : FramesOf(Inject(o))) out.push_back(f);
    return Fingerprint(out);
  };
  EXPECT_EQ(frames(only_jitter), frames(with_drops));
}

TEST(FaultInjectingSource, FaultsOnlyBetweenStartAndStop) {
  FaultInjectionOptions o = Everything(3);
  o.dropout_rate_hz = 0.0;  // a window begun before stop_s may run past it
  o.imu_gap_rate_hz = 0.0;
  o.imu_drop_probability = 0.5;
  o.jitter_probability = 0.5;
  o.start_s = 2.0;
  o.stop_s = 4.0;
  FaultInjectingSource* source = nullptr;
  const std::vector<Measurement> out = Inject(o, 6.0, &source);
  const std::vector<Measurement> in = SyntheticStream(6.0);
  std::set<std::int64_t> in_stamps;
  for (const Measurement& m : in) in_stamps.insert(MeasurementTime(m));
  std::set<std::int64_t> out_stamps;
  for (const Measurement& m : out) out_stamps.insert(MeasurementTime(m));
  for (const std::int64_t t : in_stamps) {
    const double rel = NsToSec(t - kT0);
    if (rel < 1.9 || rel >= 4.1) {
      EXPECT_TRUE(out_stamps.count(t)) << "at " << rel << " s";
    }
  }
  for (const std::int64_t t : out_stamps) {
    const double rel = NsToSec(t - kT0);
    if (rel < 1.9 || rel >= 4.1) {
      EXPECT_TRUE(in_stamps.count(t)) << "at " << rel << " s";
    }
  }
  EXPECT_GT(source->injected(InjectedFault::kImuDrop), 100u);
}

TEST(FaultInjectingSource, InvalidOptionsNameTheKey) {
  const auto message = [](const std::function<void(FaultInjectionOptions*)>& change) {
    FaultInjectionOptions o;
    change(&o);
    try {
      ValidateFaultInjectionOptions(o);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_NE(message([](auto* o) { o->jitter_probability = 1.5; }).find("jitter_probability"),
            std::string::npos);
  EXPECT_NE(message([](auto* o) { o->imu_gap_min_s = 2.0; }).find("imu_gap_min_s"),
            std::string::npos);
  EXPECT_NE(message([](auto* o) { o->dropout_rate_hz = -1.0; }).find("dropout_rate_hz"),
            std::string::npos);
  EXPECT_NE(message([](auto* o) { o->stop_s = 0.0; }).find("stop_s"), std::string::npos);
  EXPECT_NE(message([](auto* o) {
              o->imu_drop_probability = std::numeric_limits<double>::quiet_NaN();
            }).find("imu_drop_probability"),
            std::string::npos);
  EXPECT_NE(message([](auto* o) { o->depth_hole_size = 0.0; }).find("depth_hole_size"),
            std::string::npos);
  EXPECT_EQ(message([](auto*) {}), "accepted");
  EXPECT_THROW(FaultInjectingSource(std::make_unique<VectorSource>(SyntheticStream(1.0)),
                                    [] {
                                      FaultInjectionOptions o;
                                      o.black_probability = 2.0;
                                      return o;
                                    }()),
               Error);
}

TEST(FaultInjectingSource, OptionsPrintOneLinePerKey) {
  FaultInjectionOptions o;
  o.imu_gap_rate_hz = 0.25;
  std::ostringstream os;
  os << o;
  const std::string text = os.str();
  EXPECT_NE(text.find("imu_gap_rate_hz: 0.25\n"), std::string::npos);
  EXPECT_NE(text.find("seed: 1\n"), std::string::npos);
  EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), 23);
  EXPECT_STREQ(ToString(InjectedFault::kDepthHoles), "depth_holes");
}

// ---- the guard ---------------------------------------------------------------------------------

std::vector<Measurement> Guarded(const std::vector<Measurement>& in, Diagnostics* diag) {
  VectorSource source(in);
  InputGuard guard(&source, TestRig());
  std::vector<Measurement> out = Drain(&guard);
  *diag = guard.diagnostics();
  return out;
}

TEST(InputGuard, CleanStreamPassesWithoutWarnings) {
  const std::vector<Measurement> in = SyntheticStream(5.0);
  Diagnostics diag;
  EXPECT_EQ(Guarded(in, &diag).size(), in.size());
  EXPECT_EQ(diag.Total(), 0u) << (diag.Messages().empty() ? "" : diag.Messages().front());
}

// Inserts `m` before the item at `i` of `items`.
void InsertAt(std::vector<Measurement>* items, std::size_t i, Measurement m) {
  items->insert(items->begin() + static_cast<std::ptrdiff_t>(i), std::move(m));
}

std::size_t IndexAt(const std::vector<Measurement>& items, double rel_s) {
  const std::int64_t t = kT0 + SecToNs(rel_s);
  return static_cast<std::size_t>(
      std::find_if(items.begin(), items.end(),
                   [&](const Measurement& m) { return MeasurementTime(m) >= t; }) -
      items.begin());
}

TEST(InputGuard, DropsAndCountsBadImuSamples) {
  std::vector<Measurement> in = SyntheticStream(5.0);
  // A NaN sample and an inf sample (extra, so the stream is otherwise complete), a duplicate,
  // a sample from the past; then a missing sample and a 0.3 s gap.
  ImuSample bad = std::get<ImuSample>(in[IndexAt(in, 1.0)]);
  bad.accel.x() = std::numeric_limits<double>::quiet_NaN();
  bad.t_ns += 1000;
  InsertAt(&in, IndexAt(in, 1.0) + 1, bad);
  bad.accel.x() = 0.0;
  bad.gyro.z() = -std::numeric_limits<double>::infinity();
  bad.t_ns += 1000;
  InsertAt(&in, IndexAt(in, 1.0) + 2, bad);
  const std::size_t i_dup = IndexAt(in, 2.0);
  InsertAt(&in, i_dup + 1, in[i_dup]);
  ImuSample past = std::get<ImuSample>(in[IndexAt(in, 2.5)]);
  InsertAt(&in, IndexAt(in, 2.7), past);
  in.erase(in.begin() + static_cast<std::ptrdiff_t>(IndexAt(in, 3.0)));
  in.erase(in.begin() + static_cast<std::ptrdiff_t>(IndexAt(in, 4.0)),
           in.begin() + static_cast<std::ptrdiff_t>(IndexAt(in, 4.3)));
  Diagnostics diag;
  const std::vector<ImuSample> out = ImuOf(Guarded(in, &diag));
  EXPECT_EQ(diag.Count("imu_non_finite"), 2u);
  EXPECT_EQ(diag.Count("imu_duplicate"), 1u);
  EXPECT_EQ(diag.Count("imu_out_of_order"), 1u);
  EXPECT_EQ(diag.Count("imu_missing"), 1u);
  EXPECT_EQ(diag.Count("imu_gap"), 1u);
  EXPECT_EQ(ImuOf(in).size() - out.size(), 4u);
  for (std::size_t i = 1; i < out.size(); ++i) {
    ASSERT_GT(out[i].t_ns, out[i - 1].t_ns);
    ASSERT_TRUE(out[i].gyro.allFinite() && out[i].accel.allFinite());
  }
}

CameraFrame& FrameNear(std::vector<Measurement>* items, int module, double rel_s) {
  for (std::size_t i = IndexAt(*items, rel_s); i < items->size(); ++i) {
    auto* f = std::get_if<CameraFrame>(&(*items)[i]);
    if (f && f->module == module) return *f;
  }
  throw Error("no frame");
}

TEST(InputGuard, DropsAndCountsBadFrames) {
  std::vector<Measurement> in = SyntheticStream(8.0);
  FrameNear(&in, 0, 1.0).image = cv::Mat(kHeight, kWidth, CV_8UC1, cv::Scalar(255));
  FrameNear(&in, 0, 1.5).image = cv::Mat(kHeight, kWidth, CV_8UC1, cv::Scalar(0));
  FrameNear(&in, 1, 2.0).image = cv::Mat(kHeight / 2, kWidth, CV_8UC1, cv::Scalar(100));
  FrameNear(&in, 1, 2.5).module = 5;
  FrameNear(&in, 1, 3.0).depth(cv::Rect(0, 0, kWidth / 2, kHeight / 2)).setTo(0);
  // A second frame of module 0 with the stamp of its previous one, a frame 0.2 s late, a frame
  // 0.02 s late (passed), a frame 15 ms off its clock (passed), and 0.5 s without module 1.
  CameraFrame copy = FrameNear(&in, 0, 3.5);
  InsertAt(&in, IndexAt(in, 3.52), copy);
  CameraFrame late = FrameNear(&in, 0, 4.0);
  late.t_ns -= SecToNs(0.2) + 1;
  late.module = 1;
  InsertAt(&in, IndexAt(in, 4.01), late);
  CameraFrame slightly = FrameNear(&in, 1, 4.5);
  in.erase(std::find_if(in.begin(), in.end(), [&](const Measurement& m) {
    const auto* f = std::get_if<CameraFrame>(&m);
    return f && f->module == 1 && f->t_ns == slightly.t_ns;
  }));
  InsertAt(&in, IndexAt(in, NsToSec(slightly.t_ns - kT0) + 0.02), slightly);
  CameraFrame jittered = FrameNear(&in, 0, 5.0);
  in.erase(std::find_if(in.begin(), in.end(), [&](const Measurement& m) {
    const auto* f = std::get_if<CameraFrame>(&m);
    return f && f->module == 0 && f->t_ns == jittered.t_ns;
  }));
  jittered.t_ns += SecToNs(0.015);
  InsertAt(&in, IndexAt(in, NsToSec(jittered.t_ns - kT0)), jittered);
  for (std::size_t i = IndexAt(in, 6.0); i < IndexAt(in, 6.5);) {
    const auto* f = std::get_if<CameraFrame>(&in[i]);
    if (f && f->module == 1) {
      in.erase(in.begin() + static_cast<std::ptrdiff_t>(i));
    } else {
      ++i;
    }
  }
  Diagnostics diag;
  const std::vector<CameraFrame> out = FramesOf(Guarded(in, &diag));
  EXPECT_EQ(diag.Count("frame_saturated"), 1u);
  EXPECT_EQ(diag.Count("frame_black"), 1u);
  EXPECT_EQ(diag.Count("frame_bad_size"), 1u);
  EXPECT_EQ(diag.Count("frame_bad_module"), 1u);
  EXPECT_EQ(diag.Count("depth_holes"), 1u);
  EXPECT_EQ(diag.Count("frame_out_of_order"), 2u);
  EXPECT_EQ(diag.Count("frame_late"), 1u);
  EXPECT_EQ(diag.Count("frame_jitter"), 1u);
  EXPECT_EQ(diag.Count("camera_gap"), 1u);
  EXPECT_EQ(diag.Total(), 10u);
  EXPECT_EQ(FramesOf(in).size() - out.size(), 6u);
  std::int64_t last[2] = {0, 0};
  for (const CameraFrame& f : out) {
    ASSERT_TRUE(f.module == 0 || f.module == 1);
    ASSERT_GT(f.t_ns, last[f.module]);
    last[f.module] = f.t_ns;
  }
}

// What the guard reports for each injected kind on the synthetic stream: every injected fault
// once (imu_drop: adjacent drops are one missing stretch).
struct GuardCase {
  std::function<void(FaultInjectionOptions*)> enable;
  InjectedFault kind;
  std::vector<std::string> warnings;  // their sum equals the injected count
};

std::vector<GuardCase> GuardCases() {
  return {
      {[](auto* o) { o->dropout_rate_hz = 0.3; }, InjectedFault::kCameraDropout, {"camera_gap"}},
      {[](auto* o) {
         o->jitter_probability = 0.1;
         o->jitter_min_s = 0.012;
         o->jitter_max_s = 0.02;
       },
       InjectedFault::kFrameJitter,
       {"frame_jitter"}},
      {[](auto* o) { o->reorder_probability = 0.01; },
       InjectedFault::kReorder,
       {"imu_out_of_order", "frame_out_of_order"}},
      {[](auto* o) { o->imu_duplicate_probability = 0.02; },
       InjectedFault::kImuDuplicate,
       {"imu_duplicate"}},
      {[](auto* o) { o->imu_drop_probability = 0.01; }, InjectedFault::kImuDrop, {"imu_missing"}},
      {[](auto* o) { o->imu_gap_rate_hz = 0.5; }, InjectedFault::kImuGap, {"imu_gap"}},
      {[](auto* o) { o->imu_non_finite_probability = 0.02; },
       InjectedFault::kImuNonFinite,
       {"imu_non_finite"}},
      {[](auto* o) { o->saturated_probability = 0.05; },
       InjectedFault::kFrameSaturated,
       {"frame_saturated"}},
      {[](auto* o) { o->black_probability = 0.05; }, InjectedFault::kFrameBlack, {"frame_black"}},
      {[](auto* o) { o->depth_holes_probability = 0.3; },
       InjectedFault::kDepthHoles,
       {"depth_holes"}},
  };
}

TEST(InputGuard, CountsEveryInjectedKind) {
  for (const GuardCase& c : GuardCases()) {
    FaultInjectionOptions o;
    o.start_s = 1.0;  // the guard has learnt the sensor periods
    o.stop_s = 17.0;  // every window ends before the stream does
    c.enable(&o);
    FaultInjectingSource source(std::make_unique<VectorSource>(SyntheticStream(20.0)), o);
    InputGuard guard(&source, TestRig());
    Drain(&guard);
    const std::size_t injected = source.injected(c.kind);
    std::size_t counted = 0;
    for (const std::string& w : c.warnings) counted += guard.diagnostics().Count(w);
    EXPECT_GT(injected, 5u) << ToString(c.kind);
    if (c.kind == InjectedFault::kImuDrop) {
      EXPECT_LE(counted, injected);
      EXPECT_GE(counted, injected * 9 / 10) << ToString(c.kind);
    } else {
      EXPECT_EQ(counted, injected) << ToString(c.kind);
    }
  }
}

// The ROS node pushes its released stream through Admit: every kind is dropped, passed and
// counted exactly as when the guard pulls the same stream.
TEST(InputGuard, AdmitOnPushedInputEqualsNextOnPulledInput) {
  for (const GuardCase& c : GuardCases()) {
    FaultInjectionOptions o;
    o.start_s = 1.0;
    o.stop_s = 17.0;
    c.enable(&o);
    FaultInjectingSource pulled_source(std::make_unique<VectorSource>(SyntheticStream(20.0)), o);
    InputGuard pulled(&pulled_source, TestRig());
    const std::vector<Measurement> expected = Drain(&pulled);
    FaultInjectingSource pushed_source(std::make_unique<VectorSource>(SyntheticStream(20.0)), o);
    InputGuard pushed(nullptr, TestRig());
    EXPECT_FALSE(pushed.Next().has_value());
    std::vector<std::int64_t> admitted;
    for (Measurement m : Drain(&pushed_source)) {
      if (pushed.Admit(&m)) admitted.push_back(MeasurementTime(m));
    }
    std::vector<std::int64_t> expected_stamps;
    for (const Measurement& m : expected) expected_stamps.push_back(MeasurementTime(m));
    EXPECT_EQ(admitted, expected_stamps) << ToString(c.kind);
    EXPECT_EQ(pushed.diagnostics().Counts(), pulled.diagnostics().Counts()) << ToString(c.kind);
    EXPECT_GT(pushed.diagnostics().Total(), 0u) << ToString(c.kind);
  }
}

// ---- end to end: the simulated flight ----------------------------------------------------------

// 10 s of ci_flight (three cameras: mono, stereo, RGB-D; rest, take-off, the first turn),
// rendered once per build of this test: ctest runs every case in its own process.
constexpr double kFlightS = 10.0;
// Faults in [kFaultStart, kFaultStop) s of the flight (the estimator initializes at 2.7 s). The
// posyaw ATE must stay within kAteBound over the flight (kGapAteBound with IMU gaps: a restart
// is placed by dead reckoning across the gap) and within kRecoveredAteBound after kRecovered,
// when every gap or dropout has ended. Measured without faults: 0.0044 m and 0.0017 m.
constexpr double kFaultStart = 3.5;
constexpr double kFaultStop = 6.5;
constexpr double kRecovered = 8.0;
constexpr double kAteBound = 0.02;
constexpr double kGapAteBound = 0.15;
constexpr double kRecoveredAteBound = 0.01;

std::string FlightDataset() {
  const fs::path exe = fs::read_symlink("/proc/self/exe");
  const auto built = fs::last_write_time(exe).time_since_epoch().count();
  const fs::path cache = fs::path(VINSM_BINARY_DIR) / "test_cache";
  const std::string prefix = fmt::format("fault_ci_flight_{:.0f}s_", kFlightS);
  const fs::path dir = cache / (prefix + std::to_string(built));
  if (fs::exists(dir / "complete")) return dir.string();
  fs::create_directories(cache);
  for (const auto& entry : fs::directory_iterator(cache)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind(prefix, 0) == 0 && name.find(".tmp") == std::string::npos) {
      std::error_code ec;
      fs::remove_all(entry.path(), ec);  // an older build's data
    }
  }
  const fs::path tmp = dir.string() + ".tmp" + std::to_string(::getpid());
  sim::SimOptions options;
  options.out_dir = tmp.string();
  options.overwrite = true;
  options.duration_s = kFlightS;
  sim::RunSimulation(sim::LoadScenario("ci_flight"), options);
  std::ofstream(tmp / "complete") << "ok\n";
  std::error_code ec;
  fs::rename(tmp, dir, ec);  // another process may have won the race: use its copy
  if (ec) fs::remove_all(tmp);
  return dir.string();
}

double PosYawAte(const Trajectory& ref, const Trajectory& est) {
  EvalOptions options;
  options.alignment = AlignmentType::kPosYaw;
  return EvaluateTrajectories(ref, est, options).ape.stats.rmse;
}

struct FlightCase {
  const char* name;
  std::function<void(FaultInjectionOptions*)> enable;
  InjectedFault kind;
  std::vector<std::string> counted;  // guard warnings of the injected faults
  std::vector<std::string> allowed;  // other warnings they may cause
  // Checks the reported resets; `imu` are the IMU stamps the pipeline was given.
  std::function<void(const RunResult&, const std::vector<std::int64_t>& imu)> check;
};

// Passes a source through, recording the IMU stamps.
class ImuTap : public MeasurementSource {
 public:
  explicit ImuTap(MeasurementSource* source) : source_(source) {}
  std::optional<Measurement> Next() override {
    std::optional<Measurement> m = source_->Next();
    if (m && std::holds_alternative<ImuSample>(*m)) stamps.push_back(MeasurementTime(*m));
    return m;
  }
  std::vector<std::int64_t> stamps;

 private:
  MeasurementSource* source_;
};

void CountedOnce(const RunResult& r, const std::vector<std::string>& kinds, std::size_t injected) {
  std::size_t counted = 0;
  for (const std::string& k : kinds) counted += r.input.Count(k);
  EXPECT_EQ(counted, injected);
}

std::vector<FlightCase> FlightCases() {
  const auto no_reset = [](const RunResult& r, const std::vector<std::int64_t>&) {
    EXPECT_EQ(r.backend.resets, 0);
  };
  return {
      {"camera_dropout",
       [](auto* o) {
         o->dropout_rate_hz = 0.5;
         o->dropout_max_s = 1.0;
       },
       InjectedFault::kCameraDropout,
       {"camera_gap"},
       {},
       no_reset},
      {"frame_jitter",
       [](auto* o) {
         o->jitter_probability = 0.1;
         o->jitter_min_s = 0.012;
         o->jitter_max_s = 0.02;
       },
       InjectedFault::kFrameJitter,
       {"frame_jitter"},
       {},
       no_reset},
      {"reorder",
       [](auto* o) { o->reorder_probability = 0.01; },
       InjectedFault::kReorder,
       {"imu_out_of_order", "frame_out_of_order"},
       {"imu_missing"},
       no_reset},
      {"imu_duplicate",
       [](auto* o) { o->imu_duplicate_probability = 0.02; },
       InjectedFault::kImuDuplicate,
       {"imu_duplicate"},
       {},
       no_reset},
      {"imu_drop",
       [](auto* o) { o->imu_drop_probability = 0.02; },
       InjectedFault::kImuDrop,
       {"imu_missing"},
       {},
       no_reset},
      {"imu_gap",
       [](auto* o) { o->imu_gap_rate_hz = 1.0; },
       InjectedFault::kImuGap,
       {"imu_gap"},
       {},
       [](const RunResult& r, const std::vector<std::int64_t>& imu) {
         // Gaps over 0.2 s restart the estimator (docs/RELIABILITY.md), unless it is still
         // re-initializing after the previous one.
         int long_gaps = 0;
         std::string gaps;
         for (std::size_t i = 1; i < imu.size(); ++i) {
           const double dt = NsToSec(imu[i] - imu[i - 1]);
           if (dt > 0.05) gaps += fmt::format(" {:.3f}", dt);
           long_gaps += dt > 0.2;
         }
         std::cout << "IMU gaps (s):" << gaps << "\n";
         EXPECT_GE(long_gaps, 1);
         EXPECT_GE(r.backend.resets, 1);
         EXPECT_LE(r.backend.resets, long_gaps);
       }},
      {"imu_non_finite",
       [](auto* o) { o->imu_non_finite_probability = 0.02; },
       InjectedFault::kImuNonFinite,
       {"imu_non_finite"},
       {"imu_missing"},
       no_reset},
      {"frame_saturated",
       [](auto* o) { o->saturated_probability = 0.05; },
       InjectedFault::kFrameSaturated,
       {"frame_saturated"},
       {},
       no_reset},
      {"frame_black",
       [](auto* o) { o->black_probability = 0.05; },
       InjectedFault::kFrameBlack,
       {"frame_black"},
       {},
       no_reset},
      {"depth_holes",
       [](auto* o) { o->depth_holes_probability = 0.3; },
       InjectedFault::kDepthHoles,
       {"depth_holes"},
       {},
       no_reset},
  };
}

class FaultyFlight : public ::testing::TestWithParam<std::size_t> {};

TEST_P(FaultyFlight, IsSurvived) {
  const FlightCase c = FlightCases()[GetParam()];
  const std::string dir = FlightDataset();
  const RigConfig rig = ResolveRigForDataset(dir, "");
  const EstimatorConfig config = LoadEstimatorConfig(dir + "/estimator.yaml");
  FaultInjectionOptions options;
  options.seed = 11;
  options.start_s = kFaultStart;
  options.stop_s = kFaultStop;
  c.enable(&options);
  FaultInjectingSource source(OpenAslDataset(dir, rig), options);
  ImuTap tap(&source);
  const RunResult r = RunVio(&tap, rig, config);
  const std::size_t injected = source.injected(c.kind);

  // Bounded time (a hang would also hit ctest's timeout); faults counted, nothing else flagged.
  EXPECT_LT(r.wall_s, 60.0);
  EXPECT_GE(injected, 3u);
  if (c.kind == InjectedFault::kImuDrop) {
    std::size_t counted = r.input.Count("imu_missing");
    EXPECT_LE(counted, injected);
    EXPECT_GE(counted, injected * 9 / 10);
  } else {
    CountedOnce(r, c.counted, injected);
  }
  for (const auto& [kind, n] : r.input.Counts()) {
    const bool expected = std::count(c.counted.begin(), c.counted.end(), kind) +
                              std::count(c.allowed.begin(), c.allowed.end(), kind) >
                          0;
    EXPECT_TRUE(expected) << n << " unexpected '" << kind << "' warnings";
  }
  EXPECT_EQ(source.diagnostics().Total(), 0u);

  // The outputs stay well formed...
  for (std::size_t i = 1; i < r.trajectory.size(); ++i) {
    ASSERT_GT(r.trajectory[i].t, r.trajectory[i - 1].t) << "row " << i;
  }
  for (std::size_t i = 0; i < r.imu_rate.size(); ++i) {
    ASSERT_TRUE(r.imu_rate[i].T_w_b.p.allFinite()) << "IMU-rate row " << i;
    if (i > 0) {
      ASSERT_GT(r.imu_rate[i].t, r.imu_rate[i - 1].t) << "IMU-rate row " << i;
    }
  }
  // ... and the estimate recovers, or the failure is reported.
  c.check(r, tap.stamps);
  Diagnostics diag;
  const Trajectory gt = ReadTrajectory(dir + "/mav0/state_groundtruth_estimate0/data.csv",
                                       TrajectoryFormat::kEuroc, &diag);
  Trajectory recovered;
  for (const StampedPose& p : r.trajectory) {
    if (p.t >= gt.front().t + kRecovered) recovered.push_back(p);
  }
  ASSERT_GT(recovered.size(), 50u) << "no estimate after the faults";
  const double ate = PosYawAte(gt, r.trajectory);
  const double ate_recovered = PosYawAte(gt, recovered);
  EXPECT_LT(ate, c.kind == InjectedFault::kImuGap ? kGapAteBound : kAteBound);
  EXPECT_LT(ate_recovered, kRecoveredAteBound);
  const bool survived = !::testing::Test::HasFailure();
  std::cout << fmt::format(
      "| {} | {} | {} | {} | {:.4f} | {:.4f} | {:.1f} | {} |\n", c.name, injected,
      [&] {
        std::size_t n = 0;
        for (const std::string& k : c.counted) n += r.input.Count(k);
        return n;
      }(),
      r.backend.resets, ate, ate_recovered, r.wall_s, survived ? injected : 0);
  RecordProperty("injected", std::to_string(injected));
  RecordProperty("survived", std::to_string(survived ? injected : 0));
}

INSTANTIATE_TEST_SUITE_P(EveryKind, FaultyFlight, ::testing::Range<std::size_t>(0, 10),
                         [](const ::testing::TestParamInfo<std::size_t>& param) {
                           return std::string(FlightCases()[param.param].name);
                         });

TEST(FaultyFlight, EveryKindHasACase) {
  std::set<InjectedFault> kinds;
  for (const FlightCase& c : FlightCases()) kinds.insert(c.kind);
  EXPECT_EQ(kinds.size(), kNumInjectedFaults);
}

}  // namespace
}  // namespace vinsm
