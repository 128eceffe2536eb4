# Google Benchmark micro-benchmarks, one executable per stage (bench_<module>.cpp).
file(GLOB VINSM_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)
foreach(src ${VINSM_BENCH_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE vinsm benchmark::benchmark vinsm_warnings)
  target_compile_definitions(${name} PRIVATE VINSM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  # Benchmarks share the tests' synthetic-image helpers (tests/test_images.h).
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
endforeach()
# bench_backend repeats window solves and marginalizations through the estimator's internals
# (src/backend/estimator_internals.h), as the component tests do.
target_include_directories(bench_backend PRIVATE ${PROJECT_SOURCE_DIR}/src)

# Not a Google Benchmark: peak memory of the ROS 2 reader on a large MCAP (docs/BENCHMARKS.md).
add_executable(ros2_bag_memory ros2_bag_memory.cpp)
target_link_libraries(ros2_bag_memory PRIVATE vinsm vinsm_warnings)
