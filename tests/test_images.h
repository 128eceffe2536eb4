#pragma once

#include <cstdint>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace vinsm::testing {

/// Multi-scale random texture (8-bit): corners everywhere, no repetition; seeded.
inline cv::Mat RandomTexture(int w, int h, std::uint64_t seed) {
  cv::RNG rng(seed);
  cv::Mat acc = cv::Mat::zeros(h, w, CV_32F);
  for (double sigma : {1.5, 4.0, 10.0}) {
    cv::Mat n(h, w, CV_32F);
    rng.fill(n, cv::RNG::NORMAL, 0.0, 1.0);
    cv::GaussianBlur(n, n, cv::Size(0, 0), sigma);
    cv::normalize(n, n, -1.0, 1.0, cv::NORM_MINMAX);
    acc += n;
  }
  cv::Mat out;
  cv::normalize(acc, acc, 20.0, 235.0, cv::NORM_MINMAX);
  acc.convertTo(out, CV_8U);
  return out;
}

}  // namespace vinsm::testing
