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

// Load clamped to [0, max_load_n] and dfz = (Fz - Fz0)/Fz0.
inline double clamped_load(const MagicFormulaParams& p, double fz_n) noexcept {
  return std::clamp(fz_n, 0.0, p.dim.max_load_n);
}
inline double load_change(const MagicFormulaParams& p, double fz) noexcept {
  return (fz - p.dim.nominal_load_n) / p.dim.nominal_load_n;
}
// Peak factor D = max(P1 + P2·dfz, 0)·mu·Fz, one definition for mf_coefficients() and the peak
// force helpers (which the vehicle models call per corner and tick: they need D, not the rest).
inline double peak_factor(double p1, double p2, double dfz, double mu, double fz) noexcept {
  return std::max(p1 + p2 * dfz, 0.0) * mu * fz;
}

}  // namespace

MfCoefficients mf_coefficients(const MagicFormulaParams& p, double fz_n, double mu) noexcept {
  MfCoefficients c;
  const double fz = clamped_load(p, fz_n);
  const double m = std::max(mu, 0.0);
  const double fz0 = p.dim.nominal_load_n;
  const double dfz = load_change(p, fz);
  c.fz_n = fz;
  c.dfz = dfz;

  // Pure longitudinal slip.
  c.cx = p.lon.pcx1;
  c.dx_n = peak_factor(p.lon.pdx1, p.lon.pdx2, dfz, m, fz);
  c.ex = std::min(p.lon.pex1 + p.lon.pex2 * dfz + p.lon.pex3 * dfz * dfz, 1.0);
  c.kx_n = std::max(fz * (p.lon.pkx1 + p.lon.pkx2 * dfz) * std::exp(p.lon.pkx3 * dfz), 0.0);
  c.bx = (c.dx_n > kTinyForce && c.cx > 0.0) ? c.kx_n / (c.cx * c.dx_n) : 0.0;

  // Pure lateral slip (no camber).
  c.cy = p.lat.pcy1;
  c.dy_n = peak_factor(p.lat.pdy1, p.lat.pdy2, dfz, m, fz);
  c.ey = std::min(p.lat.pey1 + p.lat.pey2 * dfz, 1.0);
  // sin(2·atan(z)) = 2z/(1 + z²): the same value to rounding (<= 3 ulp) without atan and sin.
  const double z = fz / (p.lat.pky2 * fz0);
  c.ky_n_per_rad = std::max(p.lat.pky1 * fz0 * (2.0 * z / (1.0 + z * z)), 0.0);
  c.by = (c.dy_n > kTinyForce && c.cy > 0.0) ? c.ky_n_per_rad / (c.cy * c.dy_n) : 0.0;

  // Combined slip.
  c.exa = std::min(p.comb.rex1 + p.comb.rex2 * dfz, 1.0);
  c.eyk = std::min(p.comb.rey1 + p.comb.rey2 * dfz, 1.0);

  // Pneumatic trail; its slope scales with 1/mu as in MF 5.2 (Bt·LKY/LMUY), so the trail
  // collapses at a smaller slip angle on a slippery road, where Fy also peaks earlier.
  c.bt = m > 0.0 ? std::max(p.align.qbz1 + p.align.qbz2 * dfz + p.align.qbz3 * dfz * dfz, 0.0) / m
                 : 0.0;
  c.ct = p.align.qcz1;
  c.dt_m =
      std::max(fz * (p.dim.unloaded_radius_m / fz0) * (p.align.qdz1 + p.align.qdz2 * dfz), 0.0);
  c.et = std::min(p.align.qez1 + p.align.qez2 * dfz + p.align.qez3 * dfz * dfz, 1.0);
  return c;
}

TireForces magic_formula(const MagicFormulaParams& p, const MfCoefficients& c, double kappa,
                         double tan_alpha, double* slope_fx_n) noexcept {
  return detail::mf_forces<true>(p, c, kappa, tan_alpha, slope_fx_n);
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
  const double fz = std::clamp(fz_n, 0.0, p.dim.max_load_n);
  return std::max(p.dim.unloaded_radius_m - fz / p.dim.vertical_stiffness_n_per_m,
                  0.5 * p.dim.unloaded_radius_m);
}

double effective_rolling_radius_m(const MagicFormulaParams& p, double fz_n) noexcept {
  const double fz = std::clamp(fz_n, 0.0, p.dim.max_load_n);
  const double fz0 = p.dim.nominal_load_n;
  const double rho = fz / fz0;  // vertical deflection over the deflection at Fz0 [-]
  const double re = p.dim.unloaded_radius_m -
                    (fz0 / p.dim.vertical_stiffness_n_per_m) *
                        (p.dim.dreff * std::atan(p.dim.breff * rho) + p.dim.freff * rho);
  return std::max(re, 0.5 * p.dim.unloaded_radius_m);
}

double rolling_resistance_moment_nm(const MagicFormulaParams& p, double fz_n,
                                    double vx_mps) noexcept {
  const double fz = std::clamp(fz_n, 0.0, p.dim.max_load_n);
  const double v = std::abs(vx_mps) / p.roll.reference_speed_mps;
  return fz * p.dim.unloaded_radius_m * (p.roll.qsy1 + p.roll.qsy3 * v + p.roll.qsy4 * sq(sq(v)));
}

}  // namespace drivesim::vehicle
