#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <nav_msgs/Path.h>
#include <ros/callback_queue.h>
#include <ros/ros.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/Imu.h>
#include <tf2_ros/transform_broadcaster.h>

#include "live_input.h"
#include "vinsm/backend/estimator.h"
#include "vinsm/config/estimator_config.h"
#include "vinsm/config/rig_config.h"
#include "vinsm/pipeline/input_guard.h"
#include "vinsm/pipeline/vio_pipeline.h"

namespace vinsm::ros_node {

/// Parameters of vinsm_node (private namespace, docs/ROS.md).
struct NodeParams {
  std::string rig_path;     ///< ~rig (required)
  std::string config_path;  ///< ~config (optional: defaults of estimator.yaml)
  std::string world_frame = "world";
  std::string body_frame = "imu";
  LiveInputOptions input;
  /// With no IMU message for this long (wall clock), everything buffered is processed: the end
  /// of a bag is not held back by the reorder delay.
  double idle_flush_s = 0.5;
  double path_period_s = 0.1;  ///< ~path is republished at most this often (it grows)
  /// Wall seconds between the overload summaries (one ROS_WARN when something was dropped or
  /// warned since the last one; docs/ROS.md, "Overload").
  double summary_period_s = 10.0;
  /// Test / benchmark option (RealtimeOptions::test_backend_delay_s), 0 in production.
  double test_backend_delay_s = 0.0;
};

/// Reads NodeParams from the private node handle. Throws vinsm::Error without ~rig.
NodeParams ReadNodeParams(const ros::NodeHandle& pnh);

/// The live estimator, fed like the real-time driver (docs/ROS.md, docs/DESIGN.md "Threads"):
/// ROS callbacks feed a LiveInput (mutex held for the push only); the release thread hands the
/// time-ordered stream to a concurrent VioPipeline (front-end threads, back-end thread with
/// deferred solves and bounded queues: RunVioRealtime's path); the IMU callback, on its own
/// callback queue and spinner, is the pipeline's IMU-rate thread (it never waits for a solve).
class VinsmNode {
 public:
  /// Loads the rig and estimator configuration and advertises the outputs. Throws vinsm::Error.
  VinsmNode(const ros::NodeHandle& nh, const ros::NodeHandle& pnh, const NodeParams& params);
  ~VinsmNode();
  VinsmNode(const VinsmNode&) = delete;
  VinsmNode& operator=(const VinsmNode&) = delete;

  /// Subscribes and starts the spinners and the processing thread.
  void Start();
  /// Stops the spinners and threads, processes what was released and logs the final counts
  /// (call it before ros::shutdown: rosconsole prints nothing after it). The destructor calls
  /// it too; a second call does nothing.
  void Stop();

 private:
  struct ModulePubs {
    ros::Publisher pose;       ///< ~camera/<id>/pose: T_w_cam0
    ros::Publisher extrinsic;  ///< ~camera/<id>/extrinsic: T_imu_cam0 as estimated
    ros::Publisher tracks;     ///< ~camera/<id>/tracks: feature-track image
  };

  void OnImu(const sensor_msgs::ImuConstPtr& msg);
  void OnImage(int module, ImageRole role, const sensor_msgs::ImageConstPtr& msg);

  void ProcessLoop();
  /// Release thread: a new pipeline and its back-end thread (after StopPipeline).
  void StartPipeline();
  /// Release thread: ends the pipeline's input and joins its back-end thread.
  void StopPipeline();
  // Back-end thread (pipeline callbacks).
  void OnEstimate(const backend::FrameEstimate& e);
  void PublishTracks(const TrackedFrame& tf);
  void PublishLandmarks();
  /// ROS_WARNs the first message of each kind of `diagnostics` not logged yet (*logged: the
  /// kinds logged); the repeats are counted in the periodic summary.
  static void LogNewWarnings(const Diagnostics& diagnostics, std::set<std::string>* logged);
  /// Release thread: every summary_period_s, one ROS_WARN with what was dropped or warned since
  /// the last one (per module, IMU, input warnings by kind), when anything was.
  void MaybeLogSummary(bool force);

  ros::NodeHandle nh_;
  ros::NodeHandle pnh_;
  NodeParams params_;
  RigConfig rig_;
  EstimatorConfig config_;
  RunOptions run_options_;       ///< the pipeline's callbacks (on_estimate); no rows kept
  RealtimeOptions concurrency_;  ///< queues and deferral, as `vinsm run --realtime`

  // Subscriptions: images on the global callback queue, the IMU on its own.
  ros::CallbackQueue imu_queue_;
  std::unique_ptr<ros::AsyncSpinner> imu_spinner_;
  std::unique_ptr<ros::AsyncSpinner> image_spinner_;
  std::vector<ros::Subscriber> subscribers_;

  ros::Publisher odometry_pub_;
  ros::Publisher imu_odometry_pub_;
  ros::Publisher path_pub_;
  ros::Publisher cloud_pub_;
  std::vector<ModulePubs> module_pubs_;
  tf2_ros::TransformBroadcaster tf_;

  // Input, shared by the callbacks and the release thread.
  std::mutex input_mutex_;
  std::condition_variable input_cv_;
  LiveInput input_;
  std::set<std::string> diagnostics_logged_;
  bool stopped_ = false;  ///< Stop() ran (main thread)
  bool stop_ = false;
  bool reset_requested_ = false;
  std::chrono::steady_clock::time_point last_imu_wall_;

  // The pipeline: replaced by the release thread on a restart; the IMU callback takes a
  // reference under the mutex, so an old pipeline lives until its last IMU-rate output.
  std::mutex pipeline_mutex_;
  std::shared_ptr<VioPipeline> pipeline_;
  std::thread backend_;

  // Release thread only.
  // What RunVio's InputGuard checks beyond LiveInput (black, saturated images, depth holes,
  // timing), on the released stream.
  std::unique_ptr<InputGuard> guard_;
  std::set<std::string> guard_logged_;
  std::vector<Measurement> batch_;
  std::thread processing_;
  // The periodic summary: what the previous one reported (counts since the pipeline started;
  // input warnings since the node started, by kind).
  std::chrono::steady_clock::time_point last_summary_;
  std::vector<ModuleRealtimeStats> summary_modules_;
  std::size_t summary_backend_imu_dropped_ = 0;
  std::size_t summary_stale_ = 0;
  std::map<std::string, std::size_t> summary_warnings_;

  // Written by the IMU callback (the IMU-rate thread), read by the summary.
  std::atomic<std::size_t> imu_stale_estimates_{0};
  std::atomic<double> imu_max_estimate_lag_s_{0.0};

  // Back-end thread only (cleared by the release thread while no back end runs).
  nav_msgs::Path path_;
  ros::Time last_path_publish_;
  ros::Time cloud_stamp_;  ///< newest estimate whose landmarks are not published yet (zero: none)
};

}  // namespace vinsm::ros_node
