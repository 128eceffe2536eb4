cmake_minimum_required(VERSION 3.16)
project(vinsm VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(VINSM_WERROR "Treat warnings as errors" OFF)
option(VINSM_BUILD_TESTS "Build unit tests" ON)
option(VINSM_BUILD_BENCHMARKS "Build Google Benchmark micro-benchmarks" ON)
option(VINSM_WITH_ROS "Build the ROS 1 bag writer and node when ROS is found" ON)
set(VINSM_SANITIZE "" CACHE STRING "Sanitizers: '', 'address,undefined' or 'thread'")
option(VINSM_FUZZ "Build the libFuzzer targets in fuzz/ (clang only)" OFF)

include(GNUInstallDirs)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Ceres 2.1 REQUIRED)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs video calib3d features2d)
find_package(yaml-cpp REQUIRED)
find_package(fmt REQUIRED)
# The compiled spdlog (Debian's libspdlog.so): its header-only form costs ~5 CPU-s per logging
# translation unit in every build (docs/RELIABILITY.md, "CI time").
find_package(spdlog REQUIRED)
find_package(Threads REQUIRED)

# Warnings apply to project targets only (not to third-party headers, included as SYSTEM).
add_library(vinsm_warnings INTERFACE)
target_compile_options(vinsm_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow
                       -Wnon-virtual-dtor -Wcast-align -Woverloaded-virtual)
if(VINSM_WERROR)
  target_compile_options(vinsm_warnings INTERFACE -Werror)
endif()
if(VINSM_SANITIZE)
  add_compile_options(-fsanitize=${VINSM_SANITIZE} -fno-omit-frame-pointer)
  add_link_options(-fsanitize=${VINSM_SANITIZE})
endif()

# ---- core library -------------------------------------------------------------------------------
add_library(vinsm STATIC)
add_library(vinsm::vinsm ALIAS vinsm)
target_include_directories(vinsm PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(vinsm
  PUBLIC Eigen3::Eigen ${OpenCV_LIBS} Ceres::ceres yaml-cpp fmt::fmt Threads::Threads
  PRIVATE spdlog::spdlog $<BUILD_INTERFACE:vinsm_warnings>)
target_include_directories(vinsm SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
set_target_properties(vinsm PROPERTIES POSITION_INDEPENDENT_CODE ON)

# Each pipeline stage adds its own sources (src/<module>/CMakeLists.txt).
foreach(module core camera config io io_ros2 imu eval sim frontend coordinator pipeline backend)
  add_subdirectory(src/${module})
endforeach()

# ---- optional ROS 1 bag writer (the core, which reads .bag files, never includes a ROS header) -
set(VINSM_HAVE_ROSBAG OFF)
if(VINSM_WITH_ROS)
  # Debian's ROS CMake helpers run Python scripts that need Debian's python3 (with its modules),
  # not whatever python3 comes first on PATH.
  if(NOT PYTHON_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(PYTHON_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Python for ROS CMake helpers")
  endif()
  if(NOT Python3_EXECUTABLE AND PYTHON_EXECUTABLE)
    set(Python3_EXECUTABLE ${PYTHON_EXECUTABLE} CACHE FILEPATH "Python for ROS CMake helpers")
  endif()
  find_package(rosbag QUIET)
  find_package(sensor_msgs QUIET)
  if(rosbag_FOUND AND sensor_msgs_FOUND)
    set(VINSM_HAVE_ROSBAG ON)
    add_subdirectory(src/io_rosbag)
  else()
    message(STATUS "vinsm: ROS 1 rosbag/sensor_msgs not found; bag writer not built")
  endif()
endif()

# ---- CLI ----------------------------------------------------------------------------------------
add_subdirectory(apps/vinsm)

# ---- tests and benchmarks -----------------------------------------------------------------------
if(VINSM_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  add_subdirectory(tests)
endif()
if(VINSM_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
if(VINSM_FUZZ)
  add_subdirectory(fuzz)
endif()

# ---- optional ROS 1 node (ros/vinsm_ros; after tests: it registers its own) --------------------
if(VINSM_HAVE_ROSBAG)
  add_subdirectory(ros)
endif()

# ---- install + find_package(vinsm) --------------------------------------------------------------
include(CMakePackageConfigHelpers)
install(TARGETS vinsm EXPORT vinsmTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/vinsm DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT vinsmTargets NAMESPACE vinsm:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/vinsm)
configure_package_config_file(cmake/vinsmConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/vinsmConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/vinsm)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/vinsmConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/vinsmConfig.cmake
  ${CMAKE_CURRENT_BINARY_DIR}/vinsmConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/vinsm)
