# Tests of drivers/ (mirrors the source): protocols, serial ports, CAN.
add_subdirectory(protocol)
add_subdirectory(serial)
add_subdirectory(can)
add_subdirectory(fuzz)
