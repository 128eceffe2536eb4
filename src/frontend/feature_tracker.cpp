#include "vinsm/frontend/feature_tracker.h"

#include <algorithm>
#include <cassert>
#include <chrono>
#include <cmath>

#include <opencv2/calib3d.hpp>
#include <opencv2/video/tracking.hpp>

#include "vinsm/core/time.h"

namespace vinsm {
namespace {

// A frame whose grey levels vary less than this (std-dev over the coarsest pyramid level) is
// treated as covered: Shi-Tomasi would otherwise pick corners in pure sensor noise, because its
// quality threshold is relative to the strongest corner of the same image.
constexpr double kMinImageContrast = 3.0;

// Epipolar search for stereo features whose first KLT attempt failed. The pyramid KLT is seeded
// at one depth for all features; on slanted fine texture (a floor at 0.5-1.5 m) the coarse levels
// carry no signal and the disparity of near points is tens of pixels off that seed. Correlating a
// small patch along the epipolar curve finds a seed within a pixel or two, which full-resolution
// KLT then refines. Half size of the correlation patch (9x9):
constexpr int kZnccHalf = 4;
// Minimum zero-mean normalized cross-correlation for a candidate (below: occluded or no match).
constexpr double kMinZncc = 0.5;
// Nearest depth searched (m). Closer than this the two views of a patch differ too much for a
// translation-only match anyway.
constexpr double kMinSearchDepth = 0.3;
// A peak is ambiguous (repeated or random texture) when the runner-up reaches this fraction of it.
constexpr double kMaxRunnerUpRatio = 0.9;
// Search-seeded KLT must converge this close to its seed (pixels).
constexpr double kMaxSeedMovePx = 3.0;

bool InsideImage(const cv::Point2f& p, int width, int height, int border) {
  return p.x >= border && p.y >= border && p.x <= width - 1 - border && p.y <= height - 1 - border;
}

// Depths of a point seen along bearing a (left) and b (right, rotated into the left frame) with
// baseline t, by least squares on d_a * a = d_b * b + t. Both must be positive for a valid match.
bool PositiveDepths(const Eigen::Vector3d& a, const Eigen::Vector3d& b_in_left,
                    const Eigen::Vector3d& t, double* depth_a) {
  Eigen::Matrix<double, 3, 2> A;
  A.col(0) = a;
  A.col(1) = -b_in_left;
  const Eigen::Vector2d d = (A.transpose() * A).ldlt().solve(A.transpose() * t);
  *depth_a = d[0];
  return d[0] > 0.0 && d[1] > 0.0;
}

}  // namespace

FeatureTracker::FeatureTracker(int module_index, const ModuleCalib& calib,
                               const FrontendOptions& options)
    : module_index_(module_index),
      calib_(calib),
      options_(options),
      camera_(MakeCameraModel(calib.cam0, "module " + calib.id + " cam0")),
      klt_window_(options.klt_window_px, options.klt_window_px),
      klt_criteria_(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, options.klt_max_iterations,
                    options.klt_epsilon) {
  if (calib.type == ModuleType::kStereo && calib.cam1 && calib.T_imu_cam1) {
    camera_right_ = MakeCameraModel(*calib.cam1, "module " + calib.id + " cam1");
    T_c0_c1_ = calib.T_imu_cam.Inverse() * *calib.T_imu_cam1;
    T_c1_c0_ = T_c0_c1_.Inverse();
    essential_ = Skew(T_c0_c1_.p) * T_c0_c1_.R();
  }
  if (options_.clahe) clahe_ = cv::createCLAHE(3.0, cv::Size(8, 8));
}

void FeatureTracker::Reset() {
  tracks_.clear();
  has_prev_ = false;
}

bool FeatureTracker::Undistort(const cv::Point2f& uv, Eigen::Vector2d* xy) const {
  return camera_->UnprojectToNormalized(Eigen::Vector2d(uv.x, uv.y), xy);
}

FrameMeasurement FeatureTracker::Process(const CameraFrame& frame, int budget, int probe) {
  const auto start = std::chrono::steady_clock::now();
  FrameMeasurement out;
  out.module = module_index_;
  out.t_ns = frame.t_ns;
  out.budget = budget;

  if (frame.image.empty()) {
    out.rejected = static_cast<int>(tracks_.size());
    Reset();
    return out;
  }

  const int levels = cv::buildOpticalFlowPyramid(PrepareGrey(frame.image, &grey_), cur_pyramid_,
                                                 klt_window_, options_.klt_pyramid_levels, true);

  std::vector<Track> tracks;
  int rejected = 0;
  const double dt = has_prev_ ? NsToSec(frame.t_ns - prev_t_ns_) : 0.0;
  if (has_prev_ && !tracks_.empty()) {
    tracks = tracks_;
    TrackFromPrevious(&tracks, &rejected);
    RejectWithRansac(&tracks, &rejected);
  } else {
    rejected = static_cast<int>(tracks_.size());
  }

  // Contrast of the coarsest level is a cheap proxy for "is there anything to see".
  cv::Scalar mean, stddev;
  cv::meanStdDev(cur_pyramid_[2 * levels], mean, stddev);  // images at even indices
  const bool textured = stddev[0] >= kMinImageContrast;

  CapToBudget(&tracks, budget, &rejected);
  out.tracked = static_cast<int>(tracks.size());
  int detected = 0;
  int spare = 0;
  if (textured) DetectNew(&tracks, budget, probe, &detected, &spare);
  out.detected = detected;
  out.spare = spare;
  out.rejected = rejected;

  out.features.reserve(tracks.size());
  for (const Track& tr : tracks) {
    FeatureObservation obs;
    obs.id = tr.id;
    obs.uv = Eigen::Vector2d(tr.uv.x, tr.uv.y);
    obs.xy = tr.xy;
    obs.track_length = tr.length;
    if (tr.length > 1 && dt > 0.0) obs.velocity = (tr.xy - tr.prev_xy) / dt;
    out.features.push_back(obs);
  }
  if (camera_right_ && !frame.image_right.empty()) MatchStereo(frame.image_right, &tracks, &out);
  if (calib_.type == ModuleType::kRgbd && !frame.depth.empty()) LookUpDepth(frame.depth, &out);

  tracks_ = std::move(tracks);
  std::swap(prev_pyramid_, cur_pyramid_);
  prev_t_ns_ = frame.t_ns;
  has_prev_ = true;
  out.ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  return out;
}

const cv::Mat& FeatureTracker::PrepareGrey(const cv::Mat& image, cv::Mat* buffer) const {
  const cv::Mat* grey = &image;
  if (image.channels() != 1) {
    cv::cvtColor(image, *buffer, cv::COLOR_BGR2GRAY);
    grey = buffer;
  }
  if (grey->depth() != CV_8U) {
    grey->convertTo(*buffer, CV_8U);
    grey = buffer;
  }
  if (clahe_) {
    clahe_->apply(*grey, *buffer);
    grey = buffer;
  }
  return *grey;
}

void FeatureTracker::TrackForwardBackward(const std::vector<cv::Mat>& from,
                                          const std::vector<cv::Mat>& to, bool backward,
                                          int levels) {
  cv::calcOpticalFlowPyrLK(from, to, pts_a_, pts_b_, status_, err_, klt_window_, levels,
                           klt_criteria_, cv::OPTFLOW_USE_INITIAL_FLOW);
  if (!backward) return;
  pts_c_ = pts_a_;
  cv::calcOpticalFlowPyrLK(to, from, pts_b_, pts_c_, status_back_, err_, klt_window_, levels,
                           klt_criteria_, cv::OPTFLOW_USE_INITIAL_FLOW);
}

bool FeatureTracker::BackTracksWithin(std::size_t k, double max_px) const {
  const cv::Point2f d = pts_c_[k] - pts_a_[k];
  return status_back_[k] != 0 && d.x * d.x + d.y * d.y <= max_px * max_px;
}

void FeatureTracker::TrackFromPrevious(std::vector<Track>* tracks, int* rejected) {
  pts_a_.clear();
  for (const Track& tr : *tracks) pts_a_.push_back(tr.uv);
  pts_b_ = pts_a_;
  const bool fb = options_.fb_check_px > 0.0;
  TrackForwardBackward(prev_pyramid_, cur_pyramid_, fb, options_.klt_pyramid_levels);
  const int w = camera_->width();
  const int h = camera_->height();
  std::size_t kept = 0;
  for (std::size_t k = 0; k < tracks->size(); ++k) {
    bool ok = status_[k] != 0 && InsideImage(pts_b_[k], w, h, options_.border_px);
    if (ok && fb) ok = BackTracksWithin(k, options_.fb_check_px);
    Eigen::Vector2d xy;
    if (ok) ok = Undistort(pts_b_[k], &xy);
    if (!ok) {
      ++*rejected;
      continue;
    }
    Track tr = (*tracks)[k];
    tr.prev_xy = tr.xy;
    tr.xy = xy;
    tr.uv = pts_b_[k];
    ++tr.length;
    (*tracks)[kept++] = tr;
  }
  tracks->resize(kept);
}

void FeatureTracker::RejectWithRansac(std::vector<Track>* tracks, int* rejected) {
  if (tracks->size() < 8) return;
  // RANSAC on undistorted points mapped to a virtual pinhole of the camera's focal length, so
  // the threshold is in pixels regardless of distortion.
  const double f = camera_->MeanFocal();
  const double cx = camera_->intrinsics().cx;
  const double cy = camera_->intrinsics().cy;
  pts_a_.clear();
  pts_b_.clear();
  for (const Track& tr : *tracks) {
    pts_a_.emplace_back(static_cast<float>(f * tr.prev_xy.x() + cx),
                        static_cast<float>(f * tr.prev_xy.y() + cy));
    pts_b_.emplace_back(static_cast<float>(f * tr.xy.x() + cx),
                        static_cast<float>(f * tr.xy.y() + cy));
  }
  cv::findFundamentalMat(pts_a_, pts_b_, cv::FM_RANSAC, options_.ransac_threshold_px,
                         options_.ransac_confidence, status_);
  if (status_.size() != tracks->size()) return;  // degenerate configuration: keep all
  std::size_t kept = 0;
  for (std::size_t k = 0; k < tracks->size(); ++k) {
    if (status_[k]) {
      (*tracks)[kept++] = (*tracks)[k];
    } else {
      ++*rejected;
    }
  }
  tracks->resize(kept);
}

void FeatureTracker::CapToBudget(std::vector<Track>* tracks, int budget, int* rejected) {
  // Longest tracks first: they carry the most parallax. Tracks that converged onto an already
  // kept feature (inside its minimum-distance disc) are dropped, as is anything over budget.
  std::stable_sort(tracks->begin(), tracks->end(),
                   [](const Track& a, const Track& b) { return a.length > b.length; });
  mask_.create(camera_->height(), camera_->width(), CV_8UC1);
  mask_.setTo(255);
  const int radius = std::max(1, static_cast<int>(std::lround(options_.min_distance_px)));
  std::size_t kept = 0;
  for (std::size_t k = 0; k < tracks->size(); ++k) {
    const Track& tr = (*tracks)[k];
    const cv::Point pix(static_cast<int>(std::lround(tr.uv.x)),
                        static_cast<int>(std::lround(tr.uv.y)));
    if (static_cast<int>(kept) >= budget || mask_.at<std::uint8_t>(pix) == 0) {
      ++*rejected;
      continue;
    }
    cv::circle(mask_, pix, radius, cv::Scalar(0), cv::FILLED);
    (*tracks)[kept++] = tr;
  }
  tracks->resize(kept);
}

void FeatureTracker::DetectNew(std::vector<Track>* tracks, int budget, int probe, int* detected,
                               int* spare) {
  const int wanted = std::max(0, budget - static_cast<int>(tracks->size()));
  if (wanted + probe <= 0) return;
  const cv::Mat& grey = cur_pyramid_[0];
  // Corners come back strongest first: the first `wanted` are kept, the rest only counted.
  cv::goodFeaturesToTrack(grey, corners_, wanted + probe, options_.quality_level,
                          options_.min_distance_px, mask_);
  const int w = camera_->width();
  const int h = camera_->height();
  for (const cv::Point2f& c : corners_) {
    if (*detected >= wanted) {
      ++*spare;
      continue;
    }
    Eigen::Vector2d xy;
    if (!InsideImage(c, w, h, options_.border_px) || !Undistort(c, &xy)) continue;
    Track tr;
    tr.id = next_id_++;
    tr.length = 1;
    tr.uv = c;
    tr.xy = xy;
    tr.prev_xy = xy;
    tracks->push_back(tr);
    ++*detected;
  }
}

void FeatureTracker::MatchStereo(const cv::Mat& right, std::vector<Track>* tracks,
                                 FrameMeasurement* out) {
  std::vector<FeatureObservation>& features = out->features;
  if (features.empty()) return;
  assert(tracks->size() == features.size());
  cv::buildOpticalFlowPyramid(PrepareGrey(right, &grey_right_), right_pyramid_, klt_window_,
                              options_.klt_pyramid_levels, true);
  // First attempt, all features: start where the point would appear at its track's last stereo
  // depth, else at the median depth of the last frame's matches. Unrectified pairs (EuRoC) have
  // rotation-induced vertical offsets and large disparities a same-pixel start would often miss.
  pts_a_.clear();
  pts_b_.clear();
  for (std::size_t k = 0; k < features.size(); ++k) {
    const FeatureObservation& f = features[k];
    pts_a_.emplace_back(static_cast<float>(f.uv.x()), static_cast<float>(f.uv.y()));
    const double z =
        (*tracks)[k].stereo_depth > 0.0 ? (*tracks)[k].stereo_depth : stereo_depth_guess_;
    Eigen::Vector2d guess;
    const ProjectionStatus st = camera_right_->Project(T_c1_c0_ * (z * f.xy.homogeneous()), &guess);
    if (st == ProjectionStatus::kOk || st == ProjectionStatus::kOutsideImage) {
      pts_b_.emplace_back(static_cast<float>(guess.x()), static_cast<float>(guess.y()));
    } else {
      pts_b_.push_back(pts_a_.back());
    }
  }
  TrackForwardBackward(cur_pyramid_, right_pyramid_, true, options_.klt_pyramid_levels);
  depths_.clear();
  stereo_stage_.assign(features.size(), StereoStage::kKltLost);
  for (std::size_t k = 0; k < features.size(); ++k) {
    double depth = 0.0;
    stereo_stage_[k] = CheckStereoMatch(k, &features[k], &depth);
    (*tracks)[k].stereo_depth = stereo_stage_[k] == StereoStage::kMatched ? depth : 0.0;
    if (stereo_stage_[k] == StereoStage::kMatched) depths_.push_back(depth);
  }

  // Second attempt for the rest: full-resolution KLT from the correlation peak along the
  // epipolar curve.
  search_index_.clear();
  search_seed_.clear();
  pts_a_.clear();
  for (std::size_t k = 0; k < features.size(); ++k) {
    if (stereo_stage_[k] == StereoStage::kMatched) continue;
    ++stereo_stats_.searched;
    const cv::Point2f uv(static_cast<float>(features[k].uv.x()),
                         static_cast<float>(features[k].uv.y()));
    cv::Point2f seed;
    if (!SearchEpipolar(uv, features[k].xy, &seed)) {
      ++stereo_stats_.search_no_candidate;
      continue;
    }
    search_index_.push_back(k);
    search_seed_.push_back(seed);
    pts_a_.push_back(uv);
  }
  if (!search_index_.empty()) {
    pts_b_ = search_seed_;
    TrackForwardBackward(cur_pyramid_, right_pyramid_, true, 0);
    for (std::size_t j = 0; j < search_index_.size(); ++j) {
      const std::size_t k = search_index_[j];
      const cv::Point2f moved = pts_b_[j] - search_seed_[j];
      if (status_[j] && moved.dot(moved) > kMaxSeedMovePx * kMaxSeedMovePx) {
        stereo_stage_[k] = StereoStage::kSeedMoved;
        continue;
      }
      double depth = 0.0;
      stereo_stage_[k] = CheckStereoMatch(j, &features[k], &depth);
      if (stereo_stage_[k] != StereoStage::kMatched) continue;
      (*tracks)[k].stereo_depth = depth;
      depths_.push_back(depth);
      ++stereo_stats_.matched_by_search;
    }
  }

  for (const StereoStage stage : stereo_stage_) {
    ++stereo_stats_.attempted;
    switch (stage) {
      case StereoStage::kMatched:
        ++stereo_stats_.matched;
        ++out->stereo_matched;
        break;
      case StereoStage::kKltLost:
        ++stereo_stats_.klt_lost;
        break;
      case StereoStage::kOutside:
        ++stereo_stats_.outside;
        break;
      case StereoStage::kRightLeft:
        ++stereo_stats_.right_left;
        break;
      case StereoStage::kUnproject:
        ++stereo_stats_.unproject;
        break;
      case StereoStage::kEpipolar:
        ++stereo_stats_.epipolar;
        break;
      case StereoStage::kDepth:
        ++stereo_stats_.depth;
        break;
      case StereoStage::kSeedMoved:
        ++stereo_stats_.seed_moved;
        break;
    }
  }
  if (depths_.size() >= 5) {
    std::nth_element(depths_.begin(), depths_.begin() + depths_.size() / 2, depths_.end());
    stereo_depth_guess_ = depths_[depths_.size() / 2];
  }
}

FeatureTracker::StereoStage FeatureTracker::CheckStereoMatch(std::size_t k, FeatureObservation* obs,
                                                             double* depth) const {
  if (!status_[k]) return StereoStage::kKltLost;
  if (!InsideImage(pts_b_[k], camera_right_->width(), camera_right_->height(),
                   options_.border_px)) {
    return StereoStage::kOutside;
  }
  if (!BackTracksWithin(k, options_.fb_check_px > 0.0 ? options_.fb_check_px : 1.0)) {
    return StereoStage::kRightLeft;
  }
  const Eigen::Vector2d uv1(pts_b_[k].x, pts_b_[k].y);
  Eigen::Vector2d xy1;
  if (!camera_right_->UnprojectToNormalized(uv1, &xy1)) return StereoStage::kUnproject;
  const Eigen::Vector3d x0 = obs->xy.homogeneous();
  const Eigen::Vector3d x1 = xy1.homogeneous();
  const Eigen::Vector3d line = essential_ * x1;
  const double dist = std::abs(x0.dot(line)) / line.head<2>().norm();
  if (!(camera_->MeanFocal() * dist <= options_.stereo_max_epipolar_px)) {
    return StereoStage::kEpipolar;
  }
  if (!PositiveDepths(x0, T_c0_c1_.R() * x1, T_c0_c1_.p, depth)) return StereoStage::kDepth;
  obs->has_right = true;
  obs->xy_right = xy1;
  obs->uv_right = uv1;
  return StereoStage::kMatched;
}

bool FeatureTracker::SearchEpipolar(const cv::Point2f& uv, const Eigen::Vector2d& xy,
                                    cv::Point2f* found) {
  constexpr int kSide = 2 * kZnccHalf + 1;
  constexpr int kN = kSide * kSide;
  const cv::Mat& left = cur_pyramid_[0];
  const cv::Mat& right = right_pyramid_[0];
  const int u0 = static_cast<int>(std::lround(uv.x));
  const int v0 = static_cast<int>(std::lround(uv.y));
  if (u0 < kZnccHalf || v0 < kZnccHalf || u0 >= left.cols - kZnccHalf ||
      v0 >= left.rows - kZnccHalf) {
    return false;
  }
  int patch[kN];
  std::int64_t sum_a = 0, sum_aa = 0;
  for (int r = 0; r < kSide; ++r) {
    const std::uint8_t* row = left.ptr<std::uint8_t>(v0 - kZnccHalf + r) + (u0 - kZnccHalf);
    for (int c = 0; c < kSide; ++c) {
      patch[r * kSide + c] = row[c];
      sum_a += row[c];
      sum_aa += row[c] * row[c];
    }
  }
  const double var_a = static_cast<double>(kN * sum_aa - sum_a * sum_a);
  if (var_a <= 0.0) return false;  // flat patch: nothing to correlate

  // Points along the left ray, by inverse depth rho: p_c1 ~ R_c1_c0 x0 + rho t_c1_c0 (scaled by
  // rho, which projection ignores), in steps of about one pixel of disparity.
  const Eigen::Vector3d dir = T_c1_c0_.R() * xy.homogeneous();
  const Eigen::Vector3d& t = T_c1_c0_.p;
  const double px_per_rho = camera_right_->MeanFocal() * t.norm();
  const int steps = std::min(static_cast<int>(std::ceil(px_per_rho / kMinSearchDepth)), right.cols);
  search_scores_.clear();
  search_pixels_.clear();
  for (int j = 0; j <= steps; ++j) {
    Eigen::Vector2d p;
    if (camera_right_->Project(dir + (j / px_per_rho) * t, &p) != ProjectionStatus::kOk) continue;
    const cv::Point q(static_cast<int>(std::lround(p.x())), static_cast<int>(std::lround(p.y())));
    if (q.x < kZnccHalf || q.y < kZnccHalf || q.x >= right.cols - kZnccHalf ||
        q.y >= right.rows - kZnccHalf) {
      continue;
    }
    if (!search_pixels_.empty() && search_pixels_.back() == q) continue;
    std::int64_t sum_b = 0, sum_bb = 0, sum_ab = 0;
    for (int r = 0; r < kSide; ++r) {
      const std::uint8_t* row = right.ptr<std::uint8_t>(q.y - kZnccHalf + r) + (q.x - kZnccHalf);
      const int* a = patch + r * kSide;
      for (int c = 0; c < kSide; ++c) {
        sum_b += row[c];
        sum_bb += row[c] * row[c];
        sum_ab += a[c] * row[c];
      }
    }
    const double var_b = static_cast<double>(kN * sum_bb - sum_b * sum_b);
    const double cov = static_cast<double>(kN * sum_ab - sum_a * sum_b);
    search_scores_.push_back(var_b > 0.0 ? static_cast<float>(cov / std::sqrt(var_a * var_b))
                                         : -1.0f);
    search_pixels_.push_back(q);
  }
  // The two strongest local maxima: the best must pass the threshold and stand out.
  int best = -1;
  float runner_up = -1.0f;
  const int n = static_cast<int>(search_scores_.size());
  for (int i = 0; i < n; ++i) {
    const float s = search_scores_[i];
    if ((i > 0 && search_scores_[i - 1] > s) || (i + 1 < n && search_scores_[i + 1] >= s)) {
      continue;
    }
    if (best < 0 || s > search_scores_[best]) {
      if (best >= 0) runner_up = search_scores_[best];
      best = i;
    } else {
      runner_up = std::max(runner_up, s);
    }
  }
  if (best < 0 || search_scores_[best] < kMinZncc ||
      runner_up >= kMaxRunnerUpRatio * search_scores_[best]) {
    return false;
  }
  *found = cv::Point2f(search_pixels_[best]);
  return true;
}

void FeatureTracker::LookUpDepth(const cv::Mat& depth, FrameMeasurement* out) const {
  const bool is_float = depth.type() == CV_32FC1;
  if (!is_float && depth.type() != CV_16UC1) return;
  const double scale = is_float ? 1.0 : calib_.depth.scale;
  auto at = [&](int r, int c) {
    return is_float ? static_cast<double>(depth.at<float>(r, c))
                    : static_cast<double>(depth.at<std::uint16_t>(r, c)) * scale;
  };
  for (FeatureObservation& obs : out->features) {
    const int c = static_cast<int>(std::lround(obs.uv.x()));
    const int r = static_cast<int>(std::lround(obs.uv.y()));
    if (c < 1 || r < 1 || c >= depth.cols - 1 || r >= depth.rows - 1) continue;
    double lo = at(r, c);
    double hi = lo;
    bool hole = false;
    for (int dr = -1; dr <= 1; ++dr) {
      for (int dc = -1; dc <= 1; ++dc) {
        const double z = at(r + dr, c + dc);
        if (!(z > 0.0) || !std::isfinite(z)) hole = true;
        lo = std::min(lo, z);
        hi = std::max(hi, z);
      }
    }
    const double z = at(r, c);
    if (hole || z < calib_.depth.min_m || z > calib_.depth.max_m) continue;
    if (hi - lo > options_.depth_edge_ratio * z) continue;  // depth discontinuity
    obs.depth = z;
    ++out->with_depth;
  }
}

}  // namespace vinsm
