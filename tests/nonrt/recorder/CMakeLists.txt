# Tests of nonrt/recorder (docs/recording.md).
if(NOT TARGET drivesim_mcap)
  return()
endif()

# The MCAP writer/reader, the telemetry encoding, export, a batch run recorded.
add_executable(nonrt_recorder_test mcap_test.cpp telemetry_test.cpp)
target_link_libraries(nonrt_recorder_test PRIVATE drivesim_mcap drivesim_batch drivesim_config
                      drivesim_version GTest::gtest_main)
target_compile_definitions(nonrt_recorder_test PRIVATE DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}")
gtest_discover_tests(nonrt_recorder_test TEST_PREFIX "recorder." DISCOVERY_TIMEOUT 30)

# drivesim-recorder beside a live core (wall-clock time, shared memory: run alone). The
# recordings are kept for the independent reader below.
set(RECORDER_KEEP_DIR ${CMAKE_CURRENT_BINARY_DIR}/recordings)
add_executable(nonrt_recorder_process_test recorder_process_test.cpp)
target_include_directories(nonrt_recorder_process_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
target_link_libraries(nonrt_recorder_process_test PRIVATE drivesim_mcap drivesim_latency
                      drivesim_nonrt_common GTest::gtest_main)
target_compile_definitions(nonrt_recorder_process_test PRIVATE
  DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}"
  DRIVESIM_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}"
  RECORDINGS_DIR="${RECORDER_KEEP_DIR}")
add_dependencies(nonrt_recorder_process_test drivesim-core drivesim-recorder drivesim)
gtest_discover_tests(nonrt_recorder_process_test TEST_PREFIX "recorder." DISCOVERY_TIMEOUT 30
                     PROPERTIES RUN_SERIAL TRUE FIXTURES_SETUP recorder_recordings TIMEOUT 120)

# The same recordings read by @mcap/core (npm ci into the build tree; 77 without the registry).
add_test(NAME recorder.independent_reader_mcap_core
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/independent_reader_test.sh
          ${CMAKE_CURRENT_SOURCE_DIR}/js ${CMAKE_CURRENT_BINARY_DIR}/js ${RECORDER_KEEP_DIR})
set_tests_properties(recorder.independent_reader_mcap_core PROPERTIES
  SKIP_RETURN_CODE 77 FIXTURES_REQUIRED recorder_recordings TIMEOUT 600)
