#pragma once

// Per-camera pixel rays for the ray-casting renderer. Internal to the sim module.

#include <cstdint>
#include <memory>
#include <mutex>
#include <vector>

#include <Eigen/Core>

#include "vinsm/camera/camera_model.h"

namespace vinsm::sim {

/// The unit rays of every pixel of one camera (camera frame), computed once through the camera
/// model's Unproject, so the renderer sees exactly the distortion the estimator assumes.
struct RayGrid {
  /// Side of the square pixel tiles whose bounding cones cull obstacles.
  static constexpr int kTile = 16;

  /// A cone (camera frame) containing all rays of one tile.
  struct Cone {
    Eigen::Vector3d axis;
    double half_angle;  ///< radians
  };

  int width = 0;
  int height = 0;
  int supersample = 1;  ///< rays per pixel side
  int samples = 1;      ///< rays per pixel = supersample^2
  /// xyz of ray s of pixel i = v * width + u at dir[3 * (i * samples + s)]. Sub-pixel rays sit at
  /// the centres of a supersample x supersample grid over the pixel.
  std::vector<float> dir;
  /// Per pixel: angular spacing (rad) between neighbouring rays, the footprint of one ray at unit
  /// distance on a surface facing the camera.
  std::vector<float> footprint;
  /// Per pixel: 1 when the pixel centre unprojects and reprojects onto itself (inside the FOV).
  std::vector<std::uint8_t> valid;
  int tiles_x = 0;
  int tiles_y = 0;
  std::vector<Cone> cones;  ///< tile (tx, ty) at ty * tiles_x + tx
};

/// Computes the rays of `camera` with `supersample` rays per pixel side.
RayGrid BuildRayGrid(const CameraModel& camera, int supersample);

/// Thread-safe cache of ray grids keyed by the camera intrinsics and supersampling factor. A hit
/// neither allocates nor holds the lock while the caller renders.
class RayGridCache {
 public:
  std::shared_ptr<const RayGrid> Get(const CameraModel& camera, int supersample) const;

 private:
  struct Entry {
    CameraIntrinsics intrinsics;
    int supersample;
    std::shared_ptr<const RayGrid> grid;
  };
  /// Enough for any rig; beyond it the oldest entry is dropped.
  static constexpr std::size_t kMaxEntries = 32;

  mutable std::mutex mutex_;
  mutable std::vector<Entry> entries_;
};

}  // namespace vinsm::sim
