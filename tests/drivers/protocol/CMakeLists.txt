# Tests of drivers/protocol: COBS, CRC, the cab protocol and its calibration, the DAQ protocol.
add_executable(drivers_protocol_test
  cobs_crc_test.cpp
  cab_test.cpp
  calibration_test.cpp
  daq_test.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/../../support/alloc_counter.cpp)
target_link_libraries(drivers_protocol_test PRIVATE drivesim_protocol GTest::gtest_main)
target_include_directories(drivers_protocol_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../../support)
target_compile_definitions(drivers_protocol_test PRIVATE DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}")
gtest_discover_tests(drivers_protocol_test TEST_PREFIX "drivers_protocol." DISCOVERY_TIMEOUT 30)
