#pragma once
// The combined-slip Magic Formula evaluation shared by magic_formula() (tire.cpp) and the wheel
// step (wheel.cpp), inline so that step_wheel() gets it without a call and can ask for only the
// parts it needs. Internal to drivesim_wheel; the equations are those of tire.hpp.

#include <algorithm>
#include <cmath>

#include "drivesim/vehicle/atan_pair.hpp"
#include "drivesim/vehicle/tire.hpp"

namespace drivesim::vehicle::detail {

inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double kTinyForce = 1e-9;  // [N] below this a peak factor D counts as zero

inline double sq(double x) noexcept { return x * x; }

// One MF curve is y = D·sin(C·atan(phi)), phi = B·x − E·(B·x − atan(B·x)); the combined-slip
// weightings are cos(C·atan(phi)) of the same form. The kernel evaluates the arctangents of two
// curves at once (atan_pair, libmvec: within 4 ulp of std::atan) and shares them between each force, its
// slope and the weightings; the sines of the two forces and the two weighting cosines likewise
// go in pairs. The slope's and the trail's cosines stay libm (their arguments reach 3pi/2).
inline Double2 mf_phi(Double2 bx, Double2 e) noexcept { return bx - e * (bx - atan_pair(bx)); }

// dy/dx = D·cos(C·theta)·C/(1 + phi²)·dphi/dx, dphi/dx = B·(1 − E·(1 − 1/(1 + (B·x)²))).
inline double mf_slope(double d, double c, double b, double e, double bx, double phi,
                       double theta) noexcept {
  const double dphi = b * (1.0 - e * (1.0 - 1.0 / (1.0 + bx * bx)));
  return d * std::cos(c * theta) * c / (1.0 + phi * phi) * dphi;
}

// MF combined-slip weightings cos(C·theta) of both lanes, clipped to [0, 1]: with C > 1 the raw
// cosine would turn negative at extreme slip and reverse the force.
inline Double2 mf_weights(Double2 c, Double2 theta) noexcept {
  const Double2 a = c * theta;
  const Double2 arg = {std::min(std::abs(a[0]), 0.5 * kPi), std::min(std::abs(a[1]), 0.5 * kPi)};
  return cos_pair_first_quadrant(arg);
}

// Combined-slip Fx, Fy and (if kWithMoment) Mz; slope_fx_n (if not null) receives dFx/dkappa,
// and with the moment spare_atan (if not null) atan(spare_atan_arg), from a lane otherwise unused.
// The wheel step's start-of-step evaluation needs only Fx and its slope: without the moment it
// skips the pneumatic trail (two arctangents and a cosine). The Fy it returns then is the
// combined side force all the same (it sets the friction-ellipse scaling of Fx).
template <bool kWithMoment>
inline TireForces mf_forces(const MagicFormulaParams& p, const MfCoefficients& c, double kappa,
                            double tan_alpha, double* slope_fx_n, double spare_atan_arg = 0.0,
                            double* spare_atan = nullptr) noexcept {
  TireForces f;
  if (slope_fx_n) *slope_fx_n = 0.0;
  if (!(c.dx_n > kTinyForce) || !(c.dy_n > kTinyForce)) {  // no load or no friction
    if (spare_atan) *spare_atan = std::atan(spare_atan_arg);
    return f;
  }

  // Combined-slip weighting slopes, MF 5.2 (no shifts: Gxa(alpha = 0) = Gyk(kappa = 0) = 1);
  // cos(atan(z)) = 1/sqrt(1 + z²).
  const double bxa = p.comb.rbx1 / std::sqrt(1.0 + sq(p.comb.rbx2 * kappa));
  const double byk = p.comb.rby1 / std::sqrt(1.0 + sq(p.comb.rby2 * tan_alpha));

  // Lanes: {pure longitudinal, pure lateral} and {weighting of Fx, weighting of Fy}.
  const Double2 b_pure = {c.bx * kappa, c.by * tan_alpha};
  const Double2 b_comb = {bxa * tan_alpha, byk * kappa};
  const Double2 phi_pure = mf_phi(b_pure, Double2{c.ex, c.ey});
  const Double2 phi_comb = mf_phi(b_comb, Double2{c.exa, c.eyk});
  const Double2 th_pure = atan_pair(phi_pure);
  const Double2 th_comb = atan_pair(phi_comb);

  // sin_pair/cos_pair_first_quadrant: within 4 ulp of std::sin/std::cos (atan_pair.hpp).
  const Double2 sin_pure = sin_pair(Double2{c.cx, c.cy} * th_pure);
  const Double2 g = mf_weights(Double2{p.comb.rcx1, p.comb.rcy1}, th_comb);
  const double fx0 = c.dx_n * sin_pure[0];
  const double fy0 = c.dy_n * sin_pure[1];
  const double gxa = g[0];
  const double gyk = g[1];
  double fx = gxa * fx0;
  double fy = gyk * fy0;

  // Keep the resultant inside the friction ellipse of the pure-slip peaks.
  const double n = sq(fx / c.dx_n) + sq(fy / c.dy_n);
  double scale = 1.0;
  if (n > 1.0) {
    scale = 1.0 / std::sqrt(n);
    fx *= scale;
    fy *= scale;
  }
  f.fx_n = fx;
  f.fy_n = fy;

  if constexpr (kWithMoment) {
    // Aligning moment from the pneumatic trail at the combined-slip equivalent slip angle.
    const double kxky = c.ky_n_per_rad > kTinyForce ? c.kx_n / c.ky_n_per_rad : 0.0;
    double tan_eq = std::sqrt(sq(tan_alpha) + sq(kxky * kappa));
    if (tan_alpha < 0.0) tan_eq = -tan_eq;
    if (tan_alpha == 0.0) tan_eq = 0.0;
    const double cos_alpha = 1.0 / std::sqrt(1.0 + sq(tan_alpha));
    // The trail's atan(B·x) has a spare lane: it takes the caller's spare_atan_arg.
    const Double2 inner = atan_pair(Double2{c.bt * tan_eq, spare_atan_arg});
    const double bt_x = c.bt * tan_eq;
    const double th_t = atan_pair(Double2{bt_x - c.et * (bt_x - inner[0]), 0.0})[0];
    if (spare_atan) *spare_atan = inner[1];
    const double trail = c.dt_m * std::cos(c.ct * th_t) * cos_alpha;  // [m]
    f.mz_nm = -trail * fy;
  }
  if (slope_fx_n) {
    *slope_fx_n =
        mf_slope(c.dx_n, c.cx, c.bx, c.ex, b_pure[0], phi_pure[0], th_pure[0]) * gxa * scale;
  }
  return f;
}

}  // namespace drivesim::vehicle::detail
