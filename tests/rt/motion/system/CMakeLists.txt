# Tests of rt/motion/system: the whole chain on the simulated rig.
add_executable(rt_motion_system_test
  motion_chain_test.cpp
  pid_coefficients_test.cpp
  fk_confirm_test.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/../../../support/alloc_counter.cpp)
target_link_libraries(rt_motion_system_test PRIVATE drivesim_motion_system GTest::gtest_main)
target_include_directories(rt_motion_system_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../../../support)
target_compile_definitions(rt_motion_system_test PRIVATE DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}")
gtest_discover_tests(rt_motion_system_test TEST_PREFIX "motion_system." DISCOVERY_TIMEOUT 30)

# Benchmark of one chain tick and one plant tick (run: build/bin/motion_chain_bench).
add_executable(motion_chain_bench ${PROJECT_SOURCE_DIR}/bench/motion_chain_bench.cpp)
target_link_libraries(motion_chain_bench PRIVATE drivesim_motion_system benchmark::benchmark)
target_compile_definitions(motion_chain_bench PRIVATE DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}")
set_target_properties(motion_chain_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
