#include "drivesim/vehicle/wheel.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "mf_kernel.hpp"

namespace drivesim::vehicle {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kMaxDt = 0.1;           // [s]
constexpr double kStiffnessFloor = 1.0;  // Kx, Ky floor against division by zero [N]
constexpr double kMaxRelaxation = 5.0;   // [m]
// Stick/slip state: a wheel slowing down under its Coulomb friction whose spin falls below
// kStickSpeed (3 µm/s at the rim) is at rest, and a wheel at rest breaks away only above the
// static capacity, capacity·(1 + kStaticMargin) + kStaticMarginAbs. Without the margin a wheel
// whose tyre winds up to exactly balance the excess torque approaches rest asymptotically and
// flickers between stick and slip at 1e-5 rad/s.
constexpr double kStickSpeed = 1e-5;       // [rad/s]
constexpr double kStaticMargin = 0.01;     // [-]
constexpr double kStaticMarginAbs = 0.01;  // [N·m]

// True if all arguments are finite: 0·x is 0 for a finite x and NaN for ±inf and NaN, so the
// sum is finite exactly when every x is (one test instead of one per value).
template <class... T>
inline bool all_finite(T... v) noexcept {
  return std::isfinite(((0.0 * v) + ...));
}

// A rejected step: the state is unchanged, the forces are zero.
inline WheelStatus rejected(WheelStatus why, const WheelState& s, WheelOutput& out) noexcept {
  out = WheelOutput{};
  out.omega_radps = s.omega_radps;
  out.stuck = s.stuck;
  return why;
}

double smoothstep(double lo, double hi, double v) noexcept {
  if (v <= lo) return 0.0;
  if (v >= hi) return 1.0;
  const double t = (v - lo) / (hi - lo);
  return t * t * (3.0 - 2.0 * t);
}

// Below the low limit speed the deflection may reach a fraction of the peak slip (the tread
// then slides: it cannot store more), above the high one kappa, tan(alpha) = 1 (beyond that the
// MF is flat); in between a smoothstep blend.
double sliding_limit(double peak, double fraction, double blend) noexcept {
  const double lo = std::isfinite(peak) ? std::clamp(fraction * peak, 1e-3, 1.0) : 1.0;
  return lo + (1.0 - lo) * blend;
}

// A lower bound of the MF peak abscissa: phi(y) = (1 − E)·y + E·atan(y) <= max(1, 1 − E)·y for
// E <= 1, so the y solving phi(y) = tan(pi/(2C)) is at least tan(pi/(2C))/max(1, 1 − E).
double peak_slip_lower_bound(double c, double b, double e) noexcept {
  if (!(c > 1.0) || !(b > 0.0)) return std::numeric_limits<double>::infinity();
  return std::tan(0.5 * kPi / c) / (std::max(1.0, 1.0 - e) * b);
}

}  // namespace

