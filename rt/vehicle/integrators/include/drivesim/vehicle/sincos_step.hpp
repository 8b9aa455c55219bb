#pragma once
// sin and cos of an angle that moved a little from one whose sin and cos are known: the chassis
// models' attitude at an integrator stage (the tick-start angles plus a stage increment of a
// fraction of a milliradian) without three libm sincos calls per stage. Header only, rt-safe.
//
// An approximation (docs/vehicle/integrators.md): for |a1 − a0| <= kSincosStepMaxRad the
// increment's sin and cos come from their Taylor series (to d^5 and d^6: truncation below
// 2e-18 there) and the angle-sum formulas; beyond it, sincos(a1) itself. A stage of a 1 ms step
// moves an angle by rate·dt/2 or rate·dt: 0.01 rad is 10 rad/s. Error against std::sin/std::cos
// (a1) at most 4.5e-16 (a few ulp of 1) over every a0 and increment (rt_vehicle_integrators_test,
// SincosStep…).

#include <cmath>

namespace drivesim::vehicle {

struct SinCos {
  double s = 0.0, c = 1.0;
};

inline constexpr double kSincosStepMaxRad = 0.01;  // largest increment taken by the series

inline SinCos sincos_of(double a) noexcept {
  SinCos r;
  ::sincos(a, &r.s, &r.c);
  return r;
}

// sin and cos of a1, given r0 = sin and cos of a0.
inline SinCos sincos_step(double a0, const SinCos& r0, double a1) noexcept {
  const double d = a1 - a0;  // exact when a0 and a1 are close (Sterbenz)
  if (!(std::abs(d) <= kSincosStepMaxRad)) return sincos_of(a1);  // also NaN
  const double d2 = d * d;
  const double sd = d - d * d2 * (1.0 / 6.0 - d2 * (1.0 / 120.0));
  const double cd = 1.0 - d2 * (0.5 - d2 * (1.0 / 24.0 - d2 * (1.0 / 720.0)));
  return {r0.s * cd + r0.c * sd, r0.c * cd - r0.s * sd};
}

}  // namespace drivesim::vehicle
