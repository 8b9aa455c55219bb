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
