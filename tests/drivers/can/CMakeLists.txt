# Tests of drivers/can: the simulated bus (always), SocketCAN (skips without kernel CAN / vcan).
add_executable(drivers_can_test
  sim_bus_test.cpp
  socketcan_test.cpp
  open_bus_test.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/../../support/alloc_counter.cpp)
target_link_libraries(drivers_can_test PRIVATE drivesim_can drivesim_protocol GTest::gtest_main)
target_include_directories(drivers_can_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../../support)
gtest_discover_tests(drivers_can_test TEST_PREFIX "drivers_can." DISCOVERY_TIMEOUT 30)

# The same backend against a real kernel's CAN stack, in a qemu guest (this host's kernel may
# have none): a static test binary booted in a busybox initramfs on Debian's kernel package.
add_subdirectory(qemu)
