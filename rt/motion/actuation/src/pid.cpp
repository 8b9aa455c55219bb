#include "drivesim/motion/pid.hpp"

#include <algorithm>
#include <cmath>

namespace drivesim::motion {

namespace {

double clamp_integral(const PidParams& p, double i) noexcept {
  if (p.anti_windup == AntiWindup::kNone) return i;
  return std::clamp(i, -p.integrator_limit, p.integrator_limit);
}

bool finite_input(const PidInput& in) noexcept {
  return std::isfinite(in.setpoint_m) && std::isfinite(in.setpoint_rate_mps) &&
         std::isfinite(in.measured_m) && std::isfinite(in.measured_force_n);
}

}  // namespace

PidOutput pid_step(const PidParams& p, PidState& s, const PidInput& in, double dt_s) noexcept {
  return pid_step(p, pid_coefficients(p, dt_s), s, in);
}

void pid_enable(PidState& s) noexcept { s.enabled = true; }

void pid_enable(const PidParams& p, PidState& s, const PidInput& in,
                double current_output) noexcept {
  if (!finite_input(in) || !std::isfinite(current_output)) {
    s.enabled = true;
    return;
  }
  const double e = in.setpoint_m - in.measured_m;
  if (!s.primed) {
    s.prev_measured_m = in.measured_m;
    s.rate_filtered_mps = 0.0;
    s.prev_force_n = in.measured_force_n;
    s.force_highpass_n = 0.0;
    s.primed = true;
  }
  const double kff = in.setpoint_rate_mps >= 0.0 ? p.ff_extend_s_per_m : p.ff_retract_s_per_m;
  const double u0 = std::clamp(current_output, p.output_min, p.output_max);
  // The next step will see (about) the same P, D and FF; preload I so their sum is u0.
  s.integral = clamp_integral(
      p, u0 - (p.kp_per_m * e - p.kd_s_per_m * s.rate_filtered_mps + kff * in.setpoint_rate_mps -
               p.force_feedback_per_n * s.force_highpass_n));
  s.output = u0;
  s.enabled = true;
}

void pid_disable(PidState& s) noexcept { s.enabled = false; }

void pid_reset(PidState& s) noexcept {
  s.integral = 0.0;
  s.prev_measured_m = 0.0;
  s.rate_filtered_mps = 0.0;
  s.force_highpass_n = 0.0;
  s.prev_force_n = 0.0;
  s.output = 0.0;
  s.primed = false;
}

}  // namespace drivesim::motion
