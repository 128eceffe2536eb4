# Image decoding is ROS-free and lives in the core library: tested with or without ROS.
vinsm_add_test(test_image_decode SOURCES test_image_decode.cpp)

if(TARGET vinsm_rosbag)
  # The bag tests also write and inspect bags with the ROS API directly (corrupt messages,
  # independent checks of what RosbagWriter wrote).
  find_package(geometry_msgs QUIET)
  find_package(nav_msgs QUIET)
  vinsm_add_test(test_io_rosbag SOURCES test_rosbag.cpp LIBS vinsm_rosbag ${rosbag_LIBRARIES})
  target_include_directories(test_io_rosbag SYSTEM PRIVATE
    ${rosbag_INCLUDE_DIRS} ${sensor_msgs_INCLUDE_DIRS} ${geometry_msgs_INCLUDE_DIRS}
    ${nav_msgs_INCLUDE_DIRS})
endif()
