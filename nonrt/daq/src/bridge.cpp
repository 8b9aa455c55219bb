#include "drivesim/daq/bridge.hpp"

#include <cmath>

namespace drivesim::daq {

void CommandEncoder::encode(const shm::ActuatorCommand& c, bool allow_enable,
                            std::array<can::Frame, 2>& out) noexcept {
  ++counter_;
  ++n_.cycles;
  std::array<double, pd::kActuators> u{};
  for (int i = 0; i < pd::kActuators; ++i) u[static_cast<std::size_t>(i)] = c.valve[i];
  const bool enable = allow_enable && c.enable != 0;
  if (pd::encode_valve_commands(u, counter_, enable, out) != pd::DaqError::kNone) {
    ++n_.refused;
    u.fill(0.0);
    pd::encode_valve_commands(u, counter_, false, out);
  }
}

can::Frame CommandEncoder::control(pd::DaqCommand command) noexcept {
  pd::ControlFrame m;
  m.command = command;
  m.actuator_mask = 0x3F;
  m.counter = counter_;
  can::Frame f;
  pd::encode(m, f);
  ++n_.controls;
  return f;
}

namespace {
bool is_pressure(std::uint16_t id) noexcept {
  return id >= pd::kPressureAId0 && id <= pd::kPressureBId1;
}
}  // namespace

pd::DaqError FeedbackAssembler::accept(const can::Frame& f, std::int64_t now_ns) noexcept {
  pd::DaqError e = pd::DaqError::kWrongId;
  if (f.id == pd::kPositionId0 || f.id == pd::kPositionId1) {
    const std::size_t g = f.id - pd::kPositionId0;
    pd::PositionFrame m;
    e = pd::decode(f, m, pos_track_[g]);
    if (e == pd::DaqError::kNone) {
      ++n_.position;
      if (pos_have_[g]) ++n_.incomplete;  // its partner never came
      pos_have_[g] = true;
      pos_counter_[g] = m.counter;
      for (int i = 0; i < pd::kPerFrame; ++i)
        length_[g][static_cast<std::size_t>(i)] = m.length_m[static_cast<std::size_t>(i)];
      last_position_ns_ = now_ns;
      // A partner with a different counter is from another sample: it can never complete.
      const std::size_t o = 1 - g;
      if (pos_have_[o] && pos_counter_[o] != m.counter) {
        pos_have_[o] = false;
        ++n_.incomplete;
      }
    }
  } else if (is_pressure(f.id)) {
    const std::size_t k = f.id - pd::kPressureAId0;  // a0, a1, b0, b1
    pd::PressureFrame m;
    e = pd::decode(f, m, pres_track_[k]);
    if (e == pd::DaqError::kNone) {
      ++n_.pressure;
      pressure_[k] = m.pressure_pa;
      pressure_seen_ = static_cast<std::uint8_t>(pressure_seen_ | (1u << k));
    }
  } else if (f.id == pd::kStatusId) {
    pd::StatusFrame m;
    e = pd::decode(f, m, status_track_);
    if (e == pd::DaqError::kNone) {
      ++n_.status;
      status_ = m;
      have_status_ = true;
      status_ns_ = now_ns;
      if (m.faults == 0) fault_pending_ = false;
    }
  } else if (f.id == pd::kFaultId) {
    pd::FaultFrame m;
    e = pd::decode(f, m);
    if (e == pd::DaqError::kNone) {
      ++n_.fault;
      fault_ = m;
      fault_pending_ = true;
    }
  }
  switch (e) {
    case pd::DaqError::kNone:
      break;
    case pd::DaqError::kWrongId:
      ++n_.unknown;
      break;
    case pd::DaqError::kStale:
      ++n_.stale;
      break;
    default:
      ++n_.refused;
      break;
  }
  return e;
}

bool FeedbackAssembler::sample_ready() const noexcept {
  return pos_have_[0] && pos_have_[1] && pos_counter_[0] == pos_counter_[1] &&
         pressure_seen_ == 0x0F;
}

bool FeedbackAssembler::take(shm::ActuatorFeedback& fb, std::int64_t now_ns) noexcept {
  if (!sample_ready()) return false;
  pos_have_ = {false, false};
  taken_counter_ = pos_counter_[0];
  for (int i = 0; i < pd::kActuators; ++i) {
    const auto g = static_cast<std::size_t>(i / pd::kPerFrame);
    const auto s = static_cast<std::size_t>(i % pd::kPerFrame);
    fb.length_m[i] = length_[g][s];
    // p_a·A_a − p_b·A_b; a sensor fault (NaN) makes the force NaN: the core's supervisor decides.
    fb.force_n[i] = pressure_[g][s] * areas_.cap_m2 - pressure_[2 + g][s] * areas_.rod_m2;
  }
  fb.time_ns = now_ns;
  fb.status = status_bits(now_ns);
  fb.reserved = 0;
  ++n_.samples;
  return true;
}

std::uint32_t FeedbackAssembler::status_bits(std::int64_t now_ns) const noexcept {
  std::uint32_t b = 0;
  if (fault_pending_) b |= shm::kDaqFault;
  if (!have_status_) return b;
  if (now_ns - status_ns_ > pd::kStatusTimeoutNs) return b | shm::kDaqFault;
  switch (status_.state) {
    case pd::DaqState::kEnabled:
      b |= shm::kDaqEnabled;
      break;
    case pd::DaqState::kWatchdogHold:
      b |= shm::kDaqWatchdogEngaged;
      break;
    case pd::DaqState::kFault:
      b |= shm::kDaqFault;
      break;
    case pd::DaqState::kDisabled:
      break;
  }
  if (status_.faults != 0) b |= shm::kDaqFault;
  return b;
}

void FeedbackAssembler::update_counter_totals() noexcept {
  // Only the position ids advance by one per cycle; pressures (every 2nd) and status (every
  // 10th) skip counters by design, so their trackers' gaps are not losses.
  std::uint64_t gaps = 0, lost = 0;
  for (const auto& t : pos_track_) gaps += t.gaps(), lost += t.lost();
  n_.gaps = gaps;
  n_.lost = lost;
}

}  // namespace drivesim::daq
