// vinsm_node: the vinsm estimator on live ROS 1 topics (docs/ROS.md).
#include <chrono>
#include <csignal>
#include <exception>
#include <thread>

#include <ros/ros.h>

#include "vinsm_node.h"

namespace {

// Set by SIGINT / SIGTERM. The node handles them itself instead of roscpp, so that it stops
// and logs its final counts before ros::shutdown, after which rosconsole prints nothing.
volatile std::sig_atomic_t g_stop = 0;

void RequestStop(int) { g_stop = 1; }

}  // namespace

int main(int argc, char** argv) {
  ros::init(argc, argv, "vinsm_node", ros::init_options::NoSigintHandler);
  std::signal(SIGINT, RequestStop);
  std::signal(SIGTERM, RequestStop);
  int status = 0;
  {
    ros::NodeHandle nh;
    ros::NodeHandle pnh("~");
    try {
      const vinsm::ros_node::NodeParams params = vinsm::ros_node::ReadNodeParams(pnh);
      vinsm::ros_node::VinsmNode node(nh, pnh, params);
      node.Start();
      while (g_stop == 0 && ros::ok()) std::this_thread::sleep_for(std::chrono::milliseconds(50));
      node.Stop();
    } catch (const std::exception& e) {
      ROS_FATAL_STREAM("vinsm_node: " << e.what());
      status = 2;
    }
  }
  ros::shutdown();
  return status;
}
