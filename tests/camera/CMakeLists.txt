vinsm_add_test(test_camera SOURCES
  test_pinhole_radtan.cpp
  test_equidistant.cpp
  test_camera_model.cpp)
