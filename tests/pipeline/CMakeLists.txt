vinsm_add_test(test_pipeline SOURCES test_wall_inspection.cpp test_parallel_frontend.cpp
               test_vio_end_to_end.cpp test_run_cli.cpp)
add_dependencies(test_pipeline vinsm_cli)
