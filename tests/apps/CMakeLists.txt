# Pieces of the vinsm CLI (apps/vinsm) tested on their own. test_solver_log logs from several
# threads at once, as the real-time driver's back end does: it carries the ctest label `tsan`.
vinsm_add_test(test_solver_log SOURCES test_solver_log.cpp ${PROJECT_SOURCE_DIR}/apps/vinsm/solver_log.cpp
               LIBS glog::glog)
target_include_directories(test_solver_log PRIVATE ${PROJECT_SOURCE_DIR}/apps/vinsm)
vinsm_discovered_tests_properties(test_solver_log LABELS tsan)
