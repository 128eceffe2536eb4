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

/// What kind of surface texture a scene element carries.
enum class TextureKind {
  kRich,     ///< procedural multi-scale texture with corners everywhere (trackable)
  kPoor,     ///< deliberately feature-poor: near-uniform dark surface (e.g. "black wall")
};

/// Parameters of a procedurally generated scene. Units: metres, world frame z-up.
struct SceneSpec {
  /// "box_room" (walls, floor, ceiling + obstacles), "corridor", "vent_pipe", "hall".
  std::string kind = "box_room";
  Eigen::Vector3d min_corner{-5.0, -5.0, 0.0};  ///< axis-aligned bounds of room/corridor/hall
  Eigen::Vector3d max_corner{5.0, 5.0, 3.0};
  double pipe_radius = 0.6;          ///< vent_pipe: radius; the pipe axis runs along x at
  Eigen::Vector3d pipe_axis_point{0.0, 0.0, 1.0};  ///< this point (y, z of the axis)
  int num_obstacles = 6;             ///< boxes/pillars placed inside (box_room, hall)
  /// Surfaces to make feature-poor, by name: "wall_xmax", "wall_xmin", "wall_ymax", "wall_ymin",
  /// "floor", "ceiling" (box_room/corridor/hall).
  std::vector<std::string> poor_surfaces;
  /// Optional explicit poor patch (axis-aligned box) e.g. a black wall segment in a hall.
  std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> poor_boxes;
  std::uint64_t seed = 1;            ///< textures and obstacle placement
  double texels_per_metre = 400.0;   ///< base texture resolution
};

/// Rendering options of one camera.
struct RenderOptions {
  double noise_sigma = 2.0;     ///< additive Gaussian pixel noise, grey levels
  double exposure_gain = 1.0;   ///< multiplies intensities (exposure changes)
  int supersample = 1;          ///< rays per pixel side (1 = mip-mapped single ray)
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
};

/// Builds the scene. Throws vinsm::Error for an unknown kind or invalid dimensions.
std::unique_ptr<Scene> BuildScene(const SceneSpec& spec);

}  // namespace vinsm::sim
