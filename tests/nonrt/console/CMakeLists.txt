# drivesim-console: its rules (C++), the console beside a live core and a run (processes), and
# the page clicked through in Debian's Chromium driven by playwright-core (npm).

if(NOT TARGET drivesim_console)
  return()  # nonrt/console said why it is not built
endif()

add_executable(nonrt_console_test protocol_test.cpp)
target_link_libraries(nonrt_console_test PRIVATE drivesim_console GTest::gtest_main)
target_compile_definitions(nonrt_console_test PRIVATE DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}")
gtest_discover_tests(nonrt_console_test DISCOVERY_TIMEOUT 30)

add_executable(nonrt_console_process_test console_process_test.cpp)
target_include_directories(nonrt_console_process_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
target_link_libraries(nonrt_console_process_test PRIVATE drivesim_console GTest::gtest_main)
target_compile_definitions(nonrt_console_process_test PRIVATE
  DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}"
  DRIVESIM_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
add_dependencies(nonrt_console_process_test drivesim-console drivesim-core drivesim-driver drivesim)
gtest_discover_tests(nonrt_console_process_test DISCOVERY_TIMEOUT 30 PROPERTIES RUN_SERIAL TRUE)

# The browser test: playwright-core installed with npm ci into the build tree beside the script.
set(js_dir ${CMAKE_CURRENT_BINARY_DIR}/js)
add_custom_command(OUTPUT ${js_dir}/npm-ci.stamp
                   COMMAND ${CMAKE_COMMAND} -DSRC=${CMAKE_CURRENT_SOURCE_DIR}/js -DDST=${js_dir}
                           -DWHAT=playwright-core -DCHECK=node_modules/playwright-core/package.json
                           -P ${PROJECT_SOURCE_DIR}/nonrt/console/npm_ci.cmake
                   DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/js/package.json ${CMAKE_CURRENT_SOURCE_DIR}/js/package-lock.json
                   COMMENT "console browser test: npm ci (playwright-core) into ${js_dir}" VERBATIM)
add_custom_command(OUTPUT ${js_dir}/browser_test.mjs
                   COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/js/browser_test.mjs ${js_dir}/browser_test.mjs
                   DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/js/browser_test.mjs VERBATIM)
add_custom_target(nonrt_console_browser_js ALL DEPENDS ${js_dir}/npm-ci.stamp ${js_dir}/browser_test.mjs)
add_dependencies(nonrt_console_browser_js drivesim-console drivesim-core drivesim-driver drivesim)
find_program(NODE_EXECUTABLE node)
add_test(NAME nonrt_console_browser
         COMMAND ${CMAKE_COMMAND} -E env DRIVESIM_BIN_DIR=${CMAKE_RUNTIME_OUTPUT_DIRECTORY}
                 DRIVESIM_SCREENSHOT_DIR=${CMAKE_CURRENT_BINARY_DIR}/screenshots
                 bash ${CMAKE_CURRENT_SOURCE_DIR}/js/run_browser_test.sh ${js_dir})
# Long enough for the apt-get install of Chromium the script makes when it is missing.
set_tests_properties(nonrt_console_browser PROPERTIES SKIP_RETURN_CODE 77 RUN_SERIAL TRUE TIMEOUT 900)

# The full rig set's programs, where their parts are built in this tree.
foreach(t drivesim-rig-sim drivesim-daq drivesim-cab-emu drivesim-cab)
  if(TARGET ${t})
    add_dependencies(nonrt_console_process_test ${t})
    add_dependencies(nonrt_console_browser_js ${t})
  endif()
endforeach()

# --source dds: the console beside drivesim-bridge and a live core, on the bridge's topics alone
# (UDP on lo, loopback-noshm.xml: no iox-roudi needed).
if(TARGET drivesim-bridge)
  add_executable(nonrt_console_dds_test dds_process_test.cpp)
  target_include_directories(nonrt_console_dds_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
  target_link_libraries(nonrt_console_dds_test PRIVATE drivesim_console GTest::gtest_main)
  target_compile_definitions(nonrt_console_dds_test PRIVATE
    DRIVESIM_SOURCE_DIR="${DRIVESIM_SOURCE_DIR}"
    DRIVESIM_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  add_dependencies(nonrt_console_dds_test drivesim-console drivesim-core drivesim-bridge)
  gtest_discover_tests(nonrt_console_dds_test TEST_PREFIX "console." DISCOVERY_TIMEOUT 30
                       PROPERTIES RUN_SERIAL TRUE SKIP_RETURN_CODE 77 TIMEOUT 180)
endif()
