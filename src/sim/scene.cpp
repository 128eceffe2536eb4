#include "vinsm/sim/scene.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>

#include "render_rays.h"
#include "sim_random.h"
#include "texture.h"
#include "vinsm/core/error.h"

namespace vinsm::sim {
namespace {

using Vec3f = Eigen::Vector3f;

constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr int kMaxTextureSide = 2048;    // texels; larger surfaces wrap their tile
constexpr int kMaxCircumference = 4096;  // texels around a cylinder (must not wrap early)
constexpr std::size_t kTexelBudget = 256u << 20;
constexpr int kMaxObstacles = 1024;   // boxes (incl. poor boxes) and pillars, each
constexpr double kGap = 0.3;          // obstacle to obstacle / wall spacing, metres
constexpr double kMarkSquare = 0.08;  // corner mark checker square side, metres
constexpr double kMarkBorder = 0.04;  // plain frame around it, metres
constexpr int kMarksPerSurface = 2;
constexpr int kMarkGrid = 64;
// Trilinear filtering's kernel is wider than the pixel; half a level sharper brings it to the
// 4x4 supersampled area average (measured: mean |diff| 3.9 -> 2.4 grey levels after a sigma-2
// blur) without visible aliasing (KLT error unchanged).
constexpr float kLodBias = -0.5f;  // mark corners on multiples: exact on 7 mip levels
// Anisotropic filtering of planes: above this ratio of the footprint's axes (1 / cos(incidence))
// a pixel takes several taps along the major axis, at most kMaxTaps (floors and walls seen at
// grazing angles otherwise blur across the major axis into streaks). Cylinders stay isotropic:
// inside the pipe nearly every pixel is grazing and the taps would cost the frame rate.
constexpr float kAnisoStart = 1.5f;
constexpr int kMaxTaps = 2;

/// How a surface maps world points to texel coordinates.
enum class Mapping : std::uint8_t {
  kPlaneX,     ///< normal along x: u from y, v from z
  kPlaneY,     ///< normal along y: u from z, v from x
  kPlaneZ,     ///< normal along z: u from x, v from y
  kCylinderZ,  ///< vertical cylinder (pillar): u around, v from z
  kCylinderX,  ///< cylinder along x (pipe): u from x, v around
};

constexpr bool IsPlane(Mapping m) { return m <= Mapping::kPlaneZ; }

struct Surface {
  Mapping mapping = Mapping::kPlaneZ;
  bool poor = false;
  int texture = -1;
  float su = 0.0f, sv = 0.0f;  ///< texels per metre along u, v (along the arc for cylinders)
  float ou = 0.0f, ov = 0.0f;  ///< texel offsets
  float log2_scale = 0.0f;     ///< log2(max(su, sv)): angular footprint -> mip level
  float c0 = 0.0f, c1 = 0.0f, radius = 0.0f;  ///< cylinder axis (x, y) or (y, z), radius
  float inv_radius = 0.0f;
};

/// Axis-aligned solid box; face f = 2 * axis + (max side) has surface surface0 + f.
struct Box {
  Vec3f lo, hi;
  int surface0;
  Vec3f centre;  ///< bounding sphere for tile culling
  float bound;
};

/// Vertical solid cylinder between z_lo and z_hi (floor to ceiling: caps never visible).
struct Pillar {
  float cx, cy, r, z_lo, z_hi;
  int surface;
  Vec3f centre;
  float bound;
};

struct Hit {
  float t = kInf;
  int surface = -1;
};

/// Non-zero components keep the slab test free of 0 * inf.
Vec3f SafeInverse(const Vec3f& d) {
  Vec3f inv;
  for (int k = 0; k < 3; ++k) {
    const float c = std::abs(d[k]) < 1e-20f ? (d[k] < 0.0f ? -1e-20f : 1e-20f) : d[k];
    inv[k] = 1.0f / c;
  }
  return inv;
}

inline float FastGaussian(std::uint64_t r) {
  // Irwin-Hall: the sum of four 16-bit uniforms, scaled to unit variance. Tails stop at 3.46
  // sigma, irrelevant for sensor noise and an order of magnitude cheaper than Box-Muller.
  constexpr float kN = 65536.0f;
  const float s = static_cast<float>(r & 0xffff) + static_cast<float>((r >> 16) & 0xffff) +
                  static_cast<float>((r >> 32) & 0xffff) + static_cast<float>(r >> 48);
  return (s - 2.0f * (kN - 1.0f)) * (1.7320508f / kN);
}

/// atan2 to about 1e-7 rad (1e-4 texel around a 1 m cylinder at 400 texels/m) at a fraction of
/// libm's cost: octant reduction and the polynomial of Abramowitz & Stegun 4.4.49 on [0, 1].
/// The octant fix-ups are arithmetic, not branches: around a cylinder they flip from pixel to
/// pixel and mispredicted branches cost more than the polynomial.
inline float FastAtan2(float y, float x) {
  const float ax = std::abs(x), ay = std::abs(y);
  const float hi = std::max(ax, ay), lo = std::min(ax, ay);
  if (hi == 0.0f) return 0.0f;
  const float a = lo / hi;
  const float s = a * a;
  float r =
      a * (0.9999993329f +
           s * (-0.3332985605f +
                s * (0.1994653599f +
                     s * (-0.1390853351f +
                          s * (0.0964200441f +
                               s * (-0.0559098861f + s * (0.0218612288f - 0.0040540580f * s)))))));
  // r -> pi/2 - r when |y| > |x|, then r -> pi - r when x < 0 (exact for the 0/1 factors).
  const float swap = static_cast<float>(ay > ax);
  r = swap * 1.57079632679f + (1.0f - 2.0f * swap) * r;
  const float left = static_cast<float>(x < 0.0f);
  r = left * 3.14159265359f + (1.0f - 2.0f * left) * r;
  return std::copysign(r, y);
}

int RoundUpToQuantum(double texels, int max_side) {
  const int q = kTextureSizeQuantum;
  const int n = static_cast<int>(std::ceil(texels / q)) * q;
  return std::clamp(n, q, max_side);
}

/// Nearest multiple of the quantum (>= 1 quantum): the exact texel count around a cylinder.
int RoundToQuantum(double texels, int max_side) {
  const int q = kTextureSizeQuantum;
  const int n = static_cast<int>(std::lround(texels / q)) * q;
  return std::clamp(n, q, max_side);
}

double BoxSdf(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, const Eigen::Vector3d& p) {
  const Eigen::Vector3d c = 0.5 * (lo + hi), half = 0.5 * (hi - lo);
  const Eigen::Vector3d q = (p - c).cwiseAbs() - half;
  return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0);
}

double PillarSdf(const Pillar& pl, const Eigen::Vector3d& p) {
  const double radial = std::hypot(p.x() - pl.cx, p.y() - pl.cy) - pl.r;
  const double vertical = std::max(pl.z_lo - p.z(), p.z() - pl.z_hi);
  return std::hypot(std::max(radial, 0.0), std::max(vertical, 0.0)) +
         std::min(std::max(radial, vertical), 0.0);
}

std::string Fmt(const Eigen::Vector3d& v) {
  std::ostringstream os;
  os << "(" << v.x() << ", " << v.y() << ", " << v.z() << ")";
  return os.str();
}

/// A mark to bake: texel corner (cu, cv) of a surface.
struct Mark {
  int surface;
  int cu, cv;
};

class SceneImpl final : public Scene {
 public:
  explicit SceneImpl(const SceneSpec& spec);

