#include "vinsm/pipeline/input_guard.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <string>
#include <variant>

#include <fmt/format.h>

#include "vinsm/core/time.h"

namespace vinsm {
namespace {

// Intervals kept per sensor for its period, and the fewest that give one.
constexpr std::size_t kPeriodWindow = 15;
constexpr std::size_t kMinIntervals = 5;
// Image statistics look at every kStride-th pixel of every kStride-th row: enough for the
// fractions involved, and cheap next to the front end.
constexpr int kStride = 4;

std::string At(std::int64_t t_ns) { return fmt::format("t = {} ns", t_ns); }

// Fractions of the sampled 8-bit values at 0 and at 255 (all channels).
std::pair<double, double> ExtremeFractions(const cv::Mat& image) {
  std::size_t zeros = 0;
  std::size_t full = 0;
  std::size_t n = 0;
  const int values = image.cols * image.channels();
  for (int r = 0; r < image.rows; r += kStride) {
    const std::uint8_t* row = image.ptr<std::uint8_t>(r);
    for (int c = 0; c < values; c += kStride) {
      zeros += row[c] == 0;
      full += row[c] == 255;
      ++n;
    }
  }
  if (n == 0) return {0.0, 0.0};
  return {static_cast<double>(zeros) / static_cast<double>(n),
          static_cast<double>(full) / static_cast<double>(n)};
}

// Fraction of the sampled depth pixels that are invalid (0, negative or not finite).
double InvalidDepthFraction(const cv::Mat& depth) {
  const bool is_float = depth.type() == CV_32FC1;
  if (!is_float && depth.type() != CV_16UC1) return 0.0;
  std::size_t invalid = 0;
  std::size_t n = 0;
  for (int r = 0; r < depth.rows; r += kStride) {
    for (int c = 0; c < depth.cols; c += kStride) {
      const double z = is_float ? static_cast<double>(depth.at<float>(r, c))
                                : static_cast<double>(depth.at<std::uint16_t>(r, c));
      invalid += !(z > 0.0) || !std::isfinite(z);
      ++n;
    }
  }
  return n == 0 ? 0.0 : static_cast<double>(invalid) / static_cast<double>(n);
}

}  // namespace

void InputGuard::PeriodEstimate::Add(std::int64_t interval_ns) {
  intervals_.push_back(interval_ns);
  if (intervals_.size() > kPeriodWindow) intervals_.pop_front();
}

std::optional<double> InputGuard::PeriodEstimate::PeriodNs() const {
  if (intervals_.size() < kMinIntervals) return std::nullopt;
  std::array<std::int64_t, kPeriodWindow> sorted;
  const auto end = std::copy(intervals_.begin(), intervals_.end(), sorted.begin());
  const auto mid = sorted.begin() + (end - sorted.begin()) / 2;
  std::nth_element(sorted.begin(), mid, end);
  return static_cast<double>(*mid);
}

InputGuard::InputGuard(MeasurementSource* source, const RigConfig& rig,
                       const InputGuardOptions& options)
    : source_(source), rig_(rig), options_(options), modules_(rig.modules.size()) {}

std::optional<Measurement> InputGuard::Next() {
  if (!source_) return std::nullopt;
  while (std::optional<Measurement> m = source_->Next()) {
    if (Admit(&*m)) return m;
  }
  return std::nullopt;
}

bool InputGuard::Admit(Measurement* m) {
  const bool accepted = std::holds_alternative<ImuSample>(*m)
                            ? AcceptImu(std::get<ImuSample>(*m))
                            : AcceptFrame(&std::get<CameraFrame>(*m));
  if (!accepted) return false;
  const std::int64_t t_ns = MeasurementTime(*m);
  if (!newest_ns_ || t_ns > *newest_ns_) newest_ns_ = t_ns;
  return true;
}

bool InputGuard::AcceptImu(const ImuSample& s) {
  if (!s.gyro.allFinite() || !s.accel.allFinite()) {
    diagnostics_.Warn("imu_non_finite", At(s.t_ns) + ": IMU sample with a NaN or inf value");
    return false;
  }
  if (last_imu_ns_) {
    if (s.t_ns == *last_imu_ns_) {
      diagnostics_.Warn("imu_duplicate", At(s.t_ns) + ": second IMU sample at this stamp");
      return false;
    }
    if (s.t_ns < *last_imu_ns_) {
      diagnostics_.Warn("imu_out_of_order",
                        fmt::format("{}: IMU sample {:.4f} s before the last", At(s.t_ns),
                                    NsToSec(*last_imu_ns_ - s.t_ns)));
      return false;
    }
    const std::int64_t dt = s.t_ns - *last_imu_ns_;
    const std::optional<double> period = imu_period_.PeriodNs();
    if (NsToSec(dt) > options_.max_imu_gap_s) {
      diagnostics_.Warn("imu_gap",
                        fmt::format("{}: no IMU data for {:.3f} s", At(s.t_ns), NsToSec(dt)));
    } else if (period && static_cast<double>(dt) > 1.5 * *period) {
      diagnostics_.Warn("imu_missing",
                        fmt::format("{}: {} IMU sample(s) missing", At(s.t_ns),
                                    std::lround(static_cast<double>(dt) / *period) - 1));
    } else {
      imu_period_.Add(dt);
    }
  }
  last_imu_ns_ = s.t_ns;
  return true;
}

bool InputGuard::CheckImageSize(const CameraFrame& f, const cv::Mat& image, int width, int height,
                                const char* which) {
  if (image.empty() || width <= 0 || height <= 0) return true;
  if (image.cols == width && image.rows == height) return true;
  diagnostics_.Warn(
      "frame_bad_size",
      fmt::format("{}: module '{}' {} image is {}x{}, its calibration {}x{}", At(f.t_ns),
                  rig_.modules[f.module].id, which, image.cols, image.rows, width, height));
  return false;
}

bool InputGuard::AcceptFrame(CameraFrame* f) {
  if (f->module < 0 || f->module >= static_cast<int>(modules_.size())) {
    diagnostics_.Warn("frame_bad_module",
                      fmt::format("{}: frame of module index {}, the rig has {}", At(f->t_ns),
                                  f->module, modules_.size()));
    return false;
  }
  ModuleTrack& track = modules_[f->module];
  const ModuleCalib& calib = rig_.modules[f->module];
  if (track.last_ns && f->t_ns <= *track.last_ns) {
    diagnostics_.Warn("frame_out_of_order",
                      fmt::format("{}: module '{}' frame not after its previous one ({} ns)",
                                  At(f->t_ns), calib.id, *track.last_ns));
    return false;
  }
  // Timing is judged against every frame the camera delivered, dropped ones included: a
  // camera sending black frames has not gone silent.
  const std::optional<std::int64_t> previous_ns = track.seen_ns;
  if (newest_ns_ && f->t_ns < *newest_ns_) {
    const double late_s = NsToSec(*newest_ns_ - f->t_ns);
    const bool dropped = late_s > options_.max_frame_lateness_s;
    diagnostics_.Warn(dropped ? "frame_out_of_order" : "frame_late",
                      fmt::format("{}: module '{}' frame {:.4f} s older than the stream",
                                  At(f->t_ns), calib.id, late_s));
    if (dropped) return false;
  }
  track.seen_ns = f->t_ns;
  if (!CheckImageSize(*f, f->image, calib.cam0.width, calib.cam0.height, "left") ||
      !CheckImageSize(*f, f->depth, calib.cam0.width, calib.cam0.height, "depth") ||
      (calib.cam1 &&
       !CheckImageSize(*f, f->image_right, calib.cam1->width, calib.cam1->height, "right"))) {
    return false;
  }
  for (const cv::Mat* image : {&f->image, &f->image_right}) {
    if (image->empty() || image->depth() != CV_8U) continue;
    const auto [black, saturated] = ExtremeFractions(*image);
    if (black >= options_.uniform_fraction || saturated >= options_.uniform_fraction) {
      const bool is_black = black >= options_.uniform_fraction;
      diagnostics_.Warn(
          is_black ? "frame_black" : "frame_saturated",
          fmt::format("{}: module '{}' image {:.0f} % {}", At(f->t_ns), calib.id,
                      100.0 * (is_black ? black : saturated), is_black ? "black" : "saturated"));
      return false;
    }
  }
  if (!f->depth.empty()) {
    const double invalid = InvalidDepthFraction(f->depth);
    if (invalid > options_.max_depth_invalid_fraction) {
      diagnostics_.Warn("depth_holes", fmt::format("{}: module '{}' depth {:.0f} % invalid",
                                                   At(f->t_ns), calib.id, 100.0 * invalid));
    }
  }
  CheckFrameTiming(*f, previous_ns, &track);
  track.last_ns = f->t_ns;
  return true;
}

void InputGuard::CheckFrameTiming(const CameraFrame& f, std::optional<std::int64_t> previous_ns,
                                  ModuleTrack* track) {
  const ModuleCalib& calib = rig_.modules[f.module];
  const std::optional<double> period = track->period.PeriodNs();
  if (previous_ns && period) {
    const double since_last = static_cast<double>(f.t_ns - *previous_ns);
    if (since_last > options_.camera_gap_periods * *period) {
      diagnostics_.Warn("camera_gap", fmt::format("{}: module '{}' frames resume after {:.3f} s",
                                                  At(f.t_ns), calib.id, since_last * 1e-9));
      track->reference_ns = f.t_ns;  // a re-plugged camera may restart its clock
      return;
    }
  }
  if (track->reference_ns) {
    const std::int64_t elapsed = f.t_ns - *track->reference_ns;
    if (period) {
      const double k = std::max(1.0, std::round(static_cast<double>(elapsed) / *period));
      const double residual = static_cast<double>(elapsed) - k * *period;
      if (std::abs(residual) > options_.jitter_tolerance * *period) {
        diagnostics_.Warn("frame_jitter",
                          fmt::format("{}: module '{}' stamp {:.4f} s off its frame clock",
                                      At(f.t_ns), calib.id, residual * 1e-9));
        return;  // the reference stays on the regular clock
      }
      if (k == 1.0) track->period.Add(elapsed);
    } else {
      track->period.Add(elapsed);
    }
  }
  track->reference_ns = f.t_ns;
}

}  // namespace vinsm
