include(GoogleTest)

# Tests mirror the source tree. Test binaries land in build/bin like everything else.
add_subdirectory(shm)
add_subdirectory(nonrt/latency)

set(DRIVESIM_SOURCE_DIR ${PROJECT_SOURCE_DIR})

foreach(part rt/vehicle/wheel rt/vehicle/powertrain rt/vehicle/integrators rt/vehicle/lumped16
             rt/vehicle/multibody14 rt/road
             rt/motion/kinematics rt/motion/washout rt/motion/actuation rt/motion/system)
  add_subdirectory(${part})
endforeach()
# Parts that land in stages: wired when their directory exists.
foreach(part drivers nonrt/audio nonrt/visual nonrt/cab nonrt/daq nonrt/recorder nonrt/launch
             nonrt/bridge nonrt/console nonrt/report shm/dds rt/core/control_loading systemd)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${part}/CMakeLists.txt AND NOT "${part}" IN_LIST DRIVESIM_SKIP_PARTS)
    add_subdirectory(${part})
  endif()
endforeach()

add_executable(rt_config_test rt/config/reader_test.cpp rt/config/rig_test.cpp)
target_link_libraries(rt_config_test PRIVATE drivesim_config GTest::gtest_main)
target_compile_definitions(rt_config_test PRIVATE DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}")
gtest_discover_tests(rt_config_test DISCOVERY_TIMEOUT 30)

add_executable(rt_vehicle_test rt/vehicle/single_track_test.cpp)
target_link_libraries(rt_vehicle_test PRIVATE drivesim_vehicle GTest::gtest_main)
gtest_discover_tests(rt_vehicle_test DISCOVERY_TIMEOUT 30)

add_executable(rt_loop_test rt/runtime/loop_test.cpp)
target_link_libraries(rt_loop_test PRIVATE drivesim_rt GTest::gtest_main)
gtest_discover_tests(rt_loop_test DISCOVERY_TIMEOUT 30)

# The allocation counter replaces malloc for the whole test binary.
add_executable(rt_core_test rt/core/pipeline_test.cpp support/alloc_counter.cpp)
target_link_libraries(rt_core_test PRIVATE drivesim_batch drivesim_core drivesim_rt drivesim_driver GTest::gtest_main)
target_compile_definitions(rt_core_test PRIVATE DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}")
target_include_directories(rt_core_test PRIVATE support)
gtest_discover_tests(rt_core_test DISCOVERY_TIMEOUT 30)

add_executable(rt_core_block_worker_test rt/core/block_worker_test.cpp)
target_link_libraries(rt_core_block_worker_test PRIVATE drivesim_core GTest::gtest_main)
gtest_discover_tests(rt_core_block_worker_test DISCOVERY_TIMEOUT 30)

add_executable(nonrt_driver_test nonrt/driver/scenario_test.cpp nonrt/driver/virtual_driver_test.cpp
               support/alloc_counter.cpp)
target_link_libraries(nonrt_driver_test PRIVATE drivesim_driver GTest::gtest_main)
target_compile_definitions(nonrt_driver_test PRIVATE DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}")
target_include_directories(nonrt_driver_test PRIVATE support)
gtest_discover_tests(nonrt_driver_test DISCOVERY_TIMEOUT 30)

# The telemetry CSV's text (nonrt/common): the fast %.9g against to_chars, whole rows.
add_executable(nonrt_common_csv_test nonrt/common/telemetry_csv_test.cpp)
target_link_libraries(nonrt_common_csv_test PRIVATE drivesim_nonrt_common GTest::gtest_main)
gtest_discover_tests(nonrt_common_csv_test DISCOVERY_TIMEOUT 30)

# Whole processes: drivesim-core, drivesim-driver and drivesim record together.
add_executable(integration_core_test integration/core_process_test.cpp)
target_include_directories(integration_core_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
target_link_libraries(integration_core_test PRIVATE drivesim_latency drivesim_nonrt_common GTest::gtest_main)
target_compile_definitions(integration_core_test PRIVATE
  DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}"
  DRIVESIM_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
add_dependencies(integration_core_test drivesim-core drivesim-driver drivesim)
gtest_discover_tests(integration_core_test DISCOVERY_TIMEOUT 30 PROPERTIES RUN_SERIAL TRUE)

# A run on a CPU without AVX2 gives the same results to rounding (rt/cpu_features.hpp).
add_test(NAME cpu_variants.offline_runs_agree
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/cpu_variants_test.sh
          $<TARGET_FILE:drivesim> ${PROJECT_SOURCE_DIR})
set_tests_properties(cpu_variants.offline_runs_agree PROPERTIES SKIP_RETURN_CODE 77
                     TIMEOUT 300)

# The whole rig in simulation as scripts/demo and scripts/fault-drill run it (every process,
# under drivesim launch), on this build tree: about a minute each, so one at a time.
foreach(script demo fault-drill)
  add_test(NAME rig.${script}
    COMMAND ${CMAKE_COMMAND} -E env DRIVESIM_BUILD_DIR=${CMAKE_BINARY_DIR}
            bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/rig_script_test.sh ${script} ${PROJECT_SOURCE_DIR})
  set_tests_properties(rig.${script} PROPERTIES SKIP_RETURN_CODE 77 RUN_SERIAL TRUE TIMEOUT 600)
endforeach()

# Whole-pipeline batch runs on the shipped rig: validation of the vehicle models against the
# reference manoeuvres, the motion chain on every scenario, injected faults.
add_executable(rt_core_batch_test rt/core/batch_test.cpp rt/core/daq_link_test.cpp
               rt/core/operator_test.cpp)
target_link_libraries(rt_core_batch_test PRIVATE drivesim_batch GTest::gtest_main)
target_compile_definitions(rt_core_batch_test PRIVATE DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}")
gtest_discover_tests(rt_core_batch_test DISCOVERY_TIMEOUT 30)
# The same on the baseline x86-64 variants of the hot steps (what a CPU without AVX2 runs;
# rt/cpu_features.hpp).
gtest_discover_tests(rt_core_batch_test DISCOVERY_TIMEOUT 30 TEST_PREFIX "no_avx2."
                     PROPERTIES ENVIRONMENT "DRIVESIM_NO_AVX2=1")

# Benchmark of one core tick per chassis model, with and without the motion chain
# (run: build/bin/core_pipeline_bench).
add_executable(core_pipeline_bench ${PROJECT_SOURCE_DIR}/bench/core_pipeline_bench.cpp)
target_link_libraries(core_pipeline_bench PRIVATE drivesim_batch benchmark::benchmark)
target_compile_definitions(core_pipeline_bench PRIVATE DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}")
set_target_properties(core_pipeline_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
