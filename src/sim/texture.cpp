#include "texture.h"

#include <algorithm>
#include <array>
#include <cassert>
#include <climits>
#include <cmath>
#include <cstring>
#include <type_traits>

#include <opencv2/imgproc.hpp>

namespace vinsm::sim {
namespace {

/// Catmull-Rom weights for the four lattice values around fractional position t in [0, 1).
std::array<float, 4> CatmullRom(float t) {
  const float t2 = t * t;
  const float t3 = t2 * t;
  return {0.5f * (-t3 + 2.0f * t2 - t), 0.5f * (3.0f * t3 - 5.0f * t2 + 2.0f),
          0.5f * (-3.0f * t3 + 4.0f * t2 + t), 0.5f * (t3 - t2)};
}

/// Adds `amplitude` * periodic value noise with a lattice of about `cell` texels to `img`
/// (CV_32FC1, or CV_8UC1 with saturation). The lattice count divides the image, so the noise
/// tiles seamlessly.
template <typename T>
void AddValueNoise(int cell, float amplitude, SimRng* rng, cv::Mat* img) {
  const int w = img->cols;
  const int h = img->rows;
  const int nx = std::max(1, w / cell);
  const int ny = std::max(1, h / cell);
  std::vector<float> lattice(static_cast<std::size_t>(nx) * ny);
  for (float& g : lattice) g = static_cast<float>(rng->Uniform() * 2.0 - 1.0);

  // Separable interpolation. The x weights are the same for every lattice row; interpolated
  // lattice rows are made on demand in a ring of four (output rows only move forward), so the
  // scratch stays O(width).
  std::vector<int> xi(4 * static_cast<std::size_t>(w));
  std::vector<float> xw(4 * static_cast<std::size_t>(w));
  const float sx = static_cast<float>(nx) / static_cast<float>(w);
  for (int x = 0; x < w; ++x) {
    const float gx = static_cast<float>(x) * sx;
    const int ix = FastFloor(gx);
    const std::array<float, 4> wx = CatmullRom(gx - static_cast<float>(ix));
    for (int k = 0; k < 4; ++k) {
      xi[4 * x + k] = ((ix + k - 1) % nx + nx) % nx;
      xw[4 * x + k] = wx[k];
    }
  }
  std::vector<float> ring(4 * static_cast<std::size_t>(w));
  std::array<int, 4> ring_key = {INT_MIN, INT_MIN, INT_MIN, INT_MIN};
  auto lattice_row = [&](int key) -> const float* {
    const int slot = key & 3;
    float* r = &ring[static_cast<std::size_t>(slot) * w];
    if (ring_key[slot] != key) {
      ring_key[slot] = key;
      const float* g = &lattice[static_cast<std::size_t>((key % ny + ny) % ny) * nx];
      for (int x = 0; x < w; ++x) {
        const int* i = &xi[4 * x];
        const float* c = &xw[4 * x];
        r[x] = c[0] * g[i[0]] + c[1] * g[i[1]] + c[2] * g[i[2]] + c[3] * g[i[3]];
      }
    }
    return r;
  };
  const float sy = static_cast<float>(ny) / static_cast<float>(h);
  for (int y = 0; y < h; ++y) {
    const float gy = static_cast<float>(y) * sy;
    const int iy = FastFloor(gy);
    const std::array<float, 4> wy = CatmullRom(gy - static_cast<float>(iy));
    std::array<const float*, 4> r;
    for (int k = 0; k < 4; ++k) r[k] = lattice_row(iy + k - 1);
    T* out = img->ptr<T>(y);
    for (int x = 0; x < w; ++x) {
      const float n = wy[0] * r[0][x] + wy[1] * r[1][x] + wy[2] * r[2][x] + wy[3] * r[3][x];
      if constexpr (std::is_same_v<T, float>) {
        out[x] += amplitude * n;
      } else {
        out[x] = cv::saturate_cast<T>(static_cast<float>(out[x]) + amplitude * n);
      }
    }
  }
}

/// Random grey for a dead-leaves shape: mostly mid-range, sometimes saturated high-contrast.
int ShapeGrey(SimRng* rng) {
  const double u = rng->Uniform();
  if (u < 0.08) return static_cast<int>(rng->Uniform(0.0, 30.0));
  if (u < 0.16) return static_cast<int>(rng->Uniform(225.0, 255.0));
  return static_cast<int>(rng->Uniform(25.0, 230.0));
}

constexpr int kShift = 4;  // sub-texel precision bits of the OpenCV drawing calls
constexpr double kOne = 1 << kShift;

cv::Point Fixed(double x, double y) {
  return {static_cast<int>(std::lround(x * kOne)), static_cast<int>(std::lround(y * kOne))};
}

/// Draws one random shape of size `s` centred at (cx, cy), repeated across the wrap borders.
void DrawShape(double cx, double cy, double s, SimRng* rng, cv::Mat* img) {
  const int type = rng->Index(3);
  const cv::Scalar grey(ShapeGrey(rng));
  const double angle = rng->Uniform(0.0, 2.0 * M_PI);
  const double aspect = rng->Uniform(0.35, 1.0);
  std::array<cv::Point2d, 3> tri;
  for (int k = 0; k < 3; ++k) {
    const double a = angle + 2.0 * M_PI * k / 3.0 + rng->Uniform(-0.6, 0.6);
    const double r = 0.5 * s * rng->Uniform(0.5, 1.0);
    tri[k] = {r * std::cos(a), r * std::sin(a)};
  }
  const double reach = s;  // bounding radius of every shape type below
  for (int oy = -1; oy <= 1; ++oy) {
    for (int ox = -1; ox <= 1; ++ox) {
      const double x = cx + ox * img->cols;
      const double y = cy + oy * img->rows;
      if (x + reach < 0 || x - reach > img->cols || y + reach < 0 || y - reach > img->rows) {
        continue;
      }
      if (type == 0) {
        const cv::Size axes(static_cast<int>(0.5 * s * kOne),
                            static_cast<int>(0.5 * s * aspect * kOne));
        cv::ellipse(*img, Fixed(x, y), axes, angle * 180.0 / M_PI, 0.0, 360.0, grey, cv::FILLED,
                    cv::LINE_AA, kShift);
      } else if (type == 1) {
        const double c = std::cos(angle), sn = std::sin(angle);
        const double hx = 0.5 * s, hy = 0.5 * s * aspect;
        const std::array<cv::Point, 4> q = {Fixed(x + c * hx - sn * hy, y + sn * hx + c * hy),
                                            Fixed(x - c * hx - sn * hy, y - sn * hx + c * hy),
                                            Fixed(x - c * hx + sn * hy, y - sn * hx - c * hy),
                                            Fixed(x + c * hx + sn * hy, y + sn * hx - c * hy)};
        cv::fillConvexPoly(*img, q.data(), 4, grey, cv::LINE_AA, kShift);
      } else {
        const std::array<cv::Point, 3> q = {Fixed(x + tri[0].x, y + tri[0].y),
                                            Fixed(x + tri[1].x, y + tri[1].y),
                                            Fixed(x + tri[2].x, y + tri[2].y)};
        cv::fillConvexPoly(*img, q.data(), 3, grey, cv::LINE_AA, kShift);
      }
    }
  }
}

/// Thin straight edge segment, repeated across the wrap borders.
void DrawEdge(double cx, double cy, double len, SimRng* rng, cv::Mat* img) {
  const double a = rng->Uniform(0.0, M_PI);
  const double dx = 0.5 * len * std::cos(a), dy = 0.5 * len * std::sin(a);
  const cv::Scalar grey(rng->Uniform() < 0.5 ? rng->Uniform(0.0, 40.0)
                                             : rng->Uniform(215.0, 255.0));
  const int thickness = 1 + rng->Index(3);
  for (int oy = -1; oy <= 1; ++oy) {
    for (int ox = -1; ox <= 1; ++ox) {
      const double x = cx + ox * img->cols;
      const double y = cy + oy * img->rows;
      if (x + len < 0 || x - len > img->cols || y + len < 0 || y - len > img->rows) continue;
      cv::line(*img, Fixed(x - dx, y - dy), Fixed(x + dx, y + dy), grey, thickness, cv::LINE_AA,
               kShift);
    }
  }
}

/// Shape size with density p(s) ~ s^-3 on [lo, hi]: equal area coverage per octave of size,
/// i.e. a scale-invariant dead-leaves image (inverse-CDF sampling).
double PowerLawSize(double lo, double hi, SimRng* rng) {
  const double a = 1.0 / (lo * lo), b = 1.0 / (hi * hi);
  return 1.0 / std::sqrt(a - rng->Uniform() * (a - b));
}

}  // namespace

MipTexture::MipTexture(const cv::Mat& level0)
    : width_(level0.cols),
      height_(level0.rows),
      fw_(static_cast<float>(level0.cols)),
      fh_(static_cast<float>(level0.rows)),
      inv_w_(1.0f / fw_),
      inv_h_(1.0f / fh_) {
  assert(level0.type() == CV_8UC1 && !level0.empty());
  // Fixed-point level-0 coordinates up to the size must fit an int.
  assert(std::max(width_, height_) < (1 << (31 - kFracBits)));
  std::vector<cv::Size> sizes{level0.size()};
  while (sizes.size() < 12) {
    const cv::Size s = sizes.back();
    if (s.width % 2 != 0 || s.height % 2 != 0 || std::min(s.width, s.height) < 4) break;
    sizes.emplace_back(s.width / 2, s.height / 2);
  }
  storage_.resize(sizes.size());
  cv::Mat level = level0;
  for (std::size_t l = 0; l < sizes.size(); ++l) {
    if (l > 0) {
      // 2x2 box filter; the rounding offset alternates 1/2 so levels carry no mean bias.
      cv::Mat dst(sizes[l], CV_8UC1);
      for (int y = 0; y < dst.rows; ++y) {
        const std::uint8_t* r0 = level.ptr<std::uint8_t>(2 * y);
        const std::uint8_t* r1 = level.ptr<std::uint8_t>(2 * y + 1);
        std::uint8_t* out = dst.ptr<std::uint8_t>(y);
        for (int x = 0; x < dst.cols; ++x) {
          const int sum = r0[2 * x] + r0[2 * x + 1] + r1[2 * x] + r1[2 * x + 1];
          out[x] = static_cast<std::uint8_t>((sum + 1 + ((x + y) & 1)) >> 2);
        }
      }
      level = dst;
    }
    // Copy with a one-texel wrap border: bordered (x, y) holds texel (x - 1, y - 1) mod size.
    const int w = level.cols, h = level.rows;
    const std::size_t stride = static_cast<std::size_t>(w) + 2;
    std::vector<std::uint8_t>& bordered = storage_[l];
    bordered.resize(stride * (static_cast<std::size_t>(h) + 2));
    for (int y = -1; y <= h; ++y) {
      const std::uint8_t* src = level.ptr<std::uint8_t>((y + h) % h);
      std::uint8_t* dst = &bordered[static_cast<std::size_t>(y + 1) * stride];
      dst[0] = src[w - 1];
      std::memcpy(dst + 1, src, static_cast<std::size_t>(w));
      dst[w + 1] = src[0];
    }
    levels_.push_back({bordered.data(), static_cast<std::ptrdiff_t>(stride)});
  }
}

cv::Mat MakeRichTexture(int width, int height, std::uint64_t seed) {
  assert(width % kTextureSizeQuantum == 0 && height % kTextureSizeQuantum == 0);
  SimRng rng(seed);
  // Coarse shading under everything, generated at a quarter of the resolution (it is smooth)
  // and upsampled with wrap padding so that it still tiles.
  constexpr int kDown = 4, kPad = 2;
  cv::Mat coarse(height / kDown, width / kDown, CV_32FC1, cv::Scalar(128.0));
  for (int cell = 512; cell >= 32; cell /= 2) {
    AddValueNoise<float>(cell / kDown, 40.0f, &rng, &coarse);
  }
  cv::Mat padded, upsampled;
  cv::copyMakeBorder(coarse, padded, kPad, kPad, kPad, kPad, cv::BORDER_WRAP);
  padded.convertTo(padded, CV_8UC1);
  cv::resize(padded, upsampled, cv::Size(), kDown, kDown, cv::INTER_LINEAR);
  cv::Mat img = upsampled(cv::Rect(kPad * kDown, kPad * kDown, width, height)).clone();

  // Dead leaves: about twice the area covered, so little of the base shows between shapes.
  const double lo = 7.0;
  const double hi = std::min(200.0, 0.25 * std::min(width, height));
  const double mean_area = 0.6 * 2.0 * lo * lo * std::log(hi / lo);
  const int shapes = static_cast<int>(2.0 * width * height / mean_area);
  for (int i = 0; i < shapes; ++i) {
    const double cx = rng.Uniform(0.0, width), cy = rng.Uniform(0.0, height);
    DrawShape(cx, cy, PowerLawSize(lo, hi, &rng), &rng, &img);
  }
  const int edges = width * height / 20000;
  for (int i = 0; i < edges; ++i) {
    const double cx = rng.Uniform(0.0, width), cy = rng.Uniform(0.0, height);
    DrawEdge(cx, cy, rng.Uniform(20.0, 150.0), &rng, &img);
  }

  // Fine grain so that even the inside of a large shape has texture up close.
  for (int cell = 8; cell >= 2; cell /= 2) AddValueNoise<std::uint8_t>(cell, 14.0f, &rng, &img);
  return img;
}

cv::Mat MakePoorTexture(int width, int height) {
  return cv::Mat(height, width, CV_8UC1, cv::Scalar(kPoorGrey));
}

void BakeCornerMark(cv::Mat* texture, int cu, int cv, int square, int border) {
  const int w = texture->cols, h = texture->rows;
  const int half = square + border;
  for (int dy = -half; dy < half; ++dy) {
    std::uint8_t* row = texture->ptr<std::uint8_t>(((cv + dy) % h + h) % h);
    for (int dx = -half; dx < half; ++dx) {
      std::uint8_t value = 128;
      if (dx >= -square && dx < square && dy >= -square && dy < square) {
        value = ((dx < 0) == (dy < 0)) ? 35 : 220;
      }
      row[((cu + dx) % w + w) % w] = value;
    }
  }
}

}  // namespace vinsm::sim
