# Serial ports for the cab link: one interface, a libserialport backend (real USB/RS-232
# adapters) and a termios backend (any tty, and pseudo-terminals for the simulated cab).
pkg_check_modules(LIBSERIALPORT REQUIRED IMPORTED_TARGET libserialport)

add_library(drivesim_serial STATIC src/port.cpp src/termios_port.cpp src/libserialport_port.cpp
  src/pty_master.cpp src/cab_link.cpp)
target_include_directories(drivesim_serial PUBLIC include)
target_link_libraries(drivesim_serial PUBLIC drivesim_config drivesim_protocol
  PRIVATE PkgConfig::LIBSERIALPORT)
