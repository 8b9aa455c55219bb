#include "drivesim/motion/motion_chain.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace drivesim::motion {

namespace {

Pose to_pose(const Pose6& p) noexcept { return make_pose(p[0], p[1], p[2], p[3], p[4], p[5]); }

// all_finite over six, without the call and the early exit: x·0 is 0 for a finite x and NaN
// otherwise, so the sum is 0 exactly when all six are finite (the same answer).
bool finite6(const ActuatorArray& a) noexcept {
  const double z =
      ((a[0] * 0.0 + a[1] * 0.0) + (a[2] * 0.0 + a[3] * 0.0)) + (a[4] * 0.0 + a[5] * 0.0);
  return z == 0.0;
}

void fill_rates(const ActuatorArray& now, const ActuatorArray& before, double dt_s,
                ActuatorArray& rate) noexcept {
  for (int i = 0; i < kActuatorCount; ++i) rate[i] = dt_s > 0 ? (now[i] - before[i]) / dt_s : 0.0;
}

// forward_kinematics(k, target, hint, opt) when the hint already matches: the same checks and
// the same lengths (strut_lengths forms them with FK's expressions; tested bit for bit) without
// the Jacobian FK evaluates alongside. False where FK would do more than accept the hint; the
// caller then runs FK itself, as before.
bool confirm_pose(const KinematicsParams& k, const StrutLengths& target, const Pose& hint,
                  const FkOptions& opt, FkResult& res) noexcept {
  if (!target.allFinite() || (target.array() <= 0).any() || !hint.allFinite()) return false;
  const StrutLengths l = strut_lengths(k, hint);
  const double err = (l - target).cwiseAbs().maxCoeff();
  if (!(err <= opt.divergence_m) || !(err <= opt.tolerance_m)) return false;
  if (!(k.neutral_height_m + hint[kHeave] > 0)) return false;
  res.pose = hint;
  res.status = FkStatus::kConverged;
  res.iterations = 0;
  res.max_error_m = err;
  return true;
}

}  // namespace

void derive_motion_chain(MotionChainModel& m) {
  const IkResult ik = inverse_kinematics(m.kinematics, Pose::Zero());
  const HydraulicActuatorParams& a = m.actuation.actuator;
  for (int i = 0; i < kActuatorCount; ++i) {
    const double l = ik.lengths_m[i];
    if (!ik.ok() || !(l > a.min_length_m() && l < a.max_length_m())) {
      throw std::invalid_argument("strut " + std::to_string(i + 1) + ": neutral length " +
                                  std::to_string(l) + " m is outside the actuator stroke");
    }
    m.neutral_lengths_m[i] = l;
  }
  // Payload: a rigid body with its CG at c = (0, 0, h) above the platform origin. At small
  // angles the Euler-angle rates are the angular velocity, so in pose coordinates
  //   M = [[m·I, −m·[c]×], [m·[c]×, I_cg − m·[c]×²]],  g = (0, 0, m·g0, 0, 0, 0)
  // (the CG straight above the origin puts no moment on it at rest).
  const double mass = m.payload.mass_kg;
  const Eigen::Vector3d c(0.0, 0.0, m.payload.cg_above_platform_m);
  Eigen::Matrix3d cx;
  cx << 0, -c.z(), c.y(), c.z(), 0, -c.x(), -c.y(), c.x(), 0;
  m.payload_mass.setZero();
  m.payload_mass.block<3, 3>(0, 0) = mass * Eigen::Matrix3d::Identity();
  m.payload_mass.block<3, 3>(0, 3) = -mass * cx;
  m.payload_mass.block<3, 3>(3, 0) = mass * cx;
  m.payload_mass.block<3, 3>(3, 3) =
      Eigen::Matrix3d(m.payload.inertia_cg_kgm2.asDiagonal()) - mass * cx * cx;
  m.payload_gravity.setZero();
  m.payload_gravity[2] = mass * m.washout.gravity_mps2;
  m.actuator_model = make_actuator_model(a);
}

// ---- The core's chain --------------------------------------------------------------------------

