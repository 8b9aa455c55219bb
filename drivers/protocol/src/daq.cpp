#include "drivesim/protocol/daq.hpp"

#include <cmath>
#include <cstring>
#include <limits>

#include "drivesim/protocol/scaled.hpp"

namespace drivesim::protocol::daq {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

template <class W>
void put(const W& w, std::uint16_t id, can::Frame& out) noexcept {
  can::Frame f;
  f.id = id;
  f.dlc = static_cast<std::uint8_t>(sizeof(W));
  std::memcpy(f.data.data(), &w, sizeof(W));
  out = f;
}

// Checks id ∈ {ids} and DLC, then copies the payload. Returns the index of the id in ids.
template <class W, std::size_t N>
DaqError get(const can::Frame& f, const std::uint16_t (&ids)[N], W& w,
             std::size_t& which) noexcept {
  which = N;
  for (std::size_t i = 0; i < N; ++i)
    if (f.id == ids[i]) which = i;
  if (which == N) return DaqError::kWrongId;
  if (f.dlc != sizeof(W)) return DaqError::kWrongDlc;
  std::memcpy(&w, f.data.data(), sizeof(W));
  return DaqError::kNone;
}

// A sensor value: NaN ↔ kSensorFault, otherwise offset + raw·lsb inside [lo, hi].
bool sensor_to_wire(double v, double offset, double lsb, std::uint16_t& out) noexcept {
  if (std::isnan(v)) {
    out = kSensorFault;
    return true;
  }
  return to_scaled<std::uint16_t>(v - offset, 1.0 / lsb, out, 0, kSensorFault - 1);
}
double sensor_from_wire(std::uint16_t raw, double offset, double lsb) noexcept {
  return raw == kSensorFault ? kNaN : offset + raw * lsb;
}

bool group_ok(std::uint8_t g) noexcept { return g < 2; }

}  // namespace

const char* to_string(DaqError e) noexcept {
  switch (e) {
    case DaqError::kNone:
      return "ok";
    case DaqError::kWrongId:
      return "wrong CAN id for this message";
    case DaqError::kWrongDlc:
      return "wrong data length (DLC) for this message";
    case DaqError::kRange:
      return "value out of range";
    case DaqError::kStale:
      return "stale counter (repeated or went back)";
  }
  return "?";
}

// ---- valve command ------------------------------------------------------------------------------
DaqError encode(const ValveCommandFrame& m, can::Frame& out) noexcept {
  if (!group_ok(m.group)) return DaqError::kRange;
  wire::ValveCommand w{};
  for (int i = 0; i < kPerFrame; ++i)
    if (!to_scaled<std::int16_t>(m.command[i], kCommandScale, w.command[i], -32767, 32767))
      return DaqError::kRange;
  w.counter = m.counter;
  w.flags = m.enable ? wire::kFlagEnable : 0;
  put(w, m.group == 0 ? kValveCommandId0 : kValveCommandId1, out);
  return DaqError::kNone;
}

DaqError decode(const can::Frame& f, ValveCommandFrame& out) noexcept {
  static constexpr std::uint16_t kIds[] = {kValveCommandId0, kValveCommandId1};
  wire::ValveCommand w;
  std::size_t which;
  if (const DaqError e = get(f, kIds, w, which); e != DaqError::kNone) return e;
  if ((w.flags & ~wire::kFlagEnable) != 0) return DaqError::kRange;
  ValveCommandFrame m;
  m.group = static_cast<std::uint8_t>(which);
  for (int i = 0; i < kPerFrame; ++i) {
    if (w.command[i] == INT16_MIN) return DaqError::kRange;
    m.command[i] = from_scaled(w.command[i], kCommandScale);
  }
  m.counter = w.counter;
  m.enable = (w.flags & wire::kFlagEnable) != 0;
  out = m;
  return DaqError::kNone;
}

