# Motion system, actuation: the hydraulic actuator model (what the simulated servo DAQ runs), the
# per-actuator PID, the homing / resume setpoint generators and the safety supervisor.
# Pure steps (rt-safe) plus one configure-time loader (config/platform/seed_6dof.toml).
add_library(drivesim_motion_actuation STATIC
  src/hydraulic_actuator.cpp
  src/pid.cpp
  src/homing.cpp
  src/supervisor.cpp
  src/actuation_config.cpp)
target_include_directories(drivesim_motion_actuation PUBLIC include)
target_link_libraries(drivesim_motion_actuation PUBLIC Eigen3::Eigen drivesim_config)
# rt/cpu_features.hpp (the six-strut step's AVX2 or baseline variant).
target_link_libraries(drivesim_motion_actuation PUBLIC drivesim_cpu)
# The six-strut actuator step's square roots are one sqrtpd per vector only when sqrt need not
# set errno, and strut_loads' row loops vectorise only when a comparison or division is not a
# trap to keep in its branch. Neither flag changes a value (no -ffast-math: the steps rely on
# isfinite, and the tests compare the six-strut step bit for bit with the one-strut step).
# -ffp-contract=off: the six-strut step's variants must not contract a·b + c to an FMA (neither
# target has FMA today; this keeps it so should one be added), so that they keep the same bits.
# -Wno-psabi: GCC notes that a 32-byte vector value would be passed differently without AVX;
# none crosses a call (the lane helpers are always inlined into one function per variant).
set_source_files_properties(src/hydraulic_actuator.cpp PROPERTIES
  COMPILE_OPTIONS "-fno-math-errno;-fno-trapping-math;-ffp-contract=off;-Wno-psabi")
