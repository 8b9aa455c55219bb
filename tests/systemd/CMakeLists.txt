# systemd: the units linted and checked against the thread table, their hardening figures, and
# the notify/watchdog protocol of the programs against a listener of the test's own.
add_test(NAME systemd_units_verify
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/verify_units.sh ${PROJECT_SOURCE_DIR} ${CMAKE_RUNTIME_OUTPUT_DIRECTORY})
add_test(NAME systemd_units_security
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/security_units.sh ${PROJECT_SOURCE_DIR} ${CMAKE_RUNTIME_OUTPUT_DIRECTORY})
add_test(NAME systemd_units_negative
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/verify_units_negative.sh ${PROJECT_SOURCE_DIR} ${CMAKE_RUNTIME_OUTPUT_DIRECTORY})
set_tests_properties(systemd_units_verify systemd_units_security systemd_units_negative PROPERTIES
  SKIP_RETURN_CODE 77)
# verify checks that ExecStart= programs exist: build them first (ctest does not).
foreach(t systemd_units_verify systemd_units_security)
  set_property(TEST ${t} APPEND PROPERTY ENVIRONMENT DRIVESIM_BIN_DIR=${CMAKE_RUNTIME_OUTPUT_DIRECTORY})
endforeach()

add_executable(systemd_notify_test notify_watchdog_test.cpp)
target_link_libraries(systemd_notify_test PRIVATE GTest::gtest_main rt)
target_compile_definitions(systemd_notify_test PRIVATE DRIVESIM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                           DRIVESIM_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
add_dependencies(systemd_notify_test drivesim-core)
gtest_discover_tests(systemd_notify_test DISCOVERY_TIMEOUT 30 PROPERTIES RUN_SERIAL TRUE)

# The install rules of systemd/ into a temporary prefix, and the installed units verified.
add_test(NAME systemd_units_installed
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/verify_installed.sh ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR})
set_tests_properties(systemd_units_installed PROPERTIES SKIP_RETURN_CODE 77)
