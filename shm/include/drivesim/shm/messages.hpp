#pragma once
// Every message that crosses a process boundary, declared once, with units and frames on every
// field. Frames follow ISO 8855: the vehicle frame has x forward, y left, z up, origin at the
// centre of gravity; the earth-fixed frame has X, Y horizontal and Z up, with yaw measured from X
// towards Y. Angles are right-handed about the named axis.
//
// kLayoutVersion changes whenever any message, or the layout of any segment built from them,
// changes. Readers refuse a segment whose version differs from their own.

#include <cstddef>
#include <cstdint>
#include <type_traits>

namespace drivesim::shm {

inline constexpr std::uint32_t kLayoutVersion = 3;  // 3: ActuatorCommand input stamp, setpoints, state

// Gear selector as the cab reports it.
enum class GearSelector : std::int32_t { kPark = 0, kReverse = 1, kNeutral = 2, kDrive = 3 };

// DriverInput.flags bits.
inline constexpr std::uint32_t kInputEstop = 1u << 0;  // e-stop button pressed in the cab

// What the driver does, cab (or virtual driver) → core.
struct DriverInput {
  std::uint64_t seq;                // producer's sequence number, from 1; a gap means lost input
  std::int64_t source_time_ns;      // producer's CLOCK_MONOTONIC when the input came to be: a
                                    // cab frame's arrival at drivesim-cab (decoded right after
                                    // the read that completed it), the virtual driver's sample;
                                    // carried into ActuatorCommand for the end-to-end latency [ns]
  double steering_wheel_angle_rad;  // steering-wheel angle, positive turns the car left [rad]
  double throttle;                  // accelerator pedal travel [0 … 1]
  double brake;                     // brake pedal travel [0 … 1]
  double clutch;                    // clutch pedal travel, 0 = engaged [0 … 1]
  GearSelector gear;                // selector position
  std::uint32_t flags;              // kInput* bits
};
static_assert(std::is_trivially_copyable_v<DriverInput>);
static_assert(sizeof(DriverInput) == 56);

// VehicleState.status bits.
inline constexpr std::uint32_t kStateInputTimeout = 1u << 0;  // no fresh input: safe inputs used
inline constexpr std::uint32_t kStateModelFault = 1u << 1;    // non-finite state caught and reset
inline constexpr std::uint32_t kStateEstop = 1u << 2;         // e-stop latched
inline constexpr std::uint32_t kStateStalled = 1u << 3;  // batch fault injection: the core's work stopped

// The vehicle as the core computed it at the end of a tick, core → renderers, console, cab.
struct VehicleState {
  std::uint64_t tick;           // core tick number, from 0
  std::int64_t sim_time_ns;     // simulated time at the end of the tick [ns]
  double x_m;                   // CG position in the earth-fixed frame, X [m]
  double y_m;                   // CG position in the earth-fixed frame, Y [m]
  double z_m;                   // CG height in the earth-fixed frame, Z [m]
  double roll_rad;              // body roll angle about vehicle x [rad]
  double pitch_rad;             // body pitch angle about vehicle y [rad]
  double yaw_rad;               // heading, earth X towards Y [rad]
  double vx_mps;                // CG velocity in the vehicle frame, x [m/s]
  double vy_mps;                // CG velocity in the vehicle frame, y [m/s]
  double vz_mps;                // CG velocity in the vehicle frame, z [m/s]
  double roll_rate_radps;       // angular velocity about vehicle x [rad/s]
  double pitch_rate_radps;      // angular velocity about vehicle y [rad/s]
  double yaw_rate_radps;        // angular velocity about vehicle z [rad/s]
  double ax_mps2;               // CG acceleration (no gravity) in the vehicle frame, x [m/s²]
  double ay_mps2;               // CG acceleration (no gravity) in the vehicle frame, y [m/s²]
  double az_mps2;               // CG acceleration (no gravity) in the vehicle frame, z [m/s²]
  double road_wheel_angle_rad;  // mean front road-wheel steer angle, positive left [rad]
  double steering_wheel_angle_rad;  // steering-wheel angle used this tick [rad]
  double throttle;              // accelerator pedal used this tick [0 … 1]
  double brake;                 // brake pedal used this tick [0 … 1]
  double distance_m;            // path length travelled [m]
  // Specific force (acceleration minus gravity) at the driver's head, vehicle frame: what the
  // driver feels and what the washout takes; (0, 0, +g) at rest on level ground [m/s²].
  double head_fx_mps2;
  double head_fy_mps2;
  double head_fz_mps2;
  double engine_speed_radps;    // crankshaft [rad/s]; 0 for a model without an engine
  double steering_torque_nm;    // control-loading torque command for the cab's steering motor [N·m], + left
  double slip_ratio_max;        // largest |longitudinal slip| over the tyres [-]
  double slip_angle_max_rad;    // largest |slip angle| over the tyres [rad]
  std::uint32_t status;         // kState* bits
  std::int32_t gear;            // engaged gear: 1 … n forward, −1 reverse, 0 park/neutral
};
static_assert(std::is_trivially_copyable_v<VehicleState>);
static_assert(sizeof(VehicleState) == 240);

// The motion system at the end of a tick (washout → IK → supervisor → PID, and the DAQ's
// feedback), core → recorder, console, renderers. Struts are indexed 0…5 (numbered 1…6).
struct MotionState {
  double pose[6];               // platform pose from neutral: x, y, z [m], roll, pitch, yaw [rad]
  double specific_force_mps2[3];  // felt at the head on the platform, platform frame [m/s²]
  double length_cmd_m[6];       // strut length setpoints the PIDs track [m]
  double length_meas_m[6];      // strut lengths measured by the DAQ [m]
  double valve_cmd[6];          // normalised servo-valve commands sent to the DAQ [−1 … 1]
  std::uint8_t supervisor_state;  // motion::MotionState: 0 HOLD 1 HOMING 2 PARKED 3 RESUMING 4 RUN 5 FAULT
  std::uint8_t latched_fault;     // motion::FaultCause of the latched fault (0 none)
  std::uint8_t homing;            // 1 while not following the cue (hold, fault, homing, parked)
  std::uint8_t daq_engaged;       // 1 when the DAQ's watchdog has taken over (core stalled)
  std::uint8_t envelope_limited;  // bit per pose axis: the envelope limiter shaped it
  std::uint8_t strut_limited;     // bit per strut: the strut limiter shaped it
  std::uint8_t present;           // 1 when the rig has a motion platform
  std::uint8_t reserved0;         // zero
  std::uint32_t active_faults;    // motion::fault_bit()s active this tick
  std::uint32_t reserved1;        // zero
};
static_assert(std::is_trivially_copyable_v<MotionState>);
static_assert(sizeof(MotionState) == 232);

// ActuatorFeedback.status bits.
inline constexpr std::uint32_t kDaqEnabled = 1u << 0;           // the servo amplifiers are on
inline constexpr std::uint32_t kDaqWatchdogEngaged = 1u << 1;   // the DAQ parks by itself (core lost)
inline constexpr std::uint32_t kDaqFault = 1u << 2;             // the DAQ reports a fault frame

// ActuatorCommand.flags bits.
inline constexpr std::uint32_t kCommandCoreFault = 1u << 0;  // the core's supervisor latched a
                                                             // fault after the platform ran

// Valve commands, core → servo-DAQ bridge (drivesim-daq), one per core tick (seqlock slot).
struct ActuatorCommand {
  std::uint64_t seq;       // core tick, from 1: the DAQ's view of the core's heartbeat
  std::int64_t time_ns;    // the tick's deadline, CLOCK_MONOTONIC (virtual when stepped) [ns]
  double valve[6];         // normalised servo-valve commands, struts 1…6 [−1 … 1]
  std::uint32_t enable;    // 1: drive the valves; 0: valves closed (commands ignored)
  std::uint32_t flags;     // kCommand* bits
  // DriverInput.source_time_ns of the newest input the tick used (0: none yet), CLOCK_MONOTONIC:
  // the bridge takes "valve frames on the bus − this" as the end-to-end latency [ns]
  std::int64_t input_time_ns;
  double setpoint_m[6];    // the strut lengths the core's PIDs track this tick [m]: the bridge
                           // hands a parked platform back only when they are near its own
  std::uint8_t motion_state;  // motion::MotionState of the core's supervisor this tick
  std::uint8_t reserved[7];   // zero
};
static_assert(std::is_trivially_copyable_v<ActuatorCommand>);
static_assert(sizeof(ActuatorCommand) == 136);
static_assert(offsetof(ActuatorCommand, input_time_ns) == 72);
static_assert(offsetof(ActuatorCommand, setpoint_m) == 80);
static_assert(offsetof(ActuatorCommand, motion_state) == 128);

// Actuator feedback, servo-DAQ bridge → core (seqlock slot, newest wins).
struct ActuatorFeedback {
  std::uint64_t seq;       // bridge's sample counter, from 1; the core sees staleness by it
  std::int64_t time_ns;    // when the bridge received the sample, CLOCK_MONOTONIC [ns]
  double length_m[6];      // strut lengths measured by the position transducers [m]
  double force_n[6];       // hydraulic force p_a·A_a − p_b·A_b from the pressure transducers [N]
  std::uint32_t status;    // kDaq* bits
  std::uint32_t reserved;  // zero
};
static_assert(std::is_trivially_copyable_v<ActuatorFeedback>);
static_assert(sizeof(ActuatorFeedback) == 120);

// How one tick of the loop went.
struct TickTiming {
  std::int64_t scheduled_ns;     // the tick's deadline, CLOCK_MONOTONIC (virtual when stepped) [ns]
  std::int64_t wake_latency_ns;  // actual wake-up minus the deadline [ns]
  std::int64_t compute_ns;       // time from wake-up to the end of the tick's work [ns]
  std::uint64_t overruns;        // missed deadlines since start (ticks skipped)
};
static_assert(std::is_trivially_copyable_v<TickTiming>);
static_assert(sizeof(TickTiming) == 32);

// One record per tick, core → recorder / DDS bridge.
struct TelemetrySample {
  VehicleState state;
  MotionState motion;
  DriverInput input;  // the input the tick used (after the timeout/safe-input logic)
  TickTiming timing;
};
static_assert(std::is_trivially_copyable_v<TelemetrySample>);
static_assert(sizeof(TelemetrySample) == 560);

}  // namespace drivesim::shm
