# drivesim-daq: the host side of the servo-DAQ link (docs/daq.md). drivesim_daq_bridge holds the
# pure conversions (core command → CAN frames, CAN frames → actuator feedback) and the safe
# homing on a lost core (daq::Takeover, on motion::DaqFailsafe), tested alone.
add_library(drivesim_daq_bridge STATIC src/bridge.cpp src/takeover.cpp)
target_include_directories(drivesim_daq_bridge PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(drivesim_daq_bridge PUBLIC drivesim_protocol drivesim_shm drivesim_motion_system)

add_executable(drivesim-daq app/daq_main.cpp)
target_link_libraries(drivesim-daq PRIVATE drivesim_daq_bridge drivesim_can drivesim_nonrt_common
                      drivesim_motion_system drivesim_config drivesim_rt drivesim_notify
                      drivesim_version)

include(GNUInstallDirs)
install(TARGETS drivesim-daq RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
