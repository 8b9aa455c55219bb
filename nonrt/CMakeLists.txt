# Non-real-time side: peers of the core and the command-line tools.

add_library(drivesim_nonrt_common STATIC common/src/core_attach.cpp common/src/svg_plot.cpp)
target_include_directories(drivesim_nonrt_common PUBLIC common/include)
target_link_libraries(drivesim_nonrt_common PUBLIC drivesim_shm)
# The telemetry CSV's number formatting: Dragonbox's shortest digits (Debian's libdragonbox-dev).
find_package(dragonbox 1.1 REQUIRED CONFIG)
target_link_libraries(drivesim_nonrt_common PRIVATE dragonbox::dragonbox)

add_library(drivesim_driver STATIC driver/src/scenario.cpp driver/src/virtual_driver.cpp)
target_include_directories(drivesim_driver PUBLIC driver/include)
target_link_libraries(drivesim_driver PUBLIC drivesim_config drivesim_shm drivesim_road)

add_subdirectory(latency)
add_subdirectory(studies)
add_subdirectory(motion_cli)
foreach(part audio visual cab cab_emu daq rig_sim recorder launch bridge console report)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${part}/CMakeLists.txt AND NOT "nonrt/${part}" IN_LIST DRIVESIM_SKIP_PARTS)
    add_subdirectory(${part})
  endif()
endforeach()

add_executable(drivesim-driver driver/app/driver_main.cpp)
target_link_libraries(drivesim-driver PRIVATE drivesim_driver drivesim_nonrt_common drivesim_rt
                      drivesim_version)

add_executable(drivesim cli/main.cpp cli/record.cpp cli/status.cpp cli/plot.cpp cli/vehicle_info.cpp
               cli/offline.cpp)
target_link_libraries(drivesim PRIVATE drivesim_latency drivesim_nonrt_common drivesim_config
                      drivesim_studies drivesim_motion_cli drivesim_lumped16 drivesim_multibody14
                      drivesim_batch drivesim_mcap drivesim_launch drivesim_report
                      drivesim_version)
