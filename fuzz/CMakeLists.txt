# libFuzzer targets for the input parsers (docs/RELIABILITY.md). Configured by the top-level
# CMakeLists.txt only with -DVINSM_FUZZ=ON, and only with clang (libFuzzer is part of clang).
#
# The targets link a small library built from the parser sources only (core, camera, config and
# the io readers), instrumented for coverage, ASan and UBSan; the rest of vinsm is not needed and
# is not built, so a fuzz build takes a minute instead of a full library build.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "VINSM_FUZZ=ON needs clang (libFuzzer), e.g. -DCMAKE_CXX_COMPILER=clang++; "
                      "the compiler is ${CMAKE_CXX_COMPILER_ID}")
endif()

set(_fuzz_sanitizers address,undefined,float-cast-overflow)
file(GLOB _fuzz_lib_sources CONFIGURE_DEPENDS
  ${PROJECT_SOURCE_DIR}/src/core/*.cpp
  ${PROJECT_SOURCE_DIR}/src/camera/*.cpp
  ${PROJECT_SOURCE_DIR}/src/config/*.cpp)
list(APPEND _fuzz_lib_sources
  ${PROJECT_SOURCE_DIR}/src/io/csv.cpp
  ${PROJECT_SOURCE_DIR}/src/io/asl_csv.cpp
  ${PROJECT_SOURCE_DIR}/src/io/trajectory.cpp
  ${PROJECT_SOURCE_DIR}/src/io/image_decode.cpp
  ${PROJECT_SOURCE_DIR}/src/io/measurement_source.cpp
  ${PROJECT_SOURCE_DIR}/src/io/stamp_match.cpp)
# The bag readers (ROS 2 and ROS 1: fuzz_mcap, fuzz_ros2_sqlite, fuzz_rosbag) and the ROS 2 writer
# (only because they share a module; it is not fuzzed). No ROS is needed.
file(GLOB _fuzz_ros2_sources CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/io_ros2/*.cpp)
list(APPEND _fuzz_lib_sources ${_fuzz_ros2_sources})
find_package(SQLite3 REQUIRED)
find_library(VINSM_ZSTD_LIBRARY zstd REQUIRED)
find_library(VINSM_LZ4_LIBRARY lz4 REQUIRED)
find_library(VINSM_BZ2_LIBRARY bz2 REQUIRED)

add_library(vinsm_fuzz_parsers STATIC ${_fuzz_lib_sources})
target_include_directories(vinsm_fuzz_parsers PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_include_directories(vinsm_fuzz_parsers SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_link_libraries(vinsm_fuzz_parsers
  PUBLIC Eigen3::Eigen ${OpenCV_LIBS} yaml-cpp fmt::fmt ${SQLite3_LIBRARIES} ${VINSM_ZSTD_LIBRARY}
         ${VINSM_LZ4_LIBRARY} ${VINSM_BZ2_LIBRARY}
  PRIVATE vinsm_warnings)
# fuzzer-no-link: coverage instrumentation without libFuzzer's main (that comes with each target).
# No recovery: a UB report must fail the run like a crash.
target_compile_options(vinsm_fuzz_parsers PUBLIC
  -fsanitize=fuzzer-no-link,${_fuzz_sanitizers} -fno-sanitize-recover=all -fno-omit-frame-pointer
  -g)
target_link_options(vinsm_fuzz_parsers PUBLIC -fsanitize=${_fuzz_sanitizers})

# vinsm_add_fuzzer(<name>): fuzz/<name>.cpp defines LLVMFuzzerTestOneInput; its seed corpus is
# fuzz/corpus/<name>/.
function(vinsm_add_fuzzer name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE vinsm_fuzz_parsers vinsm_warnings)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  set_property(GLOBAL APPEND PROPERTY VINSM_FUZZERS ${name})
endfunction()

vinsm_add_fuzzer(fuzz_rig_yaml)
vinsm_add_fuzzer(fuzz_estimator_yaml)
vinsm_add_fuzzer(fuzz_asl_csv)
vinsm_add_fuzzer(fuzz_trajectory)
vinsm_add_fuzzer(fuzz_image_decode)
vinsm_add_fuzzer(fuzz_mcap)
vinsm_add_fuzzer(fuzz_ros2_sqlite)
vinsm_add_fuzzer(fuzz_rosbag)

get_property(_fuzzers GLOBAL PROPERTY VINSM_FUZZERS)
add_custom_target(vinsm_fuzzers DEPENDS ${_fuzzers})