DaqError encode_valve_commands(const std::array<double, kActuators>& command, std::uint8_t counter,
                               bool enable, std::array<can::Frame, 2>& out) noexcept {
  std::array<can::Frame, 2> frames;
  for (std::uint8_t g = 0; g < 2; ++g) {
    ValveCommandFrame m;
    m.group = g;
    for (int i = 0; i < kPerFrame; ++i) m.command[i] = command[g * kPerFrame + i];
    m.counter = counter;
    m.enable = enable;
    if (const DaqError e = encode(m, frames[g]); e != DaqError::kNone) return e;
  }
  out = frames;
  return DaqError::kNone;
}

// ---- position
// -------------------------------------------------------------------------------------
DaqError encode(const PositionFrame& m, can::Frame& out) noexcept {
  if (!group_ok(m.group) || (m.enabled & ~0x07u) != 0) return DaqError::kRange;
  wire::Position w{};
  for (int i = 0; i < kPerFrame; ++i)
    if (!sensor_to_wire(m.length_m[i], kLengthOffsetM, kLengthLsbM, w.length[i]))
      return DaqError::kRange;
  w.counter = m.counter;
  w.enabled = m.enabled;
  put(w, m.group == 0 ? kPositionId0 : kPositionId1, out);
  return DaqError::kNone;
}

DaqError decode(const can::Frame& f, PositionFrame& out) noexcept {
  static constexpr std::uint16_t kIds[] = {kPositionId0, kPositionId1};
  wire::Position w;
  std::size_t which;
  if (const DaqError e = get(f, kIds, w, which); e != DaqError::kNone) return e;
  if ((w.enabled & ~0x07u) != 0) return DaqError::kRange;
  PositionFrame m;
  m.group = static_cast<std::uint8_t>(which);
  for (int i = 0; i < kPerFrame; ++i)
    m.length_m[i] = sensor_from_wire(w.length[i], kLengthOffsetM, kLengthLsbM);
  m.counter = w.counter;
  m.enabled = w.enabled;
  out = m;
  return DaqError::kNone;
}

// ---- pressure
// -------------------------------------------------------------------------------------
DaqError encode(const PressureFrame& m, can::Frame& out) noexcept {
  if (!group_ok(m.group) || static_cast<std::uint8_t>(m.chamber) > 1) return DaqError::kRange;
  wire::Pressure w{};
  for (int i = 0; i < kPerFrame; ++i)
    if (!sensor_to_wire(m.pressure_pa[i], 0.0, kPressureLsbPa, w.pressure[i]))
      return DaqError::kRange;
  w.counter = m.counter;
  const std::uint16_t id = m.chamber == Chamber::kA
                               ? (m.group == 0 ? kPressureAId0 : kPressureAId1)
                               : (m.group == 0 ? kPressureBId0 : kPressureBId1);
  put(w, id, out);
  return DaqError::kNone;
}

DaqError decode(const can::Frame& f, PressureFrame& out) noexcept {
  static constexpr std::uint16_t kIds[] = {kPressureAId0, kPressureAId1, kPressureBId0,
                                           kPressureBId1};
  wire::Pressure w;
  std::size_t which;
  if (const DaqError e = get(f, kIds, w, which); e != DaqError::kNone) return e;
  if (w.reserved != 0) return DaqError::kRange;
  PressureFrame m;
  m.group = static_cast<std::uint8_t>(which % 2);
  m.chamber = which < 2 ? Chamber::kA : Chamber::kB;
  for (int i = 0; i < kPerFrame; ++i)
    m.pressure_pa[i] = sensor_from_wire(w.pressure[i], 0.0, kPressureLsbPa);
  m.counter = w.counter;
  out = m;
  return DaqError::kNone;
}

