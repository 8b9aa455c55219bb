# SocketCAN in a qemu guest (docs/can-testing.md). The guest binary is linked -static, so it
# compiles the backend's own sources instead of linking drivesim_can (whose config reader pulls
# in shared libraries); it runs socketcan_test.cpp's cases and the kernel-only ones, among them
# the servo-DAQ protocol (drivers/protocol/src/daq.cpp) between two filtered ends.
add_executable(drivers_can_guest_test
  ../socketcan_test.cpp
  socketcan_kernel_test.cpp
  ${PROJECT_SOURCE_DIR}/drivers/can/src/socketcan.cpp
  ${PROJECT_SOURCE_DIR}/drivers/can/src/bus.cpp
  ${PROJECT_SOURCE_DIR}/drivers/protocol/src/daq.cpp)
target_link_libraries(drivers_can_guest_test PRIVATE drivesim_can_frame GTest::gtest_main)
target_include_directories(drivers_can_guest_test PRIVATE ${PROJECT_SOURCE_DIR}/drivers/can/include
                           ${PROJECT_SOURCE_DIR}/drivers/protocol/include)
target_link_options(drivers_can_guest_test PRIVATE -static)

# Not discovered on the host (its cases would only skip there): one ctest test boots the guest,
# downloading qemu, busybox-static and the kernel package with apt where missing.
add_test(NAME drivers_can.socketcan_qemu
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_guest_test.sh
          --binary $<TARGET_FILE:drivers_can_guest_test>
          --cache ${CMAKE_BINARY_DIR}/qemu-can-cache
          --work ${CMAKE_CURRENT_BINARY_DIR}/guest)
set_tests_properties(drivers_can.socketcan_qemu PROPERTIES
  SKIP_RETURN_CODE 77 TIMEOUT 900 LABELS qemu)
