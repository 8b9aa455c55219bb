#include "drivesim/vehicle/driveline.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

namespace drivesim::vehicle {

namespace {

constexpr double kPi = 3.14159265358979323846;

double smoothstep01(double t) noexcept {
  t = std::clamp(t, 0.0, 1.0);
  return t * t * (3.0 - 2.0 * t);
}

// Linear interpolation of one shift-map row over the throttle breakpoints, clamped.
double shift_row(const TransmissionParams& p, const std::array<double, kMaxShiftPoints>& row,
                 double throttle) noexcept {
  const std::size_t n = p.shift_points;
  if (n == 0) return std::numeric_limits<double>::infinity();
  if (n == 1 || throttle <= p.shift_throttle[0]) return row[0];
  if (throttle >= p.shift_throttle[n - 1]) return row[n - 1];
  std::size_t i = 0;
  while (i + 2 < n && throttle >= p.shift_throttle[i + 1]) ++i;
  const double t =
      (throttle - p.shift_throttle[i]) / (p.shift_throttle[i + 1] - p.shift_throttle[i]);
  return row[i] + t * (row[i + 1] - row[i]);
}

double ramp(double value, double target, double time_s, double dt_s) noexcept {
  if (!(time_s > 0.0)) return target;
  const double step = dt_s / time_s;
  return value < target ? std::min(target, value + step) : std::max(target, value - step);
}

}  // namespace

// ---------------------------------------------------------------- torque converter

double capacity_factor(const TorqueConverterParams& p, double speed_ratio) noexcept {
  const double c = p.inverse_capacity(std::clamp(speed_ratio, 0.0, 1.0));
  if (speed_ratio >= 1.0 || !(c > 0.0)) return std::numeric_limits<double>::infinity();
  return 1.0 / std::sqrt(c);
}

TorqueConverterOutput torque_converter(const TorqueConverterParams& p, double pump_speed_radps,
                                       double turbine_speed_radps) noexcept {
  std::size_t sr_hint = 0;
  return torque_converter(p, pump_speed_radps, turbine_speed_radps, sr_hint);
}

TorqueConverterOutput torque_converter(const TorqueConverterParams& p, double pump_speed_radps,
                                       double turbine_speed_radps, std::size_t& sr_hint) noexcept {
  TorqueConverterOutput o;
  const double wp = std::max(pump_speed_radps, 0.0);
  const double wt = turbine_speed_radps;
  const double ro = p.overrun_capacity_ratio;
  // Display value; exact whenever the pump turns at more than 1 rad/s.
  o.speed_ratio = wt / std::max(wp, 1.0);
  if (wt < 0.0) {
    // Turbine dragged backwards against the pump: stall maps plus a reverse-flow drag that
    // opposes the turbine's rotation (so the term is positive on a negative speed).
    const double c0 = p.inverse_capacity(0.0);
    const double tr0 = p.torque_ratio(0.0);
    o.pump_torque_nm = c0 * wp * wp;
    o.turbine_torque_nm = tr0 * c0 * wp * wp + ro * c0 * wt * wt;
    o.torque_ratio = tr0;
  } else if (wt <= wp) {
    if (!(wp > 0.0)) return o;  // both at rest
    const double sr = wt / wp;
    const double c = p.inverse_capacity(sr, sr_hint);
    o.torque_ratio = std::max(1.0, p.torque_ratio(sr, sr_hint));
    o.pump_torque_nm = c * wp * wp;
    o.turbine_torque_nm = o.torque_ratio * o.pump_torque_nm;
  } else {
    // Overrun: the turbine drives the pump; the stator freewheels (TR = 1).
    const double srp = wp / wt;
    const double t = -ro * p.inverse_capacity(srp, sr_hint) * wt * wt;
    o.pump_torque_nm = t;
    o.turbine_torque_nm = t;
    o.torque_ratio = 1.0;
  }
  return o;
}

double converter_pump_torque(const TorqueConverterParams& p, double pump_speed_radps,
                             double turbine_speed_radps, std::size_t& sr_hint) noexcept {
  // torque_converter()'s branches and expressions for the pump torque alone.
  const double wp = std::max(pump_speed_radps, 0.0);
  const double wt = turbine_speed_radps;
  if (wt < 0.0) {
    const double c0 = p.inverse_capacity(0.0);
    return c0 * wp * wp;
  }
  if (wt <= wp) {
    if (!(wp > 0.0)) return 0.0;
    const double sr = wt / wp;
    const double c = p.inverse_capacity(sr, sr_hint);
    return c * wp * wp;
  }
  const double srp = wp / wt;
  return -p.overrun_capacity_ratio * p.inverse_capacity(srp, sr_hint) * wt * wt;
}

double converter_turbine_torque(const TorqueConverterParams& p, double pump_speed_radps,
                                double turbine_speed_radps, std::size_t& sr_hint) noexcept {
  // torque_converter()'s branches and expressions for the turbine torque alone.
  const double wp = std::max(pump_speed_radps, 0.0);
  const double wt = turbine_speed_radps;
  const double ro = p.overrun_capacity_ratio;
  if (wt < 0.0) {
    const double c0 = p.inverse_capacity(0.0);
    const double tr0 = p.torque_ratio(0.0);
    return tr0 * c0 * wp * wp + ro * c0 * wt * wt;
  }
  if (wt <= wp) {
    if (!(wp > 0.0)) return 0.0;
    const double sr = wt / wp;
    const double c = p.inverse_capacity(sr, sr_hint);
    const double tr = std::max(1.0, p.torque_ratio(sr, sr_hint));
    return tr * (c * wp * wp);
  }
  const double srp = wp / wt;
  return -ro * p.inverse_capacity(srp, sr_hint) * wt * wt;
}

// ---------------------------------------------------------------- shift map

double upshift_speed(const TransmissionParams& p, int gear, double throttle) noexcept {
  if (gear < 1 || gear >= p.gears) return std::numeric_limits<double>::infinity();
  return shift_row(p, p.upshift_mps[static_cast<std::size_t>(gear - 1)], throttle);
}

double downshift_speed(const TransmissionParams& p, int gear_from, double throttle) noexcept {
  if (gear_from < 2 || gear_from > p.gears) return -std::numeric_limits<double>::infinity();
  return shift_row(p, p.downshift_mps[static_cast<std::size_t>(gear_from - 2)], throttle);
}

int gear_for_speed(const TransmissionParams& p, double speed_mps, double throttle) noexcept {
  int g = 1;
  while (g < p.gears && speed_mps >= upshift_speed(p, g, throttle)) ++g;
  return g;
}

// ---------------------------------------------------------------- driveline

DrivelineState initial_driveline_state(const DrivelineParams& p) noexcept {
  DrivelineState s;
  s.engine = running_engine(p.engine);
  s.range = Selector::P;
  s.gear = 1;
  s.from_gear = 1;
  return s;
}

void step_driveline(const DrivelineParams& p, DrivelineState& s, const DrivelineInputs& in,
                    double dt_s, DrivelineOutputs& out) noexcept {
  const TransmissionParams& tp = p.transmission;
  const LockupParams& lp = tp.lockup;
  const EngineParams& ep = p.engine;
  const double dt = dt_s > 0.0 ? dt_s : 0.0;

  double w_case = 0.5 * (in.left_wheel_speed_radps + in.right_wheel_speed_radps);
  if (!std::isfinite(w_case)) w_case = 0.0;
  const double v = w_case * tp.shift_tyre_radius_m;  // the TCU's vehicle speed [m/s]
  const double driver_throttle = pedal_to_throttle(ep, in.pedal);

  // --- Range selection. R is refused above a forward speed (the TCU keeps neutral).
  Selector want = in.selector;
  if (want == Selector::R && v > tp.reverse_inhibit_above_mps) want = Selector::N;
  if (want != s.range) {
    const bool drive_now = s.range == Selector::D || s.range == Selector::R;
    const bool drive_next = want == Selector::D || want == Selector::R;
    if (!drive_next || drive_now) s.engagement = 0.0;  // release (D ↔ R passes through neutral)
    if (want == Selector::D) {
      s.gear = gear_for_speed(tp, v, driver_throttle);
      s.from_gear = s.gear;
    }
    s.shifting = false;
    s.shift_elapsed_s = 0.0;
    s.range = want;
  }
  const bool in_gear = s.range == Selector::D || s.range == Selector::R;
  if (in_gear) s.engagement = ramp(s.engagement, 1.0, tp.engage_time_s, dt);

  // Park pawl: drops in only at low speed, then stays in until the lever leaves P.
  if (s.range != Selector::P) {
    s.park_engaged = false;
  } else if (std::abs(v) < tp.park_lock_below_mps) {
    s.park_engaged = true;
  }

  // --- Shift schedule (D only): one shift at a time, each taking shift_time_s.
  if (s.range == Selector::D) {
    if (s.shifting) {
      s.shift_elapsed_s += dt;
      if (s.shift_elapsed_s >= tp.shift_time_s - 1e-9) {
        s.shifting = false;
        s.from_gear = s.gear;
        s.shift_elapsed_s = 0.0;
      }
    } else if (s.gear < tp.gears && v >= upshift_speed(tp, s.gear, driver_throttle)) {
      s.from_gear = s.gear;
      s.gear += 1;
      s.shifting = tp.shift_time_s > 0.0;
      s.shift_elapsed_s = 0.0;
      if (!s.shifting) s.from_gear = s.gear;
    } else if (s.gear > 1 && v < downshift_speed(tp, s.gear, driver_throttle)) {
      s.from_gear = s.gear;
      s.gear -= 1;
      s.shifting = tp.shift_time_s > 0.0;
      s.shift_elapsed_s = 0.0;
      if (!s.shifting) s.from_gear = s.gear;
    }
  }

  // --- Lock-up clutch: only in D, in the higher gears, above a speed, never while shifting.
  const bool may_lock = lp.enabled && s.range == Selector::D && !s.shifting &&
                        s.gear >= lp.min_gear && s.engagement >= 1.0;
  if (!may_lock) {
    s.lockup_on = false;
  } else if (!s.lockup_on && v >= lp.on_speed_mps) {
    s.lockup_on = true;
  } else if (s.lockup_on && v < lp.off_speed_mps) {
    s.lockup_on = false;
  }
  s.lockup = s.lockup_on ? ramp(s.lockup, 1.0, lp.engage_time_s, dt)
                         : ramp(s.lockup, 0.0, lp.release_time_s, dt);

  // --- Kinematics: overall ratio G (turbine / case speed, signed), efficiency, torque factor.
  double G = 0.0, eta = 1.0, factor = 1.0, progress = 0.0;
  if (s.range == Selector::D) {
    const auto gi = static_cast<std::size_t>(s.gear - 1);
    const auto fi = static_cast<std::size_t>(s.from_gear - 1);
    if (s.shifting) {
      progress = std::clamp(s.shift_elapsed_s / tp.shift_time_s, 0.0, 1.0);
      const double b = smoothstep01(progress);
      G = tp.ratio[fi] + b * (tp.ratio[gi] - tp.ratio[fi]);
      eta = tp.efficiency[fi] + b * (tp.efficiency[gi] - tp.efficiency[fi]);
      factor = 1.0 - tp.shift_torque_dip * std::sin(kPi * progress);
    } else {
      G = tp.ratio[gi];
      eta = tp.efficiency[gi];
    }
    G *= tp.final_drive_ratio;
    eta *= tp.final_drive_efficiency;
  } else if (s.range == Selector::R) {
    G = -tp.reverse_ratio * tp.final_drive_ratio;
    eta = tp.reverse_efficiency * tp.final_drive_efficiency;
  }
  // Garage-shift engagement blends the turbine from free-running (at pump speed, no torque)
  // to the kinematic speed: the converter torque rises smoothly with it.
  const double e = in_gear ? s.engagement : 0.0;
  const double w_kin = G * w_case;
  const auto turbine_speed = [&](double we) noexcept { return e * w_kin + (1.0 - e) * we; };
  const double c_lock = s.lockup * lp.capacity_nm;
  const auto clutch_torque = [&](double slip) noexcept {
    return c_lock > 0.0 ? c_lock * std::tanh(slip / lp.slip_band_radps) : 0.0;
  };

  // --- Engine management and the engine-speed integration.
  const bool crank_allowed = in.selector == Selector::P || in.selector == Selector::N;
  const EngineCommand cmd = engine_control_at_throttle(ep, s.engine, driver_throttle, in.ignition,
                                                       in.crank && crank_allowed, dt);
  // The step's table look-ups come in runs a small step apart (the start, the probe, the end,
  // the next step): one throttle row and segment hints carried from one look-up to the next
  // skip the searches (same arithmetic, same results).
  EngineTorqueAt engine_torque_at(ep, cmd.throttle, cmd.fuelled, s.engine_hints);
  std::size_t& sr_hint = s.converter_hint;
  const auto net_torque = [&](double we) noexcept {
    const double t_engine = engine_torque_at(we) + cmd.starter_torque_nm;
    const double wt = turbine_speed(we);
    const double t_pump = converter_pump_torque(p.converter, we, wt, sr_hint);
    return std::pair{t_engine, t_engine - t_pump - clutch_torque(we - wt)};
  };
  const double we0 = s.engine.speed_radps;
  // The engine's own torque at the step start: in the balance and in the outputs.
  const auto [t_engine, f0] = net_torque(we0);
  constexpr double kProbe = 0.01;  // finite-difference step in engine speed [rad/s]
  const double df = (net_torque(we0 + kProbe).second - f0) / kProbe;
  // Linearly implicit in the damping part only: the converter and clutch stiffen the engine
  // (df < 0); rising torque curves (df > 0) stay explicit.
  const double denom = ep.inertia_kgm2 - dt * std::min(df, 0.0);
  const double we1 = std::max(0.0, we0 + dt * f0 / denom);
  s.engine.speed_radps = we1;

  // --- Torques at the end-of-step engine speed.
  const double wt1 = turbine_speed(we1);
  const TorqueConverterOutput tc = torque_converter(p.converter, we1, wt1, sr_hint);
  const double t_clutch = clutch_torque(we1 - wt1);
  const double turbine_total1 = tc.turbine_torque_nm + t_clutch;  // converter + lock-up at wt1
  const double t_turbine = in_gear ? turbine_total1 : 0.0;
  const double eff = t_turbine >= 0.0 ? eta : 1.0 / eta;  // losses oppose the power flow
  const double t_case = factor * G * eff * t_turbine;
  out.left_wheel_torque_nm = 0.5 * t_case;
  out.right_wheel_torque_nm = 0.5 * t_case;
  // Every output is assigned below, each once (no zero-fill of the whole block first).
  out.wheel_torque_slope_nms = 0.0;
  if (in_gear && e > 0.0) {
    const auto turbine_total = [&](double wt) noexcept {
      return converter_turbine_torque(p.converter, we1, wt, sr_hint) + clutch_torque(we1 - wt);
    };
    const double dtt = (turbine_total(wt1 + kProbe) - turbine_total1) / kProbe;
    // T_wheel = ½·factor·G·η·T_t(ω_t), ω_t = e·G·(ω_l + ω_r)/2 + …  →  ∂T_l/∂ω_l:
    out.wheel_torque_slope_nms = 0.25 * factor * G * eff * dtt * e * G;
  }
  out.park_lock = s.park_engaged;

  out.engine_torque_nm = (we0 == 0.0 && we1 == 0.0 && t_engine < 0.0) ? 0.0 : t_engine;
  out.engine_speed_radps = we1;
  out.throttle = cmd.throttle;
  out.driver_throttle = cmd.driver_throttle;
  out.fuel_cut = s.engine.fuel_cut;
  out.engine_running = s.engine.running;

  out.pump_torque_nm = tc.pump_torque_nm + t_clutch;
  out.turbine_speed_radps = wt1;
  out.turbine_torque_nm = t_turbine;
  out.tc_speed_ratio = tc.speed_ratio;
  out.tc_torque_ratio = tc.torque_ratio;
  out.lockup_torque_nm = t_clutch;
  out.lockup = s.lockup;

  if (s.range == Selector::D) {
    out.gear = s.shifting ? s.from_gear : s.gear;
    out.target_gear = s.gear;
  } else if (s.range == Selector::R) {
    out.gear = out.target_gear = -1;
  } else {
    out.gear = out.target_gear = 0;
  }
  out.shifting = s.shifting;
  out.shift_progress = progress;
  out.overall_ratio = G;
  out.output_speed_radps = w_case;
  out.vehicle_speed_mps = v;
}

}  // namespace drivesim::vehicle