  bool Cast(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double footprint, double* t,
            double* intensity) const override;
  void Render(const CameraModel& camera, const Pose3& T_w_c, const RenderOptions& options,
              std::uint64_t noise_seed, cv::Mat* image, cv::Mat* depth_mm) const override;
  std::vector<Eigen::Vector3d> MarkedLandmarks() const override { return landmarks_; }
  double Clearance(const Eigen::Vector3d& p) const override;

 private:
  // ---- construction ----
  int AddSurface(Mapping mapping, double extent_u, double extent_v, bool poor, bool wrap_u,
                 bool wrap_v);
  void AddBox(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, bool poor);
  void AddPillar(double cx, double cy, double r);
  void BuildRoom();
  void BuildPipe();
  void PlaceObstacles();
  double ObstacleSdf(const Eigen::Vector3d& p) const;
  bool IsPoor(const std::string& name) const;
  void ChooseMarks();
  void AddMarkCopies(const Mark& m, int face_axis, double face_coord, const Eigen::Vector3d& lo,
                     const Eigen::Vector3d& hi);

  // ---- casting ----
  void CastEnclosure(const Vec3f& o, const Vec3f& d, Hit* hit) const;
  void CastObstacles(const Vec3f& o, const Vec3f& d, const std::uint16_t* boxes, int num_boxes,
                     const std::uint16_t* pillars, int num_pillars, Hit* hit) const;
  float Shade(const Vec3f& o, const Vec3f& d, const Hit& hit, float footprint) const;

  SceneSpec spec_;
  bool pipe_ = false;
  // Enclosure: room box (camera inside) or pipe.
  Vec3f room_lo_, room_hi_;
  int enclosure_surface0_ = 0;  ///< room: 6 faces; pipe: wall, cap x_lo, cap x_hi
  float pipe_cy_ = 0, pipe_cz_ = 0, pipe_r_ = 0;

