// Test helper: sends malformed traffic to a simulated-bus endpoint (the bridge's socket path):
// datagrams that are not simulated-bus frames, and well-formed frames the DAQ protocol refuses
// (a Position frame with a wrong DLC, a Status with an undeclared state, a Fault naming actuator
// 0x42). None of it may change what the bridge publishes; all of it must be counted.
//   nonrt_daq_inject TARGET_SOCKET SELF_SOCKET

#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <string>

#include "drivesim/can/sim_bus.hpp"
#include "drivesim/protocol/daq.hpp"

using namespace drivesim;
namespace pd = protocol::daq;

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: nonrt_daq_inject TARGET_SOCKET SELF_SOCKET\n");
    return 2;
  }
  // Raw garbage.
  const int fd = ::socket(AF_UNIX, SOCK_DGRAM, 0);
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  std::strncpy(a.sun_path, argv[1], sizeof a.sun_path - 1);
  const unsigned char junk[3][8] = {{1, 2, 3, 4, 5}, {0xDE, 0xAD, 0xBE, 0xEF, 0, 0, 0, 0}, {0}};
  int garbage = 0;
  for (const auto& j : junk)
    garbage += ::sendto(fd, j, sizeof j, 0, reinterpret_cast<sockaddr*>(&a), sizeof a) > 0;
  ::close(fd);
  // Frames the protocol refuses.
  std::string err;
  auto bus = can::SimBus::bind(argv[2], argv[1], {}, &err);
  if (!bus) {
    std::fprintf(stderr, "nonrt_daq_inject: %s\n", err.c_str());
    return 1;
  }
  int refused = 0;
  can::Frame f;
  f.id = pd::kPositionId0;
  f.dlc = 7;  // Position is 8 bytes
  refused += bus->send(f) == can::IoStatus::kOk;
  f.id = pd::kStatusId;
  f.dlc = 8;
  f.data = {9, 0, 0, 0, 0, 0, 0, 0};  // state 9: undeclared
  refused += bus->send(f) == can::IoStatus::kOk;
  f.id = pd::kFaultId;
  f.dlc = 4;
  f.data = {0, 0, 2, 0x42, 0, 0, 0, 0};  // actuator 0x42
  refused += bus->send(f) == can::IoStatus::kOk;
  bus->close();
  std::printf("nonrt_daq_inject: %d garbage datagrams, %d refusable frames sent\n", garbage,
              refused);
  return garbage == 3 && refused == 3 ? 0 : 1;
}
