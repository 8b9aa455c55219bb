#include "drivesim/rig_sim/sim_daq.hpp"

#include <algorithm>
#include <bit>
#include <cmath>

namespace drivesim::rig_sim {

SimulatedDaq::SimulatedDaq(const motion::MotionChainModel& m,
                           const motion::ActuatorArray& start_length_m, double command_timeout_s)
    : m_(m), timeout_s_(command_timeout_s) {
  motion::reset(m_, plant_, start_length_m);
}

void SimulatedDaq::raise(std::uint16_t bit, std::uint8_t code) noexcept {
  if ((faults_ & bit) != 0) return;
  faults_ = static_cast<std::uint16_t>(faults_ | bit);
  if (n_new_faults_ < new_fault_codes_.size()) new_fault_codes_[n_new_faults_++] = code;
}

bool SimulatedDaq::accept(const can::Frame& f, double time_s) noexcept {
  pd::DaqError e = pd::DaqError::kWrongId;
  bool pair = false;
  if (f.id == pd::kValveCommandId0 || f.id == pd::kValveCommandId1) {
    const std::size_t g = f.id - pd::kValveCommandId0;
    pd::ValveCommandFrame v;
    e = pd::decode(f, v, valve_track_[g]);
    if (e == pd::DaqError::kNone) {
      ++n_.valve_frames;
      if (valve_have_[g]) ++n_.incomplete;
      valve_frame_[g] = v;
      valve_have_[g] = true;
      const std::size_t o = 1 - g;
      if (valve_have_[o] && valve_frame_[o].counter != v.counter) {
        valve_have_[o] = false;
        ++n_.incomplete;
      }
      if (valve_have_[0] && valve_have_[1]) {
        valve_have_ = {false, false};
        for (int i = 0; i < pd::kActuators; ++i)
          command_[i] = valve_frame_[static_cast<std::size_t>(i / pd::kPerFrame)]
                            .command[static_cast<std::size_t>(i % pd::kPerFrame)];
        command_enable_ = valve_frame_[0].enable && valve_frame_[1].enable;
        command_s_ = time_s;
        ++n_.command_pairs;
        pair = true;
      }
    }
  } else if (f.id == pd::kControlId) {
    pd::ControlFrame c;
    e = pd::decode(f, c);  // on demand: a repeat of the same counter is a legal resend
    if (e == pd::DaqError::kNone) {
      ++n_.controls;
      switch (c.command) {
        case pd::DaqCommand::kEnable:
          if (state_ == pd::DaqState::kDisabled && faults_ == 0) {
            state_ = pd::DaqState::kEnabled;
            enabled_s_ = time_s;  // the watchdog starts watching from now
          }
          break;
        case pd::DaqCommand::kDisable:
          if (state_ == pd::DaqState::kEnabled) state_ = pd::DaqState::kDisabled;
          break;
        case pd::DaqCommand::kClearFaults:
          faults_ = 0;
          if (state_ == pd::DaqState::kFault || state_ == pd::DaqState::kWatchdogHold)
            state_ = pd::DaqState::kDisabled;
          break;
      }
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
  return pair;
}

double SimulatedDaq::command_age_s(double time_s) const noexcept {
  return command_s_ < 0 ? INFINITY : time_s - command_s_;
}

double SimulatedDaq::neutral_error_m() const noexcept {
  double e = 0;
  for (int i = 0; i < motion::kActuatorCount; ++i)
    e = std::max(e, std::abs(plant_.out[i].length_m - m_.neutral_lengths_m[i]));
  return e;
}

std::size_t SimulatedDaq::step(double time_s, double dt_s, std::span<can::Frame> out) noexcept {
  ++n_.cycles;
  valve_.fill(0.0);
  if (state_ == pd::DaqState::kEnabled) {
    // The host's heartbeat is the count of its fresh command pairs; a nulled command (enable
    // flag cleared) still beats. Silence for the timeout closes the valves: the amplifiers hold
    // and the platform settles by leakage (no parking here: that is the host's).
    const double since = std::max(command_s_, enabled_s_);
    if (time_s - since > timeout_s_) {
      state_ = pd::DaqState::kWatchdogHold;
      hold_since_s_ = time_s;
      raise(pd::kFaultCommandTimeout, 2);
    } else if (command_enable_) {
      valve_ = command_;
    }
  }
  motion::step(m_, plant_, valve_, dt_s);

  // ---- feedback frames of this cycle ----
  ++counter_;
  std::size_t k = 0;
  const auto push = [&](pd::DaqError e, const can::Frame& f) {
    if (e != pd::DaqError::kNone) {
      ++n_.encode_refused;
      return;
    }
    if (k < out.size()) out[k++] = f;
  };
  const bool driving = state_ == pd::DaqState::kEnabled;
  const auto clamp_length = [](double l) {
    return std::isnan(l) ? l : std::clamp(l, pd::kMinLengthM, pd::kMaxLengthM);
  };
  const auto clamp_pressure = [](double p) {
    return std::isnan(p) ? p : std::clamp(p, 0.0, pd::kMaxPressurePa);
  };
  for (std::uint8_t g = 0; g < 2; ++g) {
    pd::PositionFrame p;
    p.group = g;
    for (int s = 0; s < pd::kPerFrame; ++s)
      p.length_m[static_cast<std::size_t>(s)] =
          clamp_length(plant_.out[g * pd::kPerFrame + s].length_m);
    p.counter = counter_;
    p.enabled = driving ? 0x07 : 0x00;
    can::Frame f;
    push(pd::encode(p, f), f);
  }
  const pd::Chamber ch = (counter_ % 2 == 0) ? pd::Chamber::kA : pd::Chamber::kB;
  for (std::uint8_t g = 0; g < 2; ++g) {
    pd::PressureFrame p;
    p.group = g;
    p.chamber = ch;
    for (int s = 0; s < pd::kPerFrame; ++s) {
      const motion::ActuatorOutput& a = plant_.out[g * pd::kPerFrame + s];
      p.pressure_pa[static_cast<std::size_t>(s)] =
          clamp_pressure(ch == pd::Chamber::kA ? a.pressure_a_pa : a.pressure_b_pa);
    }
    p.counter = counter_;
    can::Frame f;
    push(pd::encode(p, f), f);
  }
  for (std::size_t i = 0; i < n_new_faults_; ++i) {
    pd::FaultFrame ff;
    ff.faults = faults_;
    ff.code = new_fault_codes_[i];
    ff.actuator = pd::kFaultActuatorNone;
    can::Frame f;
    push(pd::encode(ff, f), f);
  }
  const bool fault_event = n_new_faults_ > 0;
  n_new_faults_ = 0;
  if (counter_ % 10 == 0 || fault_event) {
    pd::StatusFrame st;
    st.state = state_;
    st.enabled_mask = driving ? 0x3F : 0x00;
    st.faults = faults_;
    st.counter = counter_;
    const double age_ms = command_age_s(time_s) * 1e3;
    st.command_age_ms =
        static_cast<std::uint8_t>(std::isfinite(age_ms) ? std::clamp(age_ms, 0.0, 255.0) : 255.0);
    st.supply_pressure_pa = clamp_pressure(m_.actuation.actuator.supply_pressure_pa);
    can::Frame f;
    push(pd::encode(st, f), f);
  }
  n_.frames_out += k;
  return k;
}

}  // namespace drivesim::rig_sim
