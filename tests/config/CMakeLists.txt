vinsm_add_test(test_config SOURCES
  test_rig_config.cpp
  test_estimator_config.cpp
  test_importers.cpp
  test_config_errors.cpp
  test_info_cli.cpp)
# test_info_cli runs the built `vinsm` binary.
add_dependencies(test_config vinsm_cli)
