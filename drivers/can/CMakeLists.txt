# CAN: the classic frame type (header-only, shared with the DAQ protocol), one bus interface, the
# SocketCAN backend and the simulated bus (UNIX-domain sockets, loss/delay injection).
add_library(drivesim_can_frame INTERFACE)
target_include_directories(drivesim_can_frame INTERFACE include)

add_library(drivesim_can STATIC src/bus.cpp src/socketcan.cpp src/sim_bus.cpp src/open_bus.cpp)
target_include_directories(drivesim_can PUBLIC include)
target_link_libraries(drivesim_can PUBLIC drivesim_can_frame drivesim_config)
