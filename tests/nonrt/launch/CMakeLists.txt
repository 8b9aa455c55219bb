# nonrt/launch: the notify library's watchdog pinger, the launch file, and `drivesim launch`
# running real services (the core and a peer) through a watchdog kill, a restart and a stop.
add_executable(nonrt_launch_test notify_test.cpp launch_file_test.cpp launch_process_test.cpp)
target_link_libraries(nonrt_launch_test PRIVATE drivesim_launch drivesim_notify GTest::gtest_main rt)
target_include_directories(nonrt_launch_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/systemd)
target_compile_definitions(nonrt_launch_test PRIVATE DRIVESIM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                           DRIVESIM_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
add_dependencies(nonrt_launch_test drivesim-launch drivesim-core drivesim-audio)
gtest_discover_tests(nonrt_launch_test DISCOVERY_TIMEOUT 30 PROPERTIES RUN_SERIAL TRUE)
