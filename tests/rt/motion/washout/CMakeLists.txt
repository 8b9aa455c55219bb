# Washout, envelope limiter, filters, cueing metrics and the cueing-report command.
# Physics tests: expected values come from closed-form responses and constructed signals, never
# from the code's own output. No timing assertions.
include(GoogleTest)

set(WASHOUT_SRC ${DRIVESIM_SOURCE_DIR}/rt/motion/washout/src)

add_executable(motion_washout_test
  filters_test.cpp
  limit3_constants_test.cpp
  envelope_test.cpp
  washout_test.cpp
  washout_config_test.cpp
  cueing_metrics_test.cpp)
target_link_libraries(motion_washout_test PRIVATE drivesim_motion_washout GTest::gtest_main)
target_compile_definitions(motion_washout_test PRIVATE DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}")
gtest_discover_tests(motion_washout_test DISCOVERY_TIMEOUT 30)

# The rt path makes no heap allocation: the library's sources are compiled again with Eigen's
# run-time malloc check armed (EIGEN_RUNTIME_NO_MALLOC, assertions on: -UNDEBUG), and the whole
# binary counts malloc calls (tests/support/alloc_counter).
add_executable(motion_washout_noalloc_test
  noalloc_test.cpp
  ${DRIVESIM_SOURCE_DIR}/tests/support/alloc_counter.cpp
  ${WASHOUT_SRC}/filters.cpp
  ${WASHOUT_SRC}/envelope.cpp
  ${WASHOUT_SRC}/washout.cpp
  ${WASHOUT_SRC}/cueing_metrics.cpp)
target_include_directories(motion_washout_noalloc_test PRIVATE
  ${DRIVESIM_SOURCE_DIR}/rt/motion/washout/include ${DRIVESIM_SOURCE_DIR}/tests/support)
target_compile_definitions(motion_washout_noalloc_test PRIVATE EIGEN_RUNTIME_NO_MALLOC)
target_compile_options(motion_washout_noalloc_test PRIVATE -UNDEBUG)
target_link_libraries(motion_washout_noalloc_test PRIVATE Eigen3::Eigen GTest::gtest_main)
gtest_discover_tests(motion_washout_noalloc_test DISCOVERY_TIMEOUT 30)

# `drivesim cueing-report`, run as a function.
add_executable(motion_cueing_report_test cueing_report_cmd_test.cpp)
target_link_libraries(motion_cueing_report_test PRIVATE drivesim_motion_cli GTest::gtest_main)
target_compile_definitions(motion_cueing_report_test PRIVATE
  DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}")
gtest_discover_tests(motion_cueing_report_test DISCOVERY_TIMEOUT 30)

# Benchmark: one washout step (all channels + the envelope limiter), the limiter alone, the
# head transform and the metrics accumulator. Run: build/bin/motion_washout_bench
add_executable(motion_washout_bench ${DRIVESIM_SOURCE_DIR}/bench/motion_washout_bench.cpp)
target_link_libraries(motion_washout_bench PRIVATE drivesim_motion_washout benchmark::benchmark)
set_target_properties(motion_washout_bench PROPERTIES
  RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
