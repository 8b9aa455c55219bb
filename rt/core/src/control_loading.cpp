#include "drivesim/core/control_loading.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "drivesim/config/reader.hpp"

namespace drivesim::core {

namespace {

// A late step (overruns) moves the command at most this much time's worth [s]: a descheduled
// loop never makes a jump.
constexpr double kMaxStepS = 0.1;

// Exactly `to` when within reach (from + (to − from) can round past it, and past a limit).
double move_towards(double from, double to, double max_delta) noexcept {
  const double d = to - from;
  if (std::abs(d) <= max_delta) return to;
  return d > 0.0 ? from + max_delta : from - max_delta;
}

}  // namespace

ControlLoadingModel make_control_loading_model(const config::ControlLoadingSpec& spec) {
  if (const auto v = config::check_control_loading(spec)) {
    std::string key = "control_loading." + v->key;
    if (v->index) key += "[" + std::to_string(*v->index) + "]";
    throw config::ConfigError("key '" + key + "': " + v->rule);
  }
  ControlLoadingModel m;
  m.n = spec.speed_mps.size();
  std::copy(spec.speed_mps.begin(), spec.speed_mps.end(), m.speed_mps.begin());
  std::copy(spec.friction_nm.begin(), spec.friction_nm.end(), m.friction_nm.begin());
  std::copy(spec.damping_nms_per_rad.begin(), spec.damping_nms_per_rad.end(),
            m.damping_nms_per_rad.begin());
  std::copy(spec.centring_nm_per_rad.begin(), spec.centring_nm_per_rad.end(),
            m.centring_nm_per_rad.begin());
  m.friction_smoothing_radps = spec.friction_smoothing_radps;
  m.tyre_torque_gain = spec.tyre_torque_gain;
  m.max_torque_nm = spec.max_torque_nm;
  m.slew_nm_per_s = spec.slew_nm_per_s;
  m.fault_ramp_nm_per_s = spec.fault_ramp_nm_per_s;
  return m;
}

ControlLoadingModel default_control_loading_model() {
  return make_control_loading_model(config::ControlLoadingSpec{});
}

double interpolate(const double* x, const double* y, std::size_t n, double v) noexcept {
  if (n == 0) return 0.0;
  if (!(v > x[0])) return y[0];  // below the first breakpoint, or NaN
  if (v >= x[n - 1]) return y[n - 1];
  std::size_t i = 1;
  while (v > x[i]) ++i;  // x[i-1] < v ≤ x[i]; at most 15 comparisons
  const double f = (v - x[i - 1]) / (x[i] - x[i - 1]);
  return y[i - 1] + f * (y[i] - y[i - 1]);
}

double step(const ControlLoadingModel& m, ControlLoadingState& s, const ControlLoadingInput& in,
            double dt_s) noexcept {
  ControlLoadingOutput o;
  const bool finite_in = std::isfinite(in.rack_torque_nm) &&
                         std::isfinite(in.steering_wheel_angle_rad) &&
                         std::isfinite(in.steering_wheel_rate_radps) &&
                         std::isfinite(in.speed_mps) && std::isfinite(dt_s);
  if (!finite_in) {
    ++s.nonfinite_inputs;
    o.fault = true;
    // The time step may be the bad input: ramp at the nominal 1 ms then (the slowest sensible).
    const double dt = std::isfinite(dt_s) && dt_s > 0.0 ? std::min(dt_s, kMaxStepS) : 1e-3;
    s.torque_nm = move_towards(s.torque_nm, 0.0, m.fault_ramp_nm_per_s * dt);
    o.torque_nm = s.torque_nm;
    s.last = o;
    return s.torque_nm;
  }
  const double v = std::abs(in.speed_mps);
  const double w = in.steering_wheel_rate_radps;
  const double fric = interpolate(m.speed_mps.data(), m.friction_nm.data(), m.n, v);
  const double damp = interpolate(m.speed_mps.data(), m.damping_nms_per_rad.data(), m.n, v);
  const double cent = interpolate(m.speed_mps.data(), m.centring_nm_per_rad.data(), m.n, v);
  o.rack_nm = m.tyre_torque_gain * in.rack_torque_nm;
  o.friction_nm = -fric * std::tanh(w / m.friction_smoothing_radps);
  o.damping_nm = -damp * w;
  o.centring_nm = -cent * in.steering_wheel_angle_rad;
  const double feel = o.rack_nm + o.friction_nm + o.damping_nm + o.centring_nm;
  o.target_nm = std::clamp(feel, -m.max_torque_nm, m.max_torque_nm);
  o.torque_limited = o.target_nm != feel;
  if (dt_s > 0.0) {
    const double max_delta = m.slew_nm_per_s * std::min(dt_s, kMaxStepS);
    const double next = move_towards(s.torque_nm, o.target_nm, max_delta);
    o.slew_limited = next != o.target_nm;
    s.torque_nm = next;
  }
  // The command starts at 0 and only ever moves towards a target inside ±max (or towards 0), so
  // it stays inside ±max without a second clamp that could make a step.
  o.torque_nm = s.torque_nm;
  if (o.torque_limited) ++s.torque_limited;
  if (o.slew_limited) ++s.slew_limited;
  s.last = o;
  return s.torque_nm;
}

}  // namespace drivesim::core
