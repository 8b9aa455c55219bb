# drivesim_multibody14: the multibody 14-DOF vehicle model (pure, rt-safe step), its suspension
# kinematics solved from hard points at configure time, and the loader for
# config/vehicles/*_multibody14.toml. See docs/vehicle/multibody14.md.
add_library(drivesim_multibody14 STATIC
  src/multibody14.cpp
  src/multibody14_kinematics.cpp
  src/multibody14_config.cpp)
# lumped16's header only (Lumped16Inputs, Corner): no link dependency on its implementation.
target_include_directories(drivesim_multibody14 PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                           ${PROJECT_SOURCE_DIR}/rt/vehicle/lumped16/include)
target_link_libraries(drivesim_multibody14 PUBLIC drivesim_wheel
                      drivesim_powertrain drivesim_road drivesim_integrators drivesim_vehicle
                      drivesim_config Eigen3::Eigen)
target_link_libraries(drivesim_multibody14 PRIVATE drivesim_cpu)
# The step's per-corner loops run over arrays (two corners per SSE2 instruction): a square root
# that need not set errno and a division that is not a trap to keep in its branch let GCC
# vectorise them. Neither flag changes a value (no -ffast-math: the step relies on isfinite).
set_source_files_properties(src/multibody14.cpp PROPERTIES
  COMPILE_OPTIONS "-fno-math-errno;-fno-trapping-math")