void reset(const MotionChainModel& m, MotionChainState& s, const WashoutInput& initial_cue,
           const ActuatorArray& measured_m) noexcept {
  s = MotionChainState{};
  reset(m.washout, s.washout, initial_cue);
  s.setpoint_m = measured_m;
  s.last_measured_m = measured_m;
  StrutLengths l;
  for (int i = 0; i < kActuatorCount; ++i) l[i] = measured_m[i];
  const FkResult fk = forward_kinematics(m.kinematics, l, Pose::Zero(), m.fk);
  if (fk.ok()) s.measured_pose = fk.pose;
}

void step(const MotionChainModel& m, MotionChainState& s, const MotionChainInput& in, double dt_s,
          MotionChainOutput& out) noexcept {
  const ActuationConfig& ac = m.actuation;

  // 1. Washout: the cue to a platform pose inside the envelope.
  step(m.washout, s.washout, in.cue, dt_s, out.washout);

  // 2. Inverse kinematics of that pose, and the strut rates of its rate (for the feed-forward),
  //    limited in actuator space. Stroke is the strut limiter's to keep; the joints' cones and
  //    a non-finite pose are IK failures.
  const Pose q = to_pose(out.washout.pose);
  Vector6 live_rate;
  const IkResult ik = inverse_kinematics(m.kinematics, q, to_pose(out.washout.velocity), live_rate);
  const KinematicLimits& kl = m.kinematics.limits;
  const double lo = kl.stroke_min_m + m.strut_limiter.margin_m;
  const double hi = kl.stroke_max_m - m.strut_limiter.margin_m;
  ActuatorArray live_rate_mps{};
  out.strut_limited_mask = 0;
  for (int i = 0; i < kActuatorCount; ++i) {
    double slope = 1.0;
    out.live_length_m[i] = soft_clamp(ik.lengths_m[i], lo, hi, m.strut_limiter.knee_m, &slope);
    live_rate_mps[i] = live_rate[i] * slope;
    if (slope < 1.0) out.strut_limited_mask |= static_cast<std::uint8_t>(1u << i);
  }
  if (out.strut_limited_mask) ++s.strut_limited_ticks;
  bool ik_failed = false;
  out.ik_violation = LimitViolation{};
  if (!ik.ok()) {
    const StrutState ss = strut_state(m.kinematics, q);
    for (int i = 0; i < kActuatorCount && !ik_failed; ++i) {
      if (!(ss.base_joint_angle_rad[i] <= kl.base_joint_max_angle_rad)) {
        out.ik_violation = {LimitKind::kBaseJointAngle, i, ss.base_joint_angle_rad[i],
                            kl.base_joint_max_angle_rad};
        ik_failed = true;
      } else if (!(ss.platform_joint_angle_rad[i] <= kl.platform_joint_max_angle_rad)) {
        out.ik_violation = {LimitKind::kPlatformJointAngle, i, ss.platform_joint_angle_rad[i],
                            kl.platform_joint_max_angle_rad};
        ik_failed = true;
      }
    }
    if (ik.violation.kind == LimitKind::kNonFinite) {
      out.ik_violation = ik.violation;
      ik_failed = true;
    }
  }
  if (ik_failed) ++s.ik_failures;

  // 3. Feedback: rates by difference, pose by forward kinematics from the last one.
  if (!s.have_measurement) {
    s.measured_rate_mps.fill(0.0);
    s.last_measured_m = in.measured_length_m;
    s.have_measurement = true;
  } else if (in.measurement_fresh) {
    const double mdt = in.measurement_dt_s > 0 ? in.measurement_dt_s : dt_s;
    fill_rates(in.measured_length_m, s.last_measured_m, mdt, s.measured_rate_mps);
    s.last_measured_m = in.measured_length_m;
  }  // a stale sample: the rates of the last new one stand
  StrutLengths meas;
  for (int i = 0; i < kActuatorCount; ++i) meas[i] = in.measured_length_m[i];
  // A new sample starts FK from the pose extrapolated over the last two new samples' poses:
  // Newton then needs one update instead of two. Should that fail, from the last pose.
  // The in-process rig hands over the pose it solved for these very lengths: FK from it
  // confirms it in one evaluation.
  // It may have told us that FK's residual already, which is what confirming would find.
  FkResult fk{s.measured_pose, FkStatus::kInvalidLengths, 0, 0};
  if (in.feedback_ok && in.measured_pose_hint && in.measured_pose_error_m) {
    fk = {*in.measured_pose_hint, FkStatus::kConverged, 0, *in.measured_pose_error_m};
  } else if (in.feedback_ok && in.measured_pose_hint &&
             !confirm_pose(m.kinematics, meas, *in.measured_pose_hint, m.fk, fk)) {
    fk = forward_kinematics(m.kinematics, meas, *in.measured_pose_hint, m.fk);
  }
  const bool extrapolate =
      in.feedback_ok && in.measurement_fresh && s.pose_history >= 2 && !fk.ok();
  if (extrapolate) {
    const Pose predicted = 2.0 * s.measured_pose - s.previous_measured_pose;
    fk = forward_kinematics(m.kinematics, meas, predicted, m.fk);
  }
  if (in.feedback_ok && !fk.ok())
    fk = forward_kinematics(m.kinematics, meas, s.measured_pose, m.fk);
  out.fk_status = fk.status;
  if (fk.ok()) {
    if (in.measurement_fresh) {
      s.previous_measured_pose = s.measured_pose;
      s.pose_history = std::min(s.pose_history + 1, 2);
    }
    s.measured_pose = fk.pose;
  } else {
    s.pose_history = 0;
    if (in.feedback_ok) ++s.fk_failures;
  }
  out.measured_pose = s.measured_pose;

  // 4. The supervisor decides what the PIDs track.
  const bool non_finite =
      out.washout.input_rejected || !finite6(out.live_length_m) || !finite6(live_rate_mps) ||
      (in.feedback_ok && (!finite6(in.measured_length_m) || !finite6(in.measured_force_n)));
  if (non_finite) ++s.non_finite;
  SupervisorInput si;
  si.time_s = in.time_s;
  si.core_heartbeat = in.core_heartbeat;
  si.estop = in.estop;
  si.feedback_ok = in.feedback_ok;
  si.non_finite = non_finite;
  si.ik_failed = ik_failed;
  si.limit_breach =
      in.feedback_ok && !non_finite &&
      limits_breached(ac.supervisor, ac.actuator, in.measured_length_m, s.measured_rate_mps);
  si.resume_request = in.resume_request;
  si.park_request = in.park_request;
  si.homing_done = s.homing_done;
  si.resume_done = s.resume_done;
  out.supervisor = supervisor_step(ac.supervisor, s.supervisor, si);
  const SupervisorOutput& so = out.supervisor;

  if (so.start_homing) {
    ActuatorArray from = s.setpoint_m, from_rate = s.setpoint_rate_mps;
    if (so.homing_from_measured) {
      from = in.measured_length_m;
      from_rate.fill(0.0);
    }
    plan_homing(ac.homing, from, from_rate, m.neutral_lengths_m, s.homing);
  }
  if (so.start_resume) resume_start(s.resume, ac.homing.resume_ramp_s);
  s.homing_done = s.resume_done = false;
  ActuatorArray sp = s.setpoint_m, sp_rate = s.setpoint_rate_mps;
  switch (so.source) {
    case SetpointSource::kHoming: {
      const HomingSample h = homing_step(s.homing, dt_s);
      sp = h.length_m;
      sp_rate = h.rate_mps;
      s.homing_done = h.done;
      break;
    }
    case SetpointSource::kNeutral:
      sp = m.neutral_lengths_m;
      sp_rate.fill(0.0);
      break;
    case SetpointSource::kResume: {
      const ResumeSample r =
          resume_step(s.resume, dt_s, m.neutral_lengths_m, out.live_length_m, live_rate_mps);
      sp = r.length_m;
      sp_rate = r.rate_mps;
      s.resume_done = r.done;
      break;
    }
    case SetpointSource::kLive:
      sp = out.live_length_m;
      sp_rate = live_rate_mps;
      break;
    case SetpointSource::kNone:
      // Valves closed: the setpoint follows the measurement, so the disabled PIDs preload for
      // exactly the setpoint they get when homing starts from the measured state.
      if (in.feedback_ok) sp = in.measured_length_m;
      sp_rate.fill(0.0);
      break;
  }
  // A setpoint is never allowed to turn non-finite (the supervisor faults on the cause next).
  if (!finite6(sp) || !finite6(sp_rate)) {
    sp = s.setpoint_m;
    sp_rate.fill(0.0);
  }
  s.setpoint_m = sp;
  s.setpoint_rate_mps = sp_rate;

  // 5. One PID per strut (the filter coefficients shared).
  const PidCoefficients pc = pid_coefficients(ac.pid, dt_s);
  for (int i = 0; i < kActuatorCount; ++i) {
    PidState& pid = s.pid[i];
    if (so.valves_closed) {
      pid_disable(pid);
    } else if (!pid.enabled) {
      pid_enable(pid);  // bumpless: it was tracking the closed valve
    }
    PidInput pi;
    pi.setpoint_m = sp[i];
    pi.setpoint_rate_mps = sp_rate[i];
    pi.measured_m = in.measured_length_m[i];
    pi.measured_force_n = in.measured_force_n[i];
    pi.track_output = 0.0;
    const PidOutput u = pid_step(ac.pid, pc, pid, pi);
    out.valve_command[i] = so.valves_closed || !u.valid ? 0.0 : u.command;
  }
  out.setpoint_m = sp;
  out.setpoint_rate_mps = sp_rate;
  out.homing = so.state != MotionState::kRun && so.state != MotionState::kResuming;
  s.last_time_s = in.time_s;
}

