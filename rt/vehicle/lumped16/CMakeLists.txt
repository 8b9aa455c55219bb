# drivesim_lumped16: the lumped 16-DOF vehicle model (pure, rt-safe step) and its configure-time
# loader for config/vehicles/*_lumped16.toml. See docs/vehicle/lumped16.md.
add_library(drivesim_lumped16 STATIC
  src/lumped16.cpp
  src/lumped16_config.cpp)
target_include_directories(drivesim_lumped16 PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(drivesim_lumped16 PUBLIC drivesim_wheel drivesim_powertrain drivesim_road
                      drivesim_integrators drivesim_vehicle drivesim_config Eigen3::Eigen)
target_link_libraries(drivesim_lumped16 PRIVATE drivesim_cpu)
# The step's per-corner loops run over arrays (two corners per SSE2 instruction): a square root
# that need not set errno and a division that is not a trap to keep in its branch let GCC
# vectorise them. Neither flag changes a value (no -ffast-math: the step relies on isfinite).
set_source_files_properties(src/lumped16.cpp PROPERTIES
  COMPILE_OPTIONS "-fno-math-errno;-fno-trapping-math")
