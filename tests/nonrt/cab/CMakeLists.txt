# Tests of nonrt/cab and nonrt/cab_emu (drivesim-cab, drivesim-cab-emu; docs/cab.md).
if(NOT TARGET drivesim_cab OR NOT TARGET drivesim_cab_emu)
  return()
endif()

add_executable(nonrt_cab_test host_test.cpp wheel_test.cpp emulator_test.cpp
               ${CMAKE_CURRENT_SOURCE_DIR}/../../support/alloc_counter.cpp)
target_link_libraries(nonrt_cab_test PRIVATE drivesim_cab drivesim_cab_emu drivesim_serial GTest::gtest_main)
target_include_directories(nonrt_cab_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../../support)
target_compile_definitions(nonrt_cab_test PRIVATE DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}")
gtest_discover_tests(nonrt_cab_test TEST_PREFIX "cab." DISCOVERY_TIMEOUT 30)

# The programs as processes with drivesim-core and drivesim record (wall-clock time, shared
# memory, pseudo-terminals: run alone, like the integration tests).
add_executable(nonrt_cab_process_test process_test.cpp)
target_include_directories(nonrt_cab_process_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
target_link_libraries(nonrt_cab_process_test PRIVATE GTest::gtest_main)
target_compile_definitions(nonrt_cab_process_test PRIVATE
  DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}"
  DRIVESIM_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
add_dependencies(nonrt_cab_process_test drivesim-cab drivesim-cab-emu drivesim-core drivesim)
gtest_discover_tests(nonrt_cab_process_test TEST_PREFIX "cab." DISCOVERY_TIMEOUT 30
                     PROPERTIES RUN_SERIAL TRUE)

# drivesim-cab-emu --source dds: the virtual driver on the bridge's VehicleState topic (a real
# drivesim-core, drivesim-bridge, drivesim-cab and drivesim record; UDP on lo).
if(TARGET drivesim_dds AND TARGET drivesim-bridge)
  add_executable(nonrt_cab_dds_test dds_process_test.cpp)
  target_include_directories(nonrt_cab_dds_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/support
                             ${PROJECT_SOURCE_DIR}/tests/shm/dds)
  target_link_libraries(nonrt_cab_dds_test PRIVATE GTest::gtest_main)
  target_compile_definitions(nonrt_cab_dds_test PRIVATE
    DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}"
    DRIVESIM_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  add_dependencies(nonrt_cab_dds_test drivesim-cab drivesim-cab-emu drivesim-core drivesim
                   drivesim-bridge)
  gtest_discover_tests(nonrt_cab_dds_test TEST_PREFIX "cab." DISCOVERY_TIMEOUT 30
                       PROPERTIES RUN_SERIAL TRUE SKIP_RETURN_CODE 77 TIMEOUT 180)
endif()
