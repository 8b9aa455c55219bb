# DDS topics (IDL → C with idlc at build time) and drivesim_dds, a small C++ wrapper over
# Cyclone DDS's C API: a participant from a config file, typed writers and readers. Never used
# from the real-time thread: only the bridge and the peers link it.
enable_language(C)  # idlc generates C
find_package(CycloneDDS 0.10 REQUIRED)

idlc_generate(TARGET drivesim_dds_topics FILES ${CMAKE_CURRENT_SOURCE_DIR}/idl/drivesim_topics.idl
              DEFAULT_EXTENSIBILITY final)

add_library(drivesim_dds STATIC src/participant.cpp src/config_check.cpp)
add_library(drivesim::dds ALIAS drivesim_dds)
target_include_directories(drivesim_dds PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
# The generated C sources are compiled here, in drivesim_dds (linked PRIVATE: idlc's INTERFACE
# target would otherwise hand its .c files to every consumer, in directories without C).
target_link_libraries(drivesim_dds PRIVATE drivesim_dds_topics)
target_include_directories(drivesim_dds PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(drivesim_dds PUBLIC CycloneDDS::ddsc drivesim_config Threads::Threads)

# drivesim_state_source: the non-real-time peers' vehicle state, from the core's seqlock or from
# the VehicleState topic (include/drivesim/dds/state_source.hpp). Never linked into rt code.
add_library(drivesim_state_source STATIC src/state_source.cpp)
target_link_libraries(drivesim_state_source PUBLIC drivesim_dds drivesim_shm drivesim_nonrt_common)
