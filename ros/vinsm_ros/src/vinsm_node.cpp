#include "vinsm_node.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <variant>

#include <fmt/format.h>
#include <geometry_msgs/PoseStamped.h>
#include <geometry_msgs/TransformStamped.h>
#include <nav_msgs/Odometry.h>
#include <sensor_msgs/PointCloud2.h>
#include <sensor_msgs/point_cloud2_iterator.h>
#include <opencv2/imgproc.hpp>

#include "vinsm/backend/landmark.h"
#include "vinsm/core/error.h"
#include "vinsm/core/time.h"
#include "vinsm/io/image_decode.h"

namespace vinsm::ros_node {
namespace {

// Time going back by more than this restarts the estimator (a bag played again, `rosbag play -l`).
constexpr std::int64_t kRestartJumpNs = 1'000'000'000;

ros::Time ToRos(std::int64_t t_ns) {
  ros::Time t;
  t.fromNSec(static_cast<std::uint64_t>(std::max<std::int64_t>(t_ns, 0)));
  return t;
}

std::int64_t FromRos(const ros::Time& t) {
  return static_cast<std::int64_t>(t.sec) * 1'000'000'000 + static_cast<std::int64_t>(t.nsec);
}

void SetPose(const Pose3& T, geometry_msgs::Pose* pose) {
  pose->position.x = T.p.x();
  pose->position.y = T.p.y();
  pose->position.z = T.p.z();
  pose->orientation.x = T.q.x();
  pose->orientation.y = T.q.y();
  pose->orientation.z = T.q.z();
  pose->orientation.w = T.q.w();
}

geometry_msgs::TransformStamped Transform(const Pose3& T, const ros::Time& stamp,
                                          const std::string& parent, const std::string& child) {
  geometry_msgs::TransformStamped msg;
  msg.header.stamp = stamp;
  msg.header.frame_id = parent;
  msg.child_frame_id = child;
  msg.transform.translation.x = T.p.x();
  msg.transform.translation.y = T.p.y();
  msg.transform.translation.z = T.p.z();
  msg.transform.rotation.x = T.q.x();
  msg.transform.rotation.y = T.q.y();
  msg.transform.rotation.z = T.q.z();
  msg.transform.rotation.w = T.q.w();
  return msg;
}

nav_msgs::Odometry Odometry(const ImuState& s, const Eigen::Vector3d& omega_b,
                            const ros::Time& stamp, const NodeParams& params) {
  nav_msgs::Odometry msg;
  msg.header.stamp = stamp;
  msg.header.frame_id = params.world_frame;
  msg.child_frame_id = params.body_frame;
  SetPose(Pose3(s.q, s.p), &msg.pose.pose);
  // REP 103 / nav_msgs: the twist is in the child (body) frame.
  const Eigen::Vector3d v_b = s.q.conjugate() * s.v;
  msg.twist.twist.linear.x = v_b.x();
  msg.twist.twist.linear.y = v_b.y();
  msg.twist.twist.linear.z = v_b.z();
  msg.twist.twist.angular.x = omega_b.x();
  msg.twist.twist.angular.y = omega_b.y();
  msg.twist.twist.angular.z = omega_b.z();
  return msg;
}

std::string CameraFrameId(const ModuleCalib& m, int camera) {
  return m.id + (camera == 0 ? "_cam0" : "_cam1");
}

}  // namespace

NodeParams ReadNodeParams(const ros::NodeHandle& pnh) {
  NodeParams p;
  if (!pnh.getParam("rig", p.rig_path) || p.rig_path.empty()) {
    throw Error(pnh.getNamespace() + "/rig: parameter missing (expected the path of rig.yaml)");
  }
  pnh.param("config", p.config_path, p.config_path);
  pnh.param("world_frame", p.world_frame, p.world_frame);
  pnh.param("body_frame", p.body_frame, p.body_frame);
  pnh.param("reorder_delay", p.input.reorder_delay_s, p.input.reorder_delay_s);
  pnh.param("stereo_tolerance", p.input.stereo_tolerance_s, p.input.stereo_tolerance_s);
  pnh.param("depth_tolerance", p.input.depth_tolerance_s, p.input.depth_tolerance_s);
  pnh.param("idle_flush", p.idle_flush_s, p.idle_flush_s);
  pnh.param("path_period", p.path_period_s, p.path_period_s);
  pnh.param("summary_period", p.summary_period_s, p.summary_period_s);
  pnh.param("test_backend_delay", p.test_backend_delay_s, p.test_backend_delay_s);
  for (const auto& [name, value] : {std::pair{"reorder_delay", p.input.reorder_delay_s},
                                    {"stereo_tolerance", p.input.stereo_tolerance_s},
                                    {"depth_tolerance", p.input.depth_tolerance_s},
                                    {"idle_flush", p.idle_flush_s},
                                    {"summary_period", p.summary_period_s},
                                    {"test_backend_delay", p.test_backend_delay_s}}) {
    if (!(value >= 0.0) || !std::isfinite(value)) {
      throw Error(fmt::format("{}/{}: {} (expected a finite number >= 0, seconds)",
                              pnh.getNamespace(), name, value));
    }
  }
  for (const auto& [name, bound] : {std::pair{"max_buffered_frames", &p.input.max_buffered_frames},
                                    {"max_buffered_imu", &p.input.max_buffered_imu}}) {
    int value = static_cast<int>(*bound);
    pnh.param(name, value, value);
    if (value < 1) {
      throw Error(fmt::format("{}/{}: {} (expected an integer >= 1, items)", pnh.getNamespace(),
                              name, value));
    }
    *bound = static_cast<std::size_t>(value);
  }
  return p;
}

VinsmNode::VinsmNode(const ros::NodeHandle& nh, const ros::NodeHandle& pnh,
                     const NodeParams& params)
    : nh_(nh),
      pnh_(pnh),
      params_(params),
      rig_(LoadRigConfig(params.rig_path)),
      config_(params.config_path.empty() ? EstimatorConfig{}
                                         : LoadEstimatorConfig(params.config_path)),
      input_(rig_, params.input) {
  run_options_.keep_rows = false;  // a node runs for hours: outputs are published, not kept
  concurrency_.test_backend_delay_s = params.test_backend_delay_s;
  run_options_.on_estimate = [this](const backend::FrameEstimate& e) { OnEstimate(e); };
  run_options_.after_frame = [this](const backend::Estimator&) { PublishLandmarks(); };
  odometry_pub_ = pnh_.advertise<nav_msgs::Odometry>("odometry", 100);
  imu_odometry_pub_ = pnh_.advertise<nav_msgs::Odometry>("imu_odometry", 1000);
  path_pub_ = pnh_.advertise<nav_msgs::Path>("path", 2);
  cloud_pub_ = pnh_.advertise<sensor_msgs::PointCloud2>("point_cloud", 10);
  for (const ModuleCalib& m : rig_.modules) {
    ModulePubs pubs;
    pubs.pose = pnh_.advertise<geometry_msgs::PoseStamped>("camera/" + m.id + "/pose", 100);
    pubs.extrinsic =
        pnh_.advertise<geometry_msgs::PoseStamped>("camera/" + m.id + "/extrinsic", 100);
    pubs.tracks = pnh_.advertise<sensor_msgs::Image>("camera/" + m.id + "/tracks", 4);
    module_pubs_.push_back(pubs);
  }
  path_.header.frame_id = params_.world_frame;
  StartPipeline();
}

VinsmNode::~VinsmNode() { Stop(); }

void VinsmNode::Stop() {
  if (stopped_) return;
  stopped_ = true;
  if (image_spinner_) image_spinner_->stop();
  if (imu_spinner_) imu_spinner_->stop();
  {
    std::lock_guard<std::mutex> lock(input_mutex_);
    stop_ = true;
  }
  input_cv_.notify_all();
  if (processing_.joinable()) processing_.join();
  StopPipeline();
}

void VinsmNode::Start() {
  ros::SubscribeOptions imu_options = ros::SubscribeOptions::create<sensor_msgs::Imu>(
      rig_.imu.topic, 2000, [this](const sensor_msgs::ImuConstPtr& msg) { OnImu(msg); },
      ros::VoidPtr(), &imu_queue_);
  imu_options.transport_hints = ros::TransportHints().tcpNoDelay();
  subscribers_.push_back(nh_.subscribe(imu_options));
  for (std::size_t i = 0; i < rig_.modules.size(); ++i) {
    const ModuleCalib& m = rig_.modules[i];
    const int module = static_cast<int>(i);
    const auto subscribe = [&](const std::string& topic, ImageRole role) {
      subscribers_.push_back(nh_.subscribe<sensor_msgs::Image>(
          topic, 50,
          [this, module, role](const sensor_msgs::ImageConstPtr& msg) {
            OnImage(module, role, msg);
          },
          ros::VoidPtr(), ros::TransportHints().tcpNoDelay()));
    };
    subscribe(m.image_topic, ImageRole::kImage);
    if (m.type == ModuleType::kStereo) subscribe(m.image_topic_right, ImageRole::kRight);
    if (m.type == ModuleType::kRgbd) subscribe(m.depth_topic, ImageRole::kDepth);
    ROS_INFO_STREAM("vinsm_node: module " << m.id << " (" << ToString(m.type) << ") on "
                                          << m.image_topic << " " << m.image_topic_right
                                          << m.depth_topic);
  }
  ROS_INFO_STREAM("vinsm_node: IMU on " << rig_.imu.topic);
  last_imu_wall_ = std::chrono::steady_clock::now();
  processing_ = std::thread([this] { ProcessLoop(); });
  imu_spinner_ = std::make_unique<ros::AsyncSpinner>(1, &imu_queue_);
  image_spinner_ = std::make_unique<ros::AsyncSpinner>(1);
  imu_spinner_->start();
  image_spinner_->start();
}

// ---- callbacks ----------------------------------------------------------------------------------

void VinsmNode::OnImu(const sensor_msgs::ImuConstPtr& msg) {
  ImuSample s;
  s.t_ns = FromRos(msg->header.stamp);
  s.gyro = {msg->angular_velocity.x, msg->angular_velocity.y, msg->angular_velocity.z};
  s.accel = {msg->linear_acceleration.x, msg->linear_acceleration.y, msg->linear_acceleration.z};
  if (!s.gyro.allFinite() || !s.accel.allFinite()) {
    std::lock_guard<std::mutex> lock(input_mutex_);
    input_.diagnostics().Warn("non_finite", fmt::format("{}: IMU message at {:.9f} s has NaN/inf "
                                                        "values, skipped",
                                                        rig_.imu.topic, NsToSec(s.t_ns)));
    return;
  }
  bool restart = false;
  {
    std::lock_guard<std::mutex> lock(input_mutex_);
    const std::int64_t newest = input_.newest_imu_ns();
    if (newest != std::numeric_limits<std::int64_t>::min() && s.t_ns < newest - kRestartJumpNs) {
      input_.Reset();
      reset_requested_ = true;
      restart = true;
    }
    input_.AddImu(s);
    last_imu_wall_ = std::chrono::steady_clock::now();
  }
  input_cv_.notify_one();
  if (restart) {
    ROS_WARN("vinsm_node: IMU time jumped back by more than 1 s: restarting the estimator");
  }
  // This callback is the pipeline's IMU-rate thread. Until the release thread has replaced a
  // restarted pipeline, the old one ignores the samples (not after its newest).
  std::shared_ptr<VioPipeline> pipeline;
  {
    std::lock_guard<std::mutex> lock(pipeline_mutex_);
    pipeline = pipeline_;
  }
  const ImuState* state = pipeline->PropagateImu(s);
  const ImuRateCounts& counts = pipeline->imu_rate_counts();
  imu_stale_estimates_.store(counts.stale_estimates, std::memory_order_relaxed);
  imu_max_estimate_lag_s_.store(counts.max_estimate_lag_s, std::memory_order_relaxed);
  if (state) {
    imu_odometry_pub_.publish(Odometry(*state, s.gyro - state->bg, ToRos(s.t_ns), params_));
  }
}

void VinsmNode::OnImage(int module, ImageRole role, const sensor_msgs::ImageConstPtr& msg) {
  const ModuleCalib& m = rig_.modules[static_cast<std::size_t>(module)];
  const ImageTarget target = role == ImageRole::kDepth ? ImageTarget::kDepth : ImageTarget::kGrey;
  ImageDecodeResult r =
      DecodeImage(msg->encoding, msg->width, msg->height, msg->step, msg->is_bigendian != 0,
                  msg->data.data(), msg->data.size(), target);
  const std::int64_t t_ns = FromRos(msg->header.stamp);
  const CameraIntrinsics& intr = role == ImageRole::kRight ? *m.cam1 : m.cam0;
  std::lock_guard<std::mutex> lock(input_mutex_);
  if (!r.ok()) {
    input_.diagnostics().Warn(
        DecodeErrorKind(r.error),
        fmt::format("module {}: image at {:.9f} s: {}", m.id, NsToSec(t_ns), r.message));
    return;
  }
  if (r.image.cols != intr.width || r.image.rows != intr.height) {
    input_.diagnostics().Warn(
        "wrong_image_size",
        fmt::format("module {}: image at {:.9f} s is {}x{}, expected {}x{}, "
                    "skipped",
                    m.id, NsToSec(t_ns), r.image.cols, r.image.rows, intr.width, intr.height));
    return;
  }
  input_.AddImage(module, role, t_ns, r.image);
}

// ---- processing thread --------------------------------------------------------------------------

void VinsmNode::StartPipeline() {
  guard_ = std::make_unique<InputGuard>(nullptr, rig_);
  guard_logged_.clear();
  summary_modules_.assign(rig_.modules.size(), ModuleRealtimeStats{});
  summary_backend_imu_dropped_ = 0;
  summary_stale_ = 0;
  imu_stale_estimates_.store(0);
  imu_max_estimate_lag_s_.store(0.0);
  last_summary_ = std::chrono::steady_clock::now();
  path_.poses.clear();
  last_path_publish_ = ros::Time();
  cloud_stamp_ = ros::Time();
  auto pipeline = std::make_shared<VioPipeline>(rig_, config_, run_options_,
                                                FrontendKind::kParallelImages, concurrency_);
  pipeline->SetBackendFrameTap([this](const TrackedFrame& tf) {
    if (module_pubs_[static_cast<std::size_t>(tf.measurement.module)].tracks.getNumSubscribers() >
        0) {
      PublishTracks(tf);
    }
  });
  {
    std::lock_guard<std::mutex> lock(pipeline_mutex_);
    pipeline_ = pipeline;
  }
  backend_ = std::thread([pipeline] {
    try {
      pipeline->RunBackend();
    } catch (const std::exception& e) {
      ROS_FATAL_STREAM("vinsm_node: back end stopped: " << e.what());
      ros::shutdown();
    }
  });
}

void VinsmNode::StopPipeline() {
  if (!pipeline_) return;
  pipeline_->CloseInput();
  if (backend_.joinable()) backend_.join();
  if (std::exception_ptr e = pipeline_->FrontendError()) {
    try {
      std::rethrow_exception(e);
    } catch (const std::exception& what) {
      ROS_ERROR_STREAM("vinsm_node: a front end stopped: " << what.what());
    }
  }
  MaybeLogSummary(true);
  const std::vector<ModuleRealtimeStats> counts = pipeline_->RealtimeCounts();
  for (std::size_t i = 0; i < counts.size(); ++i) {
    ROS_INFO_STREAM("vinsm_node: module "
                    << rig_.modules[i].id << ": " << counts[i].frames_to_backend
                    << " frames to the back end, " << counts[i].dropped_overload_frontend
                    << " dropped behind a busy front end, " << counts[i].dropped_overload_backend
                    << " behind a busy back end");
  }
  const QueueStats imu = pipeline_->BackendImuQueue();
  const QueueStats frames = pipeline_->BackendFrameQueue();
  std::size_t max_frames = 0;
  std::size_t max_imu = 0;
  {
    std::lock_guard<std::mutex> lock(input_mutex_);
    max_frames = input_.max_frames_held();
    max_imu = input_.max_imu_held();
  }
  ROS_INFO_STREAM(fmt::format(
      "vinsm_node: queues (most held / bound): input frames {}/{}, input IMU {}/{}, back-end "
      "frames {}/{}, back-end IMU {}/{} ({} IMU samples dropped); IMU-rate output: {} stale "
      "estimates skipped, estimate lag up to {:.3f} s",
      max_frames, params_.input.max_buffered_frames, max_imu, params_.input.max_buffered_imu,
      frames.high_water, frames.capacity, imu.high_water, imu.capacity, imu.dropped,
      imu_stale_estimates_.load(), imu_max_estimate_lag_s_.load()));
}

void VinsmNode::MaybeLogSummary(bool force) {
  const auto now = std::chrono::steady_clock::now();
  const std::chrono::duration<double> since = now - last_summary_;
  if (!force && since.count() < params_.summary_period_s) return;
  last_summary_ = now;
  std::string text;
  const std::vector<ModuleRealtimeStats> counts = pipeline_->RealtimeCounts();
  for (std::size_t i = 0; i < counts.size(); ++i) {
    const ModuleRealtimeStats& now_i = counts[i];
    const ModuleRealtimeStats& then = summary_modules_[i];
    const int front = now_i.dropped_overload_frontend - then.dropped_overload_frontend;
    const int back = now_i.dropped_overload_backend - then.dropped_overload_backend;
    if (front > 0 || back > 0) {
      text += fmt::format(
          " module {}: {} frames dropped behind a busy front end, {} behind a "
          "busy back end, {} to the back end;",
          rig_.modules[i].id, front, back, now_i.frames_to_backend - then.frames_to_backend);
    }
  }
  summary_modules_ = counts;
  const QueueStats imu = pipeline_->BackendImuQueue();
  if (imu.dropped > summary_backend_imu_dropped_) {
    text += fmt::format(" {} IMU samples dropped before the back end (queue of {});",
                        imu.dropped - summary_backend_imu_dropped_, imu.capacity);
  }
  summary_backend_imu_dropped_ = imu.dropped;
  const std::size_t stale = imu_stale_estimates_.load();
  if (stale > summary_stale_) {
    text += fmt::format(" {} estimates too old for the IMU-rate output skipped;",
                        stale - summary_stale_);
  }
  summary_stale_ = stale;
  std::map<std::string, std::size_t> warnings;
  {
    std::lock_guard<std::mutex> lock(input_mutex_);
    warnings = input_.diagnostics().Counts();
  }
  for (const auto& [kind, n] : guard_->diagnostics().Counts()) warnings[kind] += n;
  for (const auto& [kind, n] : warnings) {
    const std::size_t before = summary_warnings_[kind];
    if (n > before) text += fmt::format(" {}: {};", kind, n - before);
  }
  summary_warnings_ = std::move(warnings);
  if (text.empty()) return;
  text.pop_back();
  ROS_WARN_STREAM(
      fmt::format("vinsm_node: in the last {:.1f} s:", since.count())
      << text
      << fmt::format(" (IMU-rate estimate lag up to {:.3f} s)", imu_max_estimate_lag_s_.load()));
}

void VinsmNode::ProcessLoop() {
  while (true) {
    batch_.clear();
    {
      std::unique_lock<std::mutex> lock(input_mutex_);
      input_cv_.wait_for(lock, std::chrono::milliseconds(50));
      if (stop_) break;
      if (reset_requested_) {
        reset_requested_ = false;
        lock.unlock();
        StopPipeline();
        StartPipeline();
        continue;
      }
      const bool idle = std::chrono::steady_clock::now() - last_imu_wall_ >
                        std::chrono::duration<double>(params_.idle_flush_s);
      input_.Release(idle, &batch_);
      LogNewWarnings(input_.diagnostics(), &diagnostics_logged_);
    }
    // The release thread is the pipeline's feeder, as the player is in RunVioRealtime.
    for (Measurement& m : batch_) {
      if (!guard_->Admit(&m)) continue;
      if (const auto* imu = std::get_if<ImuSample>(&m)) {
        pipeline_->SubmitImu(*imu);
        continue;
      }
      auto& frame = std::get<CameraFrame>(m);
      if (pipeline_->Select(&frame.module)) pipeline_->SubmitImage(std::move(frame));
    }
    LogNewWarnings(guard_->diagnostics(), &guard_logged_);
    MaybeLogSummary(false);
  }
}

void VinsmNode::LogNewWarnings(const Diagnostics& diagnostics, std::set<std::string>* logged) {
  for (const auto& [kind, n] : diagnostics.Counts()) {
    if (!logged->insert(kind).second) continue;
    ROS_WARN_STREAM("vinsm_node: " << kind << ": " << diagnostics.FirstMessage(kind)
                                   << " (repeats are counted in the periodic summary)");
  }
}

// Tracks coloured by length, blue (new) to red (>= 20 frames), with the budget and decision in
// the corner, as `vinsm track --viz` draws them.
void VinsmNode::PublishTracks(const TrackedFrame& tf) {
  const FrameMeasurement& frame = tf.measurement;
  cv::Mat vis;
  cv::cvtColor(tf.image, vis, cv::COLOR_GRAY2BGR);
  for (const FeatureObservation& f : tf.measurement.features) {
    const double a = std::min(1.0, (f.track_length - 1) / 19.0);
    const cv::Scalar colour(255 * (1.0 - a), 0, 255 * a);
    cv::circle(vis, cv::Point2d(f.uv.x(), f.uv.y()), 2, colour, cv::FILLED, cv::LINE_AA);
  }
  const ModuleCalib& m = rig_.modules[static_cast<std::size_t>(frame.module)];
  const std::string text = fmt::format("{} fn={} tracked={} {}", m.id, tf.measurement.budget,
                                       tf.measurement.tracked, ToString(tf.decision.action));
  cv::putText(vis, text, cv::Point(5, 15), cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 255, 0), 1,
              cv::LINE_AA);
  sensor_msgs::Image msg;
  msg.header.stamp = ToRos(frame.t_ns);
  msg.header.frame_id = CameraFrameId(m, 0);
  msg.height = static_cast<std::uint32_t>(vis.rows);
  msg.width = static_cast<std::uint32_t>(vis.cols);
  msg.encoding = "bgr8";
  msg.is_bigendian = 0;
  msg.step = static_cast<std::uint32_t>(vis.cols * 3);
  msg.data.resize(static_cast<std::size_t>(msg.step) * msg.height);
  for (int r = 0; r < vis.rows; ++r) {
    std::copy(vis.ptr<std::uint8_t>(r), vis.ptr<std::uint8_t>(r) + msg.step,
              msg.data.begin() + static_cast<std::ptrdiff_t>(r) * msg.step);
  }
  module_pubs_[static_cast<std::size_t>(frame.module)].tracks.publish(msg);
}

