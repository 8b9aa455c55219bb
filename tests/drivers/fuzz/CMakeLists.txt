# libFuzzer targets for the wire-protocol decoders, built with clang (the rest of the tree builds
# with the default compiler) with ASan and UBSan, and run by ctest for a bounded time:
# DRIVESIM_FUZZ_SECONDS each (default 10). Where clang++ with libFuzzer is missing, the tests
# skip with that reason. Run longer by hand: build/bin/drivers_cab_fuzz -max_total_time=600 DIR
set(DRIVESIM_FUZZ_SECONDS 10 CACHE STRING "seconds each protocol fuzzer runs under ctest")
find_program(DRIVESIM_CLANGXX NAMES clang++ clang++-16 clang++-15 clang++-14)

set(fuzz_ok FALSE)
if(DRIVESIM_CLANGXX)
  set(probe ${CMAKE_CURRENT_BINARY_DIR}/probe.cpp)
  file(WRITE ${probe} "#include <cstdint>\n#include <cstddef>\nextern \"C\" int LLVMFuzzerTestOneInput(const std::uint8_t*, std::size_t) { return 0; }\n")
  execute_process(COMMAND ${DRIVESIM_CLANGXX} -fsanitize=fuzzer,address,undefined ${probe}
                          -o ${CMAKE_CURRENT_BINARY_DIR}/probe
                  RESULT_VARIABLE probe_rc OUTPUT_QUIET ERROR_QUIET)
  if(probe_rc EQUAL 0)
    set(fuzz_ok TRUE)
  endif()
endif()

set(proto ${PROJECT_SOURCE_DIR}/drivers/protocol)
set(fuzz_includes -I${proto}/include -I${PROJECT_SOURCE_DIR}/drivers/can/include)
file(GLOB fuzz_headers ${proto}/include/drivesim/protocol/*.hpp
     ${PROJECT_SOURCE_DIR}/drivers/can/include/drivesim/can/frame.hpp)

foreach(name cab daq)
  set(exe ${CMAKE_RUNTIME_OUTPUT_DIRECTORY}/drivers_${name}_fuzz)
  if(fuzz_ok)
    if(name STREQUAL "cab")
      set(srcs ${proto}/src/cab.cpp ${proto}/src/cobs.cpp ${proto}/src/crc.cpp)
    else()
      set(srcs ${proto}/src/daq.cpp)
    endif()
    add_custom_command(OUTPUT ${exe}
      COMMAND ${DRIVESIM_CLANGXX} -std=c++20 -O1 -g -fsanitize=fuzzer,address,undefined
              -fno-sanitize-recover=undefined ${fuzz_includes}
              ${CMAKE_CURRENT_SOURCE_DIR}/${name}_fuzz.cpp ${srcs} -o ${exe}
      DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${name}_fuzz.cpp ${srcs} ${fuzz_headers}
      COMMENT "Building the ${name} protocol fuzzer with clang (libFuzzer, ASan, UBSan)")
    add_custom_target(drivers_${name}_fuzz ALL DEPENDS ${exe})
    add_test(NAME drivers_fuzz.${name}
      COMMAND ${exe} -max_total_time=${DRIVESIM_FUZZ_SECONDS} -seed=1 -print_final_stats=1)
  else()
    add_test(NAME drivers_fuzz.${name}
      COMMAND sh -c "echo 'skipped: clang++ with libFuzzer (-fsanitize=fuzzer) not available'; exit 77")
    set_tests_properties(drivers_fuzz.${name} PROPERTIES SKIP_RETURN_CODE 77)
  endif()
endforeach()
