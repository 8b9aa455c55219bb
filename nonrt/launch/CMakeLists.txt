# The service-manager side: the sd_notify protocol (drivesim_notify, on Debian's libsystemd) and
# `drivesim launch`, which runs the services of a launch file with the same protocol where there
# is no systemd (drivesim_launch, and the drivesim-launch program).
pkg_check_modules(LIBSYSTEMD REQUIRED IMPORTED_TARGET libsystemd)

add_library(drivesim_notify STATIC src/notify.cpp)
target_include_directories(drivesim_notify PUBLIC include)
target_link_libraries(drivesim_notify PUBLIC PkgConfig::LIBSYSTEMD Threads::Threads)

add_library(drivesim_launch STATIC src/launch_file.cpp src/supervisor.cpp src/launch_main.cpp)
target_include_directories(drivesim_launch PUBLIC include)
target_link_libraries(drivesim_launch PUBLIC drivesim_notify drivesim_config drivesim_version PkgConfig::TOMLPP)

add_executable(drivesim-launch app/launch_main.cpp)
target_link_libraries(drivesim-launch PRIVATE drivesim_launch)
include(GNUInstallDirs)
install(TARGETS drivesim-launch RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
