# The motion chain as the core runs it (washout → IK → supervisor → PID), the simulated rig behind
# the DAQ, and the DAQ's heartbeat watchdog (docs/motion/chain.md). Pure steps (rt-safe) plus one
# configure-time loader for the whole platform file.
add_library(drivesim_motion_system STATIC
  src/motion_chain.cpp
  src/motion_chain_config.cpp)
target_include_directories(drivesim_motion_system PUBLIC include)
target_link_libraries(drivesim_motion_system PUBLIC drivesim_motion_washout
                      drivesim_motion_kinematics drivesim_motion_actuation)
