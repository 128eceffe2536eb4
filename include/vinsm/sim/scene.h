#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "vinsm/camera/camera_model.h"
#include "vinsm/core/geometry.h"

namespace vinsm::sim {

/// Parameters of a procedurally generated scene. Units: metres, world frame z-up.
///
/// Every surface carries its own texture, addressed by world-metric coordinates
/// (`texels_per_metre`) so that scale is the same everywhere. Rich surfaces get a scale-invariant
/// procedural texture (no short-period repetition: a texture tile spans at least
/// min(surface size, 5.12 m at 400 texels/m) before it wraps), poor ones a uniform dark grey.
struct SceneSpec {
  /// "box_room": closed room (walls, floor, ceiling) with box and pillar obstacles;
  /// "corridor": closed room whose obstacles (cabinets, pillars) stand along the y walls;
  /// "vent_pipe": closed cylinder along x (x from min_corner.x to max_corner.x, end caps), the
  ///   camera flies inside; no obstacles;
  /// "hall": like box_room with larger obstacles (crates, thick pillars).
  std::string kind = "box_room";
  Eigen::Vector3d min_corner{-5.0, -5.0, 0.0};  ///< axis-aligned bounds of room/corridor/hall
  Eigen::Vector3d max_corner{5.0, 5.0, 3.0};
  double pipe_radius = 0.6;  ///< vent_pipe: radius; the pipe axis runs along x at
  Eigen::Vector3d pipe_axis_point{0.0, 0.0, 1.0};  ///< this point (y, z of the axis)
  /// Boxes/pillars placed inside (box_room, corridor, hall). Obstacles keep 0.3 m from each
  /// other and from the walls (corridor cabinets stand against them); fewer are placed when they
  /// do not fit.
  int num_obstacles = 6;
  /// Obstacles never come within `keep_clear_radius` of these points (e.g. samples of the
  /// trajectory the camera will fly). When empty, the central half of the x and y extents
  /// stays free instead.
  std::vector<Eigen::Vector3d> keep_clear;
  double keep_clear_radius = 0.5;
  /// Surfaces to make feature-poor, by name: "wall_xmax", "wall_xmin", "wall_ymax", "wall_ymin",
  /// "floor", "ceiling" (box_room/corridor/hall); "pipe", "end_xmin", "end_xmax" (vent_pipe).
  std::vector<std::string> poor_surfaces;
  /// Optional explicit poor patch (axis-aligned box) e.g. a black wall segment in a hall.
  std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> poor_boxes;
  std::uint64_t seed = 1;           ///< textures and obstacle placement
  double texels_per_metre = 400.0;  ///< base texture resolution
};

/// Rendering options of one camera.
struct RenderOptions {
  double noise_sigma = 2.0;           ///< additive Gaussian pixel noise, grey levels
  double exposure_gain = 1.0;         ///< multiplies intensities (exposure changes)
  int supersample = 1;                ///< rays per pixel side (1 = mip-mapped single ray)
  double depth_noise_sigma_1m = 0.0;  ///< depth noise at 1 m (grows with z^2)
  double depth_min_m = 0.1, depth_max_m = 10.0;  ///< depth outside => 0 (invalid)
};

/// A textured world that can be ray-cast. Built once from a SceneSpec (textures pre-baked with
/// mip-maps); immutable and thread-safe to render from afterwards.
class Scene {
 public:
  virtual ~Scene() = default;
  /// Casts a ray (origin, unit direction, world frame). Returns false on miss. `t` is the hit
  /// distance along the ray; `intensity` the filtered texture value (0..255) for a pixel footprint
  /// of `footprint_m` metres per pixel at unit distance (for mip level selection).
  virtual bool Cast(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double footprint,
                    double* t, double* intensity) const = 0;
  /// Renders a grey 8-bit image of `camera` at pose T_w_c (and, if `depth_mm` non-null, a 16-bit
  /// depth image in millimetres of camera-frame z). `noise_seed` makes the noise deterministic.
  /// Output buffers are reused when their size/type already match.
  virtual void Render(const CameraModel& camera, const Pose3& T_w_c, const RenderOptions& options,
                      std::uint64_t noise_seed, cv::Mat* image, cv::Mat* depth_mm) const = 0;
  /// 3D points on textured surfaces that the scene marks as landmarks (strong, isolated corners
  /// baked into the texture), for tests that check where a known point renders.
  virtual std::vector<Eigen::Vector3d> MarkedLandmarks() const = 0;
  /// Signed distance (metres) from `p` to the nearest surface: positive in free space, negative
  /// inside an obstacle or outside the room/pipe. Lets callers check that a trajectory is
  /// collision-free.
  virtual double Clearance(const Eigen::Vector3d& p) const = 0;
};

/// Builds the scene. Throws vinsm::Error for an unknown kind or invalid dimensions.
std::unique_ptr<Scene> BuildScene(const SceneSpec& spec);

}  // namespace vinsm::sim
