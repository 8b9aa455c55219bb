# rt_vehicle_wheel_test: the Magic Formula against its own equations and physics (pure-slip
# peaks and stiffnesses, symmetry, load sensitivity, combined slip), the tyre file reader, and a
# quarter-car rig (pull-away, braking to rest, holding and rolling back on a grade). The
# allocation counter replaces malloc for the whole binary. No timing assertions.
include(GoogleTest)
add_executable(rt_vehicle_wheel_test
  tire_test.cpp
  tire_config_test.cpp
  wheel_test.cpp
  quarter_car_test.cpp
  ${DRIVESIM_SOURCE_DIR}/tests/support/alloc_counter.cpp)
target_link_libraries(rt_vehicle_wheel_test PRIVATE drivesim_wheel GTest::gtest_main)
# The tyre tests also check the internal kernel (rt/vehicle/wheel/src/mf_kernel.hpp).
target_include_directories(rt_vehicle_wheel_test PRIVATE ${DRIVESIM_SOURCE_DIR}/tests/support
                           ${DRIVESIM_SOURCE_DIR}/rt/vehicle/wheel/src)
target_compile_definitions(rt_vehicle_wheel_test PRIVATE
  DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}")
gtest_discover_tests(rt_vehicle_wheel_test DISCOVERY_TIMEOUT 30)
# The same tests on the tyre's SSE2 pair path (what a CPU without AVX2 runs; atan_pair.hpp).
gtest_discover_tests(rt_vehicle_wheel_test DISCOVERY_TIMEOUT 30 TEST_PREFIX "no_avx2."
                     PROPERTIES ENVIRONMENT "DRIVESIM_NO_AVX2=1")

# Cost per step of the tyre and of the wheel corner. Run: build/bin/vehicle_wheel_bench
add_executable(vehicle_wheel_bench ${PROJECT_SOURCE_DIR}/bench/vehicle_wheel_bench.cpp)
target_link_libraries(vehicle_wheel_bench PRIVATE drivesim_wheel benchmark::benchmark)
target_compile_definitions(vehicle_wheel_bench PRIVATE
  DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}")
set_target_properties(vehicle_wheel_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY
                      ${CMAKE_BINARY_DIR}/bin)
