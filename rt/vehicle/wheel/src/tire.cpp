#include "drivesim/vehicle/tire.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "mf_kernel.hpp"

namespace drivesim::vehicle {

namespace {

using detail::kPi;
using detail::kTinyForce;
using detail::sq;

// The x > 0 at which |y| peaks: C·atan(phi(B·x)) = pi/2. phi is monotone for E <= 1, concave
// for E > 0 and convex for E < 0, so Newton from the E = 0 solution converges monotonically.
double peak_x(double c, double b, double e) noexcept {
  if (!(c > 1.0) || !(b > 0.0)) return std::numeric_limits<double>::infinity();
  const double target = std::tan(0.5 * kPi / c);  // phi at the peak
  if (e >= 1.0 && target >= 0.5 * kPi) return std::numeric_limits<double>::infinity();
  double y = target;  // y = B·x
  for (int i = 0; i < 30; ++i) {
    const double at = std::atan(y);
    const double g = y - e * (y - at) - target;
    const double dg = 1.0 - e * (1.0 - 1.0 / (1.0 + y * y));
    if (!(dg > 0.0)) break;
    const double step = g / dg;
    y -= step;
    if (std::abs(step) <= 1e-13 * std::max(1.0, std::abs(y))) break;
  }
  return y / b;
}

using detail::clamped_load;
using detail::load_change;
using detail::peak_factor;

}  // namespace

MfCoefficients mf_coefficients(const MagicFormulaParams& p, double fz_n, double mu) noexcept {
  return detail::coefficients(p, fz_n, mu);
}

TireForces magic_formula(const MagicFormulaParams& p, const MfCoefficients& c, double kappa,
                         double tan_alpha, double* slope_fx_n) noexcept {
  return detail::mf_forces(p, c, kappa, tan_alpha, slope_fx_n);
}

TireForces magic_formula(const MagicFormulaParams& p, double fz_n, double kappa, double alpha_rad,
                         double mu) noexcept {
  const MfCoefficients c = mf_coefficients(p, fz_n, mu);
  return magic_formula(p, c, kappa, std::tan(alpha_rad));
}

double slip_stiffness_n(const MagicFormulaParams& p, double fz_n) noexcept {
  return mf_coefficients(p, fz_n, 1.0).kx_n;
}

double cornering_stiffness_n_per_rad(const MagicFormulaParams& p, double fz_n) noexcept {
  return mf_coefficients(p, fz_n, 1.0).ky_n_per_rad;
}

double peak_longitudinal_force_n(const MagicFormulaParams& p, double fz_n, double mu) noexcept {
  const double fz = clamped_load(p, fz_n);
  return peak_factor(p.lon.pdx1, p.lon.pdx2, load_change(p, fz), std::max(mu, 0.0), fz);
}

double peak_lateral_force_n(const MagicFormulaParams& p, double fz_n, double mu) noexcept {
  const double fz = clamped_load(p, fz_n);
  return peak_factor(p.lat.pdy1, p.lat.pdy2, load_change(p, fz), std::max(mu, 0.0), fz);
}

double peak_slip_ratio(const MfCoefficients& c) noexcept { return peak_x(c.cx, c.bx, c.ex); }

double peak_tan_slip_angle(const MfCoefficients& c) noexcept { return peak_x(c.cy, c.by, c.ey); }

double peak_slip_ratio(const MagicFormulaParams& p, double fz_n, double mu) noexcept {
  return peak_slip_ratio(mf_coefficients(p, fz_n, mu));
}

double peak_tan_slip_angle(const MagicFormulaParams& p, double fz_n, double mu) noexcept {
  return peak_tan_slip_angle(mf_coefficients(p, fz_n, mu));
}

double loaded_radius_m(const MagicFormulaParams& p, double fz_n) noexcept {
  return detail::loaded_radius(p, clamped_load(p, fz_n));
}

double effective_rolling_radius_m(const MagicFormulaParams& p, double fz_n) noexcept {
  const double fz = clamped_load(p, fz_n);
  return detail::effective_radius_from_atan(p, fz,
                                            std::atan(detail::effective_radius_atan_arg(p, fz)));
}

double rolling_resistance_moment_nm(const MagicFormulaParams& p, double fz_n,
                                    double vx_mps) noexcept {
  return detail::rolling_resistance_moment(p, clamped_load(p, fz_n), vx_mps);
}

}  // namespace drivesim::vehicle
