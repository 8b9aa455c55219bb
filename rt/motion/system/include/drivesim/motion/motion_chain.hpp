#pragma once
// The motion system as one chain, as the core runs it at 1 kHz (the seed paper's drive logic):
//
//   vehicle motion ─ washout ─ pose ─ inverse kinematics ─ live strut lengths/rates ─┐
//                                                                                    supervisor
//   measured strut lengths, forces (DAQ feedback) ─ forward kinematics, limit check ─┘   │
//                                         homing / resume / live setpoint ─ PID ×6 ─ valve commands
//
// and its two partners on the far side of the servo DAQ link:
//   * RigPlant: the simulated hydraulic rig (six actuator models carrying the payload through
//     the kinematics), what the simulated DAQ runs behind the same protocol;
//   * DaqFailsafe: the DAQ's own watchdog. While the core's heartbeat advances it passes the
//     core's valve commands through; when the heartbeat stalls (the core is gone, so its own
//     supervisor cannot act) it takes over with its own PIDs (bumpless) and parks the platform
//     along the same homing profile, from the measured lengths and rates.
//
// Model/data split: MotionChainModel is constant after load_motion_chain() (configure time, not
// rt-safe: reads files, may throw config::ConfigError). Every step below is rt-safe: noexcept,
// no allocation, no I/O, no clock (time comes in), fixed-size Eigen types only.

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <filesystem>

#include "drivesim/motion/homing.hpp"
#include "drivesim/motion/hydraulic_actuator.hpp"
#include "drivesim/motion/pid.hpp"
#include "drivesim/motion/stewart.hpp"
#include "drivesim/motion/supervisor.hpp"
#include "drivesim/motion/washout.hpp"

