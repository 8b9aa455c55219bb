# The road: geometry against independent references, projection, heights, ISO 3888 gates.
# The allocation counter replaces malloc for the whole binary (queries must not allocate).
add_executable(rt_road_test road_test.cpp iso3888_test.cpp
               ${DRIVESIM_SOURCE_DIR}/tests/support/alloc_counter.cpp)
target_link_libraries(rt_road_test PRIVATE drivesim_road GTest::gtest_main)
target_include_directories(rt_road_test PRIVATE ${DRIVESIM_SOURCE_DIR}/tests/support)
target_compile_definitions(rt_road_test PRIVATE DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}")
gtest_discover_tests(rt_road_test DISCOVERY_TIMEOUT 30)

# Cost per road query along shipped roads. Run: build/bin/road_queries_bench
add_executable(road_queries_bench ${DRIVESIM_SOURCE_DIR}/bench/road_queries_bench.cpp)
target_link_libraries(road_queries_bench PRIVATE drivesim_road drivesim_driver benchmark::benchmark)
target_compile_definitions(road_queries_bench PRIVATE DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}")
set_target_properties(road_queries_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY
                                                    ${CMAKE_BINARY_DIR}/bin)
