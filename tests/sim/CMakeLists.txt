# One executable for the whole simulator module; each part adds its own test_*.cpp.
file(GLOB _sim_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
vinsm_add_test(test_sim SOURCES ${_sim_test_sources})
