#pragma once
// The cab link's wire protocol (docs/protocols/cab.md), declared once: every message is a
// little-endian fixed layout whose C++ struct *is* the wire layout (naturally aligned, no padding:
// checked below), with the unit and scale on every field.
//
// A frame on the wire:  0x00 COBS( header | body | crc16 ) 0x00
//   header  4 bytes: version u8 (kCabProtocolVersion), type u8 (CabMessageType), seq u16
//   body    the message struct, size fixed by the type
//   crc16   CRC-16/CCITT-FALSE over header and body, little-endian
// The leading 0x00 ends any garbage before the frame, so at most the garbage itself is lost;
// back-to-back delimiters are not errors. Each direction has one sequence counter (u16, wraps)
// incremented per frame, whatever its type.
//
// Everything here is pure and rt-safe (no allocation, no I/O, no exceptions): encode into a
// caller's buffer, decode from bytes. The streaming decoder keeps its state in the object.

#include <bit>
#include <cstddef>
#include <cstdint>
#include <span>
#include <type_traits>
#include <variant>

namespace drivesim::protocol {

static_assert(std::endian::native == std::endian::little,
              "the cab structs are the little-endian wire layout; add byte swapping for this host");

inline constexpr std::uint8_t kCabProtocolVersion = 1;

enum class CabMessageType : std::uint8_t {
  // cab → host
  kInputs = 0x01,  // CabInputs, every cab cycle (1 kHz)
  kStatus = 0x02,  // CabStatus, 10 Hz and on any change of status or faults
  // host → cab
  kTorque = 0x81,     // TorqueCommand, 1 kHz (the cab ramps the motor to zero after 50 ms without)
  kPedalFeel = 0x82,  // PedalFeel, on change and 1 Hz
  kInstruments = 0x83,  // Instruments, 50 Hz
  kControl = 0x84,      // HostControl, on demand
};

inline constexpr std::size_t kCabHeaderBytes = 4;
inline constexpr std::size_t kCabCrcBytes = 2;

// ---- cab → host --------------------------------------------------------------------------------

// CabInputs.gear and Instruments.selector: the gear selector (same values as shm::GearSelector).
inline constexpr std::uint8_t kCabGearPark = 0;
inline constexpr std::uint8_t kCabGearReverse = 1;
inline constexpr std::uint8_t kCabGearNeutral = 2;
inline constexpr std::uint8_t kCabGearDrive = 3;
inline constexpr std::uint8_t kCabGearMax = kCabGearDrive;

// CabInputs.buttons bits.
inline constexpr std::uint16_t kCabButtonHorn = 1u << 0;
inline constexpr std::uint16_t kCabButtonIndicatorLeft = 1u << 1;
inline constexpr std::uint16_t kCabButtonIndicatorRight = 1u << 2;
inline constexpr std::uint16_t kCabButtonHighBeam = 1u << 3;
inline constexpr std::uint16_t kCabButtonWiper = 1u << 4;
inline constexpr std::uint16_t kCabButtonHazard = 1u << 5;
inline constexpr std::uint16_t kCabButtonParkingBrake = 1u << 6;
inline constexpr std::uint16_t kCabButtonStart = 1u << 7;  // experiment console: operator "go"

// The driver's controls as the cab's microcontroller sampled them (raw; calibrated on the host by
// the cab file's tables, see calibration.hpp).
struct CabInputs {
  static constexpr CabMessageType kType = CabMessageType::kInputs;
  std::uint32_t cab_time_us;         // cab MCU free-running clock at sampling, wraps [µs]
  std::int32_t steering_counts;      // steering-wheel encoder, + = wheel turned left [counts]
  std::uint16_t accelerator_counts;  // accelerator pedal sensor, rises with travel [counts]
  std::uint16_t brake_counts;        // brake pedal sensor, rises with travel [counts]
  std::uint16_t clutch_counts;       // clutch pedal sensor, rises with travel [counts]
  std::uint8_t gear;                 // selector position, kCabGear* (0 … kCabGearMax)
  std::uint8_t estop;                // 1 = e-stop button pressed, 0 = released (nothing else)
  std::uint16_t buttons;             // kCabButton* bits
  std::uint16_t reserved;            // zero
};

// CabStatus.status bits.
inline constexpr std::uint16_t kCabStatusMotorEnabled = 1u << 0;   // steering motor drive on
inline constexpr std::uint16_t kCabStatusIndexFound = 1u << 1;     // steering encoder index seen
inline constexpr std::uint16_t kCabStatusHostTimeout = 1u << 2;    // no TorqueCommand for 50 ms
inline constexpr std::uint16_t kCabStatusTorqueLimited = 1u << 3;  // cab clipped the torque
// CabStatus.faults bits (latched until HostControl kCabCommandClearFaults).
inline constexpr std::uint16_t kCabFaultSteeringEncoder = 1u << 0;
inline constexpr std::uint16_t kCabFaultAcceleratorSensor = 1u << 1;
inline constexpr std::uint16_t kCabFaultBrakeSensor = 1u << 2;
inline constexpr std::uint16_t kCabFaultClutchSensor = 1u << 3;
inline constexpr std::uint16_t kCabFaultMotorOvercurrent = 1u << 4;
inline constexpr std::uint16_t kCabFaultMotorOvertemp = 1u << 5;
inline constexpr std::uint16_t kCabFaultSupplyUndervoltage = 1u << 6;
inline constexpr std::uint16_t kCabFaultWatchdogReset = 1u << 7;  // MCU restarted by its watchdog
inline constexpr std::uint16_t kCabFaultRxOverflow = 1u << 8;     // cab's UART receiver overran

// The cab microcontroller's health.
struct CabStatus {
  static constexpr CabMessageType kType = CabMessageType::kStatus;
  std::uint32_t uptime_ms;         // since the MCU's last reset [ms]
  std::uint16_t status;            // kCabStatus* bits
  std::uint16_t faults;            // kCabFault* bits
  std::int16_t motor_current_ma;   // steering motor current, signed like the torque [mA]
  std::int16_t board_temp_c_x100;  // board temperature [0.01 °C]
  std::uint16_t supply_mv;         // motor supply voltage [mV]
  std::uint16_t rx_errors;         // frames the cab rejected since reset, wraps [frames]
  std::uint16_t firmware_version;  // cab firmware build
  std::uint16_t reserved;          // zero
};

// ---- host → cab --------------------------------------------------------------------------------

inline constexpr double kTorqueScale = 1000.0;  // TorqueCommand.torque_nm_x1000 per N·m

// The steering reaction torque the cab's motor is to apply to the wheel.
struct TorqueCommand {
  static constexpr CabMessageType kType = CabMessageType::kTorque;
  std::int16_t torque_nm_x1000;  // torque on the wheel, + turns it left [0.001 N·m] (±32.767 N·m)
  std::uint8_t enable;           // 1 = motor drive on, 0 = motor off (wheel free); nothing else
  std::uint8_t reserved;         // zero
  std::uint16_t echo_seq;        // seq of the newest CabInputs the host had used (latency probe)
  std::uint16_t reserved2;       // zero
};

// The pedal actuators' force law: F = preload + stiffness·x + damping·ẋ + friction·sign(ẋ).
struct PedalFeelParams {
  std::uint16_t preload_n_x10;         // force at rest [0.1 N]
  std::uint16_t stiffness_n_per_m;     // spring rate [N/m]
  std::uint16_t damping_ns_per_m_x10;  // viscous damping [0.1 N·s/m]
  std::uint16_t friction_n_x10;        // Coulomb friction [0.1 N]
};
struct PedalFeel {
  static constexpr CabMessageType kType = CabMessageType::kPedalFeel;
  PedalFeelParams accelerator;
  PedalFeelParams brake;
  PedalFeelParams clutch;
};

// Instruments.lamps bits.
inline constexpr std::uint16_t kLampIndicatorLeft = 1u << 0;
inline constexpr std::uint16_t kLampIndicatorRight = 1u << 1;
inline constexpr std::uint16_t kLampHighBeam = 1u << 2;
inline constexpr std::uint16_t kLampAbs = 1u << 3;
inline constexpr std::uint16_t kLampCheckEngine = 1u << 4;
inline constexpr std::uint16_t kLampOilPressure = 1u << 5;
inline constexpr std::uint16_t kLampBattery = 1u << 6;
inline constexpr std::uint16_t kLampParkingBrake = 1u << 7;
inline constexpr std::uint16_t kLampSeatbelt = 1u << 8;
inline constexpr std::uint16_t kLampEstop = 1u << 9;  // rig stopped (e-stop latched in the core)

inline constexpr double kSpeedScale = 100.0;       // Instruments.speed_mps_x100 per m/s
inline constexpr double kEngineSpeedScale = 10.0;  // Instruments.engine_speed_radps_x10 per rad/s

// What the instrument panel shows.
struct Instruments {
  static constexpr CabMessageType kType = CabMessageType::kInstruments;
  std::uint16_t speed_mps_x100;          // speed over ground, magnitude [0.01 m/s]
  std::uint16_t engine_speed_radps_x10;  // engine speed [0.1 rad/s]
  std::uint16_t lamps;                   // kLamp* bits
  std::uint8_t selector;                 // selector shown, kCabGear* (0 … kCabGearMax)
  std::int8_t gear;                      // engaged gear: −1 reverse, 0 neutral, 1 … 9
};

// HostControl.command values.
inline constexpr std::uint8_t kCabCommandNone = 0;
inline constexpr std::uint8_t kCabCommandClearFaults = 1;
inline constexpr std::uint8_t kCabCommandFindIndex = 2;  // turn the wheel slowly to its index
inline constexpr std::uint8_t kCabCommandMax = kCabCommandFindIndex;

struct HostControl {
  static constexpr CabMessageType kType = CabMessageType::kControl;
  std::uint8_t command;     // kCabCommand* (0 … kCabCommandMax)
  std::uint8_t reserved0;   // zero
  std::uint16_t reserved1;  // zero
};

// Layout checks: each struct is trivially copyable, has no padding, and has the documented size.
template <class T>
inline constexpr bool kIsWireLayout =
    std::is_trivially_copyable_v<T>&& std::has_unique_object_representations_v<T>;
static_assert(kIsWireLayout<CabInputs> && sizeof(CabInputs) == 20);
static_assert(kIsWireLayout<CabStatus> && sizeof(CabStatus) == 20);
static_assert(kIsWireLayout<TorqueCommand> && sizeof(TorqueCommand) == 8);
static_assert(kIsWireLayout<PedalFeel> && sizeof(PedalFeel) == 24);
static_assert(kIsWireLayout<Instruments> && sizeof(Instruments) == 8);
static_assert(kIsWireLayout<HostControl> && sizeof(HostControl) == 4);

using CabMessage =
    std::variant<CabInputs, CabStatus, TorqueCommand, PedalFeel, Instruments, HostControl>;

struct CabFrame {
  std::uint16_t seq = 0;  // sender's sequence number
  CabMessage message;
};

inline constexpr std::size_t kCabMaxBodyBytes = sizeof(PedalFeel);
inline constexpr std::size_t kCabMaxPacketBytes = kCabHeaderBytes + kCabMaxBodyBytes + kCabCrcBytes;
// The most bytes one frame takes on the wire, COBS overhead and both 0x00 delimiters included.
inline constexpr std::size_t kCabMaxFrameBytes = kCabMaxPacketBytes + 1 + 2;
static_assert(kCabMaxFrameBytes == 33, "docs/protocols/cab.md states 33");

// Body size of a message type; 0 for an unknown type.
std::size_t cab_body_size(std::uint8_t type) noexcept;

// Field ranges: false when a field holds a value outside its declaration (a reserved field not
// zero, a flag other than 0/1, an enum out of range). Decoding refuses such a frame; encoding too.
bool cab_valid(const CabInputs& m) noexcept;
bool cab_valid(const CabStatus& m) noexcept;
bool cab_valid(const TorqueCommand& m) noexcept;
bool cab_valid(const PedalFeel& m) noexcept;
bool cab_valid(const Instruments& m) noexcept;
bool cab_valid(const HostControl& m) noexcept;
bool cab_valid(const CabMessage& m) noexcept;

// Encodes one frame (0x00, COBS bytes, 0x00) into `out`. Returns the bytes
// written, or 0 when a field is out of range or `out` is smaller than kCabMaxFrameBytes needs.
std::size_t encode_cab_frame(const CabMessage& m, std::uint16_t seq,
                             std::span<std::uint8_t> out) noexcept;

enum class CabDecodeError : std::uint8_t {
  kNone = 0,
  kFraming,      // not valid COBS, empty, too long, or shorter than header + CRC
  kCrc,          // CRC mismatch
  kVersion,      // protocol version differs from kCabProtocolVersion
  kUnknownType,  // message type not in CabMessageType
  kLength,       // body size does not match the type
  kRange,        // a field outside its declared range
};
const char* to_string(CabDecodeError e) noexcept;

// Decodes one frame's COBS bytes (without the 0x00 delimiter).
CabDecodeError decode_cab_frame(std::span<const std::uint8_t> cobs_bytes, CabFrame& out) noexcept;

// Sequence counter of one sender: next() gives 0, 1, 2, … and wraps.
class CabSequence {
 public:
  std::uint16_t next() noexcept { return seq_++; }

