#include "drivesim/vehicle/engine.hpp"

#include <algorithm>
#include <cmath>

namespace drivesim::vehicle {

EngineState running_engine(const EngineParams& p) noexcept {
  EngineState s;
  s.speed_radps = p.idle_speed_radps;
  s.running = true;
  s.fuel_cut = false;
  s.idle_integral = 0.0;
  return s;
}

double pedal_to_throttle(const EngineParams& p, double pedal) noexcept {
  if (std::isnan(pedal)) return 0.0;  // a lost pedal signal closes the throttle
  const double span = p.pedal_full_throttle - p.pedal_dead_band;
  if (!(span > 0.0)) return pedal >= p.pedal_full_throttle ? 1.0 : 0.0;
  return std::clamp((pedal - p.pedal_dead_band) / span, 0.0, 1.0);
}

double engine_torque(const EngineParams& p, double speed_radps, double throttle,
                     bool fuelled) noexcept {
  const double w = std::max(speed_radps, 0.0);
  const double t_ct = p.closed_throttle_nm(w);
  if (!fuelled) return t_ct;
  const double t_wot = p.full_load_nm(w);
  const double f = std::clamp(p.load_fraction(std::clamp(throttle, 0.0, 1.0), w), 0.0, 1.0);
  return t_ct + f * (t_wot - t_ct);
}

EngineTorqueAt::EngineTorqueAt(const EngineParams& p, double throttle, bool fuelled,
                               EngineTableHints& hints) noexcept
    : p_(&p), hints_(&hints), fuelled_(fuelled) {
  if (fuelled) row_ = p.load_fraction.locate_row(std::clamp(throttle, 0.0, 1.0), hints.throttle);
}

double EngineTorqueAt::operator()(double speed_radps) noexcept {
  const EngineParams& p = *p_;
  const double w = std::max(speed_radps, 0.0);
  const double t_ct = p.closed_throttle_nm(w, hints_->speed);
  if (!fuelled_) return t_ct;
  const double t_wot = p.full_load_nm(w, hints_->speed);
  const double f = std::clamp(p.load_fraction.at_row(row_, w, hints_->speed), 0.0, 1.0);
  return t_ct + f * (t_wot - t_ct);
}

EngineCommand engine_control(const EngineParams& p, EngineState& s, double pedal, bool ignition,
                             bool crank, double dt_s) noexcept {
  return engine_control_at_throttle(p, s, pedal_to_throttle(p, pedal), ignition, crank, dt_s);
}

EngineCommand engine_control_at_throttle(const EngineParams& p, EngineState& s,
                                         double driver_throttle, bool ignition, bool crank,
                                         double dt_s) noexcept {
  EngineCommand c;
  c.driver_throttle = driver_throttle;
  const double w = s.speed_radps;

  // Stall, ignition and start transitions, decided on the speed at the start of the step.
  if (!ignition) {
    s.running = false;
  } else if (s.running && w < p.stall_speed_radps) {
    s.running = false;  // stalled: the idle controller could not hold it
  } else if (!s.running && crank && w >= p.start_speed_radps) {
    s.running = true;  // fires
    s.idle_integral = 0.0;
  }
  if (!s.running) {
    s.fuel_cut = false;
    s.idle_integral = 0.0;
    c.throttle = c.driver_throttle;
    c.fuelled = false;
    c.starter_torque_nm = (ignition && crank) ? p.starter_torque_nm : 0.0;
    return c;
  }

  // Rev limiter with hysteresis.
  if (!s.fuel_cut && w >= p.cutoff_speed_radps) s.fuel_cut = true;
  if (s.fuel_cut && w < p.resume_speed_radps) s.fuel_cut = false;

  // Idle PI with a clamped integrator (anti-windup): above idle the error is negative and the
  // integrator bleeds to zero, so the controller never fights the driver.
  const double err = p.idle_speed_radps - w;
  s.idle_integral =
      std::clamp(s.idle_integral + p.idle_ki_per_rad * err * dt_s, 0.0, p.idle_max_throttle);
  c.idle_throttle =
      std::clamp(p.idle_kp_per_radps * err + s.idle_integral, 0.0, p.idle_max_throttle);
  c.throttle = std::max(c.driver_throttle, c.idle_throttle);
  c.fuelled = !s.fuel_cut;
  return c;
}

EngineStepResult step_engine(const EngineParams& p, EngineState& s, double pedal,
                             double load_torque_nm, double dt_s, bool ignition,
                             bool crank) noexcept {
  EngineStepResult r;
  r.command = engine_control(p, s, pedal, ignition, crank, dt_s);
  r.torque_nm = engine_torque(p, s.speed_radps, r.command.throttle, r.command.fuelled) +
                r.command.starter_torque_nm;
  // Friction cannot turn the crank backwards: the speed stops at zero.
  s.speed_radps =
      std::max(0.0, s.speed_radps + dt_s * (r.torque_nm - load_torque_nm) / p.inertia_kgm2);
  return r;
}

}  // namespace drivesim::vehicle
