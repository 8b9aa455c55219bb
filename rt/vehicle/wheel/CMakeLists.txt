# drivesim_wheel: the Magic Formula tyre, its configuration reader and the wheel corner step
# (pure, rt-safe steps; see docs/vehicle/tire.md). Eigen is linked for the vehicle models that
# use this library; the tyre and wheel steps themselves do not use it.
add_library(drivesim_wheel STATIC
  src/tire.cpp
  src/tire_config.cpp
  src/wheel.cpp)
target_include_directories(drivesim_wheel PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(drivesim_wheel PUBLIC Eigen3::Eigen drivesim_config)
# glibc's vector maths (libmvec) for the Magic Formula's paired atan/sin/cos (atan_pair.hpp, rt/vector_math.hpp).
target_link_libraries(drivesim_wheel PRIVATE mvec m)
# rt/cpu_features.hpp and rt/vector_math.hpp, which atan_pair.hpp includes.
target_link_libraries(drivesim_wheel PUBLIC drivesim_cpu)
