#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "vinsm/camera/camera_model.h"
#include "vinsm/config/estimator_config.h"
#include "vinsm/config/rig_config.h"
#include "vinsm/core/types.h"
#include "vinsm/frontend/frame_measurement.h"

namespace vinsm {

/// Where left-to-right matching ended for the features of a stereo module, summed over every
/// frame processed since construction. Each feature of each frame counts once, under the stage
/// at which its last attempt stopped, so the stage counts add up to `attempted`.
struct StereoMatchStats {
  std::int64_t attempted = 0;
  std::int64_t matched = 0;
  std::int64_t klt_lost = 0;    ///< left-to-right KLT reported failure
  std::int64_t outside = 0;     ///< tracked to within border_px of the right image edge
  std::int64_t right_left = 0;  ///< right-to-left KLT did not come back within fb_check_px
  std::int64_t unproject = 0;   ///< right pixel could not be undistorted
  std::int64_t epipolar = 0;    ///< farther than stereo_max_epipolar_px from the epipolar line
  std::int64_t depth = 0;       ///< triangulated depth not positive in both cameras
  /// Search-seeded KLT that converged more than 3 px from its correlation peak: the peak did
  /// not hold, and whatever KLT found instead is not trusted.
  std::int64_t seed_moved = 0;
  /// Features that failed the first attempt and went to the epipolar search, how many of those
  /// the search found no (unambiguous) candidate for, and how many it rescued.
  std::int64_t searched = 0;
  std::int64_t search_no_candidate = 0;
  std::int64_t matched_by_search = 0;
};

/// The per-module front end (paper section II-A): Shi-Tomasi detection up to the current budget
/// with a minimum-distance mask, pyramidal KLT with a forward-backward check, border filtering,
/// fundamental-matrix RANSAC on undistorted points, persistent ids and normalized-plane
/// velocities; left-to-right KLT with a right-to-left, epipolar and positive-depth check for
/// stereo modules, started from each track's last stereo depth (else the median depth of the
/// last frame), and for the features that fail, a ZNCC search along the epipolar curve that
/// seeds a full-resolution KLT; depth lookup with hole and edge rejection for RGB-D modules.
///
/// One instance per camera module; not thread-safe (each front-end thread owns its tracker).
/// Pyramids and point buffers are members reused frame to frame.
class FeatureTracker {
 public:
  /// `module_index` is the module's index in the rig (stored in the output).
  FeatureTracker(int module_index, const ModuleCalib& calib, const FrontendOptions& options);

  /// Processes one frame with a feature budget fn_i (set by the coordinator). Detection also
  /// probes for up to `probe` corners beyond the budget and reports how many exist (`spare`)
  /// without keeping them. Never throws on image content: a black, covered or empty image
  /// yields zero tracked features, and tracking restarts when texture returns.
  FrameMeasurement Process(const CameraFrame& frame, int budget, int probe = 0);

  /// Forgets all tracks (e.g. after a long gap); ids keep increasing.
  void Reset();

  const CameraModel& camera() const { return *camera_; }

  /// Per-stage outcome of stereo matching since construction (kept across Reset()).
  const StereoMatchStats& stereo_stats() const { return stereo_stats_; }

 private:
  struct Track {
    std::int64_t id;
    int length;
    cv::Point2f uv;
    Eigen::Vector2d xy;         ///< undistorted normalized position in the current frame
    Eigen::Vector2d prev_xy;    ///< ... and in the previous frame (velocity, RANSAC)
    double stereo_depth = 0.0;  ///< left-camera z of the last frame's stereo match; 0 if none
  };

  enum class StereoStage {
    kMatched,
    kKltLost,
    kOutside,
    kRightLeft,
    kUnproject,
    kEpipolar,
    kDepth,
    kSeedMoved
  };

  void TrackFromPrevious(std::vector<Track>* tracks, int* rejected);
  void RejectWithRansac(std::vector<Track>* tracks, int* rejected);
  void CapToBudget(std::vector<Track>* tracks, int budget, int* rejected);
  void DetectNew(std::vector<Track>* tracks, int budget, int probe, int* detected, int* spare);
  /// `tracks` and out->features are parallel; each track's stereo_depth is updated.
  void MatchStereo(const cv::Mat& right, std::vector<Track>* tracks, FrameMeasurement* out);
  /// Checks the KLT result k (of pts_a_ -> pts_b_) for feature `obs` and, when it passes,
  /// fills the right observation and returns the left-camera depth in `depth`.
  StereoStage CheckStereoMatch(std::size_t k, FeatureObservation* obs, double* depth) const;
  /// The right-image pixel where the left patch around `uv` correlates best (ZNCC) along the
  /// epipolar curve of `xy`, from infinity down to 0.3 m depth. False when no peak is strong
  /// enough or the runner-up peak comes close (repeated texture).
  bool SearchEpipolar(const cv::Point2f& uv, const Eigen::Vector2d& xy, cv::Point2f* found);
  void LookUpDepth(const cv::Mat& depth, FrameMeasurement* out) const;
  bool Undistort(const cv::Point2f& uv, Eigen::Vector2d* xy) const;
  /// 8-bit grey (and CLAHE when enabled) view of `image`, using `buffer` when a copy is needed.
  const cv::Mat& PrepareGrey(const cv::Mat& image, cv::Mat* buffer) const;
  /// KLT of pts_a_ from `from` to `to` (starting at pts_b_) into pts_b_/status_, and when
  /// `backward` back again into pts_c_/status_back_.
  void TrackForwardBackward(const std::vector<cv::Mat>& from, const std::vector<cv::Mat>& to,
                            bool backward, int levels);
  /// Point k came back (status_back_) to within max_px of where it started.
  bool BackTracksWithin(std::size_t k, double max_px) const;

  int module_index_;
  ModuleCalib calib_;
  FrontendOptions options_;
  std::unique_ptr<CameraModel> camera_;
  std::unique_ptr<CameraModel> camera_right_;
  Pose3 T_c0_c1_;  ///< right camera -> left camera (stereo)
  Pose3 T_c1_c0_;
  Eigen::Matrix3d essential_ = Eigen::Matrix3d::Zero();  ///< x0^T E x1 = 0
  cv::Ptr<cv::CLAHE> clahe_;
  cv::Size klt_window_;
  cv::TermCriteria klt_criteria_;

  /// Median depth (left camera z, m) of the last frame's stereo matches: where the next
  /// left-to-right search starts.
  double stereo_depth_guess_ = 5.0;
  std::vector<double> depths_;
  StereoMatchStats stereo_stats_;
  std::vector<StereoStage> stereo_stage_;
  std::vector<std::size_t> search_index_;  ///< features sent to the epipolar search ...
  std::vector<cv::Point2f> search_seed_;   ///< ... and their correlation peaks
  std::vector<float> search_scores_;
  std::vector<cv::Point> search_pixels_;

  std::int64_t next_id_ = 0;
  std::int64_t prev_t_ns_ = 0;
  bool has_prev_ = false;
  std::vector<Track> tracks_;

  // Reused buffers (no per-frame allocation once sizes settle).
  cv::Mat grey_;
  cv::Mat grey_right_;
  std::vector<cv::Mat> prev_pyramid_;
  std::vector<cv::Mat> cur_pyramid_;
  std::vector<cv::Mat> right_pyramid_;
  std::vector<cv::Point2f> pts_a_, pts_b_, pts_c_;
  std::vector<std::uint8_t> status_, status_back_;
  std::vector<float> err_;
  cv::Mat mask_;
  std::vector<cv::Point2f> corners_;
};

}  // namespace vinsm
