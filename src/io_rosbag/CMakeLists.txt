# optional ROS 1 bag reader target (vinsm_rosbag)
