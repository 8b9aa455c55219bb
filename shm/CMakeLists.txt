# Shared-memory transport: segments, SPSC rings and seqlock slots, used by every process.
add_library(drivesim_shm src/segment.cpp)
add_library(drivesim::shm ALIAS drivesim_shm)
target_include_directories(drivesim_shm PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_features(drivesim_shm PUBLIC cxx_std_20)
# shm_open/shm_unlink live in librt on older glibc (in libc from 2.34; linking rt is harmless).
target_link_libraries(drivesim_shm PUBLIC Threads::Threads rt)

# Cyclone DDS topics (IDL, generated with idlc), staged: wired when the directory exists.
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/dds/CMakeLists.txt AND NOT "shm/dds" IN_LIST DRIVESIM_SKIP_PARTS)
  add_subdirectory(dds)
endif()
