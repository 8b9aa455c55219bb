#pragma once
// The closed-loop virtual driver: path following with preview and PI speed control.
//
// A pure step over a constant model (the road and the driver's parameters) and a mutable state
// (MuJoCo style): step() is noexcept, allocation-free, reads no clock and does no I/O (rt-safe),
// so the same driver runs beside the 1 kHz loop, in stepped batch runs and in tests.
//
// Lateral: the reference point is the rear axle moving along its course (its direction of
// travel from its motion; for a rolling car nearly the heading, which makes path curvature map
// straight to steering). The target path is the road's reference line shifted by a target
// lateral offset, a smooth (quintic, C²) profile over station. Steering = feed-forward of the
// target path's curvature taken (neuromuscular lag + yaw response) · v ahead, plus feedback:
// pure pursuit of the path point one preview distance L_p ahead (preview_time · v, clamped)
// minus the path's own chord curvature over L_p — for small errors κ_fb = 2·(e + L_p·e_ψ)/L_p²
// (ζ ≈ 0.71, ω = √2·v/L_p), bounded for large ones; both capped at max_lateral_accel / v².
// Road-wheel angle atan(L·κ) + K_us·v²·κ (understeer feed-forward) plus a slow, banded integral
// of the lateral error; the steering-wheel angle (× steering ratio) passes a first-order
// neuromuscular lag and a rate limit.
//
// Longitudinal: the target speed (constant or a table over station, capped before stops by
// √(2·a·distance)) is followed by a reference rate-limited in acceleration and deceleration; a PI
// controller with anti-windup gives one command split into throttle and brake with a dead band
// between them. At a stop the car is held with the brake for wait_s, then drives on.
//
// Frames: ISO 8855 (earth X, Y, Z up; yaw from X towards Y; vehicle x forward, y left).

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "drivesim/road/road.hpp"
#include "drivesim/shm/messages.hpp"

