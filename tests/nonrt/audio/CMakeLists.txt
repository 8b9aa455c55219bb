# Tests of nonrt/audio (mirrors the source), and its benchmark.
pkg_check_modules(SNDFILE REQUIRED IMPORTED_TARGET sndfile)

add_executable(nonrt_audio_test
  synth_test.cpp
  config_test.cpp
  telemetry_test.cpp
  sink_test.cpp
  offline_test.cpp
  live_test.cpp
  spectrum.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/../../support/alloc_counter.cpp)
target_link_libraries(nonrt_audio_test PRIVATE drivesim_audio_live PkgConfig::SNDFILE
                      GTest::gtest_main)
target_include_directories(nonrt_audio_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../../support)
target_compile_definitions(nonrt_audio_test PRIVATE DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}")
gtest_discover_tests(nonrt_audio_test TEST_PREFIX "audio." DISCOVERY_TIMEOUT 30)

# The program as a process, offline (on `drivesim offline` output too).
add_executable(nonrt_audio_app_test app_test.cpp)
target_link_libraries(nonrt_audio_app_test PRIVATE PkgConfig::SNDFILE GTest::gtest_main)
target_compile_definitions(nonrt_audio_app_test PRIVATE
  DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}"
  DRIVESIM_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
add_dependencies(nonrt_audio_app_test drivesim-audio drivesim)
gtest_discover_tests(nonrt_audio_app_test TEST_PREFIX "audio." DISCOVERY_TIMEOUT 30)

# Live mode against a real drivesim-core and drivesim-driver (shared memory, wall-clock time:
# run alone, like the integration tests).
add_executable(nonrt_audio_live_test live_process_test.cpp)
target_include_directories(nonrt_audio_live_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
target_link_libraries(nonrt_audio_live_test PRIVATE PkgConfig::SNDFILE GTest::gtest_main)
target_compile_definitions(nonrt_audio_live_test PRIVATE
  DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}"
  DRIVESIM_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
add_dependencies(nonrt_audio_live_test drivesim-audio drivesim-core drivesim-driver)
gtest_discover_tests(nonrt_audio_live_test TEST_PREFIX "audio." DISCOVERY_TIMEOUT 30
                     PROPERTIES RUN_SERIAL TRUE)

# Benchmark (run: build/bin/audio_bench; figures in docs/audio.md).
add_executable(audio_bench audio_bench.cpp)
target_link_libraries(audio_bench PRIVATE drivesim_audio benchmark::benchmark)
target_compile_definitions(audio_bench PRIVATE DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}")
set_target_properties(audio_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

# Live mode over DDS (--source dds): a real drivesim-core, drivesim-driver and drivesim-bridge
# (UDP on lo, loopback-noshm.xml: no iox-roudi needed).
if(TARGET drivesim_dds AND TARGET drivesim-bridge)
  add_executable(nonrt_audio_dds_test dds_process_test.cpp)
  target_include_directories(nonrt_audio_dds_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/support
                             ${PROJECT_SOURCE_DIR}/tests/shm/dds)
  target_link_libraries(nonrt_audio_dds_test PRIVATE PkgConfig::SNDFILE GTest::gtest_main)
  target_compile_definitions(nonrt_audio_dds_test PRIVATE
    DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}"
    DRIVESIM_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  add_dependencies(nonrt_audio_dds_test drivesim-audio drivesim-core drivesim-driver drivesim-bridge)
  gtest_discover_tests(nonrt_audio_dds_test TEST_PREFIX "audio." DISCOVERY_TIMEOUT 30
                       PROPERTIES RUN_SERIAL TRUE SKIP_RETURN_CODE 77 TIMEOUT 180)
endif()
