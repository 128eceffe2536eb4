#include "vinsm/io/measurement_source.h"

namespace vinsm {

std::int64_t MeasurementTime(const Measurement& m) {
  if (const auto* imu = std::get_if<ImuSample>(&m)) return imu->t_ns;
  return std::get<CameraFrame>(m).t_ns;
}

}  // namespace vinsm
