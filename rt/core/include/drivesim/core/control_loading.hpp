#pragma once
// Control force loading: the steering-wheel torque command the cab's motor renders, computed in
// the core every tick (the seed paper's table look-up of feel, over the vehicle model's tyre
// torque through the rack).
//
//   τ_feel = g·τ_rack − F(v)·tanh(ω / ω_s) − b(v)·ω − k(v)·θ
//   τ_cmd  = slew-limited(clamp(τ_feel, ±τ_max)),  |Δτ_cmd| ≤ slew·dt per step
//
// τ_rack the tyres' torque on the steering wheel through rack, pinion and assist (from the
// vehicle model), g its gain, θ the steering-wheel angle, ω its rate, v the vehicle speed; F
// (friction), b (damping) and k (centring stiffness) are tables over v, linear between the
// breakpoints and held at the end values beyond them.
//
// Sign convention (ISO 8855, z up): angles, rates and torques about the steering column are
// positive to the left (counter-clockwise as the driver sees the wheel). τ_cmd is the torque the
// cab's motor applies to the wheel (VehicleState.steering_torque_nm): in a steady left turn
// (θ > 0) it is negative, pulling the wheel back to the right, towards centre; friction and
// damping are opposite to ω.
//
// Safety: the command never exceeds ±max_torque_nm and never changes faster than
// slew_nm_per_s (no steps, also when a limit or the gain changes the target). A non-finite input
// (or time step) is counted and ramps the command to zero at fault_ramp_nm_per_s; finite inputs
// resume from wherever the ramp is, slewed.
//
// Model/data split: ControlLoadingModel is built at configure time (make_control_loading_model,
// not rt-safe: validates, may throw config::ConfigError); step() is rt-safe: no allocation, no
// I/O, no clock, no exceptions.

#include <array>
#include <cstddef>
#include <cstdint>

#include "drivesim/config/rig.hpp"

namespace drivesim::core {

struct ControlLoadingModel {
  static constexpr std::size_t kMaxBreakpoints = config::ControlLoadingSpec::kMaxBreakpoints;
  std::size_t n = 0;                                          // breakpoints in use (≥ 1)
  std::array<double, kMaxBreakpoints> speed_mps{};            // strictly increasing [m/s]
  std::array<double, kMaxBreakpoints> friction_nm{};          // Coulomb amplitude [N·m]
  std::array<double, kMaxBreakpoints> damping_nms_per_rad{};  // [N·m·s/rad]
  std::array<double, kMaxBreakpoints> centring_nm_per_rad{};  // [N·m/rad]
  double friction_smoothing_radps = 0.1;                      // ω_s [rad/s]
  double tyre_torque_gain = 1.0;                              // g [-]
  double max_torque_nm = 8.0;                                 // [N·m]
  double slew_nm_per_s = 200.0;                               // [N·m/s]
  double fault_ramp_nm_per_s = 20.0;                          // [N·m/s]
};

// Validates the spec (config::check_control_loading) and copies it into fixed storage. Throws
// config::ConfigError "key 'control_loading.KEY[i]': rule". Not rt-safe.
ControlLoadingModel make_control_loading_model(const config::ControlLoadingSpec& spec);
// The rig file's defaults (a mid-size sedan).
ControlLoadingModel default_control_loading_model();

struct ControlLoadingInput {
  double rack_torque_nm = 0;             // tyres' torque on the wheel via the rack, + left [N·m]
  double steering_wheel_angle_rad = 0;   // θ, + left [rad]
  double steering_wheel_rate_radps = 0;  // ω, + left [rad/s]
  double speed_mps = 0;                  // vehicle speed over ground, ≥ 0 [m/s]
};

// The parts of the last command, for telemetry and tests.
struct ControlLoadingOutput {
  double torque_nm = 0;    // τ_cmd, the cab's command [N·m]
  double target_nm = 0;    // τ_feel clamped to ±max (what the slew limiter moves towards) [N·m]
  double rack_nm = 0;      // g·τ_rack [N·m]
  double friction_nm = 0;  // −F·tanh(ω/ω_s) [N·m]
  double damping_nm = 0;   // −b·ω [N·m]
  double centring_nm = 0;  // −k·θ [N·m]
  bool torque_limited = false;
  bool slew_limited = false;
  bool fault = false;  // this step's input was not finite: ramping to zero
};

struct ControlLoadingState {
  double torque_nm = 0;                // the last command [N·m]
  std::uint64_t nonfinite_inputs = 0;  // steps with a non-finite input or time step
  std::uint64_t torque_limited = 0;    // steps where the clamp cut the feel torque
  std::uint64_t slew_limited = 0;      // steps where the slew limit held the command back
  ControlLoadingOutput last;
};

// Linear interpolation over the first n breakpoints x (strictly increasing), held at the ends;
// a non-finite v gives y[0]. rt-safe.
double interpolate(const double* x, const double* y, std::size_t n, double v) noexcept;

// One tick (rt-safe). dt_s is the step [s]; a step ≤ 0 holds the command.
double step(const ControlLoadingModel& m, ControlLoadingState& s, const ControlLoadingInput& in,
            double dt_s) noexcept;

}  // namespace drivesim::core