namespace drivesim::driver {

struct Scenario;

// Where the car is, as the driver sees it.
struct VehicleObservation {
  double x_m = 0;             // CG, earth X [m]
  double y_m = 0;             // CG, earth Y [m]
  double yaw_rad = 0;         // heading [rad]
  double speed_mps = 0;       // longitudinal speed, vehicle x [m/s]
  double yaw_rate_radps = 0;  // [rad/s]
};

VehicleObservation observe(const shm::VehicleState& s) noexcept;

struct OffsetKnot {
  double s_m;       // station [m]
  double offset_m;  // target lateral offset, positive left [m]
};
struct SpeedKnot {
  double s_m;        // station [m]
  double speed_mps;  // target speed [m/s]
};
struct StopPoint {
  double s_m;     // station where the CG comes to rest [m]
  double wait_s;  // how long the brake holds the car there [s]
};

struct VirtualDriverParams {
  // The vehicle as the driver knows it.
  double steering_ratio = 14.8;                    // steering-wheel / road-wheel angle [-]
  double wheelbase_m = 2.67;                       // [m]
  double cg_to_rear_axle_m = 1.629;                // b [m]
  double understeer_gradient_radpmps2 = 0.0;       // K_us feed-forward [rad/(m/s²)]
  double yaw_response_s = 0.15;                    // steering → path curvature delay [s]
  // The driver.
  double max_steering_wheel_rad = 540.0 * M_PI / 180.0;  // [rad]
  double max_steering_rate_radps = 720.0 * M_PI / 180.0; // steering-wheel rate limit [rad/s]
  double neuromuscular_lag_s = 0.1;                // first-order lag time constant [s]
  double max_lateral_accel_mps2 = 15.0;            // bounds the commanded path curvature [m/s²]
  double preview_time_s = 1.0;                     // preview distance = time · speed [s]
  double preview_min_m = 4.0;                      // [m]
  double preview_max_m = 60.0;                     // [m]
  double lateral_ki_radpms = 0.01;                 // integral of the lateral error [rad/(m·s)]
  double lateral_integral_band_m = 0.3;            // integrate only for errors below this [m]
  double max_lateral_integral_rad = 0.02;          // its clamp (road-wheel angle) [rad]
  double start_s_m = 0.0;                          // station the car starts at (seeds the hint)
  // Target path: `offset_profile` (smooth between knots, held outside) or the constant offset.
  double offset_m = 0.0;
  std::vector<OffsetKnot> offset_profile;          // strictly increasing s_m
  // Target speed: `speed_profile` (linear between knots, held outside) or the constant.
  double target_speed_mps = 0.0;
  std::vector<SpeedKnot> speed_profile;            // strictly increasing s_m
  std::vector<StopPoint> stops;                    // strictly increasing s_m
  double accel_mps2 = 2.0;                         // reference acceleration limit [m/s²]
  double decel_mps2 = 3.0;                         // reference deceleration limit [m/s²]
  double stop_decel_mps2 = 2.0;                    // planned deceleration into a stop [m/s²]
  double speed_kp = 0.4;                           // pedal per m/s of speed error [1/(m/s)]
  double speed_ki = 0.15;                          // pedal per m of integrated error [1/m]
  double speed_kff = 0.1;                          // pedal per m/s² of reference acceleration
  double dead_band = 0.02;                         // command band with neither pedal [-]
  double brake_gain = 0.5;                         // brake pedal per unit of negative command
  double hold_brake = 0.6;                         // brake pedal holding the car at a stop [-]
  shm::GearSelector gear = shm::GearSelector::kDrive;
};

// What the driver carries from one step to the next, plus diagnostics of the last step.
struct VirtualDriverState {
  road::RoadHint hint;          // the rear axle's projection
  road::RoadHint path_hint;     // the target path at the rear axle
  road::RoadHint target_hint;   // the preview (pursuit) point's
  road::RoadHint preview_hint;  // the feed-forward point's
  // Offset-profile cursors of the same three points (see target_offset's cursor overload).
  std::size_t path_knot = 0, target_knot = 0, preview_knot = 0;
  bool started = false;
  double last_x_m = 0, last_y_m = 0;  // CG at the previous step (for its course)
  double steering_lagged_rad = 0;  // after the neuromuscular lag [rad]
  double steering_out_rad = 0;     // after the rate limit: what is sent [rad]
  // The lag's factor 1 − exp(−dt/τ) for the step length and time constant it was computed for.
  double lag_dt_s = -1, lag_time_s = -1, lag_alpha = 1;
  double lateral_integral_rad = 0;
  double speed_ref_mps = 0;
  double speed_integral_m = 0;
  std::size_t next_stop = 0;
  double hold_time_s = 0;
  bool holding = false;
  // Diagnostics of the last step.
  double s_m = 0;                  // station of the CG (rear axle station + b) [m]
  double lateral_error_m = 0;      // of the rear axle from the target path, path left > 0 [m]
  // Path heading − the rear axle's course [rad], in [−π, π]: kept as the sine and cosine the
  // step has (it needs no angle), the angle on demand.
  double heading_error_sin = 0, heading_error_cos = 1;
  double heading_error_rad() const noexcept {
    return std::atan2(heading_error_sin, heading_error_cos);
  }
  double target_offset_m = 0;      // at the rear axle [m]
  double target_speed_mps = 0;     // before the rate limit [m/s]
  double preview_m = 0;            // [m]
};

// Target lateral offset at station s (quintic smoothstep between knots).
double target_offset(const VirtualDriverParams& p, double s_m) noexcept;
// The same (bit for bit) with a cursor into offset_profile kept by the caller between calls:
// O(1) when s moves little, any value of `knot` is valid (0 to start).
double target_offset(const VirtualDriverParams& p, double s_m, std::size_t& knot) noexcept;
// Target speed at station s from the profile (before stops and rate limits).
double target_speed(const VirtualDriverParams& p, double s_m) noexcept;

// One step of dt_s [s] (the time since the previous step; the first step only initialises the
// filters to the observation). rt-safe. `seq` and `source_time_ns` are left 0 for the caller.
shm::DriverInput step(const road::Road& road, const VirtualDriverParams& p, VirtualDriverState& st,
                      const VehicleObservation& obs, double dt_s) noexcept;

// Owns a copy of the road and the parameters (configure time), and its state.
class VirtualDriver {
 public:
  VirtualDriver(road::Road road, VirtualDriverParams params);
  explicit VirtualDriver(const Scenario& s);  // the scenario's road and [driver] parameters
  shm::DriverInput step(const VehicleObservation& obs, double dt_s) noexcept {  // rt-safe
    return driver::step(road_, params_, state_, obs, dt_s);
  }
  void reset() noexcept { state_ = VirtualDriverState{}; }
  const VirtualDriverState& state() const noexcept { return state_; }
  const VirtualDriverParams& params() const noexcept { return params_; }
  const road::Road& road() const noexcept { return road_; }

 private:
  road::Road road_;
  VirtualDriverParams params_;
  VirtualDriverState state_;
};

}  // namespace drivesim::driver
