#pragma once

#include <optional>
#include <variant>

#include "vinsm/core/diagnostics.h"
#include "vinsm/core/types.h"

namespace vinsm {

/// One item of the time-ordered input stream.
using Measurement = std::variant<ImuSample, CameraFrame>;

/// Timestamp of a measurement (camera stamp for frames, without t_d).
std::int64_t MeasurementTime(const Measurement& m);

/// A time-ordered stream of IMU samples and camera frames from any source (ASL folder, bag,
/// simulator, live ROS). Timestamps are non-decreasing; at equal times IMU comes first.
/// Bad items are skipped and counted in diagnostics().
class MeasurementSource {
 public:
  virtual ~MeasurementSource() = default;
  /// The next measurement, or nullopt at the end of the stream.
  virtual std::optional<Measurement> Next() = 0;
  /// Total number of items the source expects to deliver (for progress); 0 if unknown.
  virtual std::size_t SizeHint() const { return 0; }
  const Diagnostics& diagnostics() const { return diagnostics_; }

 protected:
  Diagnostics diagnostics_;
};

}  // namespace vinsm
