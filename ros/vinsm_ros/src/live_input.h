#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <map>
#include <vector>

#include <opencv2/core.hpp>

#include "vinsm/config/rig_config.h"
#include "vinsm/core/diagnostics.h"
#include "vinsm/io/measurement_source.h"

// ROS-free part of vinsm_node: turns messages arriving in receive order (each topic in order,
// topics interleaved by transport latency) into the time-ordered stream that RunVio reads from a
// dataset, so the node and `vinsm run` on the same bag see the same input (docs/ROS.md).

namespace vinsm::ros_node {

enum class ImageRole { kImage, kRight, kDepth };

struct LiveInputOptions {
  /// Stereo left/right images are partners when their stamps differ by at most this (as
  /// RosbagReaderOptions::stereo_tolerance_s).
  double stereo_tolerance_s = 0.001;
  /// Colour/depth partners: nearest stamp within this (as RosbagReaderOptions).
  double depth_tolerance_s = 0.02;
  /// Measurements are released once the IMU has passed their stamp by this much: a frame that
  /// arrives later than that after its IMU samples is out of order and dropped ("late_frame").
  double reorder_delay_s = 0.05;
  /// A half of a stereo / RGB-D pair waits this long (IMU time) for its partner.
  double pairing_timeout_s = 1.0;
  /// Bounds of the buffers (they only fill when the release thread falls behind, or images
  /// keep coming without IMU). Beyond them the oldest is dropped, with a counted warning:
  /// frames ("overload_frame"; halves of pairs per side: "unmatched_stereo" / "unmatched_depth")
  /// and IMU samples ("overload_imu": a hole the estimator sees, docs/ROS.md "Overload").
  std::size_t max_buffered_frames = 64;
  std::size_t max_buffered_imu = 8192;
};

/// Reorder buffer and pairing of the live input. Not thread-safe (the node holds a mutex).
///
/// Released items are in the order of OpenAslDataset / OpenRosbagDataset: non-decreasing stamp,
/// IMU first at equal stamps, then modules by index. Skipped with counted warnings: IMU samples
/// not after the previous one ("non_monotonic_time"), frames older than what was released
/// ("late_frame"), a second image with the same stamp on a role ("duplicate_stamp"), halves of
/// pairs without partner ("unmatched_stereo" / "unmatched_depth"), the oldest frame or IMU
/// sample beyond the buffers' bounds ("overload_frame", "overload_imu").
class LiveInput {
 public:
  LiveInput(const RigConfig& rig, const LiveInputOptions& options);

  void AddImu(const ImuSample& sample);
  /// `image` must own its pixels (it is kept until released).
  void AddImage(int module, ImageRole role, std::int64_t t_ns, const cv::Mat& image);
  /// Appends to `out` every measurement with stamp <= newest IMU stamp - reorder_delay_s, or
  /// everything complete when `flush` (end of input).
  void Release(bool flush, std::vector<Measurement>* out);
  /// Forgets everything (time jumped back: a bag restarted).
  void Reset();

  /// Stamp of the newest IMU sample (INT64_MIN before the first).
  std::int64_t newest_imu_ns() const { return newest_imu_ns_; }
  std::size_t buffered_frames() const { return frames_.size(); }
  /// The most frames / IMU samples the buffers held (how close they came to their bounds).
  std::size_t max_frames_held() const { return max_frames_held_; }
  std::size_t max_imu_held() const { return max_imu_held_; }
  Diagnostics& diagnostics() { return diagnostics_; }

 private:
  struct Halves {
    std::map<std::int64_t, cv::Mat> image;  ///< by stamp, waiting for a partner
    std::map<std::int64_t, cv::Mat> other;  ///< right or depth images, waiting
  };

  void Complete(CameraFrame frame);
  void Pair(int module, ImageRole role, std::int64_t t_ns, const cv::Mat& image);
  void Expire(std::int64_t before_ns);

  RigConfig rig_;
  LiveInputOptions options_;
  std::deque<ImuSample> imu_;
  std::map<std::pair<std::int64_t, int>, CameraFrame> frames_;  ///< by (stamp, module)
  std::vector<Halves> halves_;
  std::int64_t newest_imu_ns_;
  std::int64_t released_ns_;  ///< stamp of the last released item
  std::size_t max_frames_held_ = 0;
  std::size_t max_imu_held_ = 0;
  Diagnostics diagnostics_;
};

}  // namespace vinsm::ros_node
