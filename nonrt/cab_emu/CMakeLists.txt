# drivesim_cab_emu: the cab's microcontroller in software as pure pieces (the wheel model, the
# encoders, the firmware's cycle and host watchdog, the [emulator] settings), and the
# drivesim-cab-emu program on a pseudo-terminal or a port (docs/cab.md).
if("drivers" IN_LIST DRIVESIM_SKIP_PARTS OR "drivers/serial" IN_LIST DRIVESIM_SKIP_PARTS OR
   "drivers/protocol" IN_LIST DRIVESIM_SKIP_PARTS OR "nonrt/cab" IN_LIST DRIVESIM_SKIP_PARTS)
  message(STATUS "nonrt/cab_emu: left out (drivers or nonrt/cab skipped)")
  return()
endif()

add_library(drivesim_cab_emu STATIC src/wheel.cpp src/emulator.cpp src/round_trip.cpp)
target_include_directories(drivesim_cab_emu PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(drivesim_cab_emu PUBLIC drivesim_protocol drivesim_shm drivesim_config)

add_executable(drivesim-cab-emu app/cab_emu_main.cpp)
target_link_libraries(drivesim-cab-emu PRIVATE drivesim_cab_emu drivesim_cab drivesim_driver
                      drivesim_serial drivesim_nonrt_common drivesim_rt drivesim_version
                      drivesim_state_source)

include(GNUInstallDirs)
install(TARGETS drivesim-cab-emu RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
