find_package(CLI11 REQUIRED)
file(GLOB _cmd_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cmd_*.cpp)
add_executable(vinsm_cli main.cpp solver_log.cpp bag_input.cpp ${_cmd_sources})
set_target_properties(vinsm_cli PROPERTIES OUTPUT_NAME vinsm)
# glog: Ceres logs through it (found by find_package(Ceres)); solver_log.cpp captures it.
target_link_libraries(vinsm_cli PRIVATE vinsm CLI11::CLI11 glog::glog spdlog::spdlog vinsm_warnings)
if(TARGET vinsm_rosbag)
  target_link_libraries(vinsm_cli PRIVATE vinsm_rosbag)
  target_compile_definitions(vinsm_cli PRIVATE VINSM_HAVE_ROSBAG)
endif()
install(TARGETS vinsm_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(PROGRAMS ${PROJECT_SOURCE_DIR}/scripts/plot_trajectory.py
        DESTINATION ${CMAKE_INSTALL_DATADIR}/vinsm)