// ---- The simulated rig ------------------------------------------------------------------------

ActuatorArray rest_on_end_stops(const MotionChainModel& m) noexcept {
  ActuatorArray l;
  l.fill(m.actuation.actuator.min_length_m());
  return l;
}

void reset(const MotionChainModel& m, RigPlantState& s, const ActuatorArray& length_m) noexcept {
  s = RigPlantState{};
  StrutLengths l;
  for (int i = 0; i < kActuatorCount; ++i) l[i] = length_m[i];
  const FkResult fk = forward_kinematics(m.kinematics, l, Pose::Zero(), m.fk);
  if (fk.ok()) s.pose = fk.pose;
  s.jacobian = strut_jacobian(m.kinematics, s.pose);
  s.jacobian_valid = true;
  const StrutLoads loads = strut_loads(s.jacobian, m.payload_mass, m.payload_gravity);
  for (int i = 0; i < kActuatorCount; ++i) {
    s.actuator[i] =
        actuator_rest_state(m.actuation.actuator, length_m[i], loads.ok ? loads.force_n[i] : 0.0);
    s.out[i] = actuator_output(m.actuation.actuator, s.actuator[i]);
  }
}

void step(const MotionChainModel& m, RigPlantState& s, const ActuatorArray& valve_command,
          double dt_s) noexcept {
  if (!s.jacobian_valid) {
    s.jacobian = strut_jacobian(m.kinematics, s.pose);
    s.jacobian_valid = true;
  }
  Matrix6d jinv;
  const StrutLoads loads = strut_loads(s.jacobian, m.payload_mass, m.payload_gravity, &jinv);
  if (!loads.ok) ++s.load_failures;
  StrutLengths l, l_before;
  std::array<ActuatorLoad, kActuatorCount> load;
  for (int i = 0; i < kActuatorCount; ++i) {
    l_before[i] = s.actuator[i].length_m;
    load[i] = {loads.ok ? loads.effective_mass_kg[i] : 0.0, loads.ok ? loads.force_n[i] : 0.0};
  }
  // The six together (two struts per SSE2 instruction; the same bits as one by one).
  actuator_step(m.actuator_model, s.actuator, valve_command, load, dt_s, s.out);
  for (int i = 0; i < kActuatorCount; ++i) l[i] = s.out[i].length_m;
  // FK from the pose moved by J^{-1}·Δl (first order in the step), its first update the chord
  // step with the same J^{-1} (no factorisation; the lengths decide convergence as always, and
  // Newton takes over if one step is not enough). Should that fail, FK from the last pose, as
  // without the predictor.
  Matrix6d j_new;
  FkResult fk;
  fk.status = FkStatus::kNotConverged;
  if (loads.ok) {
    const Pose predicted = s.pose + jinv * (l - l_before);
    if (predicted.allFinite())
      fk = forward_kinematics(m.kinematics, l, predicted, m.fk, &j_new, &jinv);
  }
  if (!fk.ok()) fk = forward_kinematics(m.kinematics, l, s.pose, m.fk, &j_new);
  s.pose_solved = fk.ok();
  if (fk.ok()) {
    s.pose = fk.pose;
    s.jacobian = j_new;
    s.pose_error_m = fk.max_error_m;
  }
  ++s.steps;
}

