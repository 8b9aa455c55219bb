# drivesim-bridge: the core's telemetry ring → Cyclone DDS topics, and the --echo subscriber
# (docs/dds.md). drivesim_bridge holds the pure conversions, tested alone.
add_library(drivesim_bridge STATIC src/bridge.cpp)
target_include_directories(drivesim_bridge PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(drivesim_bridge PUBLIC drivesim_dds drivesim_shm drivesim_latency
                      drivesim_motion_actuation)

add_executable(drivesim-bridge app/bridge_main.cpp)
target_link_libraries(drivesim-bridge PRIVATE drivesim_bridge drivesim_dds drivesim_nonrt_common
                      drivesim_config)

include(GNUInstallDirs)
install(TARGETS drivesim-bridge RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
