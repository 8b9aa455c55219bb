# Real-time side: configuration, the vehicle model, the loop runtime and the core process.

# Which variant of a hot loop runs on this CPU (header only: drivesim/rt/cpu_features.hpp).
add_library(drivesim_cpu INTERFACE)
target_include_directories(drivesim_cpu INTERFACE runtime/include)

# Vehicle subsystems, each a library of pure steps.
add_subdirectory(vehicle/integrators)
add_subdirectory(vehicle/wheel)
add_subdirectory(vehicle/powertrain)
add_subdirectory(road)

add_library(drivesim_vehicle STATIC vehicle/src/single_track.cpp)
target_include_directories(drivesim_vehicle PUBLIC vehicle/include)
target_link_libraries(drivesim_vehicle PUBLIC drivesim_integrators)
add_subdirectory(vehicle/lumped16)
add_subdirectory(vehicle/multibody14)

# Motion system parts: washout, platform kinematics, actuators and their supervision.
add_subdirectory(motion/kinematics)
add_subdirectory(motion/washout)
add_subdirectory(motion/actuation)
add_subdirectory(motion/system)

add_library(drivesim_config STATIC config/src/reader.cpp config/src/rig.cpp)
target_include_directories(drivesim_config PUBLIC config/include)
target_link_libraries(drivesim_config PUBLIC drivesim_vehicle PkgConfig::TOMLPP)

add_library(drivesim_rt STATIC runtime/src/rt_setup.cpp)
target_include_directories(drivesim_rt PUBLIC runtime/include)
target_link_libraries(drivesim_rt PUBLIC drivesim_config drivesim_shm Threads::Threads)

add_library(drivesim_core STATIC core/src/pipeline.cpp core/src/vehicle_sim.cpp
            core/src/control_loading.cpp)
target_include_directories(drivesim_core PUBLIC core/include)
target_link_libraries(drivesim_core PUBLIC drivesim_vehicle drivesim_lumped16 drivesim_multibody14 drivesim_road
                      drivesim_motion_system drivesim_config drivesim_shm)

# Batch runs (stepped time, the scenario's driver in-process): drivesim-core --stepped and
# drivesim offline.
add_library(drivesim_batch STATIC core/src/batch.cpp)
target_include_directories(drivesim_batch PUBLIC core/include runtime/include)
target_link_libraries(drivesim_batch PUBLIC drivesim_core drivesim_driver)

add_executable(drivesim-core core/app/core_main.cpp)
target_link_libraries(drivesim-core PRIVATE drivesim_batch drivesim_core drivesim_rt drivesim_driver
                      drivesim_nonrt_common drivesim_latency drivesim_version drivesim_notify)
