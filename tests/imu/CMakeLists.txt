vinsm_add_test(test_imu SOURCES
  test_preintegration.cpp
  test_imu_factor.cpp
  test_imu_propagator.cpp)