namespace drivesim::motion {

// The moving payload (cab, driver, upper frame) the struts carry: the [payload] table.
struct PayloadParams {
  double mass_kg = 700.0;                                // [kg]
  double cg_above_platform_m = 0.6;                      // CG above the platform frame origin [m]
  Eigen::Vector3d inertia_cg_kgm2{230.0, 330.0, 365.0};  // principal, about the CG, x/y/z [kg·m²]
};

// Actuator-space limiting of the live command (the [strut_limiter] table): a pose inside the
// Table 1 envelope on every axis can still need more stroke than there is when several axes are
// near their limits together. Each strut's live length is passed unchanged up to `knee_m` from
// its usable range and approaches the range's end asymptotically beyond (a smooth saturation, so
// length and rate stay continuous). The usable range is the stroke less `margin_m` at each end,
// which is kept larger than the supervisor's limit margin so the limiter acts before a breach.
struct StrutLimiterParams {
  double margin_m = 0.025;  // usable range = [stroke_min + margin, stroke_max − margin] [m]
  double knee_m = 0.06;     // soft zone inside the usable range [m]
};

// Smooth saturation of x into (lo, hi), identity within knee of the ends; `slope` gets dy/dx.
// Inline: the chain calls it for each strut every tick, mostly in the identity zone.
inline double soft_clamp(double x, double lo, double hi, double knee, double* slope) noexcept {
  if (slope) *slope = 1.0;
  if (!(hi - lo > 2.0 * knee) || !(knee > 0)) return std::clamp(x, lo, hi);
  const double up = hi - knee, down = lo + knee;
  if (x > up) {
    const double th = std::tanh((x - up) / knee);
    if (slope) *slope = 1.0 - th * th;
    return up + knee * th;
  }
  if (x < down) {
    const double th = std::tanh((down - x) / knee);
    if (slope) *slope = 1.0 - th * th;
    return down - knee * th;
  }
  return x;
}

struct MotionChainModel {
  WashoutParams washout;
  KinematicsParams kinematics;
  ActuationConfig actuation;
  PayloadParams payload;
  StrutLimiterParams strut_limiter;
  FkOptions fk;  // forward kinematics on the measured lengths (feedback monitoring)
  // Derived by derive_motion_chain():
  ActuatorArray neutral_lengths_m{};            // IK at the neutral pose: the parking target [m]
  Matrix6d payload_mass = Matrix6d::Zero();     // in pose coordinates at small angles
  Vector6d payload_gravity = Vector6d::Zero();  // generalised force that holds it still
  // actuation.actuator with its constants and bulk-modulus table, for the simulated rig
  // (derive again after changing actuation.actuator).
  ActuatorModel actuator_model;
};

// Fills the derived fields (configure time; throws std::invalid_argument when the neutral pose
// is outside the stroke).
void derive_motion_chain(MotionChainModel& m);

// Reads a platform file: [kinematics], [envelope], [washout], [actuators], [pid], [homing],
// [supervisor], [payload], [strut_limiter]. Throws config::ConfigError "FILE:LINE:COL: key '…':
// rule".
MotionChainModel load_motion_chain(const std::filesystem::path& platform_file);

// ---- The core's side: washout → IK → supervisor → PID -------------------------------------

struct MotionChainInput {
  double time_s = 0;                 // injected time [s]
  WashoutInput cue;                  // specific force at the head, body rates (vehicle frame)
  std::uint64_t core_heartbeat = 0;  // the core's own heartbeat (advances every tick)
  bool estop = false;                // e-stop chain open (cab button, console, hardware)
  // DAQ feedback for this tick.
  bool feedback_ok = true;  // every strut's feedback fresh and plausible
  ActuatorArray measured_length_m{};
  ActuatorArray measured_force_n{};  // p_a·A_a − p_b·A_b from the pressure transducers [N]
  // A measurement link that can deliver late or skip ticks (the servo-DAQ bus): whether
  // measured_length_m is a new sample this tick, and the time since the previous new one [s]
  // (0: the step's dt). Rates are taken between new samples over their own interval, so a
  // late sample after a few stale ticks, or two samples that arrive together, are not read as
  // a jump.
  bool measurement_fresh = true;
  double measurement_dt_s = 0;
  // The in-process rig's own solved pose for exactly measured_length_m (RigPlantState::pose),
  // when there is one: FK of the measurement starts from it and is already converged (one
  // evaluation, no update). Null over the DAQ link, where no such pose exists.
  const Pose* measured_pose_hint = nullptr;
  // With the hint, when the rig's own FK (with this chain's FkOptions) converged on exactly
  // measured_length_m at the hint, that FK's residual (RigPlantState::pose_error_m): the chain
  // takes the hint as it is instead of confirming it (the same answer, bit for bit: both form
  // the lengths with the same expressions, FkConfirm tests).
  const double* measured_pose_error_m = nullptr;
  bool resume_request = false;  // operator RESUME
  bool park_request = false;    // operator PARK
};

struct MotionChainState {
  WashoutState washout;
  SupervisorState supervisor;
  HomingPlan homing;
  ResumeRamp resume;
  std::array<PidState, kActuatorCount> pid{};
  ActuatorArray setpoint_m{}, setpoint_rate_mps{};
  ActuatorArray last_measured_m{};  // for the measured rates
  ActuatorArray measured_rate_mps{};
  Pose measured_pose = Pose::Zero();           // FK of the measured lengths (from the last one)
  Pose previous_measured_pose = Pose::Zero();  // the one of the new sample before, for FK's start
  int pose_history = 0;  // consecutive new samples with a converged FK (0, 1, 2)
  bool homing_done = false, resume_done = false;
  bool have_measurement = false;
  double last_time_s = 0;
  std::uint64_t ik_failures = 0, fk_failures = 0, non_finite = 0, strut_limited_ticks = 0;
};

struct MotionChainOutput {
  WashoutOutput washout;                // pose, its rates, platform specific force
  ActuatorArray live_length_m{};        // IK of the washout pose, strut-limited [m]
  std::uint8_t strut_limited_mask = 0;  // bit per strut: the strut limiter shaped it
  ActuatorArray setpoint_m{};           // what the PIDs track this tick [m]
  ActuatorArray setpoint_rate_mps{};    // [m/s]
  ActuatorArray valve_command{};        // normalised spool commands [−1 … 1]
  SupervisorOutput supervisor;
  LimitViolation ik_violation;  // kind kNone when the pose was reachable
  FkStatus fk_status = FkStatus::kConverged;
  Pose measured_pose = Pose::Zero();  // platform pose from the measured lengths
  bool homing = false;                // HOLD, FAULT, HOMING or PARKED: not following the cue
};

// Neutral at rest: filters at rest for `initial_cue`, PIDs disabled, lengths at `measured_m`
// (where the rig is now). The supervisor starts in HOLD and homes once feedback is good.
void reset(const MotionChainModel& m, MotionChainState& s, const WashoutInput& initial_cue,
           const ActuatorArray& measured_m) noexcept;

// One tick of dt_s (rt-safe).
void step(const MotionChainModel& m, MotionChainState& s, const MotionChainInput& in, double dt_s,
          MotionChainOutput& out) noexcept;

// ---- The simulated rig behind the DAQ ---------------------------------------------------------

struct RigPlantState {
  std::array<HydraulicActuatorState, kActuatorCount> actuator{};
  std::array<ActuatorOutput, kActuatorCount> out{};
  Pose pose = Pose::Zero();  // the plant's own pose (FK of its lengths, from the last one)
  // `pose` is the converged FK (the model's FkOptions) of exactly out[].length_m, with this
  // residual [m] (false after a failed FK, or at reset).
  bool pose_solved = false;
  double pose_error_m = 0;
  // J at `pose`, from the FK that found it (the next step's load mapping needs it there).
  Matrix6d jacobian = Matrix6d::Zero();
  bool jacobian_valid = false;
  std::uint64_t steps = 0, load_failures = 0;
};

// At rest at `length_m` (e.g. the neutral lengths, or the lower end stops after power-up),
// holding the payload.
void reset(const MotionChainModel& m, RigPlantState& s, const ActuatorArray& length_m) noexcept;
// The rig powered down, resting on its lower end stops (where it is at start-up).
ActuatorArray rest_on_end_stops(const MotionChainModel& m) noexcept;
// Six actuators under the valve commands over dt_s, loaded by the payload's share through the
// Jacobian at the plant's pose (rt-safe).
void step(const MotionChainModel& m, RigPlantState& s, const ActuatorArray& valve_command,
          double dt_s) noexcept;

// ---- The DAQ's watchdog ---------------------------------------------------------------------

struct DaqFailsafeState {
  std::array<PidState, kActuatorCount> pid{};
  HomingPlan homing;
  ActuatorArray last_length_m{}, rate_mps{};
  std::uint64_t last_heartbeat = 0;
  double heartbeat_changed_s = 0;
  bool started = false;
  bool engaged = false;  // the DAQ has taken over and parks (or holds) the platform
  double engaged_at_s = 0;
};

struct DaqFailsafeOutput {
  ActuatorArray valve_command{};  // to the servo amplifiers
  bool engaged = false;
  bool parked = false;  // engaged and the homing plan is done
};

void reset(DaqFailsafeState& s) noexcept;
// One DAQ cycle: the core's heartbeat and valve commands as received, the measured lengths and
// forces. heartbeat_timeout_s as the supervisor's (rt-safe).
DaqFailsafeOutput step(const MotionChainModel& m, DaqFailsafeState& s, double time_s,
                       std::uint64_t core_heartbeat, const ActuatorArray& core_valve_command,
                       const ActuatorArray& measured_length_m,
                       const ActuatorArray& measured_force_n, double dt_s) noexcept;

}  // namespace drivesim::motion