namespace {

// The step, compiled twice below (AVX2 and baseline x86-64).
[[gnu::always_inline]] inline WheelStatus step_body(const WheelParams& wp,
                                                    const MagicFormulaParams& tp, WheelState& s,
                                                    const WheelInput& in, double dt_s,
                                                    WheelOutput& out) noexcept {
  if (!(dt_s > 0.0 && dt_s <= kMaxDt) || !(wp.spin_inertia_kgm2 > 0.0) ||
      !all_finite(in.fz_n, in.vx_mps, in.vy_mps, in.drive_torque_nm, in.brake_torque_capacity_nm,
                  in.mu, s.omega_radps, s.deflection_x_m, s.deflection_y_m)) {
    return rejected(WheelStatus::kInvalidInput, s, out);
  }
  const double dt = dt_s;
  const double vx = in.vx_mps;
  const double vy = in.vy_mps;
  const double abs_vx = std::abs(vx);
  // Contact-point speed over the road [m/s]; the inputs are finite and physical, so hypot's
  // overflow guard is not needed.
  const double speed = std::sqrt(vx * vx + vy * vy);
  const double inertia = wp.spin_inertia_kgm2;
  const auto& tr = tp.tr;

  // Load-dependent tyre quantities, once per step.
  const MfCoefficients c = detail::coefficients(tp, in.fz_n, in.mu);
  const double rl = detail::loaded_radius(tp, c.fz_n);
  const double kx = std::max(c.kx_n, kStiffnessFloor);
  const double ky = std::max(c.ky_n_per_rad, kStiffnessFloor);
  const double sig_x = std::clamp(kx / tr.longitudinal_stiffness_n_per_m,
                                  tr.min_relaxation_length_m, kMaxRelaxation);
  const double sig_y =
      std::clamp(ky / tr.lateral_stiffness_n_per_m, tr.min_relaxation_length_m, kMaxRelaxation);

  // Low-speed damping, as extra slip per unit slip velocity [s/m]; cosine fade to 0.
  // (libmvec's cosine, within 4 ulp of std::cos on [0, pi]: tire_test.cpp; cheaper than libm's.)
  const double w = speed < tr.damping_fade_speed_mps
                       ? 0.5 * (1.0 + detail::cos_pair(detail::Double2{
                                          kPi * speed / tr.damping_fade_speed_mps, 0.0})[0])
                       : 0.0;
  const double dkx = w * tr.low_speed_damping_x_n_s_per_m / kx;
  const double dky = w * tr.low_speed_damping_y_n_s_per_m / ky;

  // Forces and the longitudinal slope at the start of the step. The kernel's first packed
  // arctangent does not need kappa (which needs Re): Re's atan takes its other lane.
  const double omega0 = s.omega_radps;
  const double u0 = s.deflection_x_m;
  const double v0 = s.deflection_y_m;
  const double tan_a0 = v0 / sig_y - dky * vy;
  const detail::StartOfStep pre =
      detail::mf_start_pre(c, tan_a0, detail::effective_radius_atan_arg(tp, c.fz_n));
  const double re = detail::effective_radius_from_atan(tp, c.fz_n, pre.pre[0]);
  const double vsx0 = vx - omega0 * re;
  double slope = 0.0;  // dFx/dkappa'' [N]
  const double f0_fx = detail::mf_start_fx(tp, c, pre, u0 / sig_x - dkx * vsx0, tan_a0, slope);
  slope = std::max(slope, 0.0);  // a falling (post-peak) slope stays explicit

  // Linearly implicit Euler on y = (omega, u):  (I - dt·J)·dy = dt·f(y0).
  //   f_w = (T_drive - Rl·Fx - T_c)/I,  f_u = -(Vx - omega·Re) - |Vx|·u/sigma_x,
  //   dFx/du = slope/sigma_x, dFx/domega = slope·dkx·Re.
  const double fx_du = slope / sig_x;     // [N/m]
  const double fx_dw = slope * dkx * re;  // [N·s/rad]
  const double f_w = (in.drive_torque_nm - rl * f0_fx) / inertia;
  const double f_u = -vsx0 - abs_vx * u0 / sig_x;
  const double a00 = 1.0 + dt * rl * fx_dw / inertia;
  const double a01 = dt * rl * fx_du / inertia;
  const double a10 = -dt * re;
  const double a11 = 1.0 + dt * abs_vx / sig_x;
  const double det = a00 * a11 - a01 * a10;  // > 0: a00, a11 >= 1 and a01·a10 <= 0
  const double m00 = a11 / det, m01 = -a01 / det, m10 = -a10 / det, m11 = a00 / det;
  const double omega_free = omega0 + dt * (m00 * f_w + m01 * f_u);
  const double u_free = u0 + dt * (m10 * f_w + m11 * f_u);

  // Brake + rolling resistance: one Coulomb torque T_c (> 0 opposes forward spin), implicit.
  // omega1 = omega_free - k·T_c; the torque that stops the wheel within the step is
  // t_stop = omega_free/k: if the capacity covers it the wheel sticks at exactly 0. A wheel
  // at rest (or slowing to below kStickSpeed) holds up to the static capacity.
  const double rr = detail::rolling_resistance_moment(tp, c.fz_n, vx);
  const double capacity = std::max(in.brake_torque_capacity_nm, 0.0) + rr;
  const double k = dt * m00 / inertia;  // d(omega1)/d(T_c) magnitude [rad/s per N·m]
  const double t_stop = omega_free / k;
  double t_c = std::copysign(capacity, t_stop);
  double omega1 = omega_free - k * t_c;
  bool stuck = false;
  const bool near_rest = s.stuck || (std::abs(omega1) < kStickSpeed &&
                                     std::abs(omega1) < std::abs(omega0) && omega1 * omega0 > 0.0);
  const double hold =
      near_rest && capacity > 0.0 ? capacity * (1.0 + kStaticMargin) + kStaticMarginAbs : capacity;
  if (std::abs(t_stop) <= hold) {
    t_c = t_stop;
    omega1 = 0.0;
    stuck = true;
  }
  double u1 = u_free - dt * m10 * t_c / inertia;

  // Lateral deflection, decay implicit.
  double v1 = (v0 - dt * vy) / (1.0 + dt * abs_vx / sig_y);

  // Sliding limit on the deflection (ellipse in u, v).
  const double blend =
      smoothstep(tr.sliding_limit_low_speed_mps, tr.sliding_limit_high_speed_mps, speed);
  // The exact peak slips (Newton) are only needed near the limit: the limit grows with the
  // peak, so a point inside the ellipse of the closed-form lower bounds is inside the real one.
  const double frac = tr.sliding_limit_peak_fraction;
  auto ellipse = [&](double peak_x, double peak_y) {
    const double ul = sig_x * sliding_limit(peak_x, frac, blend);
    const double vl = sig_y * sliding_limit(peak_y, frac, blend);
    return (u1 / ul) * (u1 / ul) + (v1 / vl) * (v1 / vl);
  };
  // Cheapest first: the limits at their floor (peak 0, no tan) decide at speed, where the limit
  // is kappa = tan(alpha) = 1 whatever the peak.
  if (ellipse(0.0, 0.0) > 1.0 && ellipse(peak_slip_lower_bound(c.cx, c.bx, c.ex),
                                         peak_slip_lower_bound(c.cy, c.by, c.ey)) > 1.0) {
    const double n = ellipse(peak_slip_ratio(c), peak_tan_slip_angle(c));
    if (n > 1.0) {
      const double scale = 1.0 / std::sqrt(n);
      u1 *= scale;
      v1 *= scale;
    }
  }

  // Forces at the new state.
  const double kappa1 = u1 / sig_x;
  const double tan_a1 = v1 / sig_y;
  double alpha1 = 0.0;  // [rad]
  const TireForces f1 =
      detail::mf_forces(tp, c, kappa1 - dkx * (vx - omega1 * re), tan_a1 - dky * vy, nullptr,
                        tan_a1, &alpha1);  // alpha1 = atan(tan_a1) from the kernel

  if (!all_finite(omega1, u1, v1, f1.fx_n, f1.fy_n, f1.mz_nm)) {
    return rejected(WheelStatus::kNonFinite, s, out);
  }
  s.omega_radps = omega1;
  s.deflection_x_m = u1;
  s.deflection_y_m = v1;
  s.stuck = stuck;

  const double rr_share = capacity > 0.0 ? rr / capacity : 0.0;
  out = WheelOutput{.fx_n = f1.fx_n,
                    .fy_n = f1.fy_n,
                    .mz_nm = f1.mz_nm,
                    .my_nm = -t_c * rr_share,
                    .friction_torque_nm = -t_c,
                    .kappa = kappa1,
                    .alpha_rad = alpha1,
                    .omega_radps = omega1,
                    .loaded_radius_m = rl,
                    .effective_radius_m = re,
                    .relaxation_length_x_m = sig_x,
                    .relaxation_length_y_m = sig_y,
                    .stuck = stuck};
  return WheelStatus::kOk;
}

// The AVX2 variant, with everything it calls inlined (flatten): the Magic Formula's 4-lane
// libmvec calls (atan_pair.hpp) then need no wrapper call, and the rest gets AVX's 3-operand
// forms (callgrind: ~10 % fewer instructions a wheel step). No FMA, and the same libmvec
// functions as the baseline variant calls when rt::kUseAvx2 is set: the same bits
// (wheel_test.cpp, AvxAndBaselineVariants…).
__attribute__((target("avx2"), flatten)) WheelStatus step_avx2(const WheelParams& wp,
                                                               const MagicFormulaParams& tp,
                                                               WheelState& s, const WheelInput& in,
                                                               double dt_s,
                                                               WheelOutput& out) noexcept {
  return step_body(wp, tp, s, in, dt_s, out);
}
WheelStatus step_baseline(const WheelParams& wp, const MagicFormulaParams& tp, WheelState& s,
                          const WheelInput& in, double dt_s, WheelOutput& out) noexcept {
  return step_body(wp, tp, s, in, dt_s, out);
}

}  // namespace

WheelStatus step_wheel(const WheelParams& wp, const MagicFormulaParams& tp, WheelState& s,
                       const WheelInput& in, double dt_s, WheelOutput& out) noexcept {
  return rt::kUseAvx2 ? step_avx2(wp, tp, s, in, dt_s, out)
                      : step_baseline(wp, tp, s, in, dt_s, out);
}

namespace detail {
WheelStatus step_wheel_variant(const WheelParams& wp, const MagicFormulaParams& tp, WheelState& s,
                               const WheelInput& in, double dt_s, WheelOutput& out,
                               bool avx2) noexcept {
  return avx2 && rt::kUseAvx2 ? step_avx2(wp, tp, s, in, dt_s, out)
                              : step_baseline(wp, tp, s, in, dt_s, out);
}
}  // namespace detail

}  // namespace drivesim::vehicle
