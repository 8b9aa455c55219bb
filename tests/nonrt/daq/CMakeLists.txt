# Tests of nonrt/daq and nonrt/rig_sim (drivesim-daq, drivesim-rig-sim; docs/daq.md).
if(NOT TARGET drivesim_daq_bridge OR NOT TARGET drivesim_rig_sim)
  return()
endif()

# The conversions and the simulated DAQ, in one process (the allocation counter replaces malloc).
add_executable(nonrt_daq_test conversion_test.cpp takeover_test.cpp
               ${CMAKE_CURRENT_SOURCE_DIR}/../../support/alloc_counter.cpp)
target_link_libraries(nonrt_daq_test PRIVATE drivesim_daq_bridge drivesim_rig_sim drivesim_can
                      GTest::gtest_main)
target_include_directories(nonrt_daq_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../../support)
target_compile_definitions(nonrt_daq_test PRIVATE DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}")
gtest_discover_tests(nonrt_daq_test TEST_PREFIX "daq." DISCOVERY_TIMEOUT 30)

# The programs as processes with drivesim-core (live), drivesim-driver and drivesim record
# (wall-clock time, shared memory, sockets: run alone, like the integration tests).
add_executable(nonrt_daq_inject inject.cpp)  # malformed traffic for the bridge's socket
target_link_libraries(nonrt_daq_inject PRIVATE drivesim_can drivesim_protocol)
add_executable(nonrt_daq_process_test process_test.cpp)
target_include_directories(nonrt_daq_process_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
target_link_libraries(nonrt_daq_process_test PRIVATE drivesim_nonrt_common GTest::gtest_main)
target_compile_definitions(nonrt_daq_process_test PRIVATE
  DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}"
  DRIVESIM_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}"
  DRIVESIM_TEST_OUTPUT_DIR="${CMAKE_BINARY_DIR}/test-output")
add_dependencies(nonrt_daq_process_test drivesim-daq drivesim-rig-sim drivesim-core
                 drivesim-driver drivesim nonrt_daq_inject)
gtest_discover_tests(nonrt_daq_process_test TEST_PREFIX "daq." DISCOVERY_TIMEOUT 30
                     PROPERTIES RUN_SERIAL TRUE)
