vinsm_add_test(test_eval SOURCES
  test_trajectory_io.cpp
  test_json_writer.cpp
  test_association.cpp
  test_alignment.cpp
  test_metrics.cpp
  test_start_times.cpp
  test_evaluate_real.cpp)
