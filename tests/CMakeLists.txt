# vinsm_add_test(<name> SOURCES ...): one GoogleTest executable, its cases registered in ctest.
# Tests find ../shared next to the source tree (VINSM_SHARED_DIR overrides at run time).
function(vinsm_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE vinsm GTest::gtest GTest::gtest_main vinsm_warnings ${ARG_LIBS})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/tests)
  target_compile_definitions(${name} PRIVATE
    VINSM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    VINSM_BINARY_DIR="${PROJECT_BINARY_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()

# vinsm_discovered_tests_properties(<target> <property> <value> ...): set_tests_properties on
# every case of <target>. The cases are known only once gtest_discover_tests has listed them, at
# ctest time, so this writes a script that ctest includes then (<target>_TESTS lists them).
function(vinsm_discovered_tests_properties target)
  set(script ${CMAKE_CURRENT_BINARY_DIR}/${target}_properties.cmake)
  string(REPLACE ";" " " properties "${ARGN}")
  file(WRITE ${script}
       "if(${target}_TESTS)\n"
       "  set_tests_properties(\${${target}_TESTS} PROPERTIES ${properties})\n"
       "endif()\n")
  set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${script})
endfunction()

vinsm_add_test(test_core SOURCES core/test_geometry.cpp core/test_diagnostics.cpp
               core/test_running_stats.cpp)
foreach(module camera config io io_ros2 imu eval sim io_rosbag backend frontend coordinator pipeline apps)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()
