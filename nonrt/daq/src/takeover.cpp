#include "drivesim/daq/takeover.hpp"

#include <algorithm>
#include <cmath>

namespace drivesim::daq {

const char* to_string(HostState s) noexcept {
  switch (s) {
    case HostState::kWaiting:
      return "waiting";
    case HostState::kRelay:
      return "relay";
    case HostState::kHoming:
      return "homing";
    case HostState::kParked:
      return "parked";
  }
  return "?";
}

const char* to_string(TakeoverReason r) noexcept {
  switch (r) {
    case TakeoverReason::kNone:
      return "none";
    case TakeoverReason::kHeartbeat:
      return "core heartbeat stalled";
    case TakeoverReason::kCoreFault:
      return "core fault";
    case TakeoverReason::kCoreStopped:
      return "core stopped";
    case TakeoverReason::kOperator:
      return "operator safe-home";
  }
  return "?";
}

const char* to_string(ResumeBlock b) noexcept {
  switch (b) {
    case ResumeBlock::kNone:
      return "none";
    case ResumeBlock::kNotParked:
      return "not parked yet";
    case ResumeBlock::kCoreStalled:
      return "the core's heartbeat is not moving";
    case ResumeBlock::kValvesClosed:
      return "the core's valves are closed";
    case ResumeBlock::kSetpointFar:
      return "the core's setpoints are not near the parked lengths";
    case ResumeBlock::kValveFar:
      return "the core's valve commands are not near the bridge's";
    case ResumeBlock::kNoFeedback:
      return "no fresh feedback";
    case ResumeBlock::kNotTakenOver:
      return "not taken over";
  }
  return "?";
}

Takeover::Takeover(const motion::MotionChainModel& m, const TakeoverParams& p)
    : p_(p), watch_(m), force_(m) {
  watch_.actuation.supervisor.heartbeat_timeout_s = p.heartbeat_timeout_s;
  force_.actuation.supervisor.heartbeat_timeout_s = -1.0;
  motion::reset(fs_);
}

void Takeover::relay(const TakeoverInput& in, bool beat, TakeoverOutput& out) noexcept {
  out.send = beat;
  out.enable = in.command.enable != 0;
  for (int i = 0; i < motion::kActuatorCount; ++i)
    out.valve[i] = out.enable ? in.command.valve[i] : 0.0;
}

ResumeBlock Takeover::resume_check(const TakeoverInput& in) const noexcept {
  if (state_ != HostState::kParked) return ResumeBlock::kNotParked;
  if (!in.feedback_fresh) return ResumeBlock::kNoFeedback;
  if (last_seq_ == seq_at_takeover_ || in.time_s - last_beat_s_ > p_.heartbeat_timeout_s)
    return ResumeBlock::kCoreStalled;
  if (in.command.enable == 0) return ResumeBlock::kValvesClosed;
  for (int i = 0; i < motion::kActuatorCount; ++i) {
    const double e = in.command.setpoint_m[i] - watch_.neutral_lengths_m[i];
    if (!(std::abs(e) <= p_.resume_tolerance_m)) return ResumeBlock::kSetpointFar;
  }
  for (int i = 0; i < motion::kActuatorCount; ++i) {
    const double d = in.command.valve[i] - last_valve_[i];
    if (!(std::abs(d) <= p_.resume_valve_tolerance)) return ResumeBlock::kValveFar;
  }
  return ResumeBlock::kNone;
}

void Takeover::step(const TakeoverInput& in, TakeoverOutput& out) noexcept {
  out = TakeoverOutput{};
  const bool beat = in.have_command && in.command.seq != last_seq_;
  if (beat) {
    last_seq_ = in.command.seq;
    last_beat_s_ = in.time_s;
  }
  const bool fault = in.have_command && (in.command.flags & shm::kCommandCoreFault) != 0;
  const bool fault_edge = fault && !prev_fault_;
  prev_fault_ = fault;
  const double dt = std::clamp(in.sample_dt_s, 2e-4, 1e-2);

  if (state_ == HostState::kWaiting || state_ == HostState::kRelay) {
    TakeoverReason why = TakeoverReason::kNone;
    if (in.core_stopped)
      why = TakeoverReason::kCoreStopped;
    else if (fault_edge)
      why = TakeoverReason::kCoreFault;
    else if (in.safe_home)
      why = TakeoverReason::kOperator;
    if (state_ == HostState::kWaiting) {
      // Armed once the core ticks and feedback is there (a bridge waiting for its core must
      // not park a platform the core is about to home); an operator safe-home arms at once.
      if (in.feedback_fresh && (beat || why == TakeoverReason::kOperator)) {
        state_ = HostState::kRelay;
        motion::reset(fs_);
      } else {
        relay(in, beat, out);
        return;
      }
    }
    if (!in.feedback_fresh) {
      // No loop to close. A reason to take over still takes over (valves closed until feedback
      // returns, then homing from where the platform is); otherwise pass the core through.
      const bool stalled = in.time_s - last_beat_s_ > p_.heartbeat_timeout_s;
      if (why == TakeoverReason::kNone && !stalled) {
        relay(in, beat, out);
        return;
      }
      state_ = HostState::kHoming;
      reason_ = why != TakeoverReason::kNone ? why : TakeoverReason::kHeartbeat;
      seq_at_takeover_ = last_seq_;
      took_over_s_ = in.time_s;
      parked_once_ = false;
      replan_ = true;
      ++n_.takeovers;
      ++n_.no_feedback_cycles;
      out.took_over = true;
      out.send = true;
      out.enable = false;
      out.valve.fill(0.0);
      last_valve_ = out.valve;
      return;
    }
    if (!in.new_sample && why == TakeoverReason::kNone) {
      relay(in, beat, out);  // nothing new to track
      return;
    }
    motion::ActuatorArray u{};
    if (in.command.enable != 0) {
      for (int i = 0; i < motion::kActuatorCount; ++i) u[i] = in.command.valve[i];
    }
    const motion::MotionChainModel& m = why != TakeoverReason::kNone ? force_ : watch_;
    const motion::DaqFailsafeOutput fo =
        motion::step(m, fs_, in.time_s, last_seq_, u, in.length_m, in.force_n, dt);
    if (!fo.engaged) {
      relay(in, beat, out);
      last_valve_ = out.valve;
      return;
    }
    state_ = HostState::kHoming;
    reason_ = why != TakeoverReason::kNone ? why : TakeoverReason::kHeartbeat;
    seq_at_takeover_ = last_seq_;
    parked_once_ = false;
    took_over_s_ = in.time_s;
    replan_ = false;
    ++n_.takeovers;
    out.took_over = true;
    out.send = true;
    out.enable = true;
    out.valve = fo.valve_command;
    last_valve_ = out.valve;
    return;
  }

  // ---- taken over: homing or parked ----
  if (in.resume && !resume_pending_) {
    resume_pending_ = true;
    resume_asked_s_ = in.time_s;
  }
  if (in.safe_home) resume_pending_ = false;  // the operator changed their mind
  out.send = true;                            // the bridge's own heartbeat now
  if (!in.feedback_fresh) {
    // No loop to close: valves closed (the amplifiers hold); plan again once feedback is back.
    ++n_.no_feedback_cycles;
    replan_ = true;
    out.enable = false;
    out.valve.fill(0.0);
    last_valve_ = out.valve;
    block_ = ResumeBlock::kNoFeedback;
    return;
  }
  if (replan_) {
    motion::reset(fs_);  // the next step engages again from the measured lengths
    replan_ = false;
    if (state_ == HostState::kParked) state_ = HostState::kHoming;
  }
  if (in.new_sample || !fs_.engaged) {
    const motion::ActuatorArray zero{};
    const motion::DaqFailsafeOutput fo =
        motion::step(force_, fs_, in.time_s, last_seq_, zero, in.length_m, in.force_n, dt);
    for (int i = 0; i < motion::kActuatorCount; ++i)
      last_valve_[i] += std::clamp(fo.valve_command[i] - last_valve_[i], -p_.valve_step_max,
                                   p_.valve_step_max);
    if (fo.parked && state_ == HostState::kHoming) {
      // Parked; again after a re-plan (feedback was lost) only counts once per take-over.
      state_ = HostState::kParked;
      if (!parked_once_) {
        parked_s_ = in.time_s;
        ++n_.parks;
        out.parked_now = true;
        parked_once_ = true;
      }
    }
  }
  out.enable = true;
  out.valve = last_valve_;

  if (resume_pending_) {
    block_ = resume_check(in);
    if (block_ == ResumeBlock::kNone) {
      // Hand back: the core's command goes out this cycle; the watchdog starts afresh.
      double step = 0;
      for (int i = 0; i < motion::kActuatorCount; ++i)
        step = std::max(step, std::abs(in.command.valve[i] - last_valve_[i]));
      state_ = HostState::kRelay;
      reason_ = TakeoverReason::kNone;
      resume_pending_ = false;
      handed_back_s_ = in.time_s;
      ++n_.resumes;
      motion::reset(fs_);
      relay(in, true, out);
      last_valve_ = out.valve;
      out.handed_back = true;
      out.hand_back_step = step;
    } else if (in.time_s - resume_asked_s_ > p_.resume_wait_s) {
      resume_pending_ = false;
      ++n_.resumes_refused;
      out.resume_refused = true;
    }
  }
}

}  // namespace drivesim::daq
