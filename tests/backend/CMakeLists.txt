file(GLOB _backend_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
vinsm_add_test(test_backend SOURCES ${_backend_tests})
# test_backend_components.cpp tests the estimator's internal components (src/backend/*.h).
target_include_directories(test_backend PRIVATE ${PROJECT_SOURCE_DIR}/src)
