#pragma once
// Choosing the CAN backend by configuration (configure time, not rt-safe): a [bus] table names
// the backend and its endpoint, open_bus() opens it behind the Bus interface.
//
//   [bus]
//   backend = "socketcan"        # or "sim"
//   interface = "can0"           # socketcan: the interface
//   # sim: this endpoint's and the peer's socket paths (absolute), and optional test injection
//   # socket = "/run/drivesim/daq.can"  peer = "/run/drivesim/rig-sim.can"
//   # drop_every_n = 0  loss_probability = 0.0  seed = 1  delay_ms = 0.0

#include <memory>
#include <string>

#include "drivesim/can/bus.hpp"
#include "drivesim/can/sim_bus.hpp"

namespace drivesim::config {
class TableReader;
}

namespace drivesim::can {

enum class BusBackend : std::uint8_t { kSocketCan, kSim };

struct BusSettings {
  BusBackend backend = BusBackend::kSim;
  std::string interface;    // socketcan: e.g. "can0"
  std::string socket_path;  // sim: this endpoint's socket
  std::string peer_path;    // sim: the other endpoint's socket
  SimBusOptions sim;        // sim: injection (tests, drills)
};

// Reads the keys of a [bus] table (only the chosen backend's keys are read, so the other's are
// refused as unknown when the caller finishes the table). Throws config::ConfigError naming
// FILE:LINE:COL and the key. Does not call finish().
BusSettings read_bus_settings(config::TableReader& bus);

// Opens the configured backend; null with `error` naming the backend, the endpoint and the reason.
std::unique_ptr<Bus> open_bus(const BusSettings& s, std::string* error);

}  // namespace drivesim::can
