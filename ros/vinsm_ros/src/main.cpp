// vinsm_node: the vinsm estimator on live ROS 1 topics (docs/ROS.md).
#include <exception>

#include <ros/ros.h>

#include "vinsm_node.h"

int main(int argc, char** argv) {
  ros::init(argc, argv, "vinsm_node");
  ros::NodeHandle nh;
  ros::NodeHandle pnh("~");
  try {
    const vinsm::ros_node::NodeParams params = vinsm::ros_node::ReadNodeParams(pnh);
    vinsm::ros_node::VinsmNode node(nh, pnh, params);
    node.Start();
    ros::waitForShutdown();
  } catch (const std::exception& e) {
    ROS_FATAL_STREAM("vinsm_node: " << e.what());
    return 2;
  }
  return 0;
}
