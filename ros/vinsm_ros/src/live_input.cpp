#include "live_input.h"

#include <algorithm>
#include <cassert>
#include <cstdlib>
#include <limits>
#include <string>

#include <fmt/format.h>

#include "vinsm/core/time.h"

namespace vinsm::ros_node {
namespace {

constexpr std::int64_t kNoTime = std::numeric_limits<std::int64_t>::min();

// The entry of `m` nearest to t_ns within tol_ns, or m.end().
std::map<std::int64_t, cv::Mat>::iterator Nearest(std::map<std::int64_t, cv::Mat>* m,
                                                  std::int64_t t_ns, std::int64_t tol_ns) {
  auto best = m->end();
  for (auto it = m->lower_bound(t_ns - tol_ns); it != m->end() && it->first <= t_ns + tol_ns;
       ++it) {
    if (best == m->end() || std::llabs(it->first - t_ns) < std::llabs(best->first - t_ns)) {
      best = it;
    }
  }
  return best;
}

const char* RoleName(ImageRole role) {
  switch (role) {
    case ImageRole::kImage:
      return "image";
    case ImageRole::kRight:
      return "right image";
    case ImageRole::kDepth:
      return "depth image";
  }
  return "image";
}

}  // namespace

LiveInput::LiveInput(const RigConfig& rig, const LiveInputOptions& options)
    : rig_(rig),
      options_(options),
      halves_(rig.modules.size()),
      newest_imu_ns_(kNoTime),
      released_ns_(kNoTime) {}

void LiveInput::Reset() {
  imu_.clear();
  frames_.clear();
  halves_.assign(rig_.modules.size(), Halves{});
  newest_imu_ns_ = kNoTime;
  released_ns_ = kNoTime;
}

void LiveInput::AddImu(const ImuSample& sample) {
  if (newest_imu_ns_ != kNoTime && sample.t_ns <= newest_imu_ns_) {
    diagnostics_.Warn("non_monotonic_time",
                      fmt::format("{}: IMU sample at {:.9f} s is not after {:.9f} s, skipped",
                                  rig_.imu.topic, NsToSec(sample.t_ns), NsToSec(newest_imu_ns_)));
    return;
  }
  imu_.push_back(sample);
  max_imu_held_ = std::max(max_imu_held_, imu_.size());
  if (imu_.size() > options_.max_buffered_imu) {
    diagnostics_.Warn("overload_imu",
                      fmt::format("{}: IMU sample at {:.9f} s dropped: {} samples wait for "
                                  "release (max_buffered_imu)",
                                  rig_.imu.topic, NsToSec(imu_.front().t_ns), imu_.size() - 1));
    imu_.pop_front();
  }
  newest_imu_ns_ = sample.t_ns;
  Expire(newest_imu_ns_ - SecToNs(options_.pairing_timeout_s));
}

void LiveInput::AddImage(int module, ImageRole role, std::int64_t t_ns, const cv::Mat& image) {
  assert(module >= 0 && module < static_cast<int>(rig_.modules.size()));
  const ModuleCalib& m = rig_.modules[static_cast<std::size_t>(module)];
  if (m.type == ModuleType::kMono) {
    assert(role == ImageRole::kImage);
    CameraFrame frame;
    frame.module = module;
    frame.t_ns = t_ns;
    frame.image = image;
    Complete(std::move(frame));
    return;
  }
  Pair(module, role, t_ns, image);
}

void LiveInput::Pair(int module, ImageRole role, std::int64_t t_ns, const cv::Mat& image) {
  const ModuleCalib& m = rig_.modules[static_cast<std::size_t>(module)];
  const bool stereo = m.type == ModuleType::kStereo;
  assert(role == ImageRole::kImage || role == (stereo ? ImageRole::kRight : ImageRole::kDepth));
  const std::int64_t tol_ns =
      SecToNs(stereo ? options_.stereo_tolerance_s : options_.depth_tolerance_s);
  Halves& h = halves_[static_cast<std::size_t>(module)];
  const bool is_image = role == ImageRole::kImage;
  auto& mine = is_image ? h.image : h.other;
  auto& partners = is_image ? h.other : h.image;
  const auto partner = Nearest(&partners, t_ns, tol_ns);
  if (partner == partners.end()) {
    if (!mine.emplace(t_ns, image).second) {
      diagnostics_.Warn("duplicate_stamp", fmt::format("module {}: second {} at {:.9f} s, skipped",
                                                       m.id, RoleName(role), NsToSec(t_ns)));
    }
    if (mine.size() > options_.max_buffered_frames) {
      diagnostics_.Warn(
          stereo ? "unmatched_stereo" : "unmatched_depth",
          fmt::format("module {}: {} at {:.9f} s dropped without partner: {} wait "
                      "(max_buffered_frames)",
                      m.id, RoleName(role), NsToSec(mine.begin()->first), mine.size() - 1));
      mine.erase(mine.begin());
    }
    return;
  }
  CameraFrame frame;
  frame.module = module;
  // The frame carries the stamp of its (left / colour) image, as in the bag reader.
  frame.t_ns = is_image ? t_ns : partner->first;
  frame.image = is_image ? image : partner->second;
  const cv::Mat& other = is_image ? partner->second : image;
  (stereo ? frame.image_right : frame.depth) = other;
  partners.erase(partner);
  Complete(std::move(frame));
}

void LiveInput::Complete(CameraFrame frame) {
  const std::string& id = rig_.modules[static_cast<std::size_t>(frame.module)].id;
  if (released_ns_ != kNoTime && frame.t_ns < released_ns_) {
    diagnostics_.Warn(
        "late_frame",
        fmt::format("module {}: frame at {:.9f} s arrived after the stream passed "
                    "{:.9f} s (reorder_delay_s {}), skipped",
                    id, NsToSec(frame.t_ns), NsToSec(released_ns_), options_.reorder_delay_s));
    return;
  }
  const auto key = std::make_pair(frame.t_ns, frame.module);
  if (!frames_.emplace(key, std::move(frame)).second) {
    diagnostics_.Warn("duplicate_stamp", fmt::format("module {}: second frame at {:.9f} s, skipped",
                                                     id, NsToSec(key.first)));
  }
  max_frames_held_ = std::max(max_frames_held_, frames_.size());
  if (frames_.size() > options_.max_buffered_frames) {
    const auto oldest = frames_.begin();
    diagnostics_.Warn(
        "overload_frame",
        fmt::format("module {}: frame at {:.9f} s dropped: {} frames wait for release "
                    "(max_buffered_frames)",
                    rig_.modules[static_cast<std::size_t>(oldest->first.second)].id,
                    NsToSec(oldest->first.first), frames_.size() - 1));
    frames_.erase(oldest);
  }
}

void LiveInput::Expire(std::int64_t before_ns) {
  for (std::size_t i = 0; i < halves_.size(); ++i) {
    const ModuleCalib& m = rig_.modules[i];
    const bool stereo = m.type == ModuleType::kStereo;
    for (auto* side : {&halves_[i].image, &halves_[i].other}) {
      while (!side->empty() && side->begin()->first < before_ns) {
        diagnostics_.Warn(stereo ? "unmatched_stereo" : "unmatched_depth",
                          fmt::format("module {}: {} at {:.9f} s has no {} partner, skipped", m.id,
                                      side == &halves_[i].image ? "image" : "partner",
                                      NsToSec(side->begin()->first), stereo ? "stereo" : "depth"));
        side->erase(side->begin());
      }
    }
  }
}

void LiveInput::Release(bool flush, std::vector<Measurement>* out) {
  if (newest_imu_ns_ == kNoTime && !flush) return;
  const std::int64_t horizon = flush ? std::numeric_limits<std::int64_t>::max()
                                     : newest_imu_ns_ - SecToNs(options_.reorder_delay_s);
  while (true) {
    const bool have_imu = !imu_.empty() && imu_.front().t_ns <= horizon;
    const bool have_frame = !frames_.empty() && frames_.begin()->first.first <= horizon;
    if (!have_imu && !have_frame) break;
    // IMU first at equal stamps, then modules by index (the map's key order).
    if (have_imu && (!have_frame || imu_.front().t_ns <= frames_.begin()->first.first)) {
      released_ns_ = imu_.front().t_ns;
      out->emplace_back(imu_.front());
      imu_.pop_front();
    } else {
      released_ns_ = frames_.begin()->first.first;
      out->emplace_back(std::move(frames_.begin()->second));
      frames_.erase(frames_.begin());
    }
  }
}

}  // namespace vinsm::ros_node
