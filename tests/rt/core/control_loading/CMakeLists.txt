# Control loading in the core (rt/core control_loading.hpp): unit tests of the step and the rig
# file's [control_loading]; offline batch runs of the whole pipeline; the step benchmark.
add_executable(rt_core_control_loading_test
  control_loading_test.cpp
  ${PROJECT_SOURCE_DIR}/tests/support/alloc_counter.cpp)
target_link_libraries(rt_core_control_loading_test PRIVATE drivesim_core GTest::gtest_main)
target_include_directories(rt_core_control_loading_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
target_compile_definitions(rt_core_control_loading_test PRIVATE
  DRIVESIM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(rt_core_control_loading_test DISCOVERY_TIMEOUT 30)

add_executable(rt_core_control_loading_batch_test control_loading_batch_test.cpp)
target_link_libraries(rt_core_control_loading_batch_test PRIVATE drivesim_batch GTest::gtest_main)
target_compile_definitions(rt_core_control_loading_batch_test PRIVATE
  DRIVESIM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(rt_core_control_loading_batch_test DISCOVERY_TIMEOUT 30)

# ns per control-loading step. Run: build/bin/control_loading_bench
add_executable(control_loading_bench ${PROJECT_SOURCE_DIR}/bench/control_loading_bench.cpp)
target_link_libraries(control_loading_bench PRIVATE drivesim_core benchmark::benchmark)
target_compile_definitions(control_loading_bench PRIVATE DRIVESIM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
set_target_properties(control_loading_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

# Pedal feel by table (the cab file's [host.pedal_feel]): only where the cab part is built.
if(TARGET drivesim_cab)
  add_executable(rt_core_pedal_feel_table_test pedal_feel_table_test.cpp)
  target_link_libraries(rt_core_pedal_feel_table_test PRIVATE drivesim_cab GTest::gtest_main)
  gtest_discover_tests(rt_core_pedal_feel_table_test DISCOVERY_TIMEOUT 30)
endif()
