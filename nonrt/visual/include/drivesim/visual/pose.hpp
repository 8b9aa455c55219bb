#pragma once
// The vehicle pose the renderer draws from, and transport-delay compensation (pure, rt-safe).
//
// Frames (ISO 8855): earth X, Y horizontal, Z up; vehicle x forward, y left, z up at the CG.
// Attitude is Z-Y-X Euler (yaw, then pitch, then roll): pitch positive nose down, roll
// positive right side down, as in shm::VehicleState and the telemetry CSV.

#include "drivesim/shm/messages.hpp"

namespace drivesim::visual {

struct Pose {
  double x_m = 0, y_m = 0, z_m = 0;                 // CG, earth frame [m]
  double roll_rad = 0, pitch_rad = 0, yaw_rad = 0;  // [rad]
};

// The motion the predictor extrapolates with: velocities and accelerations, vehicle frame.
struct Motion {
  double vx_mps = 0, vy_mps = 0, vz_mps = 0;                             // CG velocity [m/s]
  double roll_rate_radps = 0, pitch_rate_radps = 0, yaw_rate_radps = 0;  // body rates [rad/s]
  double ax_mps2 = 0, ay_mps2 = 0, az_mps2 = 0;  // CG acceleration without gravity [m/s²]
};

Pose pose_of(const shm::VehicleState& s) noexcept;
Motion motion_of(const shm::VehicleState& s) noexcept;

// The pose `dt_s` seconds after `p` (dt ≥ 0), extrapolating with constant body rates and constant
// vehicle-frame acceleration: dv/dt = a − ω × v, dp/dt = R(attitude)·v, Euler rates from the body
// rates. Integrated with substeps of at most 1 ms (midpoint rule). rt-safe: no allocation.
Pose predict(const Pose& p, const Motion& m, double dt_s) noexcept;

// Position error [m] and heading error [rad] of `a` against `b`.
double position_error_m(const Pose& a, const Pose& b) noexcept;
double heading_error_rad(const Pose& a, const Pose& b) noexcept;

// Estimates the renderer's pipeline delay (state → photons): the age of the state when the frame
// is submitted plus the measured render time (exponentially smoothed) plus a fixed display
// latency (scan-out, one frame at the display rate by default).
class DelayEstimator {
 public:
  explicit DelayEstimator(double display_latency_s, double smoothing = 0.1) noexcept
      : display_latency_s_(display_latency_s), alpha_(smoothing) {}
  void add_render_time(double render_s) noexcept;
  // The time from the state's time stamp to display for a state `state_age_s` old now.
  double delay_s(double state_age_s) const noexcept {
    return state_age_s + render_s_ + display_latency_s_;
  }
  double render_s() const noexcept { return render_s_; }

 private:
  double display_latency_s_;
  double alpha_;
  double render_s_ = 0;
  bool first_ = true;
};

}  // namespace drivesim::visual
