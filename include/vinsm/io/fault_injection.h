#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <ostream>
#include <random>
#include <utility>

#include "vinsm/io/measurement_source.h"

namespace vinsm {

/// The kinds of faults FaultInjectingSource injects (docs/RELIABILITY.md, "Fault injection").
enum class InjectedFault {
  kCameraDropout,   ///< a window of one module's frames removed: unplugged, then re-plugged
  kFrameJitter,     ///< a frame stamp moved by jitter_min_s..jitter_max_s (either sign)
  kReorder,         ///< an item delivered late: after items stamped up to its delay later
  kImuDuplicate,    ///< an IMU sample delivered twice
  kImuDrop,         ///< one IMU sample removed
  kImuGap,          ///< every IMU sample of an imu_gap_min_s..imu_gap_max_s window removed
  kImuNonFinite,    ///< one gyro / accel component replaced by NaN, +inf or -inf
  kFrameSaturated,  ///< every pixel of the frame's image(s) 255
  kFrameBlack,      ///< every pixel of the frame's image(s) 0
  kDepthHoles,      ///< rectangular holes in a depth image (0, or NaN in a CV_32FC1 image)
};
constexpr std::size_t kNumInjectedFaults = 10;
/// Stable snake_case name ("camera_dropout", ...).
const char* ToString(InjectedFault kind);

/// What to inject. Every kind is off by default; each has a rate (windows started per second,
/// per module for dropouts) or a probability per eligible item, plus its parameters. Each kind
/// draws from its own random stream of `seed`, so enabling one kind does not move another's
/// faults. Times are seconds from the first item of the stream.
struct FaultInjectionOptions {
  std::uint64_t seed = 1;
  /// Faults start only in [start_s, stop_s) (windows begun before stop_s run to their end).
  double start_s = 0.0;
  double stop_s = std::numeric_limits<double>::infinity();

  double dropout_rate_hz = 0.0;  ///< per module, dropout windows started per second
  double dropout_min_s = 0.2;
  double dropout_max_s = 2.0;

  double jitter_probability = 0.0;  ///< per frame
  double jitter_min_s = 0.002;      ///< |stamp change| uniform in [min, max], random sign
  double jitter_max_s = 0.010;

  double reorder_probability = 0.0;  ///< per item (IMU sample or frame)
  double reorder_min_delay_s = 0.06;
  double reorder_max_delay_s = 0.3;

  double imu_duplicate_probability = 0.0;  ///< per IMU sample
  double imu_drop_probability = 0.0;       ///< per IMU sample
  double imu_gap_rate_hz = 0.0;            ///< gaps started per second
  double imu_gap_min_s = 0.1;
  double imu_gap_max_s = 1.0;
  double imu_non_finite_probability = 0.0;  ///< per IMU sample

  double saturated_probability = 0.0;    ///< per frame with an image
  double black_probability = 0.0;        ///< per frame with an image
  double depth_holes_probability = 0.0;  ///< per frame with a depth image
  int depth_holes_per_frame = 2;
  double depth_hole_size = 0.4;  ///< side of a hole as a fraction of the image's width / height
};

/// Throws vinsm::Error naming the option ("fault injection: imu_gap_min_s = 2: ...") for a
/// probability outside [0, 1], a negative or non-finite rate or duration, min > max, or an
/// empty [start_s, stop_s).
void ValidateFaultInjectionOptions(const FaultInjectionOptions& options);
/// One "key: value" line per option.
std::ostream& operator<<(std::ostream& os, const FaultInjectionOptions& options);

/// A MeasurementSource that wraps another and injects faults into its stream (tests, soak
/// runs). Jittered stamps stay in time order (the item is re-sorted, as a driver would deliver
/// it); delayed items (kReorder) break the order on purpose. Items are held back only as long
/// as a jittered or delayed item may still have to overtake them. counts() says what was
/// injected; diagnostics() receives the wrapped source's warnings at the end of the stream.
class FaultInjectingSource : public MeasurementSource {
 public:
  /// Throws vinsm::Error for invalid options (ValidateFaultInjectionOptions).
  FaultInjectingSource(std::unique_ptr<MeasurementSource> source,
                       const FaultInjectionOptions& options);

  std::optional<Measurement> Next() override;
  std::size_t SizeHint() const override { return source_->SizeHint(); }

  /// Faults injected so far, per kind (a dropout or gap window counts once).
  std::size_t injected(InjectedFault kind) const {
    return injected_[static_cast<std::size_t>(kind)];
  }
  /// Items removed by dropout windows (frames) and by gap windows (IMU samples).
  std::size_t frames_removed() const { return frames_removed_; }
  std::size_t imu_removed_in_gaps() const { return imu_removed_in_gaps_; }

 private:
  // A window of removed items (camera dropout, IMU gap).
  struct Window {
    bool scheduled = false;
    std::int64_t next_start_ns = 0;
    std::int64_t begin_ns = 0;
    std::int64_t end_ns = std::numeric_limits<std::int64_t>::min();
    bool passed_after = true;  // an item has passed since the window ended
  };

  double Uniform(InjectedFault kind);
  bool Happens(InjectedFault kind, double probability);
  bool Active(std::int64_t t_ns) const;
  // True if `t_ns` falls in a removal window of `w` (starting a new one when due).
  bool InWindow(InjectedFault kind, double rate_hz, double min_s, double max_s, std::int64_t t_ns,
                Window* w);
  void Count(InjectedFault kind) { ++injected_[static_cast<std::size_t>(kind)]; }
  void Process(Measurement m);
  void ProcessImu(ImuSample s);
  void ProcessFrame(CameraFrame f);
  void Schedule(std::int64_t key_ns, Measurement m);

  std::unique_ptr<MeasurementSource> source_;
  FaultInjectionOptions options_;
  std::array<std::mt19937_64, kNumInjectedFaults> rng_;
  std::array<std::size_t, kNumInjectedFaults> injected_{};
  std::size_t frames_removed_ = 0;
  std::size_t imu_removed_in_gaps_ = 0;
  std::optional<std::int64_t> first_ns_;
  std::int64_t source_time_ns_ = std::numeric_limits<std::int64_t>::min();
  bool source_done_ = false;
  // Items by (release key, arrival order): the key is the (jittered) stamp, or stamp + delay.
  std::map<std::pair<std::int64_t, std::uint64_t>, Measurement> pending_;
  std::uint64_t arrivals_ = 0;
  std::map<int, Window> dropouts_;  // per module
  Window imu_gap_;
};

}  // namespace vinsm
