#pragma once

#include <stdexcept>
#include <string>

namespace vinsm {

/// Error raised on bad user input (configuration, data, command line). The message always says
/// what was wrong and where (file, key or line), e.g.
/// "rig.yaml: modules[1].T_imu_cam: expected a 4x4 rigid transform (rotation part not
/// orthonormal)". Library code throws it instead of exiting; applications print `what()` as one
/// line.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

}  // namespace vinsm