// ---- status
// ---------------------------------------------------------------------------------------
DaqError encode(const StatusFrame& m, can::Frame& out) noexcept {
  if (static_cast<std::uint8_t>(m.state) > kDaqStateMax || (m.enabled_mask & ~0x3Fu) != 0)
    return DaqError::kRange;
  wire::Status w{};
  w.state = static_cast<std::uint8_t>(m.state);
  w.enabled_mask = m.enabled_mask;
  w.faults = m.faults;
  w.counter = m.counter;
  w.command_age_ms = m.command_age_ms;
  if (!sensor_to_wire(m.supply_pressure_pa, 0.0, kPressureLsbPa, w.supply_pressure))
    return DaqError::kRange;
  put(w, kStatusId, out);
  return DaqError::kNone;
}

DaqError decode(const can::Frame& f, StatusFrame& out) noexcept {
  static constexpr std::uint16_t kIds[] = {kStatusId};
  wire::Status w;
  std::size_t which;
  if (const DaqError e = get(f, kIds, w, which); e != DaqError::kNone) return e;
  if (w.state > kDaqStateMax || (w.enabled_mask & ~0x3Fu) != 0) return DaqError::kRange;
  StatusFrame m;
  m.state = static_cast<DaqState>(w.state);
  m.enabled_mask = w.enabled_mask;
  m.faults = w.faults;
  m.counter = w.counter;
  m.command_age_ms = w.command_age_ms;
  m.supply_pressure_pa = sensor_from_wire(w.supply_pressure, 0.0, kPressureLsbPa);
  out = m;
  return DaqError::kNone;
}

// ---- fault
// ----------------------------------------------------------------------------------------
DaqError encode(const FaultFrame& m, can::Frame& out) noexcept {
  if (m.code > 15 || (m.actuator >= kActuators && m.actuator != kFaultActuatorNone))
    return DaqError::kRange;
  wire::Fault w{m.faults, m.code, m.actuator};
  put(w, kFaultId, out);
  return DaqError::kNone;
}

DaqError decode(const can::Frame& f, FaultFrame& out) noexcept {
  static constexpr std::uint16_t kIds[] = {kFaultId};
  wire::Fault w;
  std::size_t which;
  if (const DaqError e = get(f, kIds, w, which); e != DaqError::kNone) return e;
  if (w.code > 15 || (w.actuator >= kActuators && w.actuator != kFaultActuatorNone))
    return DaqError::kRange;
  out = FaultFrame{w.faults, w.code, w.actuator};
  return DaqError::kNone;
}

// ---- control
// --------------------------------------------------------------------------------------
DaqError encode(const ControlFrame& m, can::Frame& out) noexcept {
  if (static_cast<std::uint8_t>(m.command) > kDaqCommandMax || (m.actuator_mask & ~0x3Fu) != 0)
    return DaqError::kRange;
  wire::Control w{static_cast<std::uint8_t>(m.command), m.actuator_mask, m.counter, 0};
  put(w, kControlId, out);
  return DaqError::kNone;
}

DaqError decode(const can::Frame& f, ControlFrame& out) noexcept {
  static constexpr std::uint16_t kIds[] = {kControlId};
  wire::Control w;
  std::size_t which;
  if (const DaqError e = get(f, kIds, w, which); e != DaqError::kNone) return e;
  if (w.command > kDaqCommandMax || (w.actuator_mask & ~0x3Fu) != 0 || w.reserved != 0)
    return DaqError::kRange;
  out = ControlFrame{static_cast<DaqCommand>(w.command), w.actuator_mask, w.counter};
  return DaqError::kNone;
}

// ---- counter ----------------------------------------------------------------------------------
DaqError CounterTracker::check(std::uint8_t counter) noexcept {
  if (!have_) {
    have_ = true;
    last_ = counter;
    return DaqError::kNone;
  }
  const auto delta = static_cast<std::uint8_t>(counter - last_);
  if (delta == 0 || delta > 128) {
    ++stale_;
    return DaqError::kStale;
  }
  if (delta > 1) {
    ++gaps_;
    lost_ += delta - 1u;
  }
  last_ = counter;
  return DaqError::kNone;
}

}  // namespace drivesim::protocol::daq
