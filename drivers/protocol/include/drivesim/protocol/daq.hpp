#pragma once
// The servo DAQ's CAN protocol (docs/protocols/daq.md): classic CAN 2.0A frames at 1 Mbit/s on a
// 1 kHz cycle between the host (drivesim-daq) and the six actuators' servo amplifiers and
// transducers (or drivesim-rig-sim). The wire layouts are declared once in `wire::` (little-
// endian, naturally aligned, no padding), with scale and unit on every field; the frame structs
// above them are the same content in SI units. encode() refuses values out of range, decode()
// refuses a wrong id, a wrong DLC, a raw value outside its declaration and (with a tracker) a
// stale counter. Everything here is pure and rt-safe.

#include <array>
#include <bit>
#include <cstddef>
#include <cstdint>
#include <type_traits>

#include "drivesim/can/frame.hpp"

namespace drivesim::protocol::daq {

static_assert(std::endian::native == std::endian::little,
              "the DAQ wire structs are the little-endian layout; add byte swapping for this host");

inline constexpr int kActuators = 6;
inline constexpr int kPerFrame = 3;  // actuators per valve/position/pressure frame (two groups)

// ---- identifiers (lower id wins arbitration) --------------------------------------------------
inline constexpr std::uint16_t kFaultId = 0x080;          // DAQ → host, event
inline constexpr std::uint16_t kControlId = 0x100;        // host → DAQ, on demand
inline constexpr std::uint16_t kValveCommandId0 = 0x110;  // host → DAQ, 1 kHz, actuators 0–2
inline constexpr std::uint16_t kValveCommandId1 = 0x111;  //                    actuators 3–5
inline constexpr std::uint16_t kPositionId0 = 0x180;      // DAQ → host, 1 kHz, actuators 0–2
inline constexpr std::uint16_t kPositionId1 = 0x181;      //                    actuators 3–5
inline constexpr std::uint16_t kPressureAId0 = 0x190;     // DAQ → host, 500 Hz (even counters)
inline constexpr std::uint16_t kPressureAId1 = 0x191;     //   chamber a (cap side)
inline constexpr std::uint16_t kPressureBId0 = 0x192;     // DAQ → host, 500 Hz (odd counters)
inline constexpr std::uint16_t kPressureBId1 = 0x193;     //   chamber b (rod side)
inline constexpr std::uint16_t kStatusId = 0x1A0;         // DAQ → host, 100 Hz

// ---- timing ------------------------------------------------------------------------------------
inline constexpr std::int64_t kCyclePeriodNs = 1'000'000;      // 1 kHz cycle [ns]
inline constexpr std::int64_t kCommandTimeoutNs = 50'000'000;  // DAQ: no fresh command → hold
inline constexpr std::int64_t kFeedbackTimeoutNs = 5'000'000;  // host: no fresh position → fault
inline constexpr std::int64_t kStatusPeriodNs = 10'000'000;    // status frame period [ns]
inline constexpr std::int64_t kStatusTimeoutNs = 50'000'000;   // host: no status → fault

// ---- scaling -----------------------------------------------------------------------------------
inline constexpr double kCommandScale = 32767.0;       // valve command per unit (−1 … 1)
inline constexpr double kLengthOffsetM = 1.0;          // strut length at raw 0 [m]
inline constexpr double kLengthLsbM = 20e-6;           // strut length per count [m] (20 µm)
inline constexpr double kPressureLsbPa = 500.0;        // pressure per count [Pa]
inline constexpr std::uint16_t kSensorFault = 0xFFFF;  // raw length/pressure: transducer fault
inline constexpr double kMinLengthM = kLengthOffsetM;  // 1.000 00 m
inline constexpr double kMaxLengthM = kLengthOffsetM + 65534 * kLengthLsbM;  // 2.310 68 m
inline constexpr double kMaxPressurePa = 65534 * kPressureLsbPa;             // 32.767 MPa

// ---- the wire layouts, declared once -----------------------------------------------------------
namespace wire {
// ValveCommand flags bits.
inline constexpr std::uint8_t kFlagEnable = 1u << 0;  // drive the valves; 0 = null them (closed)

struct ValveCommand {               // kValveCommandId0/1, DLC 8
  std::int16_t command[kPerFrame];  // normalised spool command ×32767, + extends [−32767 … 32767]
  std::uint8_t counter;             // host cycle counter, +1 per cycle, wraps
  std::uint8_t flags;               // kFlag* bits, others zero
};
struct Position {                   // kPositionId0/1, DLC 8
  std::uint16_t length[kPerFrame];  // strut length = 1.0 m + raw × 20 µm; 0xFFFF = fault [m]
  std::uint8_t counter;             // DAQ cycle counter, +1 per cycle, wraps
  std::uint8_t enabled;             // bit i: actuator (group·3 + i) valve enabled; bits 3–7 zero
};
struct Pressure {                     // kPressure{A,B}Id0/1, DLC 8
  std::uint16_t pressure[kPerFrame];  // chamber pressure (gauge) = raw × 500 Pa; 0xFFFF = fault
  std::uint8_t counter;               // DAQ cycle counter of the cycle sampled
  std::uint8_t reserved;              // zero
};
struct Status {                   // kStatusId, DLC 8
  std::uint8_t state;             // DaqState
  std::uint8_t enabled_mask;      // bit i: actuator i enabled; bits 6–7 zero
  std::uint16_t faults;           // kFault* bits latched in the DAQ
  std::uint8_t counter;           // DAQ cycle counter
  std::uint8_t command_age_ms;    // time since the last fresh valve command, saturates [ms]
  std::uint16_t supply_pressure;  // supply pressure (gauge) = raw × 500 Pa; 0xFFFF = fault
};
struct Fault {            // kFaultId, DLC 4
  std::uint16_t faults;   // kFault* bits latched after this event
  std::uint8_t code;      // the kFault* bit number that was raised (0 … 15)
  std::uint8_t actuator;  // 0 … 5, or 0xFF for the DAQ as a whole
};
struct Control {               // kControlId, DLC 4
  std::uint8_t command;        // DaqCommand
  std::uint8_t actuator_mask;  // bit i: actuator i; bits 6–7 zero
  std::uint8_t counter;        // host cycle counter
  std::uint8_t reserved;       // zero
};

template <class T>
inline constexpr bool kIsWireLayout =
    std::is_trivially_copyable_v<T>&& std::has_unique_object_representations_v<T> && sizeof(T) <= 8;
static_assert(kIsWireLayout<ValveCommand> && sizeof(ValveCommand) == 8);
static_assert(kIsWireLayout<Position> && sizeof(Position) == 8);
static_assert(kIsWireLayout<Pressure> && sizeof(Pressure) == 8);
static_assert(kIsWireLayout<Status> && sizeof(Status) == 8);
static_assert(kIsWireLayout<Fault> && sizeof(Fault) == 4);
static_assert(kIsWireLayout<Control> && sizeof(Control) == 4);
}  // namespace wire

// ---- values
// --------------------------------------------------------------------------------------
enum class DaqState : std::uint8_t {
  kDisabled = 0,      // valves nulled, waiting for enable
  kEnabled = 1,       // following valve commands
  kFault = 2,         // a fault latched: valves nulled until kClearFaults then kEnable
  kWatchdogHold = 3,  // commands stopped for kCommandTimeoutNs: valves closed, holding
};
inline constexpr std::uint8_t kDaqStateMax = 3;

enum class DaqCommand : std::uint8_t {
  kDisable = 0,
  kEnable = 1,
  kClearFaults = 2,
};
inline constexpr std::uint8_t kDaqCommandMax = 2;

// Fault bits (wire::Status.faults, wire::Fault.faults); the bit number is wire::Fault.code.
inline constexpr std::uint16_t kFaultPositionSensor = 1u << 0;
inline constexpr std::uint16_t kFaultPressureSensor = 1u << 1;
inline constexpr std::uint16_t kFaultCommandTimeout = 1u << 2;  // the DAQ's watchdog fired
inline constexpr std::uint16_t kFaultStrokeLimit = 1u << 3;     // a strut near an end stop
inline constexpr std::uint16_t kFaultSupplyPressure = 1u << 4;  // supply outside its band
inline constexpr std::uint16_t kFaultAmplifier = 1u << 5;       // servo amplifier fault
inline constexpr std::uint16_t kFaultEstop = 1u << 6;           // hardwired e-stop chain open
inline constexpr std::uint16_t kFaultBusOff = 1u << 7;          // DAQ's CAN controller recovered
inline constexpr std::uint8_t kFaultActuatorNone = 0xFF;        // wire::Fault.actuator: whole DAQ

enum class Chamber : std::uint8_t { kA = 0, kB = 1 };  // a = cap side, b = rod side

// ---- frames in SI units
// --------------------------------------------------------------------------
struct ValveCommandFrame {
  std::uint8_t group = 0;                   // 0: actuators 0–2, 1: actuators 3–5
  std::array<double, kPerFrame> command{};  // normalised spool command, + extends [−1 … 1]
  std::uint8_t counter = 0;                 // host cycle counter
  bool enable = false;                      // drive the valves (false: null them)
};
struct PositionFrame {
  std::uint8_t group = 0;
  std::array<double, kPerFrame> length_m{};  // strut length [m]; NaN = transducer fault
  std::uint8_t counter = 0;                  // DAQ cycle counter
  std::uint8_t enabled = 0;                  // bit i: actuator group·3 + i enabled
};
struct PressureFrame {
  std::uint8_t group = 0;
  Chamber chamber = Chamber::kA;
  std::array<double, kPerFrame> pressure_pa{};  // gauge pressure [Pa]; NaN = sensor fault
  std::uint8_t counter = 0;
};
struct StatusFrame {
  DaqState state = DaqState::kDisabled;
  std::uint8_t enabled_mask = 0;
  std::uint16_t faults = 0;
  std::uint8_t counter = 0;
  std::uint8_t command_age_ms = 0;  // [ms], 255 = 255 ms or more
  double supply_pressure_pa = 0;    // gauge [Pa]; NaN = sensor fault
};
struct FaultFrame {
  std::uint16_t faults = 0;
  std::uint8_t code = 0;  // bit number 0 … 15
  std::uint8_t actuator = kFaultActuatorNone;
};
struct ControlFrame {
  DaqCommand command = DaqCommand::kDisable;
  std::uint8_t actuator_mask = 0;
  std::uint8_t counter = 0;
};

enum class DaqError : std::uint8_t {
  kNone = 0,
  kWrongId,   // the frame's id is not one this message uses
  kWrongDlc,  // the frame's data length differs from the message's
  kRange,     // a value (SI on encode, raw on decode) outside its declaration
  kStale,     // the counter repeated or went back: the sender's cycle did not advance
};
const char* to_string(DaqError e) noexcept;

DaqError encode(const ValveCommandFrame& m, can::Frame& out) noexcept;
DaqError encode(const PositionFrame& m, can::Frame& out) noexcept;
DaqError encode(const PressureFrame& m, can::Frame& out) noexcept;
DaqError encode(const StatusFrame& m, can::Frame& out) noexcept;
DaqError encode(const FaultFrame& m, can::Frame& out) noexcept;
DaqError encode(const ControlFrame& m, can::Frame& out) noexcept;

DaqError decode(const can::Frame& f, ValveCommandFrame& out) noexcept;
DaqError decode(const can::Frame& f, PositionFrame& out) noexcept;
DaqError decode(const can::Frame& f, PressureFrame& out) noexcept;
DaqError decode(const can::Frame& f, StatusFrame& out) noexcept;
DaqError decode(const can::Frame& f, FaultFrame& out) noexcept;
DaqError decode(const can::Frame& f, ControlFrame& out) noexcept;

// Freshness of one sender's 8-bit cycle counter on one frame id. A counter that advanced by
// 1 … 128 is fresh (an advance > 1 is a gap: frames lost, counted); one that repeated or went back
// by 1 … 127 is stale and refused. The first counter after construction or reset() is fresh.
class CounterTracker {
 public:
  DaqError check(std::uint8_t counter) noexcept;
  void reset() noexcept { have_ = false; }
  std::uint64_t gaps() const noexcept { return gaps_; }    // fresh counters after a gap
  std::uint64_t lost() const noexcept { return lost_; }    // counter values skipped (sum)
  std::uint64_t stale() const noexcept { return stale_; }  // refused counters

 private:
  bool have_ = false;
  std::uint8_t last_ = 0;
  std::uint64_t gaps_ = 0;
  std::uint64_t lost_ = 0;
  std::uint64_t stale_ = 0;
};

// decode() and then the counter check; `tracker` is updated only when the frame decodes.
template <class M>
DaqError decode(const can::Frame& f, M& out, CounterTracker& tracker) noexcept {
  M m;
  const DaqError e = decode(f, m);
  if (e != DaqError::kNone) return e;
  const DaqError c = tracker.check(m.counter);
  if (c != DaqError::kNone) return c;
  out = m;
  return DaqError::kNone;
}

// All six actuators' commands as the two frames of one cycle.
DaqError encode_valve_commands(const std::array<double, kActuators>& command, std::uint8_t counter,
                               bool enable, std::array<can::Frame, 2>& out) noexcept;

}  // namespace drivesim::protocol::daq
