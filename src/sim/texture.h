#pragma once

// Procedural surface textures of the simulator and their trilinear (mip-mapped) sampling.
// Internal to the sim module.

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <vector>

#include <opencv2/core.hpp>

#include "sim_random.h"

namespace vinsm::sim {

/// log2 for positive normal floats to about 0.005 (mip level selection needs no more): exponent
/// plus a quadratic fit of log2 on the mantissa in [1, 2).
inline float FastLog2(float x) {
  std::uint32_t bits;
  std::memcpy(&bits, &x, sizeof bits);
  const float exponent = static_cast<float>(static_cast<int>(bits >> 23) - 127);
  bits = (bits & 0x007fffffu) | 0x3f800000u;
  float m;
  std::memcpy(&m, &bits, sizeof m);
  return exponent + (-0.34484843f * m + 2.02466578f) * m - 0.67487759f;
}

/// floor() for floats without a libm call (x86-64 baseline has no SSE4.1 roundss).
inline int FastFloor(float x) {
  const int i = static_cast<int>(x);
  return i - static_cast<int>(x < static_cast<float>(i));
}

/// A texture wrapping toroidally (u mod width, v mod height) with a box-filtered mip pyramid.
/// Level l has texels 2^l times larger than level 0; trilinear filtering between levels gives
/// alias-free minification (Williams, "Pyramidal parametrics", SIGGRAPH 1983).
///
/// Sampling is the renderer's inner loop, so it is branch-free: every level is stored with a
/// one-texel wrap border on each side (a bilinear footprint never needs a modulo), and texel
/// coordinates are fixed point with kFracBits fractional bits, so that one conversion at level 0
/// gives every level's texel index and weights by shifts.
class MipTexture {
 public:
  /// Takes the level-0 texels (CV_8UC1). Both dimensions must be divisible by 2^(levels-1) for
  /// the box filter to stay wrap-consistent; levels stop where a dimension becomes odd.
  explicit MipTexture(const cv::Mat& level0);
  // Levels point into storage_: copying would alias, moving keeps the buffers.
  MipTexture(const MipTexture&) = delete;
  MipTexture& operator=(const MipTexture&) = delete;
  MipTexture(MipTexture&&) = default;
  MipTexture& operator=(MipTexture&&) = default;

  int width() const { return width_; }
  int height() const { return height_; }
  int num_levels() const { return static_cast<int>(levels_.size()); }

  /// Trilinear sample at level-0 texel coordinates (u, v) (texel i covers [i, i+1)) for a pixel
  /// footprint of 2^lambda level-0 texels.
  float Sample(float u, float v, float lambda) const {
    // Wrap once at level 0; rounding may leave u a hair outside [0, w]: clamp it in.
    u -= fw_ * static_cast<float>(FastFloor(u * inv_w_));
    v -= fh_ * static_cast<float>(FastFloor(v * inv_h_));
    u = std::min(std::max(u, 0.0f), fw_);
    v = std::min(std::max(v, 0.0f), fh_);
    const auto fu = static_cast<std::uint32_t>(static_cast<int>(u * kOne));
    const auto fv = static_cast<std::uint32_t>(static_cast<int>(v * kOne));
    if (lambda <= 0.0f) return Bilinear(0, fu, fv);
    const int top = static_cast<int>(levels_.size()) - 1;
    if (lambda >= static_cast<float>(top)) return Bilinear(top, fu, fv);
    const int i = static_cast<int>(lambda);
    const float f = lambda - static_cast<float>(i);
    const float sa = Bilinear(i, fu, fv);
    const float sb = Bilinear(i + 1, fu, fv);
    return sa + f * (sb - sa);
  }

 private:
  static constexpr int kFracBits = 12;
  static constexpr float kOne = static_cast<float>(1 << kFracBits);
  static constexpr std::uint32_t kMask = (1u << kFracBits) - 1;

  struct Level {
    const std::uint8_t* data;  ///< texel (-1, -1) of the bordered level
    std::ptrdiff_t stride;     ///< width + 2
  };

  /// Bilinear lookup at level l of level-0 fixed-point coordinates (fu, fv) in [0, w] x [0, h].
  float Bilinear(int l, std::uint32_t fu, std::uint32_t fv) const {
    const Level& lv = levels_[static_cast<std::size_t>(l)];
    // Level-l coordinate, minus half a texel (centres sit at i + 0.5), plus one for the border:
    // non-negative, so the shift is the floor.
    constexpr std::uint32_t kHalf = 1u << (kFracBits - 1);
    const std::uint32_t x = (fu >> l) + kHalf;
    const std::uint32_t y = (fv >> l) + kHalf;
    const std::uint8_t* p = lv.data + static_cast<std::ptrdiff_t>(y >> kFracBits) * lv.stride +
                            static_cast<std::ptrdiff_t>(x >> kFracBits);
    const std::uint32_t ax = x & kMask, ay = y & kMask;
    const std::uint32_t bx = (1u << kFracBits) - ax, by = (1u << kFracBits) - ay;
    const std::uint32_t top = p[0] * bx + p[1] * ax;
    const std::uint32_t bot = p[lv.stride] * bx + p[lv.stride + 1] * ax;
    // At most 255 * 2^24: fits 32 bits.
    const std::uint32_t value = top * by + bot * ay;
    return static_cast<float>(value) * (1.0f / static_cast<float>(1u << (2 * kFracBits)));
  }

  int width_ = 0, height_ = 0;
  float fw_ = 0, fh_ = 0, inv_w_ = 0, inv_h_ = 0;
  std::vector<std::vector<std::uint8_t>> storage_;  ///< bordered levels, row-major
  std::vector<Level> levels_;
};

/// Granularity of texture sizes: sizes are multiples of this so that 8 mip levels exist.
constexpr int kTextureSizeQuantum = 128;

/// Rich texture for KLT: periodic multi-octave value noise, a "dead leaves" layer of random
/// anti-aliased discs, rectangles and triangles with power-law sizes (scale-invariant, so corners
/// exist at every viewing distance; Lee, Mumford, Huang, IJCV 2001), thin edges and fine grain.
/// Toroidally seamless; deterministic in `seed`. Width and height: multiples of
/// kTextureSizeQuantum.
cv::Mat MakeRichTexture(int width, int height, std::uint64_t seed);

/// Feature-poor surface: a uniform dark grey (only the sensor noise will vary).
cv::Mat MakePoorTexture(int width, int height);

/// Grey value of the feature-poor surface.
constexpr int kPoorGrey = 18;

/// Bakes an isolated 2x2 checker corner centred on texel corner (cu, cv): squares of `square`
/// texels inside a plain grey frame `border` texels wide. Wraps toroidally.
void BakeCornerMark(cv::Mat* texture, int cu, int cv, int square, int border);

}  // namespace vinsm::sim
