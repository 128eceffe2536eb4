# ROS 1 packages of vinsm, added by the top-level CMakeLists.txt when the bag library is built.
add_subdirectory(vinsm_ros)