 private:
  std::uint16_t seq_ = 0;
};

// What the stream decoder saw since construction or reset_counters().
struct CabLinkCounters {
  std::uint64_t bytes = 0;               // bytes fed
  std::uint64_t frames = 0;              // good frames delivered
  std::uint64_t framing_errors = 0;      // CabDecodeError::kFraming (includes oversize runs)
  std::uint64_t crc_errors = 0;          // CabDecodeError::kCrc
  std::uint64_t version_mismatches = 0;  // CabDecodeError::kVersion
  std::uint64_t unknown_types = 0;       // CabDecodeError::kUnknownType
  std::uint64_t length_errors = 0;       // CabDecodeError::kLength
  std::uint64_t range_errors = 0;        // CabDecodeError::kRange
  std::uint64_t sequence_gaps = 0;       // good frames whose seq was not last + 1
  std::uint64_t frames_lost = 0;         // sequence numbers skipped by those gaps (sum)
  std::uint64_t duplicates = 0;          // good frames whose seq repeated the last one (dropped)
};

// Streaming decoder: takes arbitrary byte chunks (as read from the port) and delivers each good
// frame to a callback; anything bad is counted and skipped, and decoding resumes at the next
// 0x00 delimiter. A partial frame carries over between chunks. rt-safe: fixed buffer.
class CabStreamDecoder {
 public:
  // Calls on_frame(const CabFrame&) for every good frame in `chunk`, in order.
  template <class OnFrame>
  void feed(std::span<const std::uint8_t> chunk, OnFrame&& on_frame) noexcept {
    for (const std::uint8_t b : chunk)
      if (push(b)) on_frame(static_cast<const CabFrame&>(frame_));
  }

