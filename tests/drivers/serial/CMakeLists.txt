# Tests of drivers/serial: termios and libserialport back-ends, and the cab protocol over a pty.
add_executable(drivers_serial_test port_test.cpp pty_link_test.cpp cab_link_test.cpp)
target_link_libraries(drivers_serial_test PRIVATE drivesim_serial drivesim_protocol GTest::gtest_main
  Threads::Threads util)
target_compile_definitions(drivers_serial_test PRIVATE DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}")
gtest_discover_tests(drivers_serial_test TEST_PREFIX "drivers_serial." DISCOVERY_TIMEOUT 30)
