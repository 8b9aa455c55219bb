# Tests of rt/motion/actuation (mirrors the source), and its benchmark.
add_executable(rt_motion_actuation_test
  hydraulic_actuator_test.cpp
  pid_test.cpp
  homing_test.cpp
  supervisor_test.cpp
  closed_loop_test.cpp
  actuation_config_test.cpp
  platform_consistency_test.cpp
  platform_envelope.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/../../../support/alloc_counter.cpp)
target_link_libraries(rt_motion_actuation_test PRIVATE drivesim_motion_actuation
  drivesim_motion_kinematics drivesim_motion_washout GTest::gtest_main)
target_include_directories(rt_motion_actuation_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../../../support)
target_compile_definitions(rt_motion_actuation_test PRIVATE DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}")
gtest_discover_tests(rt_motion_actuation_test TEST_PREFIX "motion_actuation." DISCOVERY_TIMEOUT 30)
# The six-strut step's SSE2 variant (what a CPU without AVX2 runs; rt/cpu_features.hpp) against
# the one-strut step as well.
gtest_discover_tests(rt_motion_actuation_test TEST_PREFIX "motion_actuation.no_avx2." DISCOVERY_TIMEOUT 30
                     TEST_FILTER "DerivedModel.*" PROPERTIES ENVIRONMENT "DRIVESIM_NO_AVX2=1")

# Benchmark (run: build/bin/motion_actuation_bench; figures in docs/motion/actuation.md).
add_executable(motion_actuation_bench ${PROJECT_SOURCE_DIR}/bench/motion_actuation_bench.cpp)
target_link_libraries(motion_actuation_bench PRIVATE drivesim_motion_actuation benchmark::benchmark)
set_target_properties(motion_actuation_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
