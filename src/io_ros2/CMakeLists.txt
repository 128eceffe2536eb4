# Bag reading (rosbag2 SQLite3 and MCAP with CDR; ROS 1 .bag) and ROS 2 bag writing: part of the
# core library, built with SQLite3, zstd, lz4 and bzip2 only (no ROS headers). Linked by path, so the installed
# vinsmTargets.cmake needs no extra find_dependency.
find_package(SQLite3 REQUIRED)
find_path(VINSM_ZSTD_INCLUDE zstd.h REQUIRED)
find_library(VINSM_ZSTD_LIBRARY zstd REQUIRED)
find_path(VINSM_LZ4_INCLUDE lz4frame.h REQUIRED)
find_library(VINSM_LZ4_LIBRARY lz4 REQUIRED)
find_path(VINSM_BZ2_INCLUDE bzlib.h REQUIRED)
find_library(VINSM_BZ2_LIBRARY bz2 REQUIRED)
file(GLOB _module_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
target_sources(vinsm PRIVATE ${_module_sources})
target_include_directories(vinsm SYSTEM PRIVATE ${SQLite3_INCLUDE_DIRS} ${VINSM_ZSTD_INCLUDE}
                           ${VINSM_LZ4_INCLUDE} ${VINSM_BZ2_INCLUDE})
target_link_libraries(vinsm PRIVATE ${SQLite3_LIBRARIES} ${VINSM_ZSTD_LIBRARY} ${VINSM_LZ4_LIBRARY}
                      ${VINSM_BZ2_LIBRARY})
