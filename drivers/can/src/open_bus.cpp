#include "drivesim/can/open_bus.hpp"

#include "drivesim/can/socketcan.hpp"
#include "drivesim/config/reader.hpp"

namespace drivesim::can {

BusSettings read_bus_settings(config::TableReader& t) {
  BusSettings s;
  s.backend = t.choice("backend", {"socketcan", "sim"}) == "socketcan" ? BusBackend::kSocketCan
                                                                       : BusBackend::kSim;
  if (s.backend == BusBackend::kSocketCan) {
    s.interface = t.string("interface");
    if (s.interface.empty() || s.interface.size() > 15)
      t.fail("interface", "must be an interface name of 1 … 15 characters");
    return s;
  }
  s.socket_path = t.string("socket");
  s.peer_path = t.string("peer");
  for (const char* key : {"socket", "peer"}) {
    const std::string& p = std::string(key) == "socket" ? s.socket_path : s.peer_path;
    if (p.empty() || p.front() != '/') t.fail(key, "must be an absolute socket path");
    if (p.size() > 107) t.fail(key, "is longer than a UNIX socket path may be (107)");
  }
  if (s.socket_path == s.peer_path) t.fail("peer", "must differ from socket");
  s.sim.drop_every_n = static_cast<std::uint32_t>(t.integer("drop_every_n", 0, 1'000'000, "-", 0));
  s.sim.loss_probability = t.number("loss_probability", {0.0, 1.0}, "-", 0.0);
  s.sim.seed = static_cast<std::uint64_t>(t.integer("seed", 1, INT64_MAX, "-", 1));
  s.sim.delay_ns =
      static_cast<std::int64_t>(t.number("delay_ms", {0.0, 10'000.0}, "ms", 0.0) * 1e6);
  return s;
}

std::unique_ptr<Bus> open_bus(const BusSettings& s, std::string* error) {
  if (s.backend == BusBackend::kSocketCan) return SocketCanBus::open(s.interface, error);
  return SimBus::bind(s.socket_path, s.peer_path, s.sim, error);
}

}  // namespace drivesim::can
