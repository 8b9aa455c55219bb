# Recording runs to MCAP (docs/recording.md): the MCAP writer/reader, the telemetry channels,
# `drivesim export` (export_main) and the drivesim-recorder program.

find_package(ZLIB REQUIRED)
find_package(OpenSSL REQUIRED)
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)

add_library(drivesim_mcap STATIC src/mcap_writer.cpp src/mcap_reader.cpp src/telemetry_mcap.cpp
            src/export.cpp src/offline_recording.cpp)
target_include_directories(drivesim_mcap PUBLIC include)
target_link_libraries(drivesim_mcap PUBLIC drivesim_shm drivesim_nonrt_common
                      PRIVATE drivesim_config drivesim_version ZLIB::ZLIB OpenSSL::Crypto
                              PkgConfig::ZSTD)

add_executable(drivesim-recorder app/recorder_main.cpp)
target_link_libraries(drivesim-recorder PRIVATE drivesim_mcap drivesim_config drivesim_nonrt_common
                      drivesim_version)
install(TARGETS drivesim-recorder RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
