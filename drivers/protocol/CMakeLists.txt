# Wire protocols of the hardware links (docs/protocols/): the cab's serial protocol (COBS,
# CRC-16, streaming decoder), the cab's calibration tables, and the servo DAQ's CAN protocol.
# Pure encode/decode, rt-safe; only the calibration loaders (configure time) read files.
add_library(drivesim_protocol STATIC
  src/crc.cpp
  src/cobs.cpp
  src/cab.cpp
  src/calibration.cpp
  src/daq.cpp)
target_include_directories(drivesim_protocol PUBLIC include)
target_link_libraries(drivesim_protocol PUBLIC drivesim_can_frame drivesim_config)
