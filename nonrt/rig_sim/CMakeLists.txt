# drivesim-rig-sim: the simulated servo DAQ and hydraulic platform behind the DAQ protocol
# (docs/daq.md). drivesim_rig_sim holds the DAQ object (frames in, watchdog + plant, frames out).
add_library(drivesim_rig_sim STATIC src/sim_daq.cpp)
target_include_directories(drivesim_rig_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(drivesim_rig_sim PUBLIC drivesim_protocol drivesim_motion_system)

add_executable(drivesim-rig-sim app/rig_sim_main.cpp)
target_link_libraries(drivesim-rig-sim PRIVATE drivesim_nonrt_common drivesim_rig_sim drivesim_can drivesim_config drivesim_rt
                      drivesim_version)

include(GNUInstallDirs)
install(TARGETS drivesim-rig-sim RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