  std::vector<Surface> surfaces_;
  std::vector<cv::Mat> pending_texels_;  ///< level-0 texels until the mip pyramids are built
  std::vector<MipTexture> textures_;
  std::vector<Box> boxes_;
  std::vector<Pillar> pillars_;
  std::vector<std::uint16_t> all_boxes_, all_pillars_;
  std::vector<Mark> marks_;
  std::vector<Eigen::Vector3d> landmarks_;
  std::size_t texel_count_ = 0;
  SimRng rng_;
  RayGridCache rays_;
};

SceneImpl::SceneImpl(const SceneSpec& spec) : spec_(spec), rng_(Mix64(spec.seed ^ 0x5ce4e5b9ULL)) {
  const std::string& k = spec.kind;
  if (k != "box_room" && k != "corridor" && k != "vent_pipe" && k != "hall") {
    throw Error("scene.kind: unknown scene kind '" + k +
                "' (expected box_room, corridor, vent_pipe or hall)");
  }
  const Eigen::Vector3d ext = spec.max_corner - spec.min_corner;
  if (!spec.min_corner.allFinite() || !spec.max_corner.allFinite() || (ext.array() < 0.5).any()) {
    throw Error("scene: min_corner " + Fmt(spec.min_corner) + " / max_corner " +
                Fmt(spec.max_corner) +
                ": expected finite bounds at least 0.5 m apart on each axis");
  }
  if (!(spec.texels_per_metre >= 1.0 && spec.texels_per_metre <= 10000.0)) {
    throw Error("scene.texels_per_metre: expected 1..10000, got " +
                std::to_string(spec.texels_per_metre));
  }
  if (spec.num_obstacles < 0 || spec.num_obstacles > kMaxObstacles) {
    throw Error("scene.num_obstacles: expected 0.." + std::to_string(kMaxObstacles) + ", got " +
                std::to_string(spec.num_obstacles));
  }
  if (!(spec.keep_clear_radius >= 0.0)) {
    throw Error("scene.keep_clear_radius: expected >= 0, got " +
                std::to_string(spec.keep_clear_radius));
  }
  if (spec.poor_boxes.size() + spec.num_obstacles > kMaxObstacles) {
    throw Error("scene.poor_boxes: at most " + std::to_string(kMaxObstacles) +
                " boxes including obstacles");
  }
  const std::vector<std::string> names =
      k == "vent_pipe" ? std::vector<std::string>{"pipe", "end_xmin", "end_xmax"}
                       : std::vector<std::string>{"wall_xmin", "wall_xmax", "wall_ymin",
                                                  "wall_ymax", "floor",     "ceiling"};
  for (const std::string& n : spec.poor_surfaces) {
    if (std::find(names.begin(), names.end(), n) == names.end()) {
      std::string list;
      for (const std::string& v : names) list += (list.empty() ? "" : ", ") + v;
      throw Error("scene.poor_surfaces: unknown surface '" + n + "' for kind " + k +
                  " (expected one of " + list + ")");
    }
  }

  if (k == "vent_pipe") {
    BuildPipe();
  } else {
    BuildRoom();
    PlaceObstacles();
  }
  for (std::size_t i = 0; i < spec.poor_boxes.size(); ++i) {
    const auto& [lo, hi] = spec.poor_boxes[i];
    if (!lo.allFinite() || !hi.allFinite() || ((hi - lo).array() <= 0.0).any()) {
      throw Error("scene.poor_boxes[" + std::to_string(i) + "]: expected min " + Fmt(lo) +
                  " < max " + Fmt(hi) + " on every axis");
    }
    AddBox(lo, hi, true);
  }
  ChooseMarks();

  for (const Mark& m : marks_) {
    const double square = std::max(2.0, std::round(kMarkSquare * surfaces_[m.surface].su));
    const double border = std::max(2.0, std::round(kMarkBorder * surfaces_[m.surface].su));
    BakeCornerMark(&pending_texels_[surfaces_[m.surface].texture], m.cu, m.cv,
                   static_cast<int>(square), static_cast<int>(border));
  }
  textures_.reserve(pending_texels_.size());
  for (const cv::Mat& t : pending_texels_) textures_.emplace_back(t);
  pending_texels_.clear();
  for (std::size_t i = 0; i < boxes_.size(); ++i)
    all_boxes_.push_back(static_cast<std::uint16_t>(i));
  for (std::size_t i = 0; i < pillars_.size(); ++i) {
    all_pillars_.push_back(static_cast<std::uint16_t>(i));
  }
}

int SceneImpl::AddSurface(Mapping mapping, double extent_u, double extent_v, bool poor, bool wrap_u,
                          bool wrap_v) {
  const double tpm = spec_.texels_per_metre;
  // A cylinder's circumference gets an exact texel count (scale adjusted by < 2%) so the texture
  // closes without a seam; other sides cover the surface or wrap at kMaxTextureSide.
  const int w = wrap_u ? RoundToQuantum(extent_u * tpm, kMaxCircumference)
                       : RoundUpToQuantum(extent_u * tpm, kMaxTextureSide);
  const int h = wrap_v ? RoundToQuantum(extent_v * tpm, kMaxCircumference)
                       : RoundUpToQuantum(extent_v * tpm, kMaxTextureSide);
  Surface s;
  s.mapping = mapping;
  s.poor = poor;
  s.su = static_cast<float>(wrap_u ? w / extent_u : tpm);
  s.sv = static_cast<float>(wrap_v ? h / extent_v : tpm);
  s.log2_scale = std::log2(std::max(s.su, s.sv));
  const int index = static_cast<int>(surfaces_.size());
  const std::uint64_t seed = Mix64(spec_.seed ^ Mix64(static_cast<std::uint64_t>(index) + 1));
  SimRng offsets(seed);
  s.ou = wrap_u ? 0.0f : static_cast<float>(offsets.Uniform() * w);
  s.ov = wrap_v ? 0.0f : static_cast<float>(offsets.Uniform() * h);
  if (poor) {
    // Uniform: a small tile is enough and keeps the cache warm.
    pending_texels_.push_back(MakePoorTexture(kTextureSizeQuantum, kTextureSizeQuantum));
  } else {
    texel_count_ += static_cast<std::size_t>(w) * h;
    if (texel_count_ > kTexelBudget) {
      throw Error("scene: textures exceed " + std::to_string(kTexelBudget >> 20) +
                  " Mtexels; lower scene.texels_per_metre (" + std::to_string(tpm) +
                  ") or num_obstacles (" + std::to_string(spec_.num_obstacles) + ")");
    }
    pending_texels_.push_back(MakeRichTexture(w, h, seed));
  }
  s.texture = static_cast<int>(pending_texels_.size()) - 1;
  surfaces_.push_back(s);
  return index;
}

bool SceneImpl::IsPoor(const std::string& name) const {
  return std::find(spec_.poor_surfaces.begin(), spec_.poor_surfaces.end(), name) !=
         spec_.poor_surfaces.end();
}

void SceneImpl::BuildRoom() {
  const Eigen::Vector3d lo = spec_.min_corner, hi = spec_.max_corner, ext = hi - lo;
  room_lo_ = lo.cast<float>();
  room_hi_ = hi.cast<float>();
  static const char* kNames[6] = {"wall_xmin", "wall_xmax", "wall_ymin",
                                  "wall_ymax", "floor",     "ceiling"};
  enclosure_surface0_ = static_cast<int>(surfaces_.size());
  for (int f = 0; f < 6; ++f) {
    const int axis = f / 2;
    const Mapping m = static_cast<Mapping>(axis);
    AddSurface(m, ext[(axis + 1) % 3], ext[(axis + 2) % 3], IsPoor(kNames[f]), false, false);
  }
}

void SceneImpl::BuildPipe() {
  pipe_ = true;
  const double r = spec_.pipe_radius;
  if (!(r >= 0.05 && r <= 100.0)) {
    throw Error("scene.pipe_radius: expected 0.05..100 m, got " + std::to_string(r));
  }
  if (!spec_.pipe_axis_point.allFinite()) {
    throw Error("scene.pipe_axis_point: expected finite values, got " + Fmt(spec_.pipe_axis_point));
  }
  pipe_cy_ = static_cast<float>(spec_.pipe_axis_point.y());
  pipe_cz_ = static_cast<float>(spec_.pipe_axis_point.z());
  pipe_r_ = static_cast<float>(r);
  room_lo_ =
      Vec3f(static_cast<float>(spec_.min_corner.x()), pipe_cy_ - pipe_r_, pipe_cz_ - pipe_r_);
  room_hi_ =
      Vec3f(static_cast<float>(spec_.max_corner.x()), pipe_cy_ + pipe_r_, pipe_cz_ + pipe_r_);
  const double length = spec_.max_corner.x() - spec_.min_corner.x();
  enclosure_surface0_ = static_cast<int>(surfaces_.size());
  const int wall =
      AddSurface(Mapping::kCylinderX, length, 2.0 * M_PI * r, IsPoor("pipe"), false, true);
  surfaces_[wall].c0 = pipe_cy_;
  surfaces_[wall].c1 = pipe_cz_;
  surfaces_[wall].radius = pipe_r_;
  surfaces_[wall].inv_radius = 1.0f / pipe_r_;
  AddSurface(Mapping::kPlaneX, 2.0 * r, 2.0 * r, IsPoor("end_xmin"), false, false);
  AddSurface(Mapping::kPlaneX, 2.0 * r, 2.0 * r, IsPoor("end_xmax"), false, false);
}

void SceneImpl::AddBox(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, bool poor) {
  Box b;
  b.lo = lo.cast<float>();
  b.hi = hi.cast<float>();
  b.centre = (0.5 * (lo + hi)).cast<float>();
  b.bound = static_cast<float>(0.5 * (hi - lo).norm());
  b.surface0 = static_cast<int>(surfaces_.size());
  const Eigen::Vector3d ext = hi - lo;
  for (int f = 0; f < 6; ++f) {
    const int axis = f / 2;
    if (f == 4 && !poor) {
      surfaces_.emplace_back();  // bottom: filled with the top's mapping below
      continue;
    }
    AddSurface(static_cast<Mapping>(axis), ext[(axis + 1) % 3], ext[(axis + 2) % 3], poor, false,
               false);
  }
  // The bottom rests on the floor and is never seen: it shares the top's texture.
  if (!poor) surfaces_[b.surface0 + 4] = surfaces_[b.surface0 + 5];
  boxes_.push_back(b);
}

void SceneImpl::AddPillar(double cx, double cy, double r) {
  Pillar p;
  p.cx = static_cast<float>(cx);
  p.cy = static_cast<float>(cy);
  p.r = static_cast<float>(r);
  p.z_lo = room_lo_.z();
  p.z_hi = room_hi_.z();
  const float half_h = 0.5f * (p.z_hi - p.z_lo);
  p.centre = Vec3f(p.cx, p.cy, p.z_lo + half_h);
  p.bound = std::sqrt(p.r * p.r + half_h * half_h);
  p.surface = AddSurface(Mapping::kCylinderZ, 2.0 * M_PI * r, p.z_hi - p.z_lo, false, true, false);
  surfaces_[p.surface].c0 = p.cx;
  surfaces_[p.surface].c1 = p.cy;
  surfaces_[p.surface].radius = p.r;
  surfaces_[p.surface].inv_radius = 1.0f / p.r;
  pillars_.push_back(p);
}

double SceneImpl::ObstacleSdf(const Eigen::Vector3d& p) const {
  double d = std::numeric_limits<double>::infinity();
  for (const Box& b : boxes_) d = std::min(d, BoxSdf(b.lo.cast<double>(), b.hi.cast<double>(), p));
  for (const Pillar& pl : pillars_) d = std::min(d, PillarSdf(pl, p));
  return d;
}

void SceneImpl::PlaceObstacles() {
  const Eigen::Vector3d lo = spec_.min_corner, hi = spec_.max_corner, ext = hi - lo;
  const Eigen::Vector3d centre = 0.5 * (lo + hi);
  const bool corridor = spec_.kind == "corridor";
  const bool hall = spec_.kind == "hall";
  // Footprints (x, y) already taken, inflated by the gap when tested.
  std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> taken;

  for (int i = 0; i < spec_.num_obstacles; ++i) {
    const bool pillar = i % 2 == 1;
    for (int attempt = 0; attempt < 200; ++attempt) {
      Eigen::Vector2d flo, fhi;  // footprint
      double height = ext.z();
      double radius = 0.0;
      if (pillar) {
        radius = hall       ? rng_.Uniform(0.25, 0.6)
                 : corridor ? rng_.Uniform(0.1, 0.2)
                            : rng_.Uniform(0.12, 0.3);
        Eigen::Vector2d c;
        if (corridor) {
          const bool ymax = rng_.Uniform() < 0.5;
          c = Eigen::Vector2d(rng_.Uniform(lo.x() + kGap + radius, hi.x() - kGap - radius),
                              ymax ? hi.y() - 0.1 - radius : lo.y() + 0.1 + radius);
        } else {
          c = Eigen::Vector2d(rng_.Uniform(lo.x() + kGap + radius, hi.x() - kGap - radius),
                              rng_.Uniform(lo.y() + kGap + radius, hi.y() - kGap - radius));
        }
        flo = c.array() - radius;
        fhi = c.array() + radius;
      } else {
        Eigen::Vector2d size;
        if (corridor) {
          size = Eigen::Vector2d(rng_.Uniform(0.5, 2.0), rng_.Uniform(0.25, 0.5));
          height = rng_.Uniform(0.6, std::max(0.7, std::min(2.2, ext.z() - 0.1)));
          const bool ymax = rng_.Uniform() < 0.5;
          const double x0 = rng_.Uniform(lo.x() + kGap, hi.x() - kGap - size.x());
          flo = Eigen::Vector2d(x0, ymax ? hi.y() - size.y() : lo.y());
        } else {
          const double s0 = hall ? 0.8 : 0.4, s1 = hall ? 3.0 : 1.2;
          size = Eigen::Vector2d(rng_.Uniform(s0, s1), rng_.Uniform(s0, s1));
          height = rng_.Uniform(s0, std::max(s0 + 0.1, std::min(hall ? 4.0 : 2.0, ext.z() - 0.2)));
          flo = Eigen::Vector2d(rng_.Uniform(lo.x() + kGap, hi.x() - kGap - size.x()),
                                rng_.Uniform(lo.y() + kGap, hi.y() - kGap - size.y()));
        }
        fhi = flo + size;
        height = std::min(height, ext.z() - 0.1);
      }
      // Inside the room (a corridor cabinet may touch its wall).
      const double wall_gap = corridor ? 0.0 : kGap;
      if (flo.x() < lo.x() + kGap - 1e-9 || fhi.x() > hi.x() - kGap + 1e-9 ||
          flo.y() < lo.y() + wall_gap - 1e-9 || fhi.y() > hi.y() - wall_gap + 1e-9 ||
          height <= 0.1) {
        continue;
      }
      bool ok = true;
      for (const auto& [tlo, thi] : taken) {
        if (flo.x() < thi.x() + kGap && fhi.x() > tlo.x() - kGap && flo.y() < thi.y() + kGap &&
            fhi.y() > tlo.y() - kGap) {
          ok = false;
          break;
        }
      }
      if (!ok) continue;
      if (spec_.keep_clear.empty()) {
        // Central free zone: middle half of y (corridor) or of x and y.
        const Eigen::Vector2d zlo = centre.head<2>() - 0.25 * ext.head<2>();
        const Eigen::Vector2d zhi = centre.head<2>() + 0.25 * ext.head<2>();
        const bool in_y = flo.y() < zhi.y() && fhi.y() > zlo.y();
        const bool in_x = flo.x() < zhi.x() && fhi.x() > zlo.x();
        if (in_y && (corridor || in_x)) continue;
      } else {
        const Eigen::Vector3d blo(flo.x(), flo.y(), lo.z()), bhi(fhi.x(), fhi.y(), lo.z() + height);
        for (const Eigen::Vector3d& p : spec_.keep_clear) {
          const double d = pillar ? std::hypot(p.x() - 0.5 * (flo.x() + fhi.x()),
                                               p.y() - 0.5 * (flo.y() + fhi.y())) -
                                        radius
                                  : BoxSdf(blo, bhi, p);
          if (d < spec_.keep_clear_radius) {
            ok = false;
            break;
          }
        }
        if (!ok) continue;
      }
      taken.emplace_back(flo, fhi);
      if (pillar) {
        AddPillar(0.5 * (flo.x() + fhi.x()), 0.5 * (flo.y() + fhi.y()), radius);
      } else {
        AddBox(Eigen::Vector3d(flo.x(), flo.y(), lo.z()),
               Eigen::Vector3d(fhi.x(), fhi.y(), lo.z() + height), false);
      }
      break;
    }
  }
}

void SceneImpl::ChooseMarks() {
  // Marks go on the enclosure's rich surfaces at random texel corners on the kMarkGrid lattice.
  const int count = pipe_ ? 3 : 6;
  for (int f = 0; f < count; ++f) {
    const int si = enclosure_surface0_ + f;
    const Surface& s = surfaces_[si];
    if (s.poor) continue;  // stays uniform
    const cv::Mat& tex = pending_texels_[s.texture];
    for (int k = 0; k < kMarksPerSurface; ++k) {
      Mark m;
      m.surface = si;
      m.cu = kMarkGrid * rng_.Index(tex.cols / kMarkGrid);
      m.cv = kMarkGrid * rng_.Index(tex.rows / kMarkGrid);
      marks_.push_back(m);
      if (pipe_ && f == 0) {
        AddMarkCopies(m, -1, 0.0, room_lo_.cast<double>(), room_hi_.cast<double>());
      } else if (pipe_) {
        const Eigen::Vector3d lo = room_lo_.cast<double>(), hi = room_hi_.cast<double>();
        AddMarkCopies(m, 0, f == 1 ? lo.x() : hi.x(), lo, hi);
      } else {
        AddMarkCopies(m, f / 2, f % 2 == 0 ? spec_.min_corner[f / 2] : spec_.max_corner[f / 2],
                      spec_.min_corner, spec_.max_corner);
      }
    }
  }
}

void SceneImpl::AddMarkCopies(const Mark& m, int face_axis, double face_coord,
                              const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  const Surface& s = surfaces_[m.surface];
  const cv::Mat& tex = pending_texels_[s.texture];
  const double margin = (kMarkSquare + kMarkBorder) * 1.5;
  // World coordinates along a texture axis where texel coordinate c repeats.
  auto copies = [&](int c, double scale, double offset, int period, double a_lo, double a_hi) {
    std::vector<double> out;
    const double first = std::ceil(((a_lo + margin) * scale + offset - c) / period);
    for (double k = first;; k += 1.0) {
      const double a = (c + k * period - offset) / scale;
      if (a > a_hi - margin) break;
      out.push_back(a);
    }
    return out;
  };
  std::vector<Eigen::Vector3d> points;
  if (face_axis < 0) {
    // Pipe wall: u along x, v around the axis (exactly one turn per texture height).
    const double angle = (m.cv - s.ov) / (s.radius * s.sv);
    for (double x : copies(m.cu, s.su, s.ou, tex.cols, lo.x(), hi.x())) {
      points.emplace_back(x, s.c0 + s.radius * std::cos(angle), s.c1 + s.radius * std::sin(angle));
    }
  } else {
    const int a = (face_axis + 1) % 3, b = (face_axis + 2) % 3;
    for (double pa : copies(m.cu, s.su, s.ou, tex.cols, lo[a], hi[a])) {
      for (double pb : copies(m.cv, s.sv, s.ov, tex.rows, lo[b], hi[b])) {
        Eigen::Vector3d p;
        p[face_axis] = face_coord;
        p[a] = pa;
        p[b] = pb;
        if (pipe_ && std::hypot(p.y() - pipe_cy_, p.z() - pipe_cz_) > pipe_r_ - margin) continue;
        points.push_back(p);
      }
    }
  }
  for (const Eigen::Vector3d& p : points) {
    if (ObstacleSdf(p) > kGap) landmarks_.push_back(p);
  }
}

double SceneImpl::Clearance(const Eigen::Vector3d& p) const {
  double d;
  if (pipe_) {
    const double radial = std::hypot(p.y() - pipe_cy_, p.z() - pipe_cz_);
    d = std::min({pipe_r_ - radial, p.x() - room_lo_.x(), room_hi_.x() - p.x()});
  } else {
    d = std::min((p - spec_.min_corner).minCoeff(), (spec_.max_corner - p).minCoeff());
  }
  return std::min(d, ObstacleSdf(p));
}

// ---- casting -----------------------------------------------------------------------------------

void SceneImpl::CastEnclosure(const Vec3f& o, const Vec3f& d, Hit* hit) const {
  if (pipe_) {
    const float oy = o.y() - pipe_cy_, oz = o.z() - pipe_cz_;
    const float a = d.y() * d.y() + d.z() * d.z();
    float t_wall = kInf;
    if (a > 1e-12f) {
      // Closest approach to the axis first: numerically stable far root.
      const float inv_a = 1.0f / a;
      const float tc = -(oy * d.y() + oz * d.z()) * inv_a;
      const float qy = oy + tc * d.y(), qz = oz + tc * d.z();
      const float h2 = pipe_r_ * pipe_r_ - (qy * qy + qz * qz);
      if (h2 >= 0.0f) t_wall = tc + std::sqrt(h2 * inv_a);
    }
    // The cap ahead is nearer when its distance along x is below t_wall |d.x|: divide only then.
    const float n_cap = d.x() > 0.0f ? room_hi_.x() - o.x() : o.x() - room_lo_.x();
    const float a_cap = std::abs(d.x());
    if (n_cap < t_wall * a_cap) {
      hit->t = n_cap / a_cap;
      hit->surface = enclosure_surface0_ + (d.x() > 0.0f ? 2 : 1);
    } else {
      hit->t = t_wall;
      hit->surface = enclosure_surface0_;
    }
  } else {
    // Distance to the wall ahead along each axis over the speed along it; the nearest wall by
    // cross-multiplication (n_i / a_i < n_j / a_j <=> n_i a_j < n_j a_i for a >= 0), so that
    // only the hit needs a division.
    const float nx = d.x() > 0.0f ? room_hi_.x() - o.x() : o.x() - room_lo_.x();
    const float ny = d.y() > 0.0f ? room_hi_.y() - o.y() : o.y() - room_lo_.y();
    const float nz = d.z() > 0.0f ? room_hi_.z() - o.z() : o.z() - room_lo_.z();
    const float ax = std::abs(d.x()), ay = std::abs(d.y()), az = std::abs(d.z());
    int axis = 0;
    float n = nx, a = ax;
    if (ny * a < n * ay) {
      n = ny;
      a = ay;
      axis = 1;
    }
    if (nz * a < n * az) {
      n = nz;
      a = az;
      axis = 2;
    }
    hit->t = n / a;
    hit->surface = enclosure_surface0_ + 2 * axis + (d[axis] > 0.0f ? 1 : 0);
  }
  if (!(hit->t > 0.0f)) hit->surface = -1;  // camera outside the enclosure
}

void SceneImpl::CastObstacles(const Vec3f& o, const Vec3f& d, const std::uint16_t* boxes,
                              int num_boxes, const std::uint16_t* pillars, int num_pillars,
                              Hit* hit) const {
  const Vec3f inv = num_boxes > 0 ? SafeInverse(d) : Vec3f::Zero();
  for (int k = 0; k < num_boxes; ++k) {
    const Box& b = boxes_[boxes[k]];
    // Slab test (Kay & Kajiya); the entry face is the axis of the largest near distance.
    const float x0 = (b.lo.x() - o.x()) * inv.x(), x1 = (b.hi.x() - o.x()) * inv.x();
    const float y0 = (b.lo.y() - o.y()) * inv.y(), y1 = (b.hi.y() - o.y()) * inv.y();
    const float z0 = (b.lo.z() - o.z()) * inv.z(), z1 = (b.hi.z() - o.z()) * inv.z();
    const float nx = std::min(x0, x1), ny = std::min(y0, y1), nz = std::min(z0, z1);
    const float far = std::min({std::max(x0, x1), std::max(y0, y1), std::max(z0, z1)});
    float near = nx;
    int axis = 0;
    if (ny > near) {
      near = ny;
      axis = 1;
    }
    if (nz > near) {
      near = nz;
      axis = 2;
    }
    if (near <= far && near > 0.0f && near < hit->t) {
      hit->t = near;
      hit->surface = b.surface0 + 2 * axis + (d[axis] > 0.0f ? 0 : 1);
    }
  }
  for (int k = 0; k < num_pillars; ++k) {
    const Pillar& p = pillars_[pillars[k]];
    const float ox = o.x() - p.cx, oy = o.y() - p.cy;
    const float a = d.x() * d.x() + d.y() * d.y();
    if (a < 1e-12f) continue;
    const float tc = -(ox * d.x() + oy * d.y()) / a;
    const float qx = ox + tc * d.x(), qy = oy + tc * d.y();
    const float h2 = p.r * p.r - (qx * qx + qy * qy);
    if (h2 < 0.0f) continue;
    const float t = tc - std::sqrt(h2 / a);
    if (t <= 0.0f || t >= hit->t) continue;
    const float z = o.z() + t * d.z();
    if (z < p.z_lo || z > p.z_hi) continue;
    hit->t = t;
    hit->surface = p.surface;
  }
}

float SceneImpl::Shade(const Vec3f& o, const Vec3f& d, const Hit& hit, float footprint) const {
  const Surface& s = surfaces_[hit.surface];
  const Vec3f p = o + hit.t * d;
  // (u, v): texel coordinates of the hit; on planes (mu, mv): texels per metre of ray travel
  // along the surface, i.e. the direction of the footprint ellipse's major axis in texture space.
  float u, v, cos_inc, mu = 0.0f, mv = 0.0f;
  switch (s.mapping) {
    case Mapping::kPlaneX:
      u = p.y() * s.su + s.ou;
      v = p.z() * s.sv + s.ov;
      mu = d.y() * s.su;
      mv = d.z() * s.sv;
      cos_inc = std::abs(d.x());
      break;
    case Mapping::kPlaneY:
      u = p.z() * s.su + s.ou;
      v = p.x() * s.sv + s.ov;
      mu = d.z() * s.su;
      mv = d.x() * s.sv;
      cos_inc = std::abs(d.y());
      break;
    case Mapping::kPlaneZ:
      u = p.x() * s.su + s.ou;
      v = p.y() * s.sv + s.ov;
      mu = d.x() * s.su;
      mv = d.y() * s.sv;
      cos_inc = std::abs(d.z());
      break;
    case Mapping::kCylinderZ: {
      const float rx = p.x() - s.c0, ry = p.y() - s.c1;
      u = FastAtan2(ry, rx) * s.radius * s.su + s.ou;
      v = p.z() * s.sv + s.ov;
      cos_inc = std::abs(rx * d.x() + ry * d.y()) * s.inv_radius;
      break;
    }
    case Mapping::kCylinderX:
    default: {
      const float ry = p.y() - s.c0, rz = p.z() - s.c1;
      u = p.x() * s.su + s.ou;
      v = FastAtan2(rz, ry) * s.radius * s.sv + s.ov;
      cos_inc = std::abs(ry * d.y() + rz * d.z()) * s.inv_radius;
      break;
    }
  }
  const MipTexture& tex = textures_[s.texture];
  // The pixel footprint (width `width` across the ray) lies on the surface as an ellipse: minor
  // axis `width`, major axis width / cos(incidence) along (mu, mv).
  const float width = hit.t * footprint;
  const float ratio = 1.0f / std::max(cos_inc, 0.02f);
  if (ratio <= kAnisoStart || !IsPlane(s.mapping)) {
    return tex.Sample(u, v, FastLog2(width * ratio) + s.log2_scale + kLodBias);
  }
  // Anisotropic: taps along the major axis, each filtering an isotropic footprint of at most
  // kAnisoStart minor axes (more when kMaxTaps cannot cover the major axis), so the filter width
  // stays continuous in the incidence (the approach of hardware anisotropic filtering, cf. the
  // EXT_texture_filter_anisotropic footprint approximation).
  const int taps = std::min(kMaxTaps, 1 + static_cast<int>(ratio * (1.0f / kAnisoStart)));
  const float major = width * ratio;
  const float tap = std::max(width * kAnisoStart, major * (1.0f / kMaxTaps));
  const float lambda = FastLog2(tap) + s.log2_scale + kLodBias;
  // Tap spacing in texels: major / taps metres along the unit in-surface direction, whose
  // length in (mu, mv) is sin(incidence).
  const float sin_inc = std::sqrt(std::max(1.0f - cos_inc * cos_inc, 1e-6f));
  const float step = major / (static_cast<float>(taps) * sin_inc);
  const float su = mu * step, sv = mv * step;
  float offset = 0.5f * static_cast<float>(1 - taps);
  float sum = 0.0f;
  for (int k = 0; k < taps; ++k, offset += 1.0f) {
    sum += tex.Sample(u + offset * su, v + offset * sv, lambda);
  }
  return sum * (1.0f / static_cast<float>(taps));
}

bool SceneImpl::Cast(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double footprint,
                     double* t, double* intensity) const {
  const Vec3f o = origin.cast<float>();
  const Vec3f d = dir.normalized().cast<float>();
  Hit hit;
  CastEnclosure(o, d, &hit);
  if (hit.surface < 0) return false;
  CastObstacles(o, d, all_boxes_.data(), static_cast<int>(all_boxes_.size()), all_pillars_.data(),
                static_cast<int>(all_pillars_.size()), &hit);
  *t = hit.t;
  *intensity = Shade(o, d, hit, static_cast<float>(footprint));
  return true;
}

/// True when a sphere may intersect the cone (apex o, unit axis, half angle given by cos/sin).
bool ConeMayHit(const Eigen::Vector3d& o, const Eigen::Vector3d& axis, double cos_half,
                double sin_half, const Vec3f& centre, float radius) {
  const Eigen::Vector3d v = centre.cast<double>() - o;
  const double dist = v.norm();
  if (dist <= radius) return true;
  if (cos_half <= 0.0) return true;  // half angle >= 90 deg: do not bother
  const double sin_g = radius / dist, cos_g = std::sqrt(1.0 - sin_g * sin_g);
  // Angle(v, axis) <= half + gamma  <=>  cos(angle) >= cos(half + gamma).
  return v.dot(axis) / dist >= cos_half * cos_g - sin_half * sin_g;
}

void SceneImpl::Render(const CameraModel& camera, const Pose3& T_w_c, const RenderOptions& options,
                       std::uint64_t noise_seed, cv::Mat* image, cv::Mat* depth_mm) const {
  if (options.supersample < 1 || options.supersample > 8) {
    throw Error("render.supersample: expected 1..8, got " + std::to_string(options.supersample));
  }
  if (!(options.noise_sigma >= 0.0) || !(options.exposure_gain > 0.0) ||
      !(options.depth_noise_sigma_1m >= 0.0) || !(options.depth_min_m < options.depth_max_m)) {
    throw Error(
        "render: expected noise_sigma >= 0, exposure_gain > 0, depth_noise_sigma_1m >= 0 and "
        "depth_min_m < depth_max_m");
  }
  const std::shared_ptr<const RayGrid> grid = rays_.Get(camera, options.supersample);
  // Depth is the z of the pixel-centre ray even when the image is supersampled.
  const std::shared_ptr<const RayGrid> centre =
      depth_mm != nullptr && options.supersample > 1 ? rays_.Get(camera, 1) : grid;
  const int w = grid->width, h = grid->height, samples = grid->samples;
  image->create(h, w, CV_8UC1);
  if (depth_mm != nullptr) depth_mm->create(h, w, CV_16UC1);

  const Eigen::Matrix3d R = T_w_c.R();
  const Eigen::Matrix3f Rf = R.cast<float>();
  const Vec3f o = T_w_c.p.cast<float>();
  const float gain = static_cast<float>(options.exposure_gain / samples);
  const float sigma = static_cast<float>(options.noise_sigma);
  const float depth_sigma = static_cast<float>(options.depth_noise_sigma_1m);
  const float z_min = static_cast<float>(options.depth_min_m);
  const float z_max = static_cast<float>(std::min(options.depth_max_m, 65.535));
  const std::uint64_t image_stream = Mix64(noise_seed);
  const std::uint64_t depth_stream = Mix64(noise_seed ^ 0xd1b54a32d192ed03ULL);

  std::array<std::uint16_t, kMaxObstacles> cand_boxes;
  std::array<std::uint16_t, kMaxObstacles> cand_pillars;
  for (int ty = 0; ty < grid->tiles_y; ++ty) {
    for (int tx = 0; tx < grid->tiles_x; ++tx) {
      const RayGrid::Cone& cone = grid->cones[static_cast<std::size_t>(ty) * grid->tiles_x + tx];
      const Eigen::Vector3d axis = R * cone.axis;
      const double cos_half = std::cos(cone.half_angle), sin_half = std::sin(cone.half_angle);
      int nb = 0, np = 0;
      for (std::size_t k = 0; k < boxes_.size(); ++k) {
        if (ConeMayHit(T_w_c.p, axis, cos_half, sin_half, boxes_[k].centre, boxes_[k].bound)) {
          cand_boxes[nb++] = static_cast<std::uint16_t>(k);
        }
      }
      for (std::size_t k = 0; k < pillars_.size(); ++k) {
        if (ConeMayHit(T_w_c.p, axis, cos_half, sin_half, pillars_[k].centre, pillars_[k].bound)) {
          cand_pillars[np++] = static_cast<std::uint16_t>(k);
        }
      }

      const int u0 = tx * RayGrid::kTile, u1 = std::min(w, u0 + RayGrid::kTile);
      const int v0 = ty * RayGrid::kTile, v1 = std::min(h, v0 + RayGrid::kTile);
      for (int v = v0; v < v1; ++v) {
        std::uint8_t* out = image->ptr<std::uint8_t>(v);
        std::uint16_t* dout = depth_mm != nullptr ? depth_mm->ptr<std::uint16_t>(v) : nullptr;
        for (int u = u0; u < u1; ++u) {
          const std::size_t i = static_cast<std::size_t>(v) * w + u;
          if (!grid->valid[i]) {
            out[u] = 0;
            if (dout != nullptr) dout[u] = 0;
            continue;
          }
          const float footprint = grid->footprint[i];
          float sum = 0.0f;
          Hit centre_hit;
          for (int s = 0; s < samples; ++s) {
            const float* dc = &grid->dir[3 * (i * samples + s)];
            const Vec3f d = Rf * Vec3f(dc[0], dc[1], dc[2]);
            Hit hit;
            CastEnclosure(o, d, &hit);
            if (hit.surface < 0) continue;
            if (nb + np > 0) {
              CastObstacles(o, d, cand_boxes.data(), nb, cand_pillars.data(), np, &hit);
            }
            sum += Shade(o, d, hit, footprint);
            if (samples == 1) centre_hit = hit;
          }
          const float noise = sigma > 0.0f ? sigma * FastGaussian(Mix64(image_stream + i)) : 0.0f;
          const float value = sum * gain + noise + 0.5f;
          out[u] = static_cast<std::uint8_t>(std::clamp(value, 0.0f, 255.0f));
          if (dout == nullptr) continue;

          const float* dc = &centre->dir[3 * i];
          if (samples > 1) {
            const Vec3f d = Rf * Vec3f(dc[0], dc[1], dc[2]);
            CastEnclosure(o, d, &centre_hit);
            if (centre_hit.surface >= 0 && nb + np > 0) {
              CastObstacles(o, d, cand_boxes.data(), nb, cand_pillars.data(), np, &centre_hit);
            }
          }
          // Camera-frame z of the hit: the ray is unit length in both frames.
          float z = centre_hit.surface >= 0 ? centre_hit.t * dc[2] : 0.0f;
          if (depth_sigma > 0.0f) z += depth_sigma * z * z * FastGaussian(Mix64(depth_stream + i));
          dout[u] = z >= z_min && z <= z_max ? static_cast<std::uint16_t>(z * 1000.0f + 0.5f) : 0;
        }
      }
    }
  }
}

}  // namespace

std::unique_ptr<Scene> BuildScene(const SceneSpec& spec) {
  return std::make_unique<SceneImpl>(spec);
}

}  // namespace vinsm::sim
