# drivesim_audio: vehicle sound synthesis (pure library: model, state, render), its
# configuration, the telemetry reader, the WAV (libsndfile) and ALSA sinks; drivesim_audio_live:
# rendering from a running core's vehicle state; and the drivesim-audio program (docs/audio.md).
pkg_check_modules(SNDFILE REQUIRED IMPORTED_TARGET sndfile)
pkg_check_modules(ALSA REQUIRED IMPORTED_TARGET alsa)

# The synthesis alone: no I/O, no dependencies beyond the C++ library.
add_library(drivesim_audio_synth STATIC src/synth.cpp)
target_include_directories(drivesim_audio_synth PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_features(drivesim_audio_synth PUBLIC cxx_std_20)

add_library(drivesim_audio STATIC
  src/config.cpp
  src/telemetry.cpp
  src/offline.cpp
  src/wav_sink.cpp
  src/alsa_sink.cpp
)
target_include_directories(drivesim_audio PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(drivesim_audio PUBLIC drivesim_audio_synth drivesim_config
                      PRIVATE PkgConfig::SNDFILE PkgConfig::ALSA)

# Live mode: a peer of the core that reads its vehicle-state seqlock (shared memory).
add_library(drivesim_audio_live STATIC src/live.cpp)
target_include_directories(drivesim_audio_live PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(drivesim_audio_live PUBLIC drivesim_audio drivesim_nonrt_common
                      drivesim_state_source)

add_executable(drivesim-audio app/audio_main.cpp)
target_link_libraries(drivesim-audio PRIVATE drivesim_audio_live drivesim_config drivesim_driver
                      drivesim_version)

include(GNUInstallDirs)
install(TARGETS drivesim-audio RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
