# SocketCAN in a qemu guest (docs/can-testing.md). The guest binary is linked -static, so it
# compiles the backend's own sources instead of linking drivesim_can (whose config reader pulls
# in shared libraries); it runs socketcan_test.cpp's cases and the kernel-only ones, among them
# the servo-DAQ protocol (drivers/protocol/src/daq.cpp) between two filtered ends.
include(CheckCXXSourceCompiles)
set(CMAKE_REQUIRED_LINK_OPTIONS -static)
check_cxx_source_compiles("#include <string>\nint main() { return std::string(\"x\").size() == 1 ? 0 : 1; }"
                          DRIVESIM_STATIC_CXX_LINKS)
unset(CMAKE_REQUIRED_LINK_OPTIONS)

if(NOT DRIVESIM_STATIC_CXX_LINKS)
  # Sanitizer flags or no static libc/libstdc++ (libc6-dev, libstdc++-12-dev): say so in ctest.
  add_test(NAME drivers_can.socketcan_qemu
    COMMAND sh -c "echo 'SKIP: this toolchain cannot link -static (sanitizer flags, or no static libc/libstdc++), so no guest test binary'; exit 77")
  set_tests_properties(drivers_can.socketcan_qemu PROPERTIES SKIP_RETURN_CODE 77 LABELS qemu)
  return()
endif()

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
# downloading qemu, busybox-static and the kernel package with apt where missing. The cache sits
# in the build tree: reruns reuse the downloads, a fresh build tree fetches them again.
add_test(NAME drivers_can.socketcan_qemu
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_guest_test.sh
          --binary $<TARGET_FILE:drivers_can_guest_test>
          --cache ${CMAKE_BINARY_DIR}/qemu-can-cache
          --work ${CMAKE_CURRENT_BINARY_DIR}/guest)
set_tests_properties(drivers_can.socketcan_qemu PROPERTIES
  SKIP_RETURN_CODE 77 TIMEOUT 900 LABELS qemu)