void VinsmNode::OnEstimate(const backend::FrameEstimate& e) {
  const ros::Time stamp = ToRos(e.t_ns);
  const Pose3 T_w_b(e.state.q, e.state.p);
  // Angular velocity is not part of the window state: the IMU-rate topic carries it.
  odometry_pub_.publish(Odometry(e.state, Eigen::Vector3d::Zero(), stamp, params_));

  geometry_msgs::PoseStamped pose;
  pose.header.stamp = stamp;
  pose.header.frame_id = params_.world_frame;
  SetPose(T_w_b, &pose.pose);
  path_.poses.push_back(pose);
  if (path_pub_.getNumSubscribers() > 0 &&
      (stamp - last_path_publish_).toSec() >= params_.path_period_s) {
    path_.header.stamp = stamp;
    path_pub_.publish(path_);
    last_path_publish_ = stamp;
  }

  const ModuleCalib& rig_module = rig_.modules[static_cast<std::size_t>(e.module)];
  const ModuleCalib calib = pipeline_->Calibration(e.module);
  std::vector<geometry_msgs::TransformStamped> transforms;
  transforms.push_back(Transform(T_w_b, stamp, params_.world_frame, params_.body_frame));
  transforms.push_back(
      Transform(calib.T_imu_cam, stamp, params_.body_frame, CameraFrameId(rig_module, 0)));
  if (calib.T_imu_cam1) {
    transforms.push_back(
        Transform(*calib.T_imu_cam1, stamp, params_.body_frame, CameraFrameId(rig_module, 1)));
  }
  tf_.sendTransform(transforms);

  const ModulePubs& pubs = module_pubs_[static_cast<std::size_t>(e.module)];
  geometry_msgs::PoseStamped camera = pose;
  SetPose(T_w_b * calib.T_imu_cam, &camera.pose);
  pubs.pose.publish(camera);
  geometry_msgs::PoseStamped extrinsic;
  extrinsic.header.stamp = stamp;
  extrinsic.header.frame_id = params_.body_frame;
  SetPose(calib.T_imu_cam, &extrinsic.pose);
  pubs.extrinsic.publish(extrinsic);

  cloud_stamp_ = stamp;
}

// The window's landmarks as the estimator holds them after the frame (world frame), once per
// new estimate: after_frame runs once the estimator is done with the frame.
void VinsmNode::PublishLandmarks() {
  if (cloud_stamp_.isZero() || cloud_pub_.getNumSubscribers() == 0) return;
  const std::vector<backend::Landmark> landmarks = pipeline_->Landmarks();
  sensor_msgs::PointCloud2 cloud;
  cloud.header.stamp = cloud_stamp_;
  cloud_stamp_ = ros::Time();
  cloud.header.frame_id = params_.world_frame;
  sensor_msgs::PointCloud2Modifier modifier(cloud);
  modifier.setPointCloud2FieldsByString(1, "xyz");
  modifier.resize(landmarks.size());
  sensor_msgs::PointCloud2Iterator<float> x(cloud, "x"), y(cloud, "y"), z(cloud, "z");
  for (const backend::Landmark& l : landmarks) {
    *x = static_cast<float>(l.p_w.x());
    *y = static_cast<float>(l.p_w.y());
    *z = static_cast<float>(l.p_w.z());
    ++x;
    ++y;
    ++z;
  }
  cloud_pub_.publish(cloud);
}

}  // namespace vinsm::ros_node
