#include "render_rays.h"

#include <algorithm>
#include <cmath>

namespace vinsm::sim {
namespace {

bool SameIntrinsics(const CameraIntrinsics& a, const CameraIntrinsics& b) {
  return a.model == b.model && a.width == b.width && a.height == b.height && a.fx == b.fx &&
         a.fy == b.fy && a.cx == b.cx && a.cy == b.cy && a.distortion == b.distortion;
}

/// Pixel-centre bearing when the pixel round-trips through the model (inside the FOV).
bool CentreBearing(const CameraModel& camera, int u, int v, Eigen::Vector3d* bearing) {
  const Eigen::Vector2d uv(u, v);
  if (!camera.Unproject(uv, bearing)) return false;
  Eigen::Vector2d back;
  if (camera.Project(*bearing, &back) != ProjectionStatus::kOk) return false;
  return (back - uv).norm() < 1e-2;
}

}  // namespace

RayGrid BuildRayGrid(const CameraModel& camera, int supersample) {
  RayGrid g;
  g.width = camera.width();
  g.height = camera.height();
  g.supersample = supersample;
  g.samples = supersample * supersample;
  const int w = g.width, h = g.height;
  const std::size_t n = static_cast<std::size_t>(w) * h;

  std::vector<Eigen::Vector3d> centre(n, Eigen::Vector3d::UnitZ());
  g.valid.assign(n, 0);
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * w + u;
      g.valid[i] = CentreBearing(camera, u, v, &centre[i]) ? 1 : 0;
    }
  }

  // Footprint from the spacing to the neighbouring pixel rays (forward, else backward
  // difference); the larger of the two directions, as isotropic mip selection requires.
  g.footprint.assign(n, static_cast<float>(1.0 / camera.MeanFocal() / supersample));
  auto spacing = [&](std::size_t i, std::size_t j) { return (centre[i] - centre[j]).norm(); };
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * w + u;
      if (!g.valid[i]) continue;
      double du = -1.0, dv = -1.0;
      if (u + 1 < w && g.valid[i + 1]) {
        du = spacing(i, i + 1);
      } else if (u > 0 && g.valid[i - 1]) {
        du = spacing(i, i - 1);
      }
      if (v + 1 < h && g.valid[i + w]) {
        dv = spacing(i, i + w);
      } else if (v > 0 && g.valid[i - w]) {
        dv = spacing(i, i - w);
      }
      const double d = std::max(du, dv);
      if (d > 0.0) g.footprint[i] = static_cast<float>(d / supersample);
    }
  }

  g.dir.resize(3 * n * g.samples);
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * w + u;
      for (int s = 0; s < g.samples; ++s) {
        Eigen::Vector3d b = centre[i];
        if (g.samples > 1 && g.valid[i]) {
          const double du = (s % supersample + 0.5) / supersample - 0.5;
          const double dv = (s / supersample + 0.5) / supersample - 0.5;
          Eigen::Vector3d sub;
          // A sub-ray beyond the FOV edge falls back to the pixel centre ray.
          if (camera.Unproject(Eigen::Vector2d(u + du, v + dv), &sub)) b = sub;
        }
        float* d = &g.dir[3 * (i * g.samples + s)];
        d[0] = static_cast<float>(b.x());
        d[1] = static_cast<float>(b.y());
        d[2] = static_cast<float>(b.z());
      }
    }
  }

  g.tiles_x = (w + RayGrid::kTile - 1) / RayGrid::kTile;
  g.tiles_y = (h + RayGrid::kTile - 1) / RayGrid::kTile;
  g.cones.resize(static_cast<std::size_t>(g.tiles_x) * g.tiles_y);
  for (int ty = 0; ty < g.tiles_y; ++ty) {
    for (int tx = 0; tx < g.tiles_x; ++tx) {
      const int u0 = tx * RayGrid::kTile, u1 = std::min(w, u0 + RayGrid::kTile);
      const int v0 = ty * RayGrid::kTile, v1 = std::min(h, v0 + RayGrid::kTile);
      auto for_each_ray = [&](auto&& fn) {
        for (int v = v0; v < v1; ++v) {
          for (int u = u0; u < u1; ++u) {
            const std::size_t i = static_cast<std::size_t>(v) * w + u;
            for (int s = 0; s < g.samples; ++s) {
              const float* d = &g.dir[3 * (i * g.samples + s)];
              fn(Eigen::Vector3d(d[0], d[1], d[2]));
            }
          }
        }
      };
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      for_each_ray([&](const Eigen::Vector3d& d) { sum += d; });
      RayGrid::Cone& cone = g.cones[static_cast<std::size_t>(ty) * g.tiles_x + tx];
      cone.axis = sum.norm() > 1e-9 ? Eigen::Vector3d(sum.normalized()) : Eigen::Vector3d::UnitZ();
      double max_angle = 0.0;
      for_each_ray([&](const Eigen::Vector3d& d) {
        max_angle = std::max(max_angle, std::acos(std::clamp(cone.axis.dot(d), -1.0, 1.0)));
      });
      // Margin for the float rounding of the rays.
      cone.half_angle = max_angle + 1e-4;
    }
  }
  return g;
}

std::shared_ptr<const RayGrid> RayGridCache::Get(const CameraModel& camera, int supersample) const {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const Entry& e : entries_) {
      if (e.supersample == supersample && SameIntrinsics(e.intrinsics, camera.intrinsics())) {
        return e.grid;
      }
    }
  }
  // Built outside the lock so that other cameras keep rendering meanwhile.
  auto grid = std::make_shared<const RayGrid>(BuildRayGrid(camera, supersample));
  std::lock_guard<std::mutex> lock(mutex_);
  for (const Entry& e : entries_) {
    if (e.supersample == supersample && SameIntrinsics(e.intrinsics, camera.intrinsics())) {
      return e.grid;
    }
  }
  if (entries_.size() >= kMaxEntries) entries_.erase(entries_.begin());
  entries_.push_back({camera.intrinsics(), supersample, grid});
  return grid;
}

}  // namespace vinsm::sim
