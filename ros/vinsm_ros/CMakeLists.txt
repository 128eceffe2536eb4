# vinsm_ros: the ROS 1 node (docs/ROS.md). Two ways to build it:
#  - from vinsm's top-level CMakeLists.txt (targets vinsm, vinsm_rosbag and vinsm_warnings
#    exist; also builds the tests), the usual way: cmake -S . -B build && cmake --build build
#  - as a catkin package in a workspace, against an installed vinsm (find_package(vinsm)).
# ROS headers do not compile clean under the project's warnings: they are SYSTEM includes and
# ROS is linked PRIVATE; only this package includes ROS headers, never the core library.
if(NOT TARGET vinsm)
  cmake_minimum_required(VERSION 3.16)
  project(vinsm_ros LANGUAGES CXX)
  set(CMAKE_CXX_STANDARD 17)
  set(CMAKE_CXX_STANDARD_REQUIRED ON)
  find_package(catkin REQUIRED COMPONENTS roscpp sensor_msgs nav_msgs geometry_msgs tf2_ros)
  catkin_package()
  find_package(vinsm REQUIRED)
  set(_ros_include_dirs ${catkin_INCLUDE_DIRS})
  set(_ros_libraries ${catkin_LIBRARIES})
  set(_vinsm_libs vinsm::vinsm)
  set(_in_tree OFF)
else()
  foreach(pkg roscpp tf2_ros geometry_msgs nav_msgs sensor_msgs)
    find_package(${pkg} QUIET)
    if(NOT ${pkg}_FOUND)
      message(STATUS "vinsm: ROS 1 package ${pkg} not found; vinsm_node and its tests not built")
      return()
    endif()
  endforeach()
  set(_ros_include_dirs ${roscpp_INCLUDE_DIRS} ${tf2_ros_INCLUDE_DIRS} ${sensor_msgs_INCLUDE_DIRS}
      ${nav_msgs_INCLUDE_DIRS} ${geometry_msgs_INCLUDE_DIRS})
  set(_ros_libraries ${roscpp_LIBRARIES} ${tf2_ros_LIBRARIES})
  set(_vinsm_libs vinsm $<BUILD_INTERFACE:vinsm_warnings>)
  set(_in_tree ON)
endif()

# The ROS-free input stage (reorder buffer, stereo / depth pairing), unit-tested without ROS.
add_library(vinsm_live_input STATIC src/live_input.cpp)
target_include_directories(vinsm_live_input PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(vinsm_live_input PUBLIC ${_vinsm_libs})

add_executable(vinsm_node src/main.cpp src/vinsm_node.cpp)
target_link_libraries(vinsm_node PRIVATE vinsm_live_input ${_vinsm_libs} ${_ros_libraries})
target_include_directories(vinsm_node SYSTEM PRIVATE ${_ros_include_dirs})

if(NOT _in_tree)
  install(TARGETS vinsm_node RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
  install(DIRECTORY launch rviz DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
  return()
endif()

# In-tree: the build directory doubles as a catkin devel space, so that roslaunch finds the node
# (<prefix>/lib/vinsm_ros/vinsm_node in a prefix holding a .catkin marker that names the source
# space): CMAKE_PREFIX_PATH=build:$CMAKE_PREFIX_PATH ROS_PACKAGE_PATH=$PWD/ros roslaunch ...
set_target_properties(vinsm_node PROPERTIES
  RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib/vinsm_ros)
file(WRITE ${CMAKE_BINARY_DIR}/.catkin ${PROJECT_SOURCE_DIR}/ros)

if(VINSM_BUILD_TESTS)
  add_subdirectory(test)
endif()