// ---- The DAQ's watchdog -----------------------------------------------------------------------

void reset(DaqFailsafeState& s) noexcept { s = DaqFailsafeState{}; }

DaqFailsafeOutput step(const MotionChainModel& m, DaqFailsafeState& s, double time_s,
                       std::uint64_t core_heartbeat, const ActuatorArray& core_valve_command,
                       const ActuatorArray& measured_length_m,
                       const ActuatorArray& measured_force_n, double dt_s) noexcept {
  const ActuationConfig& ac = m.actuation;
  if (!s.started) {
    s.started = true;
    s.last_heartbeat = core_heartbeat;
    s.heartbeat_changed_s = time_s;
    s.last_length_m = measured_length_m;
  }
  fill_rates(measured_length_m, s.last_length_m, dt_s, s.rate_mps);
  s.last_length_m = measured_length_m;
  if (core_heartbeat != s.last_heartbeat) {
    s.last_heartbeat = core_heartbeat;
    s.heartbeat_changed_s = time_s;
  }
  const bool stalled = time_s - s.heartbeat_changed_s > ac.supervisor.heartbeat_timeout_s;

  DaqFailsafeOutput out;
  if (!s.engaged && stalled) {
    // Take over: park from where the platform is and how it moves, PIDs enabled bumplessly
    // (they have been tracking the core's commands).
    s.engaged = true;
    s.engaged_at_s = time_s;
    ActuatorArray rate = s.rate_mps;
    if (!finite6(rate)) rate.fill(0.0);
    plan_homing(ac.homing, measured_length_m, rate, m.neutral_lengths_m, s.homing);
    for (auto& pid : s.pid) pid_enable(pid);
  }
  const PidCoefficients pc = pid_coefficients(ac.pid, dt_s);  // shared by the six
  if (!s.engaged) {
    for (int i = 0; i < kActuatorCount; ++i) {
      // Tracking the core: setpoint on the measurement and its rate as the feed-forward — what
      // the homing plan starts from — so the preloaded integrator makes the take-over bumpless.
      PidInput pi;
      pi.setpoint_m = measured_length_m[i];
      pi.setpoint_rate_mps = std::isfinite(s.rate_mps[i]) ? s.rate_mps[i] : 0.0;
      pi.measured_m = measured_length_m[i];
      pi.measured_force_n = measured_force_n[i];
      pi.track_output = std::isfinite(core_valve_command[i]) ? core_valve_command[i] : 0.0;
      pid_step(ac.pid, pc, s.pid[i], pi);
      out.valve_command[i] = pi.track_output;
    }
    return out;
  }
  const HomingSample h = homing_step(s.homing, dt_s);
  for (int i = 0; i < kActuatorCount; ++i) {
    PidInput pi;
    pi.setpoint_m = h.length_m[i];
    pi.setpoint_rate_mps = h.rate_mps[i];
    pi.measured_m = measured_length_m[i];
    pi.measured_force_n = measured_force_n[i];
    const PidOutput u = pid_step(ac.pid, pc, s.pid[i], pi);
    out.valve_command[i] = u.valid ? u.command : 0.0;
  }
  out.engaged = true;
  out.parked = h.done;
  return out;
}

}  // namespace drivesim::motion
