# Tests of shm/dds (the IDL topics, drivesim_dds) and nonrt/bridge (drivesim-bridge; docs/dds.md).
if(NOT TARGET drivesim_dds OR NOT TARGET drivesim_bridge)
  return()
endif()
find_package(iceoryx_posh REQUIRED)  # its ChunkSettings judges RouDi's pool sizes

# In one process: the IDL against messages.hpp, RouDi's pools, the shipped configs, the
# bridge's conversions.
add_executable(dds_idl_test idl_mirror_test.cpp)
target_link_libraries(dds_idl_test PRIVATE drivesim_bridge drivesim_dds iceoryx_posh::iceoryx_posh
                      GTest::gtest_main)
target_compile_definitions(dds_idl_test PRIVATE DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}")
gtest_discover_tests(dds_idl_test TEST_PREFIX "dds." DISCOVERY_TIMEOUT 30)

# drivesim_state_source (the peers' vehicle state over shm or DDS) in one process: UDP on lo.
add_executable(dds_state_source_test state_source_test.cpp)
target_link_libraries(dds_state_source_test PRIVATE drivesim_state_source drivesim_bridge
                      GTest::gtest_main)
target_compile_definitions(dds_state_source_test PRIVATE DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}")
gtest_discover_tests(dds_state_source_test TEST_PREFIX "dds." DISCOVERY_TIMEOUT 30
                     PROPERTIES RUN_SERIAL TRUE)

# drivesim-core, drivesim-bridge and its --echo subscribers as processes (wall-clock time,
# sockets, namespaces, iox-roudi: run alone). Skipped (77) with a message where a test cannot
# run: no iox-roudi for shared memory, no permission for network namespaces.
add_executable(dds_process_test dds_process_test.cpp)
target_include_directories(dds_process_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
target_link_libraries(dds_process_test PRIVATE drivesim_dds GTest::gtest_main)
target_compile_definitions(dds_process_test PRIVATE
  DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}"
  DRIVESIM_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
add_dependencies(dds_process_test drivesim-bridge drivesim-core)
gtest_discover_tests(dds_process_test TEST_PREFIX "dds." DISCOVERY_TIMEOUT 30
                     PROPERTIES RUN_SERIAL TRUE SKIP_RETURN_CODE 77 TIMEOUT 180)
