#pragma once

// Procedural surface textures of the simulator and their trilinear (mip-mapped) sampling.
// Internal to the sim module.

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
class MipTexture {
 public:
  /// Takes the level-0 texels (CV_8UC1). Both dimensions must be divisible by 2^(levels-1) for
  /// the box filter to stay wrap-consistent; levels stop where a dimension becomes odd.
  /// Shares level0's (continuous) buffer: the caller must not modify it afterwards.
  explicit MipTexture(const cv::Mat& level0);
  // Levels point into images_: copying would alias, moving keeps the buffers.
  MipTexture(const MipTexture&) = delete;
  MipTexture& operator=(const MipTexture&) = delete;
  MipTexture(MipTexture&&) = default;
  MipTexture& operator=(MipTexture&&) = default;

  int width() const { return levels_.front().w; }
  int height() const { return levels_.front().h; }
  int num_levels() const { return static_cast<int>(levels_.size()); }

  /// Trilinear sample at level-0 texel coordinates (u, v) (texel i covers [i, i+1)) for a pixel
  /// footprint of 2^lambda level-0 texels.
  float Sample(float u, float v, float lambda) const {
    // Wrap once at level 0; every level then sees coordinates in [0, w_l) up to rounding.
    const Level& l0 = levels_[0];
    u -= l0.fw * static_cast<float>(FastFloor(u * l0.inv_w));
    v -= l0.fh * static_cast<float>(FastFloor(v * l0.inv_h));
    if (lambda <= 0.0f) return Bilinear(l0, u, v);
    const int top = static_cast<int>(levels_.size()) - 1;
    if (lambda >= static_cast<float>(top)) {
      const Level& l = levels_[top];
      return Bilinear(l, u * l.scale, v * l.scale);
    }
    const int i = static_cast<int>(lambda);
    const float f = lambda - static_cast<float>(i);
    const Level& a = levels_[i];
    const Level& b = levels_[i + 1];
    const float sa = Bilinear(a, u * a.scale, v * a.scale);
    const float sb = Bilinear(b, u * b.scale, v * b.scale);
    return sa + f * (sb - sa);
  }

 private:
  struct Level {
    int w, h;
    float fw, fh, inv_w, inv_h;
    float scale;  ///< 2^-l: level-0 texel coordinates to this level's
    const std::uint8_t* data;
  };

  /// Bilinear lookup at this level's texel coordinates, already wrapped to about [0, w) x [0, h).
  static float Bilinear(const Level& l, float x, float y) {
    // Texel centres sit at i + 0.5.
    x -= 0.5f;
    y -= 0.5f;
    int x0 = FastFloor(x);
    int y0 = FastFloor(y);
    const float ax = x - static_cast<float>(x0);
    const float ay = y - static_cast<float>(y0);
    if (x0 < 0) {
      x0 += l.w;
    } else if (x0 >= l.w) {
      x0 -= l.w;
    }
    if (y0 < 0) {
      y0 += l.h;
    } else if (y0 >= l.h) {
      y0 -= l.h;
    }
    const int x1 = x0 + 1 == l.w ? 0 : x0 + 1;
    const int y1 = y0 + 1 == l.h ? 0 : y0 + 1;
    const std::uint8_t* r0 = l.data + static_cast<std::ptrdiff_t>(y0) * l.w;
    const std::uint8_t* r1 = l.data + static_cast<std::ptrdiff_t>(y1) * l.w;
    const float top = static_cast<float>(r0[x0]) + ax * static_cast<float>(r0[x1] - r0[x0]);
    const float bot = static_cast<float>(r1[x0]) + ax * static_cast<float>(r1[x1] - r1[x0]);
    return top + ay * (bot - top);
  }

  std::vector<cv::Mat> images_;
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
