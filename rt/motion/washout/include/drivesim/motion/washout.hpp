#pragma once
// Classical washout (Reid & Nahon structure) for the motion platform: the vehicle's specific
// force at the driver's head and its angular rates in, the platform pose out.
//
//   f (head, vehicle frame) ─ −(0,0,g) ─┬─ gain, soft limit ─ R_p· ─ 3rd-order HP ─ ∬ ──────── x, y, z
//                                      └─ gain, soft limit ─ 2nd-order LP ─ asin(·/g) ─ rate-limited
//                                                                      tilt (limit3, 3°/s) ─ + ─ roll, pitch
//   ω (vehicle frame) ── gain, soft limit ─ T(φ_p, θ_p) ─ 2nd-order HP ─ ∫ ────────────────┘─── yaw
//                                                  pose command ─ EnvelopeLimiter ─ pose out
//
// The real-time boundary: parse_*/load_washout_file/validate/reset run at configure time (may
// throw, may allocate); step() is rt-safe: pure, noexcept, no allocation, no I/O, no clock.
//
// SIGN CONVENTIONS (ISO 8855: x forward, y left, z up; R = Rz(yaw)·Ry(pitch)·Rx(roll), right-handed)
//
//   Specific force f = a − g_vec, expressed in the body's own frame, with g_vec = (0, 0, −g) in the
//   earth (or platform-neutral) frame. A body at rest and level feels f = (0, 0, +g). With
//   R = Rz·Ry·Rx the gravity part is −Rᵀ·g_vec = g·(−sin θ, cos θ·sin φ, cos θ·cos φ).
//
//   Positive pitch θ (right-handed about y, which points LEFT) lowers the nose. So
//     * braking (a_x < 0) gives f_x < 0 — the driver is pushed forward into the belt — and it is
//       reproduced by pitching NOSE DOWN, θ > 0, since f_x = −g·sin θ < 0;
//     * sustained forward acceleration (f_x > 0, pressed into the seat back) is reproduced by
//       pitching NOSE UP, θ < 0: the tilt-coordination angle is θ = −asin(f_x/g).
//   Positive roll φ lifts the left side. A left turn (a_y > 0, f_y > 0, the driver is pushed to
//   the right against the door) is reproduced by φ > 0 (left side up): φ = asin(f_y/(g·cos θ)).
//   Under these tilts the platform's own specific force has the SAME sign as the vehicle's on
//   each axis: f_p,x = −g·sin θ = f_x, f_p,y = g·cos θ·sin φ = f_y (tested).
//
// The platform's specific force (output, and what cueing metrics compare) is that of the pose's
// reference point: f_p = R_pᵀ·(a_p − g_vec) with a_p the limited translational acceleration in the
// neutral frame. Place the pose's reference point (the kinematics' tool point) at the driver's
// head, or the rotational channel adds small tangential terms this does not include.

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <filesystem>

#include "drivesim/motion/envelope.hpp"
#include "drivesim/motion/filters.hpp"

namespace drivesim::config {
class TableReader;
}

