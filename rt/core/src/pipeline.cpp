#include "drivesim/core/pipeline.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <stdexcept>
#include <string>

namespace drivesim::core {

const char* to_string(FaultInjection::Kind k) noexcept {
  switch (k) {
    case FaultInjection::Kind::kNone:
      return "none";
    case FaultInjection::Kind::kNan:
      return "nan";
    case FaultInjection::Kind::kCoreStall:
      return "core-stall";
    case FaultInjection::Kind::kFeedbackLoss:
      return "feedback-loss";
    case FaultInjection::Kind::kEstop:
      return "estop";
  }
  return "?";
}

FaultInjection parse_fault(const std::string& spec) {
  const auto at = spec.find('@');
  if (at == std::string::npos) {
    throw std::invalid_argument("'" + spec + "' is not KIND@T (e.g. estop@10)");
  }
  const std::string kind = spec.substr(0, at), time = spec.substr(at + 1);
  FaultInjection f;
  if (kind == "nan")
    f.kind = FaultInjection::Kind::kNan;
  else if (kind == "core-stall")
    f.kind = FaultInjection::Kind::kCoreStall;
  else if (kind == "feedback-loss")
    f.kind = FaultInjection::Kind::kFeedbackLoss;
  else if (kind == "estop")
    f.kind = FaultInjection::Kind::kEstop;
  else
    throw std::invalid_argument("'" + kind + "' is not a fault kind (nan, core-stall, " +
                                "feedback-loss, estop)");
  char* end = nullptr;
  f.time_s = std::strtod(time.c_str(), &end);
  if (time.empty() || *end || !std::isfinite(f.time_s) || f.time_s < 0) {
    throw std::invalid_argument("'" + time + "' is not a time ≥ 0 in seconds");
  }
  return f;
}

void CorePipeline::operator_command(shm::OperatorCommandKind kind) noexcept {
  ++data_.operator_commands;
  switch (kind) {
    case shm::OperatorCommandKind::kEstop:
      data_.estop_latched = true;
      data_.operator_hold = true;
      data_.resume_pending = false;
      break;
    case shm::OperatorCommandKind::kSafeHome:
      data_.park_pending = true;
      data_.operator_hold = true;
      data_.resume_pending = false;
      break;
    case shm::OperatorCommandKind::kResume:
      data_.estop_latched = false;
      data_.operator_hold = false;
      data_.park_pending = false;
      data_.resume_pending = model_.motion != nullptr;
      break;
    case shm::OperatorCommandKind::kClear:
      data_.estop_latched = false;
      break;
    case shm::OperatorCommandKind::kNone:
      --data_.operator_commands;
      break;
  }
}

void init_core_segment(shm::CoreSegment& seg, std::int64_t period_ns) {
  auto& st = seg.status;
  st.run_state.store(static_cast<std::uint32_t>(shm::CoreRunState::kStarting));
  st.rt_active.store(0);
  st.period_ns.store(period_ns);
  st.start_time_ns.store(0);
  st.ticks.store(0);
  st.overruns.store(0);
  st.input_timeouts.store(0);
  st.inputs_received.store(0);
  st.inputs_lost.store(0);
  st.model_faults.store(0);
  st.telemetry_dropped.store(0);
  st.rt_priority.store(0);
  st.rt_cpu.store(-1);
  seg.driver_input.init(shm::OverflowPolicy::kOverwriteOldest);
  seg.vehicle_state.init();
  seg.telemetry.init(shm::OverflowPolicy::kOverwriteOldest);
  seg.actuator_command.init();
  seg.actuator_feedback.init();
  seg.wake_latency.reset();
  seg.compute_time.reset();
}

CorePipeline::CorePipeline(const CoreModel& model, shm::CoreSegment& segment)
    : model_(model), seg_(segment), input_(segment.driver_input), telemetry_(segment.telemetry) {
  const auto pid = static_cast<std::int32_t>(::getpid());
  if (!seg_.driver_input.try_claim_consumer(pid)) {
    throw std::runtime_error("the driver-input ring already has a live consumer");
  }
  if (!seg_.telemetry.try_claim_producer(pid)) {
    throw std::runtime_error("the telemetry ring already has a live producer");
  }
  init_vehicle(0, 0, 0, 0, shm::GearSelector::kDrive);
  if (model_.motion) {
    const motion::MotionChainModel& m = *model_.motion;
    const motion::ActuatorArray l =
        model_.motion_start_parked ? m.neutral_lengths_m : motion::rest_on_end_stops(m);
    motion::reset(m, data_.rig, l);
    motion::reset(m, data_.motion, motion::WashoutInput{}, l);
    motion::reset(data_.daq);
  }
}

void CorePipeline::init_vehicle(double x_m, double y_m, double yaw_rad, double speed_mps,
                                shm::GearSelector gear) {
  init(model_.vehicle, data_.vehicle, x_m, y_m, yaw_rad, speed_mps, gear);
  fill_state(model_.vehicle, data_.vehicle, data_.last_state);
}

void CorePipeline::motion_tick(const TickHandoff& h) noexcept {
  const double t_s = h.t_s, dt_s = h.dt_s;
  const shm::VehicleState& vs = h.state;
  const bool work = h.work;
  const motion::MotionChainModel& m = *model_.motion;
  const bool link = model_.rig_link == CoreModel::RigLink::kDaq;
  motion::ActuatorArray meas{}, force{};
  bool link_ok = true;
  bool fresh = true;        // a new measurement this tick (always, in-process)
  double fresh_dt_s = 0.0;  // since the previous new one (0: the tick's dt)
  if (link) fresh = false;
  if (link) {
    // The bridge's newest sample; fresh when its sequence moved within the timeout.
    shm::ActuatorFeedback fb{};
    if (seg_.actuator_feedback.load(fb, 4) == shm::ReadStatus::kOk &&
        fb.seq != data_.feedback.seq) {
      // The interval the two samples span: the larger of their arrival times' difference (two
      // samples in one tick: the bridge published a late one and the next together) and the
      // ticks between them (two samples that arrived close together after a gap).
      if (data_.feedback.seq > 0) {
        const double arrival_s = 1e-9 * static_cast<double>(fb.time_ns - data_.feedback.time_ns);
        const double ticks_s = 1e-9 * static_cast<double>(h.sim_ns - data_.feedback_sim_ns);
        fresh_dt_s = std::max(arrival_s, ticks_s);
      }
      fresh = true;
      data_.feedback = fb;
      data_.feedback_sim_ns = h.sim_ns;
    }
    link_ok =
        data_.feedback.seq > 0 && h.sim_ns - data_.feedback_sim_ns <= model_.feedback_timeout_ns;
    if (!link_ok) ++data_.feedback_timeouts;
    for (int i = 0; i < motion::kActuatorCount; ++i) {
      meas[i] = data_.feedback.length_m[i];
      force[i] = data_.feedback.force_n[i];
    }
  } else {
    for (int i = 0; i < motion::kActuatorCount; ++i) {
      meas[i] = data_.rig.out[i].length_m;
      force[i] = data_.rig.out[i].force_n;
    }
  }
  if (work) {
    const FaultInjection& f = model_.fault;
    motion::MotionChainInput in;
    in.time_s = t_s;
    in.cue.specific_force_mps2 = Eigen::Vector3d(vs.head_fx_mps2, vs.head_fy_mps2, vs.head_fz_mps2);
    in.cue.angular_rate_radps =
        Eigen::Vector3d(vs.roll_rate_radps, vs.pitch_rate_radps, vs.yaw_rate_radps);
    in.core_heartbeat = ++data_.heartbeat;
    in.estop = h.estop_latched;
    // While drivesim-daq holds the platform itself (its watchdog took over) the feedback is not
    // the chain's to close a loop on: HOLD, valves closed, PIDs idle. The bridge clears the bit
    // when the operator's RESUME is pending; the chain then re-homes from the measured lengths
    // with fresh PIDs, so its commands meet the bridge's at the park and the hand-back is smooth.
    const bool daq_holds = link && (data_.feedback.status & shm::kDaqWatchdogEngaged) != 0;
    in.feedback_ok = link_ok && !daq_holds &&
                     !(f.kind == FaultInjection::Kind::kFeedbackLoss && t_s >= f.time_s &&
                       t_s < f.time_s + f.feedback_loss_s);
    in.measured_length_m = meas;
    in.measured_force_n = force;
    in.measurement_fresh = fresh;
    in.measurement_dt_s = fresh_dt_s;
    if (!link) {
      in.measured_pose_hint = &data_.rig.pose;  // the rig's pose for `meas`
      if (data_.rig.pose_solved) in.measured_pose_error_m = &data_.rig.pose_error_m;
    }
    // The start-up park is followed by a RESUME; after a fault in motion the operator decides.
    // Before the first run two latches are the power-up itself, not faults: feedback missing
    // (the DAQ link coming up after the core) and a limit breach (the rig rests on its end stops).
    const motion::SupervisorOutput& so = data_.motion_out.supervisor;
    const bool start_up =
        !data_.motion_ran && (so.latched_cause == motion::FaultCause::kNone ||
                              so.latched_cause == motion::FaultCause::kFeedbackLost ||
                              so.latched_cause == motion::FaultCause::kLimitBreach);
    in.resume_request = model_.motion_auto_resume && !data_.operator_hold &&
                        so.state == motion::MotionState::kParked &&
                        (so.latched_cause == motion::FaultCause::kNone || start_up);
    // The operator's RESUME waits for the park; one given while running is moot.
    if (data_.resume_pending) {
      if (so.state == motion::MotionState::kParked) {
        in.resume_request = true;
        data_.resume_pending = false;
      } else if (so.state == motion::MotionState::kRun ||
                 so.state == motion::MotionState::kResuming) {
        data_.resume_pending = false;
      }
    }
    in.park_request = data_.park_pending;
    data_.park_pending = false;
    motion::step(m, data_.motion, in, dt_s, data_.motion_out);
    if (data_.motion_out.supervisor.state == motion::MotionState::kRun) data_.motion_ran = true;
  }
  if (link) {
    // To the servo-DAQ bridge; a stalled core stops updating the slot, and the DAQ's own
    // watchdog sees its sequence freeze.
    if (work) {
      shm::ActuatorCommand cmd{};
      cmd.seq = data_.heartbeat;
      cmd.time_ns = h.sim_ns;
      const bool closed = data_.motion_out.supervisor.valves_closed;
      for (int i = 0; i < motion::kActuatorCount; ++i)
        cmd.valve[i] = closed ? 0.0 : data_.motion_out.valve_command[i];
      cmd.enable = closed ? 0u : 1u;
      // For the bridge: the stamp of the input this tick used (end-to-end latency), what the
      // PIDs track and the supervisor's state (its hand-back of a parked platform, and a fault
      // in motion, which makes the bridge take over).
      cmd.input_time_ns = h.input_time_ns;
      const motion::SupervisorOutput& so = data_.motion_out.supervisor;
      for (int i = 0; i < motion::kActuatorCount; ++i)
        cmd.setpoint_m[i] = data_.motion_out.setpoint_m[i];
      cmd.motion_state = static_cast<std::uint8_t>(so.state);
      cmd.flags = data_.motion_ran && so.latched_cause != motion::FaultCause::kNone
                      ? shm::kCommandCoreFault
                      : 0u;
      seg_.actuator_command.store(cmd);
    }
    data_.daq_out.valve_command = data_.motion_out.valve_command;
    data_.daq_out.engaged = (data_.feedback.status & shm::kDaqWatchdogEngaged) != 0;
    data_.measured_length_m = meas;
    return;
  }
  // The DAQ's side: its watchdog passes the core's commands through while the heartbeat
  // advances; the simulated rig moves under what the DAQ applies.
  data_.daq_out = motion::step(m, data_.daq, t_s, data_.heartbeat, data_.motion_out.valve_command,
                               meas, force, dt_s);
  motion::step(m, data_.rig, data_.daq_out.valve_command, dt_s);
  for (int i = 0; i < motion::kActuatorCount; ++i) {
    data_.measured_length_m[i] = data_.rig.out[i].length_m;
  }
}

void CorePipeline::tick(const shm::TickTiming& timing) noexcept {
  TickHandoff h;
  vehicle_half(timing, h);
  motion_half(h);
}

void CorePipeline::vehicle_half(const shm::TickTiming& timing, TickHandoff& h) noexcept {
  // Simulated time follows the deadline grid, so after skipped deadlines the model takes one
  // longer step (bounded) and stays in step with the wall clock without bursting.
  const std::int64_t sim_ns = timing.scheduled_ns - data_.start_ns + model_.period_ns;
  std::int64_t dt_ns = sim_ns - data_.sim_ns;
  dt_ns =
      std::clamp<std::int64_t>(dt_ns, model_.period_ns, model_.period_ns * model_.max_step_periods);
  data_.sim_ns = sim_ns;
  const double t_s = static_cast<double>(sim_ns) * 1e-9;
  const double dt_s = static_cast<double>(dt_ns) * 1e-9;
  const FaultInjection& f = model_.fault;
  h.timing = timing;
  h.sim_ns = sim_ns;
  h.t_s = t_s;
  h.dt_s = dt_s;

  if (f.kind == FaultInjection::Kind::kCoreStall && t_s >= f.time_s) data_.stalled = true;
  if (data_.stalled) {
    // Injected: the core's work has stopped (no input, no vehicle, no chain, no heartbeat). The
    // DAQ's side keeps running; the record continues so the run shows what the DAQ did.
    h.work = false;
    h.state = data_.last_state;
    h.state.status |= shm::kStateStalled;
    h.state.sim_time_ns = sim_ns;
    h.input = data_.input;
  } else {
    // Drain the input ring, keep the newest.
    shm::DriverInput in{};
    bool fresh = false;
    while (input_.pop(in)) {
      data_.input = in;
      fresh = true;
      ++data_.inputs_received;
    }
    if (fresh) {
      data_.have_input = true;
      data_.input_sim_ns = sim_ns;
    }
    if (data_.input.flags & shm::kInputEstop) data_.estop_latched = true;
    if (f.kind == FaultInjection::Kind::kEstop && t_s >= f.time_s) data_.estop_latched = true;

    // Supervision: stale or missing input, or a latched e-stop, gives safe inputs: no throttle,
    // brake applied, steering held where it was.
    const bool timed_out =
        !data_.have_input || (sim_ns - data_.input_sim_ns) > model_.input_timeout_ns;
    shm::DriverInput used = data_.input;
    if (timed_out || data_.estop_latched) {
      used.throttle = 0.0;
      used.brake = std::max(model_.safe_brake, data_.have_input ? data_.input.brake : 0.0);
      if (timed_out) ++data_.input_timeouts;
    }

    VehicleSimInput u;
    u.steering_wheel_angle_rad = std::isfinite(used.steering_wheel_angle_rad)
                                     ? used.steering_wheel_angle_rad
                                     : data_.vehicle.steering_wheel_angle_rad;
    u.throttle = std::isfinite(used.throttle) ? std::clamp(used.throttle, 0.0, 1.0) : 0.0;
    u.brake = std::isfinite(used.brake) ? std::clamp(used.brake, 0.0, 1.0) : 1.0;
    u.gear = used.gear;

    std::uint32_t status = 0;
    if (step(model_.vehicle, data_.vehicle, u, dt_s) != vehicle::StepStatus::kOk) {
      // Non-finite state: count it and bring the car to rest where it last was valid.
      ++data_.model_faults;
      status |= shm::kStateModelFault;
      make_safe(model_.vehicle, data_.vehicle);
    }
    if (timed_out) status |= shm::kStateInputTimeout;
    if (data_.estop_latched) status |= shm::kStateEstop;

    shm::VehicleState out{};
    fill_state(model_.vehicle, data_.vehicle, out);
    out.tick = data_.tick;
    out.sim_time_ns = sim_ns;
    out.steering_wheel_angle_rad = u.steering_wheel_angle_rad;
    out.throttle = u.throttle;
    out.brake = u.brake;
    out.status = status;
    if (f.kind == FaultInjection::Kind::kNan && t_s >= f.time_s && t_s < f.time_s + dt_s) {
      out.head_fy_mps2 = std::numeric_limits<double>::quiet_NaN();  // injected
    }
    seg_.vehicle_state.store(out);
    data_.last_state = out;
    h.work = true;
    h.estop_latched = data_.estop_latched;
    h.input_time_ns = data_.have_input ? data_.input.source_time_ns : 0;
    h.state = out;
    h.input = used;
  }
  ++data_.tick;

  auto& st = seg_.status;
  st.input_timeouts.store(data_.input_timeouts, std::memory_order_relaxed);
  st.inputs_received.store(data_.inputs_received, std::memory_order_relaxed);
  st.inputs_lost.store(input_.lost(), std::memory_order_relaxed);
  st.model_faults.store(data_.model_faults, std::memory_order_relaxed);
}

void CorePipeline::motion_half(const TickHandoff& h) noexcept {
  if (model_.motion) motion_tick(h);
  shm::TelemetrySample sample{};
  sample.state = h.state;
  sample.input = h.input;
  shm::MotionState& ms = sample.motion;
  if (model_.motion) {
    const motion::MotionChainOutput& mo = data_.motion_out;
    for (int a = 0; a < 6; ++a) ms.pose[a] = mo.washout.pose[static_cast<std::size_t>(a)];
    for (int a = 0; a < 3; ++a)
      ms.specific_force_mps2[a] = mo.washout.platform_specific_force_mps2[a];
    for (int i = 0; i < motion::kActuatorCount; ++i) {
      ms.length_cmd_m[i] = mo.setpoint_m[i];
      ms.length_meas_m[i] = data_.measured_length_m[i];
      ms.valve_cmd[i] = data_.daq_out.valve_command[i];
    }
    ms.supervisor_state = static_cast<std::uint8_t>(mo.supervisor.state);
    ms.latched_fault = static_cast<std::uint8_t>(mo.supervisor.latched_cause);
    ms.daq_engaged = data_.daq_out.engaged ? 1 : 0;
    ms.homing = mo.homing || data_.daq_out.engaged ? 1 : 0;
    ms.envelope_limited = mo.washout.limited_mask;
    ms.strut_limited = mo.strut_limited_mask;
    ms.active_faults = mo.supervisor.active_faults;
    ms.present = 1;
  }
  sample.timing = h.timing;
  // Stored only when it changes: in a batch run this half runs on another thread than the
  // vehicle half, whose counters share the status block's cache line.
  if (!telemetry_.push(sample)) {
    ++data_.telemetry_dropped;
    seg_.status.telemetry_dropped.store(data_.telemetry_dropped, std::memory_order_relaxed);
  }
  if (h.work) shm::bump_heartbeat(seg_.header);
}

}  // namespace drivesim::core
