# Tests of nonrt/visual (mirrors the source), and its benchmark.
pkg_check_modules(PNG REQUIRED IMPORTED_TARGET libpng)

add_executable(nonrt_visual_test
  pose_test.cpp
  camera_test.cpp
  histogram_test.cpp
  database_test.cpp
  scene_test.cpp
  telemetry_test.cpp
  renderer_test.cpp
  live_test.cpp
  visual_test_support.cpp)
target_link_libraries(nonrt_visual_test PRIVATE drivesim_visual GTest::gtest_main)
target_compile_definitions(nonrt_visual_test PRIVATE DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}")
gtest_discover_tests(nonrt_visual_test TEST_PREFIX "visual." DISCOVERY_TIMEOUT 60)

# The program as a process (offline on a small CSV and on drivesim offline's output, usage errors).
add_executable(nonrt_visual_app_test app_test.cpp)
target_link_libraries(nonrt_visual_app_test PRIVATE drivesim_visual GTest::gtest_main)
target_compile_definitions(nonrt_visual_app_test PRIVATE
  DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}"
  DRIVESIM_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
add_dependencies(nonrt_visual_app_test drivesim-visual drivesim)
gtest_discover_tests(nonrt_visual_app_test TEST_PREFIX "visual." DISCOVERY_TIMEOUT 30)

# Benchmark (run: build/bin/visual_bench; figures in docs/visual.md).
add_executable(visual_bench visual_bench.cpp visual_test_support.cpp)
target_link_libraries(visual_bench PRIVATE drivesim_visual benchmark::benchmark GTest::gtest)
target_compile_definitions(visual_bench PRIVATE DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}")
set_target_properties(visual_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

# Live mode against a real drivesim-core and drivesim-driver (shared memory, wall-clock time:
# run alone, like the integration tests).
add_executable(nonrt_visual_live_test live_process_test.cpp)
target_include_directories(nonrt_visual_live_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
target_link_libraries(nonrt_visual_live_test PRIVATE GTest::gtest_main)
target_compile_definitions(nonrt_visual_live_test PRIVATE
  DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}"
  DRIVESIM_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
add_dependencies(nonrt_visual_live_test drivesim-visual drivesim-core drivesim-driver)
gtest_discover_tests(nonrt_visual_live_test TEST_PREFIX "visual." DISCOVERY_TIMEOUT 30
                     PROPERTIES RUN_SERIAL TRUE)

# The on-screen output (--display x11) under an Xvfb of each test's own (skipped without Xvfb).
pkg_check_modules(X11 REQUIRED IMPORTED_TARGET x11)
add_executable(nonrt_visual_x11_test x11_test.cpp visual_test_support.cpp)
target_link_libraries(nonrt_visual_x11_test PRIVATE drivesim_visual PkgConfig::X11 GTest::gtest_main)
target_compile_definitions(nonrt_visual_x11_test PRIVATE
  DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}"
  DRIVESIM_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
add_dependencies(nonrt_visual_x11_test drivesim-visual drivesim)
gtest_discover_tests(nonrt_visual_x11_test TEST_PREFIX "visual." DISCOVERY_TIMEOUT 30)

# Live mode over DDS (--source dds): a real drivesim-core, drivesim-driver and drivesim-bridge,
# the renderer subscribing on lo and from a second network namespace across a veth pair (skipped,
# 77, where namespaces cannot be made), over UDP (loopback-noshm.xml) and through shared memory
# (loopback.xml; skipped, 77, without iox-roudi).
if(TARGET drivesim_dds AND TARGET drivesim-bridge)
  add_executable(nonrt_visual_dds_test dds_process_test.cpp)
  target_include_directories(nonrt_visual_dds_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/support
                             ${PROJECT_SOURCE_DIR}/tests/shm/dds)
  target_link_libraries(nonrt_visual_dds_test PRIVATE drivesim_dds GTest::gtest_main)
  target_compile_definitions(nonrt_visual_dds_test PRIVATE
    DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}"
    DRIVESIM_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  add_dependencies(nonrt_visual_dds_test drivesim-visual drivesim-core drivesim-driver
                   drivesim-bridge)
  gtest_discover_tests(nonrt_visual_dds_test TEST_PREFIX "visual." DISCOVERY_TIMEOUT 30
                       PROPERTIES RUN_SERIAL TRUE SKIP_RETURN_CODE 77 TIMEOUT 180)
endif()