  // One byte; true when it completed a good frame, then available in frame().
  bool push(std::uint8_t byte) noexcept;
  const CabFrame& frame() const noexcept { return frame_; }

  const CabLinkCounters& counters() const noexcept { return counters_; }
  CabDecodeError last_error() const noexcept { return last_error_; }
  void reset_counters() noexcept { counters_ = {}; }
  // After a reconnect: drop any partial frame and forget the last sequence number (the next good
  // frame is not counted as a gap). Counters are kept.
  void reset_stream() noexcept;

 private:
  void error(CabDecodeError e) noexcept;

  static constexpr std::size_t kBufferBytes = 64;  // > kCabMaxFrameBytes: longer runs are garbage
  std::uint8_t buf_[kBufferBytes] = {};
  std::size_t len_ = 0;
  bool overflow_ = false;  // the current run outgrew the buffer: discard until the delimiter
  bool have_seq_ = false;
  std::uint16_t last_seq_ = 0;
  CabFrame frame_{};
  CabLinkCounters counters_{};
  CabDecodeError last_error_ = CabDecodeError::kNone;
};

// SI → wire for the host's messages, range-checked: false (and `out` untouched) when a value is
// not finite or does not fit its field. The speed shown is the magnitude of speed_mps.
bool instruments_from_si(double speed_mps, double engine_speed_radps, std::uint8_t selector,
                         std::int8_t gear, std::uint16_t lamps, Instruments& out) noexcept;
bool pedal_feel_from_si(double preload_n, double stiffness_n_per_m, double damping_ns_per_m,
                        double friction_n, PedalFeelParams& out) noexcept;

// Torque helpers (range-checked): false for a non-finite value or |τ| > 32.767 N·m.
bool torque_to_wire(double torque_nm, std::int16_t& out) noexcept;
inline double torque_from_wire(std::int16_t raw) noexcept {
  return static_cast<double>(raw) / kTorqueScale;
}

}  // namespace drivesim::protocol
