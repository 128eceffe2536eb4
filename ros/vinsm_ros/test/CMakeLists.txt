# Tests of the ROS package, registered in ctest by the top-level build (scripts/test.sh).
vinsm_add_test(test_vinsm_ros_input SOURCES test_live_input.cpp LIBS vinsm_live_input)

# `vinsm sim --bag` + `vinsm run` on the bag vs the ASL folder (needs only the bag library).
vinsm_add_test(test_vinsm_ros_bag SOURCES test_bag_path.cpp)
add_dependencies(test_vinsm_ros_bag vinsm_cli)

# roscore + rosbag play + vinsm_node + a roscpp subscriber (this test program).
vinsm_add_test(test_vinsm_ros_node SOURCES test_node_ros.cpp process.cpp
               LIBS ${_ros_libraries})
target_include_directories(test_vinsm_ros_node SYSTEM PRIVATE ${_ros_include_dirs})
add_dependencies(test_vinsm_ros_node vinsm_cli vinsm_node)
# The node tests measure a live node against the wall clock (the overload case bounds the
# IMU-rate ATE of a node that cannot keep up): they run alone, not next to a flight test of
# `ctest -j`.
vinsm_discovered_tests_properties(test_vinsm_ros_node RUN_SERIAL TRUE)

