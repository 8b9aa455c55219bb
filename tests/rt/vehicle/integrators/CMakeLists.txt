# Tests of the integrators (rt/vehicle/integrators), of the single-track model with each of them,
# and of the integrator study (nonrt/studies); the integrator benchmark.

add_executable(rt_vehicle_integrators_test
  integrators_test.cpp
  sincos_step_test.cpp
  single_track_integrators_test.cpp
)
target_link_libraries(rt_vehicle_integrators_test PRIVATE
  drivesim_integrators drivesim_vehicle drivesim_config GTest::gtest_main)
target_compile_definitions(rt_vehicle_integrators_test PRIVATE
  DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}")
gtest_discover_tests(rt_vehicle_integrators_test DISCOVERY_TIMEOUT 30)

# Zero heap use. The allocation counter replaces malloc for the whole binary, and the test TU
# defines EIGEN_RUNTIME_NO_MALLOC, so it is a binary of its own.
add_executable(rt_vehicle_integrators_nomalloc_test
  no_malloc_test.cpp
  ${DRIVESIM_SOURCE_DIR}/tests/support/alloc_counter.cpp
)
target_include_directories(rt_vehicle_integrators_nomalloc_test PRIVATE
  ${DRIVESIM_SOURCE_DIR}/tests/support)
target_link_libraries(rt_vehicle_integrators_nomalloc_test PRIVATE
  drivesim_integrators drivesim_vehicle GTest::gtest_main)
gtest_discover_tests(rt_vehicle_integrators_nomalloc_test DISCOVERY_TIMEOUT 30)

# The study (`drivesim integrators-study`).
add_executable(rt_vehicle_integrators_study_test integrators_study_test.cpp)
target_link_libraries(rt_vehicle_integrators_study_test PRIVATE drivesim_studies GTest::gtest_main)
target_compile_definitions(rt_vehicle_integrators_study_test PRIVATE
  DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}")
gtest_discover_tests(rt_vehicle_integrators_study_test DISCOVERY_TIMEOUT 30)

# ns per single-track step with each integrator. Run: build/bin/vehicle_integrators_bench
add_executable(vehicle_integrators_bench ${DRIVESIM_SOURCE_DIR}/bench/vehicle_integrators_bench.cpp)
target_link_libraries(vehicle_integrators_bench PRIVATE drivesim_integrators drivesim_vehicle
                      benchmark::benchmark)
set_target_properties(vehicle_integrators_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY
                      ${CMAKE_BINARY_DIR}/bin)
