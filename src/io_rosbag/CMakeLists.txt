# Optional ROS 1 bag writer (RosbagWriter, on librosbag): target vinsm_rosbag (alias
# vinsm::rosbag). Added by the top-level CMakeLists.txt only when rosbag and sensor_msgs are found.
# Reading .bag files needs no ROS: it is in the core library (src/io_ros2/ros1_file.cpp). Its
# public header is ROS-free, so ROS is linked PRIVATE and its include directories are SYSTEM (ROS
# headers do not compile clean under the project's warnings).
find_package(geometry_msgs QUIET)
find_package(nav_msgs QUIET)
if(NOT geometry_msgs_FOUND OR NOT nav_msgs_FOUND)
  message(STATUS "vinsm: geometry_msgs/nav_msgs not found; vinsm_rosbag not built")
  return()
endif()

file(GLOB _rosbag_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(vinsm_rosbag STATIC ${_rosbag_sources})
add_library(vinsm::rosbag ALIAS vinsm_rosbag)
target_link_libraries(vinsm_rosbag
  PUBLIC vinsm
  PRIVATE ${rosbag_LIBRARIES} $<BUILD_INTERFACE:vinsm_warnings>)
target_include_directories(vinsm_rosbag SYSTEM PRIVATE
  ${rosbag_INCLUDE_DIRS} ${sensor_msgs_INCLUDE_DIRS} ${geometry_msgs_INCLUDE_DIRS}
  ${nav_msgs_INCLUDE_DIRS})
set_target_properties(vinsm_rosbag PROPERTIES POSITION_INDEPENDENT_CODE ON)
