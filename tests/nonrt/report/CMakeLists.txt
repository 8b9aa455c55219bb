# drivesim summary (nonrt/report): the page from a real `drivesim offline` run, from a recording,
# and from a synthetic folder with a DAQ homing trace; figures against the CSV, sections, size,
# well-formedness (xmllint when installed), bad input.
add_executable(nonrt_report_test summary_test.cpp)
target_link_libraries(nonrt_report_test PRIVATE drivesim_report drivesim_latency drivesim_nonrt_common
                      GTest::gtest_main)
target_compile_definitions(nonrt_report_test PRIVATE
  DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}"
  DRIVESIM_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}"
  DRIVESIM_TEST_OUTPUT_DIR="${CMAKE_BINARY_DIR}/test-output/report")
add_dependencies(nonrt_report_test drivesim)
gtest_discover_tests(nonrt_report_test DISCOVERY_TIMEOUT 30 PROPERTIES SKIP_RETURN_CODE 77)

# The command line alone (exit codes, messages): summary_main as a program.
add_executable(nonrt_report_summary_cli summary_cli.cpp)
target_link_libraries(nonrt_report_summary_cli PRIVATE drivesim_report)
add_dependencies(nonrt_report_test nonrt_report_summary_cli)
