#include "drivesim/cab_emu/wheel.hpp"

#include <algorithm>
#include <cmath>

namespace drivesim::cab_emu {

double hand_torque(const HandParams& h, const WheelInput& in, const WheelState& s) noexcept {
  if (!in.hands_on) return 0.0;
  return h.stiffness_nm_per_rad * (in.hand_target_rad - s.angle_rad) -
         h.damping_nms_per_rad * s.rate_radps;
}

WheelState step_wheel(const WheelModel& m, const WheelState& s0, const WheelInput& in,
                      double dt_s) noexcept {
  WheelState s = s0;
  if (!(dt_s > 0)) return s;
  const WheelParams& p = m.wheel;
  const double cmd = std::isfinite(in.motor_command_nm) ? in.motor_command_nm : 0.0;
  const double clipped = std::clamp(cmd, -p.motor_max_nm, p.motor_max_nm);
  s.motor_clipped = clipped != cmd;
  const int n = std::max(1, static_cast<int>(std::ceil(dt_s / 0.25e-3)));
  const double h = dt_s / n;
  const double lag =
      p.motor_time_constant_s > 0 ? 1.0 - std::exp(-h / p.motor_time_constant_s) : 1.0;
  for (int i = 0; i < n; ++i) {
    s.motor_nm += (clipped - s.motor_nm) * lag;
    double stop = 0;
    if (s.angle_rad > p.lock_rad)
      stop = -p.end_stop_nm_per_rad * (s.angle_rad - p.lock_rad) -
             p.end_stop_damping_nms_per_rad * s.rate_radps;
    if (s.angle_rad < -p.lock_rad)
      stop = -p.end_stop_nm_per_rad * (s.angle_rad + p.lock_rad) -
             p.end_stop_damping_nms_per_rad * s.rate_radps;
    const double drive = s.motor_nm + hand_torque(m.hands, in, s) + stop + in.external_nm;
    double accel;
    if (s.rate_radps == 0.0) {
      if (std::abs(drive) <= p.breakaway_nm) continue;  // stuck: static friction holds it
      accel = (drive - std::copysign(p.coulomb_nm, drive)) / p.inertia_kgm2;
    } else {
      accel = (drive - p.viscous_nms_per_rad * s.rate_radps -
               std::copysign(p.coulomb_nm, s.rate_radps)) /
              p.inertia_kgm2;
    }
    const double w = s.rate_radps + accel * h;
    // Friction stops the wheel but never reverses it: a sign change is a stop.
    s.rate_radps = (s.rate_radps != 0.0 && (w > 0) != (s.rate_radps > 0)) ? 0.0 : w;
    s.angle_rad += s.rate_radps * h;
  }
  return s;
}

}  // namespace drivesim::cab_emu
