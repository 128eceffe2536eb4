# Every .cpp here belongs to test_io (ASL reader / writer, CSV helper, trajectory files).
file(GLOB _io_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
vinsm_add_test(test_io SOURCES ${_io_test_sources})
