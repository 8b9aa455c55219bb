#pragma once
// One CAN bus interface, two backends behind it: SocketCAN for the rig (socketcan.hpp) and a
// simulated bus between two endpoints, in one process or between processes (sim_bus.hpp), chosen
// by configuration. The servo-DAQ protocol (protocol/daq.hpp) runs unchanged over either.
//
// Opening a backend is configure time (not rt-safe: allocates, reports errors as text).
// send(), receive() and status() are rt-safe in the sense of the rig's non-RT bridge processes:
// no allocation, no locks, no logging, never blocking longer than the timeout asked for (send
// never blocks at all). Errors come back as an IoStatus and are counted in BusStatus.

#include <cstdint>
#include <span>

#include "drivesim/can/frame.hpp"

namespace drivesim::can {

// Accept a frame when (frame.id & mask) == (id & mask), as SocketCAN's CAN_RAW_FILTER. A bus
// accepts any frame until set_filters() is called; an empty filter list accepts nothing.
struct Filter {
  std::uint16_t id = 0;
  std::uint16_t mask = 0;  // 0x7FF: exactly id; 0: anything
};

// Error confinement state of the local controller (ISO 11898-1).
enum class BusState : std::uint8_t {
  kErrorActive = 0,   // normal
  kErrorWarning = 1,  // an error counter reached 96
  kErrorPassive = 2,  // an error counter reached 128
  kBusOff = 3,        // TEC passed 255: the controller is off the bus until restarted
};
const char* to_string(BusState s) noexcept;

struct BusStatus {
  BusState state = BusState::kErrorActive;
  std::uint8_t tx_error_counter = 0;  // TEC as last reported by the controller
  std::uint8_t rx_error_counter = 0;  // REC as last reported by the controller
  std::uint64_t tx_frames = 0;        // frames handed to the bus
  std::uint64_t rx_frames = 0;        // data frames delivered by receive()
  std::uint64_t tx_dropped = 0;      // send() refused: buffer full, bus off, no peer, injected loss
  std::uint64_t rx_dropped = 0;      // frames lost on the way in (socket or controller overflow)
  std::uint64_t rx_invalid = 0;      // malformed frames refused (bad length, extended/remote id)
  std::uint64_t rx_filtered = 0;     // frames the filters refused (simulated bus only)
  std::uint64_t error_frames = 0;    // error frames received from the controller
  std::uint64_t bus_off_events = 0;  // times the controller went bus-off
  std::uint64_t restarts = 0;        // times it came back (controller restarted)
  std::uint64_t protocol_errors = 0;      // bus errors: stuff, form, bit, CRC (error class PROT)
  std::uint64_t ack_errors = 0;           // transmissions nobody acknowledged
  std::uint64_t arbitration_lost = 0;     // lost-arbitration reports
  std::uint64_t controller_problems = 0;  // overflows, warning/passive transitions
  std::uint64_t tx_timeouts = 0;          // driver TX timeouts
  std::uint64_t transceiver_errors = 0;
};

enum class IoStatus : std::uint8_t {
  kOk = 0,
  kTimeout,     // receive(): nothing arrived in time
  kWouldBlock,  // send(): the transmit queue is full, frame not sent (counted in tx_dropped)
  kBusOff,      // send(): the controller is bus-off, frame not sent
  kDropped,     // send(): not delivered (simulated: no peer, or an injected loss)
  kInvalid,     // send(): the frame is not a valid classic 11-bit frame
  kClosed,      // the bus is closed, the peer endpoint is gone, or the interface went away
  kError,       // any other system error (errno in last_errno())
};
const char* to_string(IoStatus s) noexcept;

class Bus {
 public:
  virtual ~Bus() = default;
  Bus() = default;
  Bus(const Bus&) = delete;
  Bus& operator=(const Bus&) = delete;

  // Queues one frame; never blocks.
  virtual IoStatus send(const Frame& f) noexcept = 0;
  // Waits up to timeout_ns (0: just look) for one data frame that passes the filters. Error
  // frames from the controller are consumed here, decoded into status(), and never returned.
  virtual IoStatus receive(Frame& out, std::int64_t timeout_ns) noexcept = 0;
  // Replaces the acceptance filters (configure time). False when the backend refuses them.
  virtual bool set_filters(std::span<const Filter> filters) noexcept = 0;
  virtual BusStatus status() const noexcept = 0;
  // The descriptor to poll for readability (a caller multiplexing several sources), −1 if closed.
  virtual int fd() const noexcept = 0;
  virtual int last_errno() const noexcept = 0;
};

// True when f passes `filters` (the CAN_RAW_FILTER rule).
bool passes(const Frame& f, std::span<const Filter> filters) noexcept;

}  // namespace drivesim::can
