// The must-show ROS test (docs/ROS.md): a real roscore on a free port, a simulator bag played
// by `rosbag play`, vinsm_node, and a roscpp subscriber (this process) checking that odometry
// arrives at camera rate and at IMU rate and that the final pose matches the ground truth.
#include <sys/wait.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <thread>

#include <geometry_msgs/PoseStamped.h>
#include <gtest/gtest.h>
#include <nav_msgs/Odometry.h>
#include <ros/ros.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/Imu.h>
#include <sensor_msgs/PointCloud2.h>

#include "process.h"
#include "test_data.h"
#include "vinsm/config/rig_config.h"
#include "vinsm/eval/evaluate.h"
#include "vinsm/io/trajectory.h"

namespace vinsm {
namespace {

const std::string kBin = std::string(VINSM_BINARY_DIR) + "/bin";
const std::string kNode = std::string(VINSM_BINARY_DIR) + "/lib/vinsm_ros/vinsm_node";

// 12 s of the CI flight (3 modules: mono 20 Hz, stereo 15 Hz, RGB-D 10 Hz; 240x180; IMU
// 200 Hz): rest, take-off and the first manoeuvres, enough for initialization (at 2.5 s) and
// ~9.5 s of tracking, played in real time (the sequential pipeline needs ~11 s of CPU for it).
constexpr double kDuration = 12.0;
constexpr double kPlayRate = 1.0;
// The whole test must stay under 90 s; every wait below is bounded by what is left.
constexpr double kBudget = 85.0;
// Final pose vs ground truth after the 4-DoF (position + yaw) alignment VIO cannot observe:
// the ATE bound of the 32 s CI flight (tests/pipeline/test_vio_end_to_end.cpp, measured 0.010
// m there), which IMU-only dead reckoning misses; here for the pose at the end of the bag.
constexpr double kFinalPositionBound = 0.05;
constexpr double kFinalRotationBoundDeg = 1.0;
// The IMU-rate pose at the end is the newest estimate propagated over the node's processing
// lag. When the node keeps up (its output ends within kKeptUpS of the bag) that is a fraction
// of a second and the camera-rate bounds apply; on a loaded machine the lag is seconds
// (measured 5-11 s with a load of 15 on 2 cores: 0.05-0.18 m) and the IMU-rate accuracy is only
// reported (test_vio_end_to_end checks the same ImuPropagator output offline).
constexpr double kKeptUpS = 1.0;
// Longest sensor-time gap between camera-rate estimates once tracking: a back end that defers
// at most 3 solves in a row solves every few frames, also on a loaded machine; a stalled one
// fails this.
constexpr double kMaxOdometryGapS = 1.5;

std::string ReadFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

double Now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

StampedPose ToStamped(const nav_msgs::Odometry& m) {
  const auto& p = m.pose.pose;
  return {m.header.stamp.toSec(), Pose3(Eigen::Quaterniond(p.orientation.w, p.orientation.x,
                                                           p.orientation.y, p.orientation.z),
                                        Eigen::Vector3d(p.position.x, p.position.y, p.position.z))};
}

// What the subscriber saw.
struct Received {
  Trajectory odometry;
  Trajectory imu_odometry;
  Trajectory ground_truth;
  std::vector<double> imu_stamps;
  std::map<std::string, int> tracks;  // module -> images
  int clouds = 0;
  double last_message_wall = 0.0;
};

// Final pose error after position + yaw alignment of the whole trajectory onto the truth.
struct FinalError {
  double position = 0.0;
  double rotation_deg = 0.0;
  double ate = 0.0;
  double t = 0.0;
};

FinalError CompareFinal(const Trajectory& truth, const Trajectory& est) {
  EvalOptions options;
  options.alignment = AlignmentType::kPosYaw;
  options.max_diff = 0.003;  // truth at 200 Hz: the nearest pose is within 2.5 ms
  const Evaluation ev = EvaluateTrajectories(truth, est, options);
  FinalError e;
  e.position = ev.ape.errors.back();
  e.rotation_deg =
      ev.ref.back().T_w_b.q.angularDistance(ev.est_aligned.back().T_w_b.q) * 180.0 / M_PI;
  e.ate = ev.ape.stats.rmse;
  e.t = ev.ref.back().t;
  return e;
}

// ros::init once per process; ros::shutdown before the children (roscore) are stopped.
struct RosClient {
  RosClient() {
    int argc = 1;
    char name[] = "vinsm_ros_test";
    char* argv[] = {name, nullptr};
    ros::init(argc, argv, "vinsm_ros_test",
              ros::init_options::NoSigintHandler | ros::init_options::AnonymousName |
                  ros::init_options::NoRosout);
  }
  ~RosClient() {
    ros::shutdown();
    ros::waitForShutdown();
  }
};

// One run of the node on a simulator bag: how it is played and what is checked beyond the
// common checks.
struct NodeCase {
  std::string name;
  double play_rate = kPlayRate;
  /// Extra private parameters of vinsm_node (`_name:=value`).
  std::vector<std::string> node_args;
  /// Overload: the node cannot keep up by construction; both streams' ATE over the whole run
  /// must stay within kOverloadAteBound and node.log must carry the drop summary.
  bool overloaded = false;
};

// Overload case (issue 23): the node's back end made slower than the sensors with the
// test_backend_delay option (20 ms per frame: 50 frames/s of wall time against 180 frames/s
// played at 4x), so frames are dropped and solves deferred. The IMU-rate odometry a controller
// flies on must stay as accurate as the camera-rate one (the ATE bound of the CI flight).
constexpr double kOverloadPlayRate = 4.0;
constexpr double kOverloadBackendDelayS = 0.02;
constexpr double kOverloadAteBound = 0.05;
// The last camera-rate estimate within this of the end of the bag (sensor s; measured 0.57 s).
constexpr double kOverloadEndS = 2.5;

double PosYawAte(const Trajectory& truth, const Trajectory& est) {
  EvalOptions options;
  options.alignment = AlignmentType::kPosYaw;
  options.max_diff = 0.003;
  return EvaluateTrajectories(truth, est, options).ape.stats.rmse;
}

void RunNode(const NodeCase& c) {
  const double start = Now();
  const auto left = [&] { return kBudget - (Now() - start); };
  for (const char* tool : {"roscore", "rosbag"}) {
    if (testing::FindOnPath(tool).empty()) {
      GTEST_SKIP() << tool << " not on PATH: install the ROS 1 packages "
                   << "(scripts/install-deps.sh) to run the ROS node test";
    }
  }
  ASSERT_TRUE(std::filesystem::exists(kNode)) << kNode;
  const std::string dir = testing::MakeTempDir("vinsm_ros_node_" + c.name);

  // The simulator bag (and its ASL folder with rig.yaml, estimator.yaml, ground truth).
  const std::string sim_log = dir + "/sim.log";
  const std::string sim_cmd = kBin + "/vinsm sim --scenario ci_flight --duration " +
                              std::to_string(kDuration) + " --overwrite --out " + dir +
                              "/data --bag " + dir + "/sim.bag > " + sim_log + " 2>&1";
  const int sim_status = std::system(sim_cmd.c_str());
  ASSERT_TRUE(WIFEXITED(sim_status) && WEXITSTATUS(sim_status) == 0) << ReadFile(sim_log);
  const RigConfig rig = LoadRigConfig(dir + "/data/rig.yaml");

  // A private ROS world: master on a free port, logs and ROS_HOME in the temp dir.
  const int port = testing::FreePort();
  const std::string master = "http://localhost:" + std::to_string(port);
  setenv("ROS_MASTER_URI", master.c_str(), 1);
  setenv("ROS_HOME", (dir + "/ros_home").c_str(), 1);
  setenv("ROS_LOG_DIR", (dir + "/ros_log").c_str(), 1);
  setenv("ROS_HOSTNAME", "localhost", 1);
  unsetenv("ROS_IP");
  testing::ChildProcess roscore({"roscore", "-p", std::to_string(port)}, dir + "/roscore.log");
  RosClient client;
  const double roscore_start = Now();
  while (!ros::master::check()) {
    ASSERT_TRUE(roscore.Running()) << "roscore exited:\n" << ReadFile(dir + "/roscore.log");
    ASSERT_LT(Now() - roscore_start, 20.0) << "roscore did not come up:\n"
                                           << ReadFile(dir + "/roscore.log");
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }

  const double node_start = Now();
  std::vector<std::string> node_cmd = {kNode, "_rig:=" + dir + "/data/rig.yaml",
                                       "_config:=" + dir + "/data/estimator.yaml",
                                       "__name:=vinsm_node"};
  node_cmd.insert(node_cmd.end(), c.node_args.begin(), c.node_args.end());
  testing::ChildProcess node(node_cmd, dir + "/node.log");

  Received rx;
  ros::NodeHandle nh;
  const auto odom_cb = [&](Trajectory* out) {
    return [&rx, out](const nav_msgs::OdometryConstPtr& m) {
      out->push_back(ToStamped(*m));
      rx.last_message_wall = Now();
    };
  };
  std::vector<ros::Subscriber> subs;
  subs.push_back(
      nh.subscribe<nav_msgs::Odometry>("/vinsm_node/odometry", 1000, odom_cb(&rx.odometry)));
  subs.push_back(nh.subscribe<nav_msgs::Odometry>("/vinsm_node/imu_odometry", 5000,
                                                  odom_cb(&rx.imu_odometry)));
  subs.push_back(nh.subscribe<nav_msgs::Odometry>(
      "/ground_truth", 5000,
      [&](const nav_msgs::OdometryConstPtr& m) { rx.ground_truth.push_back(ToStamped(*m)); }));
  subs.push_back(
      nh.subscribe<sensor_msgs::Imu>(rig.imu.topic, 5000, [&](const sensor_msgs::ImuConstPtr& m) {
        rx.imu_stamps.push_back(m->header.stamp.toSec());
      }));
  subs.push_back(nh.subscribe<sensor_msgs::PointCloud2>(
      "/vinsm_node/point_cloud", 100,
      [&](const sensor_msgs::PointCloud2ConstPtr&) { ++rx.clouds; }));
  for (const ModuleCalib& m : rig.modules) {
    const std::string id = m.id;
    subs.push_back(nh.subscribe<sensor_msgs::Image>(
        "/vinsm_node/camera/" + id + "/tracks", 100,
        [&rx, id](const sensor_msgs::ImageConstPtr&) { ++rx.tracks[id]; }));
  }
  // The node is up when its outputs are connected to us.
  while (subs[0].getNumPublishers() == 0 || subs[1].getNumPublishers() == 0) {
    ASSERT_TRUE(node.Running()) << "vinsm_node exited:\n" << ReadFile(dir + "/node.log");
    ASSERT_LT(Now() - node_start, 15.0) << "vinsm_node did not advertise:\n"
                                        << ReadFile(dir + "/node.log");
    ros::spinOnce();
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }

  // -d: after advertising, wait for the subscribers (node and test) to connect.
  const double play_start = Now();
  testing::ChildProcess play({"rosbag", "play", "--quiet", "-d", "1.5", "-r",
                              std::to_string(c.play_rate), dir + "/sim.bag"},
                             dir + "/play.log");
  while (play.Running()) {
    ASSERT_GT(left(), 5.0) << "rosbag play did not finish:\n" << ReadFile(dir + "/play.log");
    ros::spinOnce();
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ASSERT_EQ(play.exit_code(), 0) << ReadFile(dir + "/play.log");
  const double play_end = Now();
  const double play_wall = play_end - play_start;
  // The node flushes its reorder buffer after 0.5 s without IMU; wait until output stops.
  while (Now() - std::max(rx.last_message_wall, play_start + play_wall) < 2.0 && left() > 3.0) {
    ros::spinOnce();
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ASSERT_TRUE(node.Running()) << "vinsm_node died:\n" << ReadFile(dir + "/node.log");
  node.Stop();
  EXPECT_EQ(node.exit_code(), 0) << ReadFile(dir + "/node.log");

  // Camera rate: every solve gives one odometry message. The node runs the real-time driver's
  // pipeline: when its back end falls behind (a loaded machine) frames wait in bounded queues
  // (the oldest dropped, counted in node.log) and up to 3 in a row are inserted without a solve
  // of their own, so the rate is between a fraction and all of the summed camera rates; what
  // must hold is that the estimate keeps coming (no gap of seconds) while tracking.
  // Overloaded by construction, the 12 s bag played in 3 s gets 9-12 solves (loaded machine).
  ASSERT_GT(rx.odometry.size(), c.overloaded ? 5u : 10u) << ReadFile(dir + "/node.log");
  double camera_rate_hz = 0.0;
  for (const ModuleCalib& m : rig.modules) camera_rate_hz += m.rate_hz;
  const double tracked_s = rx.odometry.back().t - rx.odometry.front().t;
  const double odometry_hz = static_cast<double>(rx.odometry.size() - 1) / tracked_s;
  EXPECT_GT(tracked_s, kDuration - 6.0) << "initialized late";
  if (c.overloaded) {
    // Overloaded, the camera-rate stream gets a message per solve, and a back end that defers
    // at most 3 in a row of the frames it takes still solves several times per sensor second
    // (measured 1.0-1.3 Hz on the loaded 2-core machine).
    EXPECT_GT(odometry_hz, 0.3);
  }
  EXPECT_GT(odometry_hz, 0.02 * camera_rate_hz);
  EXPECT_LE(odometry_hz, camera_rate_hz * 1.05);
  double max_gap_s = 0.0;
  for (std::size_t i = 1; i < rx.odometry.size(); ++i) {
    ASSERT_GT(rx.odometry[i].t, rx.odometry[i - 1].t) << "camera-rate stamps not increasing";
    max_gap_s = std::max(max_gap_s, rx.odometry[i].t - rx.odometry[i - 1].t);
  }
  if (!c.overloaded) {
    EXPECT_LT(max_gap_s, kMaxOdometryGapS);
  }

  // IMU rate: from its first message on, one message per IMU sample, none missing. It starts
  // with the first IMU sample after the first estimate reached the IMU callback: the samples
  // in between (the reorder delay plus the first solve, longer on a loaded machine) are
  // replayed onto the estimate, not published.
  ASSERT_GT(rx.imu_odometry.size(), 200u) << "less than 1 s of IMU-rate output";
  const double first_imu_rate = rx.imu_odometry.front().t;
  const std::size_t imu_from_first =
      static_cast<std::size_t>(std::count_if(rx.imu_stamps.begin(), rx.imu_stamps.end(),
                                             [&](double t) { return t >= first_imu_rate - 1e-6; }));
  EXPECT_EQ(rx.imu_odometry.size(), imu_from_first);
  EXPECT_GT(first_imu_rate, rx.odometry.front().t);
  const double imu_hz = static_cast<double>(rx.imu_odometry.size() - 1) /
                        (rx.imu_odometry.back().t - rx.imu_odometry.front().t);
  EXPECT_NEAR(imu_hz, rig.imu.rate_hz, 0.02 * rig.imu.rate_hz);
  // Final pose vs the truth the bag carried.
  ASSERT_GT(rx.ground_truth.size(), 100u);
  const FinalError cam = CompareFinal(rx.ground_truth, rx.odometry);
  const FinalError imu = CompareFinal(rx.ground_truth, rx.imu_odometry);
  EXPECT_LT(cam.position, kFinalPositionBound);
  EXPECT_LT(cam.rotation_deg, kFinalRotationBoundDeg);
  const double lag_s = rx.last_message_wall - play_end;
  const double ate_cam = PosYawAte(rx.ground_truth, rx.odometry);
  const double ate_imu = PosYawAte(rx.ground_truth, rx.imu_odometry);
  if (c.overloaded) {
    // Both streams over the whole run, and the drops reported with their counts (the node's
    // overload summary, logged at shutdown at the latest).
    EXPECT_LT(ate_cam, kOverloadAteBound);
    EXPECT_LT(ate_imu, kOverloadAteBound);
    const std::string log = ReadFile(dir + "/node.log");
    EXPECT_NE(log.find("frames dropped behind a busy front end"), std::string::npos) << log;
    EXPECT_NE(log.find("IMU-rate output:"), std::string::npos) << log;
  } else if (lag_s < kKeptUpS) {
    EXPECT_LT(imu.position, kFinalPositionBound);
    EXPECT_LT(imu.rotation_deg, kFinalRotationBoundDeg);
  } else {
    std::cout << "the node lagged " << lag_s << " s behind the bag (machine loaded): IMU-rate "
              << "final pose not bounded\n";
  }
  // Overloaded, the last frames may be dropped or deferred (no solve of their own).
  EXPECT_GT(cam.t, rx.ground_truth.back().t - (c.overloaded ? kOverloadEndS : 0.5))
      << "the last estimate is not at the end";

  // The other outputs arrived too.
  for (const ModuleCalib& m : rig.modules) EXPECT_GT(rx.tracks[m.id], 0) << m.id;
  EXPECT_GT(rx.clouds, 0);

  std::cout << "camera-rate odometry " << rx.odometry.size() << " msgs (" << odometry_hz
            << " Hz of " << camera_rate_hz << ", longest gap " << max_gap_s << " s), IMU-rate "
            << rx.imu_odometry.size() << " of " << imu_from_first << " IMU msgs after the first ("
            << imu_hz << " Hz); final error camera-rate " << cam.position << " m / "
            << cam.rotation_deg << " deg (ATE " << cam.ate << " m), IMU-rate " << imu.position
            << " m / " << imu.rotation_deg << " deg; ATE camera-rate " << ate_cam << " m, IMU-rate "
            << ate_imu << " m; IMU-rate output from " << first_imu_rate - rx.odometry.front().t
            << " s after the first estimate; play " << play_wall << " s, output ended " << lag_s
            << " s after the bag, total " << Now() - start << " s\n";
}

TEST(VinsmNode, OdometryAtBothRatesMatchesGroundTruth) {
  NodeCase c;
  c.name = "real_time";
  RunNode(c);
}

// A bag played faster than the node can process (issue 23): it keeps running, drops frames
// with counts, and both odometry streams stay within the CI flight's ATE bound.
TEST(VinsmNode, OverloadedNodeKeepsBothStreamsAccurate) {
  NodeCase c;
  c.name = "overload";
  c.play_rate = kOverloadPlayRate;
  c.node_args = {"_test_backend_delay:=" + std::to_string(kOverloadBackendDelayS)};
  c.overloaded = true;
  RunNode(c);
}

}  // namespace
}  // namespace vinsm
