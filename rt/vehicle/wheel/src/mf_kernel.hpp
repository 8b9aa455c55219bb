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

// mf_coefficients() (tire.hpp), inline here so that step_wheel() gets it without a call and
// without storing the fields it does not read.
inline MfCoefficients coefficients(const MagicFormulaParams& p, double fz_n, double mu) noexcept {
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

// Effective rolling radius (MF 5.2) in two halves around its arctangent, so that the wheel step
// can take atan(BREFF·Fz/Fz0) from a spare lane of a packed call; fz is clamped_load()'s.
inline double effective_radius_atan_arg(const MagicFormulaParams& p, double fz) noexcept {
  return p.dim.breff * (fz / p.dim.nominal_load_n);
}
inline double effective_radius_from_atan(const MagicFormulaParams& p, double fz,
                                         double atan_arg) noexcept {
  const double fz0 = p.dim.nominal_load_n;
  const double rho = fz / fz0;  // vertical deflection over the deflection at Fz0 [-]
  const double re = p.dim.unloaded_radius_m - (fz0 / p.dim.vertical_stiffness_n_per_m) *
                                                  (p.dim.dreff * atan_arg + p.dim.freff * rho);
  return std::max(re, 0.5 * p.dim.unloaded_radius_m);
}

inline double loaded_radius(const MagicFormulaParams& p, double fz) noexcept {
  return std::max(p.dim.unloaded_radius_m - fz / p.dim.vertical_stiffness_n_per_m,
                  0.5 * p.dim.unloaded_radius_m);
}

inline double rolling_resistance_moment(const MagicFormulaParams& p, double fz,
                                        double vx_mps) noexcept {
  const double v = std::abs(vx_mps) / p.roll.reference_speed_mps;
  return fz * p.dim.unloaded_radius_m * (p.roll.qsy1 + p.roll.qsy3 * v + p.roll.qsy4 * sq(sq(v)));
}

// One MF curve is y = D·sin(C·atan(phi)), phi = B·x − E·(B·x − atan(B·x)); the combined-slip
// weightings are cos(C·atan(phi)) of the same form. The kernel evaluates the arctangents of two
// curves at once (atan_pair, libmvec: within 4 ulp of std::atan) and shares them between each
// force, its slope and the weightings; the sines of the two forces and the two weighting cosines
// likewise go in pairs; the slope's and the trail's cosines (arguments up to 3pi/2) use libmvec
// too.

// dy/dx = D·cos(C·theta)·C/(1 + phi²)·dphi/dx, dphi/dx = B·(1 − E·(1 − 1/(1 + (B·x)²))).
inline double mf_slope(double d, double c, double b, double e, double bx, double phi,
                       double theta) noexcept {
  const double dphi = b * (1.0 - e * (1.0 - 1.0 / (1.0 + bx * bx)));
  return d * std::cos(c * theta) * c / (1.0 + phi * phi) * dphi;
}

// MF combined-slip weightings cos(C·theta) of both lanes, clipped to [0, 1]: with C > 1 the raw
// cosine would turn negative at extreme slip and reverse the force. These are their arguments.
inline Double2 mf_weight_args(Double2 c, Double2 theta) noexcept {
  const Double2 a = c * theta;
  return Double2{std::min(std::abs(a[0]), 0.5 * kPi), std::min(std::abs(a[1]), 0.5 * kPi)};
}

// Combined-slip Fx, Fy and Mz; slope_fx_n (if not null) receives dFx/dkappa, and spare_atan (if
// not null) atan(spare_atan_arg), from a lane otherwise unused.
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

  // Lanes: {pure longitudinal, pure lateral}, {weighting of Fx, weighting of Fy} and the
  // pneumatic trail at the combined-slip equivalent slip angle, whose atan(B·x) has a spare lane
  // (the caller's spare_atan_arg). Their eleven arctangents in three atan_quad() calls: the
  // four inner ones of the curves; the trail's inner one, the spare and the pure curves' outer
  // ones; the weightings' and the trail's outer ones. phi = B·x − E·(B·x − atan(B·x)) per lane.
  const Double2 b_pure = {c.bx * kappa, c.by * tan_alpha};
  const Double2 b_comb = {bxa * tan_alpha, byk * kappa};
  const double kxky = c.ky_n_per_rad > kTinyForce ? c.kx_n / c.ky_n_per_rad : 0.0;
  double tan_eq = std::sqrt(sq(tan_alpha) + sq(kxky * kappa));
  if (tan_alpha < 0.0) tan_eq = -tan_eq;
  if (tan_alpha == 0.0) tan_eq = 0.0;
  const double bt_x = c.bt * tan_eq;

  const Double2x2 q1 = atan_quad(b_pure, b_comb);
  const Double2 phi_pure = b_pure - Double2{c.ex, c.ey} * (b_pure - q1.a);
  const Double2 phi_comb = b_comb - Double2{c.exa, c.eyk} * (b_comb - q1.b);
  const Double2x2 q2 = atan_quad(Double2{bt_x, spare_atan_arg}, phi_pure);
  const Double2 th_pure = q2.b;
  if (spare_atan) *spare_atan = q2.a[1];
  const double phi_t = bt_x - c.et * (bt_x - q2.a[0]);
  const Double2x2 q3 = atan_quad(phi_comb, Double2{phi_t, 0.0});
  const Double2 th_comb = q3.a;
  const double th_t = q3.b[0];

  // sin_pair/cos_quad: within 4 ulp of std::sin/std::cos (atan_pair.hpp). The two weightings
  // and the trail's cosine (|Ct·th_t| < 3pi/2) in one cos_quad().
  const Double2 sin_pure = sin_pair(Double2{c.cx, c.cy} * th_pure);
  const Double2x2 cq = cos_quad(mf_weight_args(Double2{p.comb.rcx1, p.comb.rcy1}, th_comb),
                                Double2{c.ct * th_t, 0.0});
  const Double2 g = cq.a;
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

  // Aligning moment from the pneumatic trail.
  const double cos_alpha = 1.0 / std::sqrt(1.0 + sq(tan_alpha));
  const double trail = c.dt_m * cq.b[0] * cos_alpha;  // [m]
  f.mz_nm = -trail * fy;
  if (slope_fx_n) {
    *slope_fx_n =
        mf_slope(c.dx_n, c.cx, c.bx, c.ex, b_pure[0], phi_pure[0], th_pure[0]) * gxa * scale;
  }
  return f;
}

