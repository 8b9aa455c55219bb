#include "drivesim/can/bus.hpp"

namespace drivesim::can {

const char* to_string(BusState s) noexcept {
  switch (s) {
    case BusState::kErrorActive:
      return "error-active";
    case BusState::kErrorWarning:
      return "error-warning";
    case BusState::kErrorPassive:
      return "error-passive";
    case BusState::kBusOff:
      return "bus-off";
  }
  return "?";
}

const char* to_string(IoStatus s) noexcept {
  switch (s) {
    case IoStatus::kOk:
      return "ok";
    case IoStatus::kTimeout:
      return "timeout";
    case IoStatus::kWouldBlock:
      return "transmit queue full";
    case IoStatus::kBusOff:
      return "bus-off";
    case IoStatus::kDropped:
      return "dropped (no peer or injected loss)";
    case IoStatus::kInvalid:
      return "invalid frame";
    case IoStatus::kClosed:
      return "closed";
    case IoStatus::kError:
      return "system error";
  }
  return "?";
}

bool passes(const Frame& f, std::span<const Filter> filters) noexcept {
  for (const Filter& flt : filters)
    if ((f.id & flt.mask) == (flt.id & flt.mask)) return true;
  return false;
}

}  // namespace drivesim::can
