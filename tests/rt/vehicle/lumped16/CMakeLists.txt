# rt_vehicle_lumped16_test: the lumped 16-DOF model against physics (static loads, yaw gain vs
# the single-track model, braking to rest and holding) and zero heap allocation in step().
# The allocation counter replaces malloc for the whole binary. No timing assertions.
add_executable(rt_vehicle_lumped16_test
  lumped16_test.cpp
  ${PROJECT_SOURCE_DIR}/tests/support/alloc_counter.cpp)
target_link_libraries(rt_vehicle_lumped16_test PRIVATE drivesim_lumped16 drivesim_cpu GTest::gtest_main)
target_include_directories(rt_vehicle_lumped16_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
target_compile_definitions(rt_vehicle_lumped16_test PRIVATE
  DRIVESIM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(rt_vehicle_lumped16_test DISCOVERY_TIMEOUT 30)
# The same on the baseline x86-64 variants of the hot steps (what a CPU without AVX2 runs;
# rt/cpu_features.hpp).
gtest_discover_tests(rt_vehicle_lumped16_test DISCOVERY_TIMEOUT 30 TEST_PREFIX "no_avx2."
                     PROPERTIES ENVIRONMENT "DRIVESIM_NO_AVX2=1")

# Cost per step of lumped16 and of the single-track model with each integrator.
# Run: build/bin/vehicle_models_bench (figures in docs/vehicle/lumped16.md).
add_executable(vehicle_models_bench ${PROJECT_SOURCE_DIR}/bench/vehicle_models_bench.cpp)
target_link_libraries(vehicle_models_bench PRIVATE drivesim_lumped16 benchmark::benchmark)
target_compile_definitions(vehicle_models_bench PRIVATE
  DRIVESIM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
set_target_properties(vehicle_models_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY
                      ${CMAKE_BINARY_DIR}/bin)
