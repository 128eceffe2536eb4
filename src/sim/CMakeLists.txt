# Every .cpp of this module belongs to the vinsm library.
file(GLOB _module_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
target_sources(vinsm PRIVATE ${_module_sources})

# Built-in simulator scenarios (config/scenarios/*.yaml) are compiled into the library, so
# `vinsm sim --scenario NAME` works from the build tree and after install. Generated at configure
# time; editing or adding a preset re-runs CMake.
file(GLOB _sim_presets CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/config/scenarios/*.yaml)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${_sim_presets}
             ${CMAKE_CURRENT_SOURCE_DIR}/embed_presets.cmake)
set(VINSM_PRESETS_DIR ${PROJECT_SOURCE_DIR}/config/scenarios)
set(VINSM_PRESETS_OUT ${CMAKE_CURRENT_BINARY_DIR}/sim_presets.cpp)
set(VINSM_PRESETS_HEADER ${CMAKE_CURRENT_SOURCE_DIR}/sim_presets.h)
include(${CMAKE_CURRENT_SOURCE_DIR}/embed_presets.cmake)
target_sources(vinsm PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/sim_presets.cpp)
