# Power-train tests (physics checks against the shipped sedan file) and the step benchmark.
add_executable(rt_vehicle_powertrain_test
  engine_test.cpp
  torque_converter_test.cpp
  transmission_test.cpp
  brakes_test.cpp
  steering_test.cpp
  table_lookup_test.cpp
  powertrain_config_test.cpp
  vehicle_launch_test.cpp
  rt_safety_test.cpp
  ${PROJECT_SOURCE_DIR}/tests/support/alloc_counter.cpp)
target_link_libraries(rt_vehicle_powertrain_test PRIVATE drivesim_powertrain GTest::gtest_main)
target_include_directories(rt_vehicle_powertrain_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/support
                                                              ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(rt_vehicle_powertrain_test PRIVATE
  DRIVESIM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(rt_vehicle_powertrain_test DISCOVERY_TIMEOUT 30)

# ns per step_driveline / brake_capacity / steering call. Run: build/bin/vehicle_powertrain_bench
add_executable(vehicle_powertrain_bench ${PROJECT_SOURCE_DIR}/bench/vehicle_powertrain_bench.cpp)
target_link_libraries(vehicle_powertrain_bench PRIVATE drivesim_powertrain benchmark::benchmark)
target_compile_definitions(vehicle_powertrain_bench PRIVATE
  DRIVESIM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
set_target_properties(vehicle_powertrain_bench PROPERTIES
  RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
