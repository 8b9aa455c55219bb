# rt_vehicle_multibody14_test: the multibody 14-DOF model against physics (static loads, the
# suspension kinematics' signs and roll centres, yaw gain vs the equivalent single-track model,
# the ISO 4138 constant-radius understeer gradient against the measured car, braking and holding
# on a grade, pulling away) and zero heap allocation in step(). The allocation counter replaces
# malloc for the whole binary. No timing assertions.
include(GoogleTest)
add_executable(rt_vehicle_multibody14_test
  multibody14_test.cpp
  ${PROJECT_SOURCE_DIR}/tests/support/alloc_counter.cpp)
target_link_libraries(rt_vehicle_multibody14_test PRIVATE drivesim_multibody14 drivesim_cpu GTest::gtest_main)
target_include_directories(rt_vehicle_multibody14_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
target_compile_definitions(rt_vehicle_multibody14_test PRIVATE
  DRIVESIM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(rt_vehicle_multibody14_test DISCOVERY_TIMEOUT 30)
# The same on the baseline x86-64 variants of the hot steps (what a CPU without AVX2 runs;
# rt/cpu_features.hpp).
gtest_discover_tests(rt_vehicle_multibody14_test DISCOVERY_TIMEOUT 30 TEST_PREFIX "no_avx2."
                     PROPERTIES ENVIRONMENT "DRIVESIM_NO_AVX2=1")

# Cost per 1 ms step, per integrator. Run: build/bin/vehicle_multibody14_bench
add_executable(vehicle_multibody14_bench ${PROJECT_SOURCE_DIR}/bench/vehicle_multibody14_bench.cpp)
target_link_libraries(vehicle_multibody14_bench PRIVATE drivesim_multibody14 benchmark::benchmark)
target_compile_definitions(vehicle_multibody14_bench PRIVATE
  DRIVESIM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
set_target_properties(vehicle_multibody14_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY
                      ${CMAKE_BINARY_DIR}/bin)
