#pragma once

#include <cstdint>

#include <Eigen/Core>

namespace vinsm::backend {

/// A landmark of the window with a depth estimate (docs/BACKEND.md).
struct Landmark {
  int module = -1;                                ///< camera module whose track it is
  std::int64_t track_id = 0;                      ///< the front end's track id within that module
  Eigen::Vector3d p_w = Eigen::Vector3d::Zero();  ///< position in the world frame (m)
  std::int64_t anchor_t_ns = 0;  ///< state time of the anchor (first) observation's frame
  int observations = 0;          ///< observations in the window
};

}  // namespace vinsm::backend
