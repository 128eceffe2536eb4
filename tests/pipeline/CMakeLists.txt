vinsm_add_test(test_pipeline SOURCES test_wall_inspection.cpp test_vio_end_to_end.cpp
               test_imu_rate_output.cpp
               test_run_cli.cpp test_tracks_run.cpp test_bounded_stats.cpp test_rest_move.cpp)
add_dependencies(test_pipeline vinsm_cli)

# The concurrent pipeline, in its own (small) executable with the ctest label `tsan`, so a
# -DVINSM_SANITIZE=thread build can build and run just these: `ctest -L tsan`. The label is
# set at ctest time, once gtest_discover_tests has listed the cases.
vinsm_add_test(test_pipeline_threads SOURCES test_parallel_frontend.cpp test_realtime.cpp)
vinsm_discovered_tests_properties(test_pipeline_threads LABELS tsan)

# Fault injection through the simulator and the measurement-stream wrapper (issue 9).
vinsm_add_test(test_fault_injection SOURCES test_fault_injection.cpp)
