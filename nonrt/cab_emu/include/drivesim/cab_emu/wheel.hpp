#pragma once
// The cab's steering mechanics: wheel, column and motor rotor as one inertia J under the motor's
// torque, the driver's hands and friction, with soft end stops at the lock:
//   J·ω̇ = τ_motor + τ_hands + τ_stop − c·ω − τ_coulomb·sign(ω)
// (τ_stop: a spring-damper beyond ±lock)
// At rest the wheel sticks while |τ_motor + τ_hands + τ_stop| ≤ breakaway (static friction);
// moving, sliding friction opposes the motion and can stop it but never reverse it. The motor's
// current loop is a first-order lag to the command, clipped at the drive's maximum. The hands
// are a spring-damper pulling the wheel to the angle the driver wants.
//
// A pure step over constant parameters (MuJoCo style): noexcept, no allocation, no clock, no I/O
// (rt-safe). Semi-implicit Euler in sub-steps of at most 0.25 ms.

namespace drivesim::cab_emu {

struct WheelParams {
  double inertia_kgm2 = 0.05;                 // J [kg·m²]
  double viscous_nms_per_rad = 0.06;          // c [N·m·s/rad]
  double coulomb_nm = 0.25;                   // sliding friction [N·m]
  double breakaway_nm = 0.4;                  // static friction [N·m], ≥ coulomb_nm
  double lock_rad = 7.853982;                 // end stops at ±lock [rad]
  double end_stop_nm_per_rad = 400.0;         // [N·m/rad]
  double end_stop_damping_nms_per_rad = 8.0;  // inside the stop (≈ critical) [N·m·s/rad]
  double motor_max_nm = 12.0;                 // the drive's clip [N·m]
  double motor_time_constant_s = 0.002;       // current loop (0: ideal) [s]
  double motor_nm_per_a = 0.12;               // torque constant [N·m/A]
};

struct HandParams {
  double stiffness_nm_per_rad = 200.0;  // [N·m/rad]
  double damping_nms_per_rad = 6.0;     // [N·m·s/rad]
};

struct WheelModel {
  WheelParams wheel;
  HandParams hands;
};

struct WheelState {
  double angle_rad = 0;        // + left [rad]
  double rate_radps = 0;       // [rad/s]
  double motor_nm = 0;         // torque the motor makes (after its lag and clip) [N·m]
  bool motor_clipped = false;  // the last step clipped the command at motor_max_nm
};

struct WheelInput {
  double motor_command_nm = 0;  // commanded motor torque, + left [N·m] (0 when disabled)
  bool hands_on = true;         // the driver holds the wheel
  double hand_target_rad = 0;   // the angle the driver wants [rad]
  double external_nm = 0;       // any other torque on the wheel [N·m]
};

// Torque of the driver's hands on the wheel in state s [N·m].
double hand_torque(const HandParams& h, const WheelInput& in, const WheelState& s) noexcept;

// Advances the wheel by dt_s [s] (≤ 0 or NaN: unchanged). rt-safe.
WheelState step_wheel(const WheelModel& m, const WheelState& s, const WheelInput& in,
                      double dt_s) noexcept;

}  // namespace drivesim::cab_emu
