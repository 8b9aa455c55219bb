#pragma once
// The platform's motion envelope in pose space (the seed paper's Table 1, after MIL-STD-1558) and
// the limiter that keeps a commanded pose inside it.
//
// Pose convention (shared with the kinematics): pose = (x, y, z, roll, pitch, yaw) of the
// platform's reference point relative to neutral, ISO 8855 axes (x forward, y left, z up) [m, m,
// m, rad, rad, rad]; the platform's attitude is R = Rz(yaw)·Ry(pitch)·Rx(roll). Positive roll lifts
// the left side, positive pitch lowers the nose (right-handed about y, which points left).
//
// The limiter works per axis like LinuxCNC's limit3: it follows the command (with its velocity as
// feed-forward) and, approaching a position limit, caps the velocity at the exact discrete braking
// curve (≈ sqrt(2·a_brake·distance)) and the acceleration at a_max. Every step, on every axis:
//   |position| ≤ limit, |velocity| ≤ limit, |Δvelocity| ≤ a_max·dt.
// There is no clamp that zeroes a velocity: the output is continuous in position and velocity
// (the acceleration may step; there is no jerk limit). Inside the envelope, with command
// velocities and accelerations inside it too, the output equals the command exactly.
//
// Actuator-space limits (stroke, strut velocity) are not known here: the caller checks the pose
// with the kinematics after this limiter and can tighten the envelope between cycles.

#include <array>
#include <cstddef>
#include <cstdint>

#include "drivesim/motion/filters.hpp"

namespace drivesim::config {
class TableReader;
}

namespace drivesim::motion {

using Pose6 = std::array<double, 6>;  // (x, y, z [m], roll, pitch, yaw [rad]) or their rates
enum PoseAxis : std::size_t { kPoseX = 0, kPoseY, kPoseZ, kPoseRoll, kPosePitch, kPoseYaw };
inline constexpr std::size_t kPoseAxes = 6;
const char* pose_axis_name(std::size_t axis) noexcept;  // "x", "y", "z", "roll", "pitch", "yaw"

struct AxisLimits {
  double position;      // ±, [m] or [rad]
  double velocity;      // ±, [m/s] or [rad/s]
  double acceleration;  // ±, [m/s²] or [rad/s²]
};

struct EnvelopeParams {
  // Defaults: Table 1. ±250 mm, ±0.6 m/s, ±1 g per translational axis; ±20° roll, ±25° pitch,
  // ±20° yaw; ±60°/s; ±60°/s².
  std::array<AxisLimits, kPoseAxes> axis{{
      {0.250, 0.6, 9.80665},
      {0.250, 0.6, 9.80665},
      {0.250, 0.6, 9.80665},
      {20.0 * 0.017453292519943295, 60.0 * 0.017453292519943295, 60.0 * 0.017453292519943295},
      {25.0 * 0.017453292519943295, 60.0 * 0.017453292519943295, 60.0 * 0.017453292519943295},
      {20.0 * 0.017453292519943295, 60.0 * 0.017453292519943295, 60.0 * 0.017453292519943295},
  }};
  // Braking planned when approaching a position limit, as a fraction of the axis's acceleration
  // limit (the acceleration limit itself is always honoured).
  double braking_accel_fraction = 0.5;
  // Re-joining the command after limiting: linear gain, and the acceleration relative to the
  // command's own (a fraction of the axis's acceleration limit), so the return after a limit is
  // gentle, not a second jolt.
  double tracking_gain_per_s = 4.0;
  double tracking_accel_fraction = 0.25;
};

// Throws std::invalid_argument naming the parameter (configure time, not rt-safe).
void validate(const EnvelopeParams& p);

struct EnvelopeState {
  std::array<Limit3State, kPoseAxes> axis{};  // the output pose, its velocity and acceleration
  Pose6 command_prev{};  // last command (the reset pose at first), for its velocity
  std::array<std::uint64_t, kPoseAxes> limited_ticks{};  // ticks each axis was shaped by a limit
  std::uint64_t invalid_commands = 0;                    // non-finite commands seen
  // Each axis's limit3 parameters and their constants for the last step size (derived from the
  // parameters when the step size changes, arithmetic only; reset after changing parameters).
  std::array<Limit3Params, kPoseAxes> axis_params{};
  std::array<Limit3Constants, kPoseAxes> axis_constants{};
};

struct EnvelopeOutput {
  Pose6 pose{};        // limited pose [m, rad]
  Pose6 velocity{};    // its rate [m/s, rad/s] (Euler-angle rates for the angles)
  Pose6 accel{};       // its acceleration over the last step [m/s², rad/s²]
  std::uint8_t limited_mask = 0;  // bit i: axis i shaped by a limit this step (or off the command)
};

// Resets to rest at `pose` (must be inside the envelope; it is clamped into it).
void reset(const EnvelopeParams& p, EnvelopeState& s, const Pose6& pose = {}) noexcept;

// One step of dt_s seconds towards `command` (rt-safe, pure). A non-finite command component
// brings that axis to rest and is counted.
void step(const EnvelopeParams& p, EnvelopeState& s, const Pose6& command, double dt_s,
          EnvelopeOutput& out) noexcept;

// The same with its own parameters and state.
class EnvelopeLimiter {
 public:
  explicit EnvelopeLimiter(const EnvelopeParams& p = {});  // validates (throws; not rt-safe)
  void reset(const Pose6& pose = {}) noexcept { motion::reset(params_, state_, pose); }
  const EnvelopeOutput& step(const Pose6& command, double dt_s) noexcept {  // rt-safe
    motion::step(params_, state_, command, dt_s, out_);
    return out_;
  }
  const EnvelopeParams& params() const noexcept { return params_; }
  const EnvelopeState& state() const noexcept { return state_; }
  const EnvelopeOutput& output() const noexcept { return out_; }

 private:
  EnvelopeParams params_;
  EnvelopeState state_;
  EnvelopeOutput out_;
};

// Reads an [envelope] table (configure time; throws config::ConfigError "FILE:LINE:COL: key
// 'envelope.…': …"). Accepts the [envelope] table itself, or the root (then reads its [envelope]
// table). Calls finish() on [envelope] and its sub-tables, never on the root.
//   [envelope]                 braking_accel_fraction, tracking_gain_per_s, tracking_accel_fraction
//   [envelope.surge|sway|heave] position_m, velocity_mps, acceleration_mps2
//   [envelope.roll|pitch|yaw]   angle_deg, rate_dps, accel_dps2
EnvelopeParams parse_envelope(const config::TableReader& table);

}  // namespace drivesim::motion