// The wheel step's start-of-step evaluation: the combined-slip Fx and dFx/dkappa only (no Fy
// output, no moment), in the order the step needs. Its first packed arctangent, of
// {pre_atan_arg, By·tan_alpha}, does not depend on kappa, so the caller gets that call's result
// (pre_atan) before it forms kappa: the wheel step puts its effective rolling radius's atan
// there. Then:
// - the lateral weighting Gyk only matters through the friction-ellipse scaling, and Gyk <= 1:
//   when the ellipse holds with Gyk = 1, (Fx/Dx)² + (Fy0/Dy)² <= 1 - 1e-12, it holds (as the
//   floating-point n of mf_forces()) for the real Gyk, the scaling is 1 and Gyk's outer
//   arctangent and cosine are skipped (1e-12 covers libmvec's cosine exceeding 1 by a few ulp);
// - the slope's cosine cos(Cx·theta) rides in the second lane of the Fx weighting's cosine.
// Fx equals mf_forces()'s to the bit, the slope to libmvec's cosine (within 4 ulp of std::cos).
struct StartOfStep {
  Double2 pre;  // {atan(pre_atan_arg), atan(By·tan_alpha)}
};
inline StartOfStep mf_start_pre(const MfCoefficients& c, double tan_alpha,
                                double pre_atan_arg) noexcept {
  return {atan_half_quad(Double2{pre_atan_arg, c.by * tan_alpha})};
}
inline double mf_start_fx(const MagicFormulaParams& p, const MfCoefficients& c,
                          const StartOfStep& pre, double kappa, double tan_alpha,
                          double& slope_fx_n) noexcept {
  slope_fx_n = 0.0;
  if (!(c.dx_n > kTinyForce) || !(c.dy_n > kTinyForce)) return 0.0;  // no load or no friction

  const double bxa = p.comb.rbx1 / std::sqrt(1.0 + sq(p.comb.rbx2 * kappa));
  const double byk = p.comb.rby1 / std::sqrt(1.0 + sq(p.comb.rby2 * tan_alpha));
  // Lanes as mf_forces() (same arithmetic and the same packed functions per lane): the inner
  // arctangents of {pure x, weighting of Fx}, then the outer ones of {pure x, pure y} and of the
  // weighting of Fx.
  const double bx = c.bx * kappa;
  const double by = c.by * tan_alpha;
  const double bxa_t = bxa * tan_alpha;
  const double byk_k = byk * kappa;
  const Double2 inner = atan_half_quad(Double2{bx, bxa_t});
  const Double2 phi_pure = {bx - c.ex * (bx - inner[0]), by - c.ey * (by - pre.pre[1])};
  const double phi_xa = bxa_t - c.exa * (bxa_t - inner[1]);
  // The Gyk curve's inner atan takes the outer call's spare lane (its outer one is needed only
  // near the ellipse, below).
  const Double2x2 th = atan_quad(phi_pure, Double2{phi_xa, byk_k});
  const Double2 th_pure = th.a;

  const Double2 sin_pure = sin_pair(Double2{c.cx, c.cy} * th_pure);
  // {Gxa (clipped as mf_forces()), cos(Cx·theta) of the slope: |Cx·theta| < 3pi/2}.
  const Double2 cw = cos_half_quad(
      Double2{std::min(std::abs(p.comb.rcx1 * th.b[0]), 0.5 * kPi), c.cx * th_pure[0]});
  const double fx0 = c.dx_n * sin_pure[0];
  const double fy0 = c.dy_n * sin_pure[1];
  const double gxa = cw[0];
  double fx = gxa * fx0;

  double scale = 1.0;
  const double nx = sq(fx / c.dx_n);
  if (nx + sq(fy0 / c.dy_n) > 1.0 - 1e-12) {  // the ellipse may bind: Gyk as mf_forces()
    const double phi_yk = byk_k - c.eyk * (byk_k - th.b[1]);
    const double th_yk = atan_half_quad(Double2{phi_yk, 0.0})[0];
    const double gyk =
        cos_half_quad(Double2{std::min(std::abs(p.comb.rcy1 * th_yk), 0.5 * kPi), 0.0})[0];
    const double fy = gyk * fy0;
    const double n = nx + sq(fy / c.dy_n);
    if (n > 1.0) {
      scale = 1.0 / std::sqrt(n);
      fx *= scale;
    }
  }
  // dFx/dkappa as mf_slope(), with the cosine from the pair above.
  const double dphi = c.bx * (1.0 - c.ex * (1.0 - 1.0 / (1.0 + bx * bx)));
  slope_fx_n = c.dx_n * cw[1] * c.cx / (1.0 + sq(phi_pure[0])) * dphi * gxa * scale;
  return fx;
}

}  // namespace drivesim::vehicle::detail
