# drivesim_cab: the host's end of the cab link as pure pieces (the cab file, CabInputs →
# DriverInput, the reaction-torque limiter, the instrument panel), and the drivesim-cab program
# that carries the link to and from the core's segment (docs/cab.md).
# Needs drivers/protocol and drivers/serial: left out of a tree that skips them.
if("drivers" IN_LIST DRIVESIM_SKIP_PARTS OR "drivers/serial" IN_LIST DRIVESIM_SKIP_PARTS OR
   "drivers/protocol" IN_LIST DRIVESIM_SKIP_PARTS)
  message(STATUS "nonrt/cab: left out (drivers skipped)")
  return()
endif()

add_library(drivesim_cab STATIC src/cab_file.cpp src/host.cpp)
target_include_directories(drivesim_cab PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(drivesim_cab PUBLIC drivesim_protocol drivesim_serial drivesim_shm drivesim_config)

add_executable(drivesim-cab app/cab_main.cpp)
target_link_libraries(drivesim-cab PRIVATE drivesim_cab drivesim_nonrt_common drivesim_rt
                      drivesim_version)

include(GNUInstallDirs)
install(TARGETS drivesim-cab RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
