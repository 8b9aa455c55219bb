// libFuzzer target for the DAQ protocol's decoders (drivers/protocol/src/daq.cpp). Any frame into
// every decoder: a declared result, never a crash; whatever is accepted re-encodes to the same
// payload; a counter tracker fed the accepted counters never accepts a repeat.
#include <cstddef>
#include <cstdint>
#include <cstring>

#include "drivesim/protocol/daq.hpp"

using namespace drivesim;
using namespace drivesim::protocol::daq;

namespace {

void check(bool ok) {
  if (!ok) __builtin_trap();
}

int accepted_counter = -1;

template <class M>
void one(const can::Frame& f, CounterTracker& t) {
  M m;
  const DaqError e = decode(f, m);
  check(static_cast<int>(e) <= static_cast<int>(DaqError::kStale));
  check(e != DaqError::kStale);  // only the tracking overload answers stale
  if (e != DaqError::kNone) return;
  can::Frame g;
  check(encode(m, g) == DaqError::kNone);
  check(can::same_payload(f, g));
  if constexpr (requires(M x) { x.counter; }) {
    M tracked;
    const DaqError te = decode(f, tracked, t);
    if (te == DaqError::kNone) {
      check(accepted_counter != m.counter);  // fresh means not the last accepted counter
      accepted_counter = m.counter;
    } else {
      check(te == DaqError::kStale);
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  CounterTracker t;
  accepted_counter = -1;
  // Frames of 11 bytes each: id (2, masked to 11 bits), dlc (1, 0 … 8), data (8).
  for (std::size_t at = 0; at + 11 <= size; at += 11) {
    can::Frame f;
    std::uint16_t id;
    std::memcpy(&id, data + at, 2);
    f.id = static_cast<std::uint16_t>(id & 0x7FF);
    f.dlc = static_cast<std::uint8_t>(data[at + 2] % 9);
    std::memcpy(f.data.data(), data + at + 3, f.dlc);
    one<ValveCommandFrame>(f, t);
    one<PositionFrame>(f, t);
    one<PressureFrame>(f, t);
    one<StatusFrame>(f, t);
    one<FaultFrame>(f, t);
    one<ControlFrame>(f, t);
  }
  return 0;
}
