# Power train, brakes and steering: pure steps over constant parameters (rt-safe), plus the
# configure-time loader for config/powertrain/*.toml. See docs/vehicle/powertrain.md.
add_library(drivesim_powertrain STATIC
  src/engine.cpp
  src/driveline.cpp
  src/brakes.cpp
  src/steering.cpp
  src/powertrain_config.cpp)
target_include_directories(drivesim_powertrain PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(drivesim_powertrain PUBLIC drivesim_config Eigen3::Eigen)
# glibc's vector maths (libmvec) for the steering's paired Ackermann arctangents (steering.cpp, rt/vector_math.hpp).
target_link_libraries(drivesim_powertrain PRIVATE mvec m drivesim_cpu)
