#include "vinsm/frontend/feature_tracker.h"

#include <algorithm>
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
  if (camera_right_ && !frame.image_right.empty()) MatchStereo(frame.image_right, &out);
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
                                          const std::vector<cv::Mat>& to, bool backward) {
  cv::calcOpticalFlowPyrLK(from, to, pts_a_, pts_b_, status_, err_, klt_window_,
                           options_.klt_pyramid_levels, klt_criteria_,
                           cv::OPTFLOW_USE_INITIAL_FLOW);
  if (!backward) return;
  pts_c_ = pts_a_;
  cv::calcOpticalFlowPyrLK(to, from, pts_b_, pts_c_, status_back_, err_, klt_window_,
                           options_.klt_pyramid_levels, klt_criteria_,
                           cv::OPTFLOW_USE_INITIAL_FLOW);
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
  TrackForwardBackward(prev_pyramid_, cur_pyramid_, fb);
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

void FeatureTracker::MatchStereo(const cv::Mat& right, FrameMeasurement* out) {
  if (out->features.empty()) return;
  cv::buildOpticalFlowPyramid(PrepareGrey(right, &grey_right_), right_pyramid_, klt_window_,
                              options_.klt_pyramid_levels, true);
  // Start each search where the point would appear at the typical depth of recent matches:
  // unrectified pairs (EuRoC) have rotation-induced vertical offsets and large disparities
  // that a same-pixel start would often miss.
  const Pose3 T_c1_c0 = T_c0_c1_.Inverse();
  pts_a_.clear();
  pts_b_.clear();
  for (const FeatureObservation& f : out->features) {
    pts_a_.emplace_back(static_cast<float>(f.uv.x()), static_cast<float>(f.uv.y()));
    Eigen::Vector2d guess;
    const ProjectionStatus st =
        camera_right_->Project(T_c1_c0 * (stereo_depth_guess_ * f.xy.homogeneous().eval()), &guess);
    if (st == ProjectionStatus::kOk || st == ProjectionStatus::kOutsideImage) {
      pts_b_.emplace_back(static_cast<float>(guess.x()), static_cast<float>(guess.y()));
    } else {
      pts_b_.push_back(pts_a_.back());
    }
  }
  TrackForwardBackward(cur_pyramid_, right_pyramid_, true);
  const Eigen::Matrix3d R = T_c0_c1_.R();
  const Eigen::Vector3d t = T_c0_c1_.p;
  const Eigen::Matrix3d E = Skew(t) * R;  // x0^T E x1 = 0
  const double f = camera_->MeanFocal();
  const double fb = options_.fb_check_px > 0.0 ? options_.fb_check_px : 1.0;
  const int w = camera_right_->width();
  const int h = camera_right_->height();
  depths_.clear();
  for (std::size_t k = 0; k < out->features.size(); ++k) {
    if (!status_[k] || !InsideImage(pts_b_[k], w, h, options_.border_px) ||
        !BackTracksWithin(k, fb)) {
      continue;
    }
    Eigen::Vector2d xy1;
    if (!camera_right_->UnprojectToNormalized(Eigen::Vector2d(pts_b_[k].x, pts_b_[k].y), &xy1)) {
      continue;
    }
    FeatureObservation& obs = out->features[k];
    const Eigen::Vector3d x0 = obs.xy.homogeneous();
    const Eigen::Vector3d x1 = xy1.homogeneous();
    const Eigen::Vector3d line = E * x1;
    const double dist = std::abs(x0.dot(line)) / line.head<2>().norm();
    if (!(f * dist <= options_.stereo_max_epipolar_px)) continue;
    double depth = 0.0;
    if (!PositiveDepths(x0, R * x1, t, &depth)) continue;
    depths_.push_back(depth);
    obs.has_right = true;
    obs.xy_right = xy1;
    obs.uv_right = Eigen::Vector2d(pts_b_[k].x, pts_b_[k].y);
    ++out->stereo_matched;
  }
  if (depths_.size() >= 5) {
    std::nth_element(depths_.begin(), depths_.begin() + depths_.size() / 2, depths_.end());
    stereo_depth_guess_ = depths_[depths_.size() / 2];
  }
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
