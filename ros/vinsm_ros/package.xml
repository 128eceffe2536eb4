<?xml version="1.0"?>
<package format="2">
  <name>vinsm_ros</name>
  <version>0.1.0</version>
  <description>
    ROS 1 node of vinsm, the asynchronous multi-camera + IMU visual-inertial odometry library:
    subscribes to the rig's image and IMU topics, publishes odometry at camera and IMU rate,
    path, point cloud, per-camera poses and extrinsics, feature-track images and tf
    (docs/ROS.md).
  </description>
  <maintainer email="vinsm@example.org">vinsm developers</maintainer>
  <license>See README.md, section Licence</license>

  <buildtool_depend>catkin</buildtool_depend>
  <depend>roscpp</depend>
  <depend>sensor_msgs</depend>
  <depend>nav_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>tf2_ros</depend>
  <exec_depend>rosbag</exec_depend>
  <exec_depend>rviz</exec_depend>
</package>
