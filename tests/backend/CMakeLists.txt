file(GLOB _backend_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
vinsm_add_test(test_backend SOURCES ${_backend_tests})
