#include "vinsm/io/fault_injection.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <variant>

#include <opencv2/core.hpp>

#include "vinsm/core/error.h"
#include "vinsm/core/time.h"

namespace vinsm {
namespace {

// SplitMix64: independent seeds of the per-kind streams.
std::uint64_t Mix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

[[noreturn]] void Invalid(const std::string& key, double value, const std::string& expected) {
  throw Error("fault injection: " + key + " = " + std::to_string(value) + ": expected " + expected);
}

void CheckProbability(const std::string& key, double p) {
  if (!(p >= 0.0 && p <= 1.0)) Invalid(key, p, "a probability in [0, 1]");
}

void CheckNonNegative(const std::string& key, double v) {
  if (!(v >= 0.0) || !std::isfinite(v)) Invalid(key, v, "a finite value >= 0");
}

void CheckRange(const std::string& min_key, double min_v, const std::string& max_key,
                double max_v) {
  CheckNonNegative(min_key, min_v);
  CheckNonNegative(max_key, max_v);
  if (min_v > max_v) Invalid(min_key, min_v, "at most " + max_key + " = " + std::to_string(max_v));
}

void Fill(cv::Mat* image, double value) {
  if (!image->empty()) *image = cv::Mat(image->size(), image->type(), cv::Scalar::all(value));
}

}  // namespace

const char* ToString(InjectedFault kind) {
  switch (kind) {
    case InjectedFault::kCameraDropout:
      return "camera_dropout";
    case InjectedFault::kFrameJitter:
      return "frame_jitter";
    case InjectedFault::kReorder:
      return "reorder";
    case InjectedFault::kImuDuplicate:
      return "imu_duplicate";
    case InjectedFault::kImuDrop:
      return "imu_drop";
    case InjectedFault::kImuGap:
      return "imu_gap";
    case InjectedFault::kImuNonFinite:
      return "imu_non_finite";
    case InjectedFault::kFrameSaturated:
      return "frame_saturated";
    case InjectedFault::kFrameBlack:
      return "frame_black";
    case InjectedFault::kDepthHoles:
      return "depth_holes";
  }
  return "unknown";
}

void ValidateFaultInjectionOptions(const FaultInjectionOptions& o) {
  CheckNonNegative("start_s", o.start_s);
  if (!(o.stop_s > o.start_s)) Invalid("stop_s", o.stop_s, "more than start_s");
  CheckNonNegative("dropout_rate_hz", o.dropout_rate_hz);
  CheckRange("dropout_min_s", o.dropout_min_s, "dropout_max_s", o.dropout_max_s);
  CheckProbability("jitter_probability", o.jitter_probability);
  CheckRange("jitter_min_s", o.jitter_min_s, "jitter_max_s", o.jitter_max_s);
  if (o.jitter_max_s > 1.0) Invalid("jitter_max_s", o.jitter_max_s, "at most 1 s");
  CheckProbability("reorder_probability", o.reorder_probability);
  CheckRange("reorder_min_delay_s", o.reorder_min_delay_s, "reorder_max_delay_s",
             o.reorder_max_delay_s);
  if (o.reorder_max_delay_s > 10.0) {
    Invalid("reorder_max_delay_s", o.reorder_max_delay_s, "at most 10 s");
  }
  CheckProbability("imu_duplicate_probability", o.imu_duplicate_probability);
  CheckProbability("imu_drop_probability", o.imu_drop_probability);
  CheckNonNegative("imu_gap_rate_hz", o.imu_gap_rate_hz);
  CheckRange("imu_gap_min_s", o.imu_gap_min_s, "imu_gap_max_s", o.imu_gap_max_s);
  CheckProbability("imu_non_finite_probability", o.imu_non_finite_probability);
  CheckProbability("saturated_probability", o.saturated_probability);
  CheckProbability("black_probability", o.black_probability);
  CheckProbability("depth_holes_probability", o.depth_holes_probability);
  if (o.depth_holes_per_frame < 1) {
    Invalid("depth_holes_per_frame", o.depth_holes_per_frame, "at least 1");
  }
  if (!(o.depth_hole_size > 0.0 && o.depth_hole_size <= 1.0)) {
    Invalid("depth_hole_size", o.depth_hole_size, "a fraction in (0, 1]");
  }
}

std::ostream& operator<<(std::ostream& os, const FaultInjectionOptions& o) {
  os << "seed: " << o.seed << "\nstart_s: " << o.start_s << "\nstop_s: " << o.stop_s
     << "\ndropout_rate_hz: " << o.dropout_rate_hz << "\ndropout_min_s: " << o.dropout_min_s
     << "\ndropout_max_s: " << o.dropout_max_s << "\njitter_probability: " << o.jitter_probability
     << "\njitter_min_s: " << o.jitter_min_s << "\njitter_max_s: " << o.jitter_max_s
     << "\nreorder_probability: " << o.reorder_probability
     << "\nreorder_min_delay_s: " << o.reorder_min_delay_s
     << "\nreorder_max_delay_s: " << o.reorder_max_delay_s
     << "\nimu_duplicate_probability: " << o.imu_duplicate_probability
     << "\nimu_drop_probability: " << o.imu_drop_probability
     << "\nimu_gap_rate_hz: " << o.imu_gap_rate_hz << "\nimu_gap_min_s: " << o.imu_gap_min_s
     << "\nimu_gap_max_s: " << o.imu_gap_max_s
     << "\nimu_non_finite_probability: " << o.imu_non_finite_probability
     << "\nsaturated_probability: " << o.saturated_probability
     << "\nblack_probability: " << o.black_probability
     << "\ndepth_holes_probability: " << o.depth_holes_probability
     << "\ndepth_holes_per_frame: " << o.depth_holes_per_frame
     << "\ndepth_hole_size: " << o.depth_hole_size << "\n";
  return os;
}

FaultInjectingSource::FaultInjectingSource(std::unique_ptr<MeasurementSource> source,
                                           const FaultInjectionOptions& options)
    : source_(std::move(source)), options_(options) {
  if (!source_) throw Error("FaultInjectingSource: no source to wrap");
  ValidateFaultInjectionOptions(options_);
  for (std::size_t k = 0; k < kNumInjectedFaults; ++k) {
    rng_[k].seed(Mix64(options_.seed ^ Mix64(k + 1)));
  }
}

double FaultInjectingSource::Uniform(InjectedFault kind) {
  // 53 random bits: the std:: distributions are implementation-defined, this is not.
  return static_cast<double>(rng_[static_cast<std::size_t>(kind)]() >> 11) * 0x1.0p-53;
}

bool FaultInjectingSource::Happens(InjectedFault kind, double probability) {
  // No draw when the kind is off, so enabled kinds see the same stream whatever else is on.
  return probability > 0.0 && Uniform(kind) < probability;
}

bool FaultInjectingSource::Active(std::int64_t t_ns) const {
  const double t = NsToSec(t_ns - *first_ns_);
  return t >= options_.start_s && t < options_.stop_s;
}

bool FaultInjectingSource::InWindow(InjectedFault kind, double rate_hz, double min_s, double max_s,
                                    std::int64_t t_ns, Window* w) {
  if (rate_hz <= 0.0) return false;
  if (t_ns >= w->begin_ns && t_ns < w->end_ns) return true;
  // The first item after a window always passes: windows never merge, so each is seen.
  if (!w->passed_after) {
    w->passed_after = true;
    return false;
  }
  // Poisson starts: exponential waits from the end of the last window (or from start_s).
  const auto wait_ns = [&] { return SecToNs(-std::log(1.0 - Uniform(kind)) / rate_hz); };
  if (!w->scheduled) {
    w->scheduled = true;
    w->next_start_ns = *first_ns_ + SecToNs(options_.start_s) + wait_ns();
  }
  if (t_ns < w->next_start_ns || !Active(t_ns)) return false;
  w->begin_ns = t_ns;
  w->end_ns = t_ns + SecToNs(min_s + (max_s - min_s) * Uniform(kind));
  w->passed_after = false;
  w->next_start_ns = w->end_ns + wait_ns();
  Count(kind);
  return true;
}

void FaultInjectingSource::Schedule(std::int64_t key_ns, Measurement m) {
  pending_.emplace(std::make_pair(key_ns, arrivals_++), std::move(m));
}

void FaultInjectingSource::ProcessImu(ImuSample s) {
  if (InWindow(InjectedFault::kImuGap, options_.imu_gap_rate_hz, options_.imu_gap_min_s,
               options_.imu_gap_max_s, s.t_ns, &imu_gap_)) {
    ++imu_removed_in_gaps_;
    return;
  }
  const bool active = Active(s.t_ns);
  if (active && Happens(InjectedFault::kImuDrop, options_.imu_drop_probability)) {
    Count(InjectedFault::kImuDrop);
    return;
  }
  if (active && Happens(InjectedFault::kImuNonFinite, options_.imu_non_finite_probability)) {
    constexpr double kValues[] = {std::numeric_limits<double>::quiet_NaN(),
                                  std::numeric_limits<double>::infinity(),
                                  -std::numeric_limits<double>::infinity()};
    const auto pick = [&](int n) {
      return std::min(n - 1, static_cast<int>(Uniform(InjectedFault::kImuNonFinite) * n));
    };
    const int component = pick(6);
    const double value = kValues[pick(3)];
    (component < 3 ? s.gyro : s.accel)[component % 3] = value;
    Count(InjectedFault::kImuNonFinite);
  }
  const bool duplicate =
      active && Happens(InjectedFault::kImuDuplicate, options_.imu_duplicate_probability);
  std::int64_t key = s.t_ns;
  if (active && Happens(InjectedFault::kReorder, options_.reorder_probability)) {
    key += SecToNs(options_.reorder_min_delay_s +
                   (options_.reorder_max_delay_s - options_.reorder_min_delay_s) *
                       Uniform(InjectedFault::kReorder));
    Count(InjectedFault::kReorder);
  }
  if (duplicate) {
    Count(InjectedFault::kImuDuplicate);
    Schedule(key, s);
  }
  Schedule(key, s);
}

void FaultInjectingSource::ProcessFrame(CameraFrame f) {
  if (InWindow(InjectedFault::kCameraDropout, options_.dropout_rate_hz, options_.dropout_min_s,
               options_.dropout_max_s, f.t_ns, &dropouts_[f.module])) {
    ++frames_removed_;
    return;
  }
  if (!Active(f.t_ns)) {
    Schedule(f.t_ns, std::move(f));
    return;
  }
  if (!f.image.empty()) {
    // A frame is at most one of saturated / black; both streams draw for every frame.
    const bool saturated = Happens(InjectedFault::kFrameSaturated, options_.saturated_probability);
    const bool black = Happens(InjectedFault::kFrameBlack, options_.black_probability);
    if (saturated || black) {
      const double value = saturated ? 255.0 : 0.0;
      Fill(&f.image, value);
      Fill(&f.image_right, value);
      Count(saturated ? InjectedFault::kFrameSaturated : InjectedFault::kFrameBlack);
    }
  }
  if (!f.depth.empty() && Happens(InjectedFault::kDepthHoles, options_.depth_holes_probability)) {
    // A copy: the source may share the pixels with another consumer.
    f.depth = f.depth.clone();
    const double hole = f.depth.type() == CV_32FC1 ? std::numeric_limits<double>::quiet_NaN() : 0.0;
    const int w = std::max(1, static_cast<int>(options_.depth_hole_size * f.depth.cols));
    const int h = std::max(1, static_cast<int>(options_.depth_hole_size * f.depth.rows));
    for (int i = 0; i < options_.depth_holes_per_frame; ++i) {
      const int x = static_cast<int>(Uniform(InjectedFault::kDepthHoles) * (f.depth.cols - w + 1));
      const int y = static_cast<int>(Uniform(InjectedFault::kDepthHoles) * (f.depth.rows - h + 1));
      f.depth(cv::Rect(x, y, w, h)).setTo(cv::Scalar::all(hole));
    }
    Count(InjectedFault::kDepthHoles);
  }
  std::int64_t key = f.t_ns;
  if (Happens(InjectedFault::kFrameJitter, options_.jitter_probability)) {
    const double magnitude =
        options_.jitter_min_s +
        (options_.jitter_max_s - options_.jitter_min_s) * Uniform(InjectedFault::kFrameJitter);
    const double sign = Uniform(InjectedFault::kFrameJitter) < 0.5 ? -1.0 : 1.0;
    f.t_ns += SecToNs(sign * magnitude);
    key = f.t_ns;
    Count(InjectedFault::kFrameJitter);
  }
  if (Happens(InjectedFault::kReorder, options_.reorder_probability)) {
    key += SecToNs(options_.reorder_min_delay_s +
                   (options_.reorder_max_delay_s - options_.reorder_min_delay_s) *
                       Uniform(InjectedFault::kReorder));
    Count(InjectedFault::kReorder);
  }
  Schedule(key, std::move(f));
}

void FaultInjectingSource::Process(Measurement m) {
  const std::int64_t t_ns = MeasurementTime(m);
  if (!first_ns_) first_ns_ = t_ns;
  source_time_ns_ = std::max(source_time_ns_, t_ns);
  if (auto* imu = std::get_if<ImuSample>(&m)) {
    ProcessImu(*imu);
  } else {
    ProcessFrame(std::move(std::get<CameraFrame>(m)));
  }
}

std::optional<Measurement> FaultInjectingSource::Next() {
  // Later items of the source are stamped at least source_time_ns_, so their keys are at least
  // that minus the largest negative jitter: every pending key below that is final.
  const std::int64_t overtake_ns =
      options_.jitter_probability > 0.0 ? SecToNs(options_.jitter_max_s) : 0;
  while (true) {
    if (!pending_.empty() &&
        (source_done_ || pending_.begin()->first.first < source_time_ns_ - overtake_ns)) {
      auto node = pending_.extract(pending_.begin());
      return std::move(node.mapped());
    }
    if (source_done_) return std::nullopt;
    std::optional<Measurement> m = source_->Next();
    if (!m) {
      source_done_ = true;
      diagnostics_.Merge(source_->diagnostics());
      continue;
    }
    Process(std::move(*m));
  }
}

}  // namespace vinsm
