# ROS 2 bag reading and writing (rosbag2 SQLite3 and MCAP, CDR): part of the core library, built
# with SQLite3, zstd and lz4 only (no ROS 2 headers). Linked by path, so the installed
# vinsmTargets.cmake needs no extra find_dependency.
find_package(SQLite3 REQUIRED)
find_path(VINSM_ZSTD_INCLUDE zstd.h REQUIRED)
find_library(VINSM_ZSTD_LIBRARY zstd REQUIRED)
find_path(VINSM_LZ4_INCLUDE lz4frame.h REQUIRED)
find_library(VINSM_LZ4_LIBRARY lz4 REQUIRED)
file(GLOB _module_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
target_sources(vinsm PRIVATE ${_module_sources})
target_include_directories(vinsm SYSTEM PRIVATE ${SQLite3_INCLUDE_DIRS} ${VINSM_ZSTD_INCLUDE}
                           ${VINSM_LZ4_INCLUDE})
target_link_libraries(vinsm PRIVATE ${SQLite3_LIBRARIES} ${VINSM_ZSTD_LIBRARY} ${VINSM_LZ4_LIBRARY})
