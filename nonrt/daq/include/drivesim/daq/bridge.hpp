#pragma once
// The host side of the servo-DAQ link (drivesim-daq, docs/daq.md), as pure conversions the
// process drives from its 1 kHz loop:
//   CommandEncoder    the core's ActuatorCommand → the cycle's two ValveCommand frames (and
//                     Control frames), with the host's cycle counter;
//   FeedbackAssembler Position / Pressure / Status / Fault frames → one ActuatorFeedback per
//                     complete fresh position sample, force from the chamber pressures and the
//                     cylinder areas, kDaq* status bits from the DAQ's status and fault frames.
// Everything here is noexcept, allocation-free and clock-free (time is passed in): rt-safe.

#include <array>
#include <cstdint>

#include "drivesim/can/frame.hpp"
#include "drivesim/protocol/daq.hpp"
#include "drivesim/shm/messages.hpp"

namespace drivesim::daq {

namespace pd = protocol::daq;

// The cylinder areas the force is computed with (the platform file's [actuators]: one cylinder
// type for all six struts).
struct CylinderAreas {
  double cap_m2 = 0;  // A_a, piston (chamber a) [m²]
  double rod_m2 = 0;  // A_b, annulus (chamber b) [m²]
};

// ---- host → DAQ -----------------------------------------------------------------------------
struct CommandCounters {
  std::uint64_t cycles = 0;    // valve-command pairs encoded
  std::uint64_t refused = 0;   // commands the encoder refused (non-finite or outside [−1, 1]):
                               // sent as nulled valves with the enable flag cleared
  std::uint64_t controls = 0;  // control frames encoded
};

class CommandEncoder {
 public:
  // The next cycle's pair: the host counter advances by one per call. `allow_enable` false
  // forces the enable flag off (valves nulled) whatever the core asked. Never fails: a command
  // the protocol refuses is replaced by nulled valves, enable off, and counted.
  void encode(const shm::ActuatorCommand& c, bool allow_enable,
              std::array<can::Frame, 2>& out) noexcept;
  // A Control frame for all six actuators, carrying the counter of the last pair.
  can::Frame control(pd::DaqCommand command) noexcept;
  std::uint8_t counter() const noexcept { return counter_; }
  const CommandCounters& counters() const noexcept { return n_; }

 private:
  std::uint8_t counter_ = 0;
  CommandCounters n_;
};

// ---- DAQ → host -----------------------------------------------------------------------------
struct FeedbackCounters {
  std::uint64_t position = 0, pressure = 0, status = 0, fault = 0;  // frames accepted
  std::uint64_t stale = 0;       // refused: counter repeated or went back
  std::uint64_t refused = 0;     // refused: wrong DLC or raw value out of range
  std::uint64_t unknown = 0;     // ids that are not DAQ → host frames
  std::uint64_t gaps = 0;        // fresh Position frames after a gap in their counter
  std::uint64_t lost = 0;        // Position counter values skipped (both groups summed)
  std::uint64_t samples = 0;     // complete position samples published
  std::uint64_t incomplete = 0;  // position frames overwritten before their partner arrived
};

class FeedbackAssembler {
 public:
  explicit FeedbackAssembler(const CylinderAreas& areas) noexcept : areas_(areas) {}

  // One received frame (time `now_ns`, CLOCK_MONOTONIC): decoded, counter-checked per id,
  // stored. kNone when accepted; kWrongId for a frame that is not DAQ → host.
  pd::DaqError accept(const can::Frame& f, std::int64_t now_ns) noexcept;

  // A complete fresh position sample is waiting: both groups' Position frames with the same
  // DAQ counter, not yet taken, and each chamber's pressure seen at least once.
  bool sample_ready() const noexcept;
  // Fills `fb` (length, force, status, time_ns = now_ns; seq is the caller's) and consumes the
  // sample. False (and `fb` untouched) when none is ready.
  bool take(shm::ActuatorFeedback& fb, std::int64_t now_ns) noexcept;

  // kDaq* bits now: kDaqEnabled while the DAQ's status says enabled, kDaqWatchdogEngaged while
  // it says watchdog hold, kDaqFault while it says fault or reports latched fault bits, after a
  // Fault frame until a status without faults, and when the status stopped (kStatusTimeoutNs).
  std::uint32_t status_bits(std::int64_t now_ns) const noexcept;

  bool have_status() const noexcept { return have_status_; }
  const pd::StatusFrame& last_status() const noexcept { return status_; }
  const pd::FaultFrame& last_fault() const noexcept { return fault_; }
  // Time of the last accepted Position frame (0: none yet) [ns].
  std::int64_t last_position_ns() const noexcept { return last_position_ns_; }
  const FeedbackCounters& counters() const noexcept { return n_; }
  // The DAQ cycle counter of the last sample taken: the DAQ samples at 1 kHz, so counter steps
  // are its sample times (the arrival times carry the bus's and the scheduler's jitter).
  std::uint8_t taken_counter() const noexcept { return taken_counter_; }
  // The Position trackers' totals folded into counters() (gaps, lost).
  void update_counter_totals() noexcept;

 private:
  CylinderAreas areas_;
  std::array<pd::CounterTracker, 2> pos_track_{};
  std::array<pd::CounterTracker, 4> pres_track_{};  // a0, a1, b0, b1
  pd::CounterTracker status_track_{};
  std::array<std::array<double, pd::kPerFrame>, 2> length_{};
  std::array<std::uint8_t, 2> pos_counter_{};
  std::array<bool, 2> pos_have_{};
  std::array<std::array<double, pd::kPerFrame>, 4> pressure_{};  // a0, a1, b0, b1
  std::uint8_t pressure_seen_ = 0;                               // bit per pressure id
  pd::StatusFrame status_{};
  bool have_status_ = false;
  std::int64_t status_ns_ = 0;
  pd::FaultFrame fault_{};
  bool fault_pending_ = false;  // a Fault frame not yet followed by a status without faults
  std::int64_t last_position_ns_ = 0;
  std::uint8_t taken_counter_ = 0;
  FeedbackCounters n_;
};

}  // namespace drivesim::daq