namespace drivesim::motion {

inline constexpr double kStandardGravity = 9.80665;  // [m/s²]
inline constexpr double kDegToRad = 0.017453292519943295;

// ----------------------------------------------------------------------------------------------
// Pure kinematic helpers.

// R = Rz(yaw)·Ry(pitch)·Rx(roll): maps body (platform or vehicle) coordinates to the earth
// (neutral) frame.
Eigen::Matrix3d rotation(double roll_rad, double pitch_rad, double yaw_rad) noexcept;

// The vehicle's motion at its centre of gravity, vehicle frame (shm::VehicleState fields).
struct VehicleMotion {
  Eigen::Vector3d accel_cg_mps2 = Eigen::Vector3d::Zero();  // (ax, ay, az), without gravity [m/s²]
  Eigen::Vector3d angular_rate_radps = Eigen::Vector3d::Zero();  // (p, q, r) [rad/s]
  // (ṗ, q̇, ṙ) [rad/s²]; leave zero when not known (drops the tangential term α × r only).
  Eigen::Vector3d angular_accel_radps2 = Eigen::Vector3d::Zero();
  double roll_rad = 0.0;   // vehicle attitude; yaw does not enter the specific force
  double pitch_rad = 0.0;
};

// Specific force at a point r (the driver's head) fixed in the vehicle, vehicle frame:
//   f = a_cg + α × r + ω × (ω × r) + g·(−sin θ, cos θ·sin φ, cos θ·cos φ)   [m/s²]
// (rigid-body acceleration of the point minus gravity, with the vehicle's own attitude).
Eigen::Vector3d specific_force_at_point(const VehicleMotion& v, const Eigen::Vector3d& r_m,
                                        double g_mps2 = kStandardGravity) noexcept;

// Specific force of a platform at `pose` accelerating at accel_mps2 (neutral frame, the
// translational part of the pose's second derivative), in the platform's frame:
//   f_p = R_pᵀ·(a + (0, 0, g))   [m/s²]
Eigen::Vector3d platform_specific_force(const Pose6& pose, const Eigen::Vector3d& accel_mps2,
                                        double g_mps2 = kStandardGravity) noexcept;

// The tilt (roll, pitch) whose gravity component alone reproduces (f_x, f_y):
//   pitch = −asin(f_x/g), roll = asin(f_y/(g·cos pitch)); the sines clamped to ±sin(max_rad).
struct Tilt {
  double roll_rad;
  double pitch_rad;
};
Tilt tilt_for_specific_force(double fx_mps2, double fy_mps2, double g_mps2,
                             double max_rad) noexcept;

// Euler-angle rates (φ̇, θ̇, ψ̇) of R = Rz·Ry·Rx for body rates ω = (p, q, r).
Eigen::Vector3d euler_rates(double roll_rad, double pitch_rad, const Eigen::Vector3d& w) noexcept;

// ----------------------------------------------------------------------------------------------
// Parameters (the [washout] table of the platform file; defaults as in config/platform/seed_6dof.toml).

// Translational (high-frequency) channel, one axis of the neutral frame.
struct TranslationalChannelParams {
  double gain = 0.5;               // scale on the specific-force deviation [-]
  double soft_knee_mps2 = 1.2;     // passed unchanged up to here [m/s²]
  double soft_limit_mps2 = 2.4;    // asymptote of the soft limiter [m/s²]
  // 3: (s²+2ζω_n s+ω_n²)(s+ω_b) — the position re-centres. 2: s²+2ζω_n s+ω_n² — the position
  // holds an offset for a sustained input and NEVER re-centres; for analysis and tests only
  // (the configuration file always builds 3).
  int hp_order = 3;
  double hp_natural_freq_radps = 2.5;  // ω_n [rad/s]
  double hp_damping_ratio = 1.0;       // ζ [-]
  double hp_break_freq_radps = 0.5;    // ω_b, the third-order pole [rad/s]
};

// Rotational channel, one Euler angle: high-pass on the angular rate, integrated to an angle.
// Angle/rate = s/(s² + 2ζω_n s + ω_n²): a sustained rate gives an angle that returns to 0.
struct RotationalChannelParams {
  double gain = 0.5;                   // scale on the angular rate [-]
  double soft_knee_radps = 10.0 * kDegToRad;
  double soft_limit_radps = 20.0 * kDegToRad;
  double hp_natural_freq_radps = 1.0;
  double hp_damping_ratio = 1.0;
};

// Tilt coordination: low-passed longitudinal/lateral specific force → pitch/roll through asin,
// followed by a rate- and acceleration-limited tracker so the rotation stays below the
// perception threshold (~3°/s) while the sustained cue builds.
struct TiltCoordinationParams {
  bool enabled = true;
  // Scale on f_x, f_y for the sustained cue [-]. 0.6 rather than 1: the tilt can only return at
  // its rate limit, so after a stop the sustained cue lingers for θ/(3°/s); a smaller tilt
  // shortens that (see docs/motion/washout.md for the measured trade-off).
  double gain = 0.6;
  double soft_knee_mps2 = 2.0;     // scaled input passed unchanged up to here [m/s²]
  double soft_limit_mps2 = 2.5;    // [m/s²]; asin(2.5/g) = 14.8°
  double lp_natural_freq_radps = 5.0;
  double lp_damping_ratio = 1.0;
  double max_angle_rad = 16.0 * kDegToRad;      // tilt never beyond this
  double rate_limit_radps = 3.0 * kDegToRad;    // below the roll/pitch perception threshold
  double accel_limit_radps2 = 5.0 * kDegToRad;  // onset and stop of the tilt rotation
  double tracking_gain_per_s = 2.0;             // final approach of the tracker (linear zone)
};

struct WashoutParams {
  double gravity_mps2 = kStandardGravity;
  // Driver's head relative to the vehicle's CG, vehicle frame [m] (for specific_force_at_head;
  // typical left-hand-drive saloon, measure for the cab).
  Eigen::Vector3d head_from_cg_m = Eigen::Vector3d(-0.45, 0.37, 0.60);
  std::array<TranslationalChannelParams, 3> translational{{
      {},                                       // surge (x)
      {},                                       // sway (y)
      {0.5, 1.0, 2.0, 3, 4.0, 1.0, 1.0},        // heave (z)
  }};
  std::array<RotationalChannelParams, 3> rotational{{
      {},                                                        // roll
      {},                                                        // pitch
      {0.5, 15.0 * kDegToRad, 30.0 * kDegToRad, 1.0, 1.0},       // yaw
  }};
  TiltCoordinationParams tilt;
  EnvelopeParams envelope;
  bool prewarp = true;          // Tustin pre-warped at each filter's natural frequency
  double max_substep_s = 0.001;  // longer steps (after an overrun) are split into substeps
};

// Throws std::invalid_argument naming the parameter (configure time). Checks ranges, soft limits
// (0 ≤ knee < limit), orders, that every filter frequency is below 0.3·Nyquist of max_substep_s,
// that the tilt fits inside the envelope (angle, rate and acceleration), and the envelope.
void validate(const WashoutParams& p);
namespace detail {
void validate_channels(const WashoutParams& p);  // everything that does not involve the envelope
}

// ----------------------------------------------------------------------------------------------
// State, input, output and the step.

struct WashoutInput {
  // Specific force at the driver's head, vehicle frame, including gravity with the vehicle's own
  // attitude (≈ (0, 0, +g) at rest) [m/s²]; see specific_force_at_point.
  Eigen::Vector3d specific_force_mps2 = Eigen::Vector3d(0.0, 0.0, kStandardGravity);
  Eigen::Vector3d angular_rate_radps = Eigen::Vector3d::Zero();  // (p, q, r), vehicle frame
};

// The input for a vehicle motion: specific force at p.head_from_cg_m and the body rates.
WashoutInput washout_input(const WashoutParams& p, const VehicleMotion& v) noexcept;

struct WashoutState {
  std::array<CompanionState, 3> translational;  // HP + ∬, neutral-frame x, y, z
  std::array<CompanionState, 3> rotational;     // HP + ∫, roll, pitch, yaw
  std::array<CompanionState, 2> tilt_lp;        // low-passed f_x, f_y
  std::array<Limit3State, 2> tilt;              // tilt roll, tilt pitch [rad, rad/s]
  EnvelopeState envelope;                       // the limited pose
  Eigen::Matrix3d platform_rotation = Eigen::Matrix3d::Identity();  // R of that pose
  WashoutInput last_input;                      // for interpolation across substeps
  std::uint64_t steps = 0;
  std::uint64_t rejected_inputs = 0;            // non-finite inputs (the last valid one is held)
  // Derived from the parameters for the last substep size (computed when it changes, arithmetic
  // only, like the filters' discretisations; reset after changing parameters).
  struct Derived {
    double h_s = 0.0;  // 0: not computed yet
    std::array<CompanionModel, 3> translational{}, rotational{};
    CompanionModel tilt_lp{};
    Limit3Params tilt{};
    Limit3Constants tilt_constants{};
    double sin_max_tilt = 0.0;  // sin(tilt.max_angle_rad)
  } derived;
  // sin/cos of the roll and cos of the pitch platform_rotation was made from, for the Euler
  // rates of the next substep (the same libm results, not computed twice).
  double trig_roll_rad = 0.0, trig_pitch_rad = 0.0;
  double sin_roll = 0.0, cos_roll = 1.0, cos_pitch = 1.0;
};

struct WashoutOutput {
  Pose6 pose{};       // platform pose relative to neutral, inside the envelope [m, rad]
  Pose6 velocity{};   // its rate [m/s, rad/s] (Euler-angle rates)
  Pose6 accel{};      // its acceleration over the last (sub)step [m/s², rad/s²]
  Pose6 command{};    // the washout's pose before the envelope limiter [m, rad]
  // Platform specific force at the pose's reference point, platform frame, incl. gravity [m/s²].
  Eigen::Vector3d platform_specific_force_mps2 = Eigen::Vector3d(0.0, 0.0, kStandardGravity);
  double tilt_roll_rad = 0.0, tilt_pitch_rad = 0.0;            // tilt-coordination part
  double tilt_roll_rate_radps = 0.0, tilt_pitch_rate_radps = 0.0;
  std::uint8_t limited_mask = 0;  // bit per pose axis: the envelope limiter shaped it
  bool input_rejected = false;    // the input was not finite; the last valid one was used
};

// Resets to neutral at rest (configure time or a cycle boundary; rt-safe). With `initial`, the
// filters start in equilibrium for that input (no start-up transient); the tilt still builds
// from zero at its rate limit.
void reset(const WashoutParams& p, WashoutState& s) noexcept;
void reset(const WashoutParams& p, WashoutState& s, const WashoutInput& initial) noexcept;

// One step of dt_s seconds (rt-safe, pure). Steps longer than p.max_substep_s are split into
// equal substeps with the input interpolated linearly from the previous one.
void step(const WashoutParams& p, WashoutState& s, const WashoutInput& in, double dt_s,
          WashoutOutput& out) noexcept;

// ----------------------------------------------------------------------------------------------
// Configuration (configure time; throw config::ConfigError "FILE:LINE:COL: key '…': …").

// Reads a [washout] table (or the root, then its [washout] table) with its sub-tables
// [washout.surge|sway|heave|roll|pitch|yaw|tilt]; calls finish() on those, never on the root.
// The envelope is left at its defaults (see parse_envelope).
WashoutParams parse_washout(const config::TableReader& table);

// Loads [washout] and [envelope] of a platform file (other tables, e.g. [kinematics] and
// [actuators], are left to their readers) and validates the whole.
WashoutParams load_washout_file(const std::filesystem::path& path);

}  // namespace drivesim::motion
