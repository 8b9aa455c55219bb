// The Magic Formula against its own defining equations, written out again here from the
// coefficients (peak factors, stiffnesses, trail), and against physics: peaks where the
// formula puts them, odd symmetry, load sensitivity, friction scaling, combined slip inside the
// friction ellipse and each force falling as the other slip grows.

#include "drivesim/vehicle/tire.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "drivesim/vehicle/atan_pair.hpp"
#include "mf_kernel.hpp"

namespace {

using drivesim::vehicle::cornering_stiffness_n_per_rad;
using drivesim::vehicle::effective_rolling_radius_m;
using drivesim::vehicle::load_tire;
using drivesim::vehicle::loaded_radius_m;
using drivesim::vehicle::magic_formula;
using drivesim::vehicle::MagicFormulaParams;
using drivesim::vehicle::peak_slip_ratio;
using drivesim::vehicle::peak_tan_slip_angle;
using drivesim::vehicle::rolling_resistance_moment_nm;
using drivesim::vehicle::slip_stiffness_n;

const MagicFormulaParams& tyre() {
  static const MagicFormulaParams p =
      load_tire(DRIVESIM_SOURCE_DIR "/config/tires/sedan_205_55r16.toml");
  return p;
}

double dfz(double fz) { return (fz - tyre().dim.nominal_load_n) / tyre().dim.nominal_load_n; }
// Peak factors and stiffnesses written out from the MF 5.2 equations.
double dx_by_hand(double fz, double mu) {
  return (tyre().lon.pdx1 + tyre().lon.pdx2 * dfz(fz)) * mu * fz;
}
double dy_by_hand(double fz, double mu) {
  return (tyre().lat.pdy1 + tyre().lat.pdy2 * dfz(fz)) * mu * fz;
}
double kx_by_hand(double fz) {
  return fz * (tyre().lon.pkx1 + tyre().lon.pkx2 * dfz(fz)) * std::exp(tyre().lon.pkx3 * dfz(fz));
}
double ky_by_hand(double fz) {
  const double fz0 = tyre().dim.nominal_load_n;
  return tyre().lat.pky1 * fz0 * std::sin(2.0 * std::atan(fz / (tyre().lat.pky2 * fz0)));
}

double fx(double fz, double kappa, double alpha = 0.0, double mu = 1.0) {
  return magic_formula(tyre(), fz, kappa, alpha, mu).fx_n;
}
double fy(double fz, double alpha, double kappa = 0.0, double mu = 1.0) {
  return magic_formula(tyre(), fz, kappa, alpha, mu).fy_n;
}

struct Peak {
  double at;
  double value;
};
template <class F>
Peak find_peak(F&& f, double lo, double hi, double step) {
  Peak p{lo, f(lo)};
  for (double x = lo; x <= hi; x += step) {
    const double v = f(x);
    if (v > p.value) p = {x, v};
  }
  return p;
}

TEST(MagicFormula, LongitudinalPeakIsMuTimesLoadAtThePeakSlip) {
  for (double fz : {2000.0, 4000.0, 6000.0, 8000.0}) {
    const Peak p = find_peak([&](double k) { return fx(fz, k); }, 0.0, 0.6, 1e-5);
    EXPECT_NEAR(p.value, dx_by_hand(fz, 1.0), 1e-6 * dx_by_hand(fz, 1.0)) << fz;
    EXPECT_NEAR(p.at, peak_slip_ratio(tyre(), fz, 1.0), 2e-5) << fz;
    // A passenger tyre on dry asphalt peaks at 8–20 % slip.
    EXPECT_GT(p.at, 0.08) << fz;
    EXPECT_LT(p.at, 0.20) << fz;
  }
  // Beyond the peak the force falls: a locked wheel brakes less than the peak.
  EXPECT_LT(-fx(4000, -1.0), 0.95 * dx_by_hand(4000, 1.0));
  EXPECT_GT(-fx(4000, -1.0), 0.6 * dx_by_hand(4000, 1.0));
}

TEST(MagicFormula, LateralPeakIsMuTimesLoadAtThePeakSlipAngle) {
  for (double fz : {2000.0, 4000.0, 6000.0}) {
    const Peak p = find_peak([&](double a) { return fy(fz, a); }, 0.0, 0.6, 1e-5);
    EXPECT_NEAR(p.value, dy_by_hand(fz, 1.0), 1e-6 * dy_by_hand(fz, 1.0)) << fz;
    EXPECT_NEAR(std::tan(p.at), peak_tan_slip_angle(tyre(), fz, 1.0), 3e-5) << fz;
    // Passenger tyres peak at 4–12° at their nominal load, later as the load grows.
    EXPECT_GT(p.at, 4.0 * M_PI / 180) << fz;
    EXPECT_LT(p.at, (fz <= 4000 ? 12.0 : 14.0) * M_PI / 180) << fz;
  }
}

TEST(MagicFormula, SlopesAtTheOriginAreTheSlipAndCorneringStiffness) {
  for (double fz : {1000.0, 4000.0, 7000.0}) {
    const double h = 1e-6;
    EXPECT_NEAR(fx(fz, h) / h, kx_by_hand(fz), 1e-4 * kx_by_hand(fz)) << fz;
    EXPECT_NEAR(fy(fz, h) / h, ky_by_hand(fz), 1e-4 * ky_by_hand(fz)) << fz;
    EXPECT_DOUBLE_EQ(slip_stiffness_n(tyre(), fz), kx_by_hand(fz));
    EXPECT_DOUBLE_EQ(cornering_stiffness_n_per_rad(tyre(), fz), ky_by_hand(fz));
  }
  // And the linear range: at 1° the side force is within 3 % of Ky·alpha.
  const double a = 1.0 * M_PI / 180;
  EXPECT_NEAR(fy(4000, a), ky_by_hand(4000) * a, 0.03 * ky_by_hand(4000) * a);
  // The shipped tyre: Ky/Fz ≈ 17.5 /rad, Kx/Fz ≈ 22.3 at the nominal load.
  EXPECT_NEAR(ky_by_hand(4000) / 4000, 17.5, 0.1);
  EXPECT_NEAR(kx_by_hand(4000) / 4000, 22.3, 0.1);
}

// Ky is evaluated as PKY1·Fz0·2z/(1 + z²), z = Fz/(PKY2·Fz0), the identity for sin(2·atan(z)):
// over the whole load range it equals the MF 5.2 form to rounding (4 ulp).
TEST(MagicFormula, CorneringStiffnessEqualsTheSinAtanFormOverTheLoadRange) {
  for (double fz = 0.0; fz <= tyre().dim.max_load_n; fz += 0.731) {
    EXPECT_DOUBLE_EQ(cornering_stiffness_n_per_rad(tyre(), fz), ky_by_hand(fz)) << fz;
  }
}

// Distance in units in the last place between two doubles of the same sign (their bit patterns'
// distance).
std::int64_t ulps(double a, double b) {
  std::int64_t x = 0, y = 0;
  std::memcpy(&x, &a, sizeof x);
  std::memcpy(&y, &b, sizeof y);
  return x > y ? x - y : y - x;
}

// The kernel's packed arctangent (atan_pair.hpp: glibc's libmvec) replaces std::atan: within
// libmvec's documented 4 ulp of it over the whole double range (log sweep 1e-300..1e300 plus
// dense random values where range reductions switch; 2 ulp measured), exactly odd, and right at
// 0, ±inf and NaN.
TEST(MagicFormula, PackedArctangentIsWithinFourUlpEverywhere) {
  using drivesim::vehicle::detail::atan_pair;
  using drivesim::vehicle::detail::Double2;
  std::int64_t worst = 0;
  auto check = [&](double x) {
    const Double2 r = atan_pair(Double2{x, -x});
    const std::int64_t u = ulps(r[0], std::atan(x));
    worst = std::max(worst, u);
    EXPECT_EQ(r[1], -r[0]) << x;
    return u;
  };
  for (double x = 1e-300; x < 1e300; x *= 1.001) ASSERT_LE(check(x), 4) << x;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0.0, 3.0);
  for (int i = 0; i < 1000000; ++i) {
    const double x = u(rng);
    ASSERT_LE(check(x), 4) << x;
  }
  for (double x : {0.41421356237309503, 2.414213562373095, 1.0}) {
    for (double y = x * (1 - 1e-12); y < x * (1 + 1e-12); y = std::nextafter(y, 10.0) + 1e-16 * x) {
      ASSERT_LE(check(y), 4) << y;
    }
  }
  const double inf = std::numeric_limits<double>::infinity();
  const Double2 special = atan_pair(Double2{inf, 0.0});
  EXPECT_EQ(special[0], std::atan(inf));
  EXPECT_EQ(special[1], 0.0);
  EXPECT_TRUE(std::isnan(atan_pair(Double2{std::nan(""), 1.0})[0]));
  std::printf("atan_pair: worst %lld ulp from std::atan\n", static_cast<long long>(worst));
}

// The packed sine (|x| <= 3pi/2, the MF's C·atan(phi) with C <= 3) and first-quadrant cosine
// of the kernel (libmvec): within its documented 4 ulp of std::sin / std::cos over those domains
// (3 measured), exactly odd, and the clipped weighting cos(pi/2) as small as libm's.
TEST(MagicFormula, PackedSineAndCosineAreWithinFourUlpOnTheirDomains) {
  using drivesim::vehicle::detail::cos_pair_first_quadrant;
  using drivesim::vehicle::detail::Double2;
  using drivesim::vehicle::detail::sin_pair;
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> us(-1.5 * M_PI, 1.5 * M_PI), uc(0.0, 0.5 * M_PI);
  std::int64_t worst_sin = 0, worst_cos = 0;
  for (int i = 0; i < 1000000; ++i) {
    const double x = us(rng), w = uc(rng);
    const Double2 s = sin_pair(Double2{x, -x});
    const Double2 c = cos_pair_first_quadrant(Double2{w, 0.5 * M_PI - w});
    worst_sin = std::max(worst_sin, ulps(s[0], std::sin(x)));
    worst_cos = std::max(worst_cos,
                         std::max(ulps(c[0], std::cos(w)), ulps(c[1], std::cos(0.5 * M_PI - w))));
    ASSERT_EQ(s[1], -s[0]) << x;
  }
  for (double x = 1e-300; x < 1.5 * M_PI; x *= 1.001) {
    worst_sin = std::max(worst_sin, ulps(sin_pair(Double2{x, 0.0})[0], std::sin(x)));
  }
  EXPECT_LE(worst_sin, 4);
  EXPECT_LE(worst_cos, 4);
  const double cos_clip = cos_pair_first_quadrant(Double2{0.5 * M_PI, 0.0})[0];
  EXPECT_GE(cos_clip, 0.0);  // a clipped weighting never reverses the force
  EXPECT_LE(cos_clip, 1e-16);
  std::printf("sin_pair: worst %lld ulp, cos_pair_first_quadrant: worst %lld ulp\n",
              static_cast<long long>(worst_sin), static_cast<long long>(worst_cos));
}

// The slope's and the trail's cosine cos(C·atan(phi)) with C <= 3 (the kernel's cos_pair,
// libmvec) against std::cos over |x| <= 3pi/2: within 4 ulp away from the zeros of cos, and
// within 4 ulp of 1 (2.2e-16·4) absolute everywhere, including next to ±pi/2 and ±3pi/2
// where any rounding of the argument dominates the relative error; exactly even.
TEST(MagicFormula, PackedCosineIsWithinFourUlpOverTheSlopeAndTrailDomain) {
  using drivesim::vehicle::detail::cos_pair;
  using drivesim::vehicle::detail::Double2;
  std::mt19937_64 rng(13);
  std::uniform_real_distribution<double> u(-1.5 * M_PI, 1.5 * M_PI);
  std::int64_t worst = 0;
  double worst_abs = 0.0;
  auto check = [&](double x) {
    const Double2 c = cos_pair(Double2{x, -x});
    ASSERT_EQ(c[0], c[1]) << x;
    const double ref = std::cos(x);
    worst_abs = std::max(worst_abs, std::abs(c[0] - ref));
    if (std::abs(ref) > 1e-3) worst = std::max(worst, ulps(c[0], ref));
  };
  for (int i = 0; i < 1000000; ++i) check(u(rng));
  for (double z : {0.5 * M_PI, 1.5 * M_PI}) {
    for (double x = z * (1 - 1e-10); x < z * (1 + 1e-10) && x < 1.5 * M_PI;
         x = std::nextafter(x, 10.0) + 1e-17 * z) {
      check(x);
    }
  }
  EXPECT_LE(worst, 4);
  EXPECT_LE(worst_abs, 4 * 2.3e-16);
  std::printf("cos_pair on |x| <= 3pi/2: worst %lld ulp (|cos| > 1e-3), %.3g absolute\n",
              static_cast<long long>(worst), worst_abs);
}

// The four-lane arctangent and cosine (atan_pair.hpp: libmvec's AVX2 variants where the CPU has
// AVX2, two pair calls elsewhere): within 4 ulp of std::atan / std::cos over the kernel's
// domains (atan: the log sweep 1e-300..1e300 and dense values in [0, 3]; cos: |x| <= 3pi/2 away
// from its zeros, 4 ulp of 1 absolute next to them), and a value does not depend on its lane.
TEST(MagicFormula, FourLaneArctangentAndCosineAreWithinFourUlp) {
  using drivesim::vehicle::detail::atan_quad;
  using drivesim::vehicle::detail::cos_quad;
  using drivesim::vehicle::detail::Double2;
  std::printf("atan_quad/cos_quad: %s\n", drivesim::vehicle::detail::atan_quad_uses_avx2()
                                              ? "AVX2 (4-lane libmvec)"
                                              : "two SSE2 pairs");
  std::int64_t worst_atan = 0, worst_cos = 0;
  double worst_cos_abs = 0.0;
  auto check_atan = [&](double x) {
    const auto r = atan_quad(Double2{x, -x}, Double2{0.5 * x, x});
    const double ref = std::atan(x);
    worst_atan = std::max(worst_atan, ulps(r.a[0], ref));
    ASSERT_EQ(r.a[1], -r.a[0]) << x;
    ASSERT_EQ(r.b[1], r.a[0]) << x;  // the same value in another lane
  };
  for (double x = 1e-300; x < 1e300; x *= 1.001) check_atan(x);
  std::mt19937_64 rng(19);
  std::uniform_real_distribution<double> ua(0.0, 3.0), uc(-1.5 * M_PI, 1.5 * M_PI);
  for (int i = 0; i < 500000; ++i) {
    check_atan(ua(rng));
    const double x = uc(rng);
    const auto c = cos_quad(Double2{x, 0.25 * x}, Double2{-x, x});
    const double ref = std::cos(x);
    if (std::abs(ref) > 1e-3) worst_cos = std::max(worst_cos, ulps(c.a[0], ref));
    worst_cos_abs = std::max(worst_cos_abs, std::abs(c.a[0] - ref));
    ASSERT_EQ(c.b[0], c.a[0]) << x;
    ASSERT_EQ(c.b[1], c.a[0]) << x;
  }
  EXPECT_LE(worst_atan, 4);
  EXPECT_LE(worst_cos, 4);
  EXPECT_LE(worst_cos_abs, 4 * 2.3e-16);
  std::printf("atan_quad: worst %lld ulp; cos_quad: worst %lld ulp, %.3g absolute\n",
              static_cast<long long>(worst_atan), static_cast<long long>(worst_cos), worst_cos_abs);
}

// The wheel step's start-of-step kernel (mf_start_fx) against the full one (mf_forces), over
// loads, friction and slips that cover the skipped-Gyk fast path and the binding ellipse: Fx to
// the bit; the slope dFx/dkappa to the packed cosine's 4 ulp, i.e. within 1e-15 of the slope's
// scale D·C·dphi/(1 + phi²) (the factor multiplying the cosine); and the effective rolling
// radius from the packed atan within 1e-15 relative of effective_rolling_radius_m().
TEST(MagicFormula, StartOfStepKernelEqualsTheFullKernel) {
  namespace d = drivesim::vehicle::detail;
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> ufz(-100.0, 1.2 * tyre().dim.max_load_n), umu(0.0, 1.5);
  std::uniform_real_distribution<double> uk(-1.0, 1.0), ua(-0.6, 0.6), ue(-12.0, 0.0);
  int slow = 0, fast = 0;
  double worst_slope = 0.0, worst_re = 0.0;
  for (int i = 0; i < 200000; ++i) {
    const double fz = ufz(rng), mu = umu(rng);
    // Slips spread over decades, from the linear range to full sliding.
    const double kappa = uk(rng) * std::pow(10.0, ue(rng) / 4);
    const double tan_a = ua(rng) * std::pow(10.0, ue(rng) / 4);
    const auto c = drivesim::vehicle::mf_coefficients(tyre(), fz, mu);
    double slope_full = 0.0, slope = 0.0;
    const auto full = d::mf_forces(tyre(), c, kappa, tan_a, &slope_full);
    const d::StartOfStep pre =
        d::mf_start_pre(c, tan_a, d::effective_radius_atan_arg(tyre(), c.fz_n));
    const double fx = d::mf_start_fx(tyre(), c, pre, kappa, tan_a, slope);
    ASSERT_EQ(fx, full.fx_n) << fz << " " << mu << " " << kappa << " " << tan_a;
    if (c.dx_n > d::kTinyForce && c.dy_n > d::kTinyForce) {
      const double bx = c.bx * kappa;
      const double phi = bx - c.ex * (bx - std::atan(bx));
      const double dphi = c.bx * (1.0 - c.ex * (1.0 - 1.0 / (1.0 + bx * bx)));
      const double scale_of_cos = c.dx_n * c.cx / (1.0 + phi * phi) * std::abs(dphi);
      worst_slope = std::max(worst_slope, std::abs(slope - slope_full) / scale_of_cos);
      // After the scaling a binding ellipse leaves n = 1: the skipped-Gyk path cannot give that.
      const double n = d::sq(full.fx_n / c.dx_n) + d::sq(full.fy_n / c.dy_n);
      (n > 1.0 - 1e-9 ? slow : fast)++;
    } else {
      ASSERT_EQ(slope, 0.0);
    }
    const double re = d::effective_radius_from_atan(tyre(), c.fz_n, pre.pre[0]);
    const double re_ref = drivesim::vehicle::effective_rolling_radius_m(tyre(), fz);
    worst_re = std::max(worst_re, std::abs(re - re_ref) / re_ref);
  }
  EXPECT_LE(worst_slope, 1e-15);
  EXPECT_LE(worst_re, 1e-15);
  EXPECT_GT(slow, 1000);  // the binding ellipse and the inside are both exercised
  EXPECT_GT(fast, 1000);
  std::printf(
      "start-of-step kernel: slope within %.3g of its scale, Re within %.3g relative "
      "(%d on the ellipse, %d inside)\n",
      worst_slope, worst_re, slow, fast);
}

// End to end at the largest shape factors a tyre file may set (C = 3, where C·atan(phi) reaches
// the packed sine's 3pi/2 limit): pure-slip forces equal D·sin(C·atan(phi)) written out with
// libm to 1e-12 of D over the whole slip range, in both directions.
TEST(MagicFormula, PureSlipMatchesTheLibmFormulaAtTheLargestShapeFactor) {
  MagicFormulaParams p = tyre();
  p.lon.pcx1 = 3.0;
  p.lat.pcy1 = 3.0;
  const auto c = drivesim::vehicle::mf_coefficients(p, 4000, 1.0);
  auto curve = [](double d, double cc, double b, double e, double x) {
    const double bx = b * x;
    return d * std::sin(cc * std::atan(bx - e * (bx - std::atan(bx))));
  };
  for (double x = -50.0; x <= 50.0; x += 0.0137) {
    const auto fk = magic_formula(p, c, x, 0.0);
    const auto fa = magic_formula(p, c, 0.0, x);
    EXPECT_NEAR(fk.fx_n, curve(c.dx_n, c.cx, c.bx, c.ex, x), 1e-12 * c.dx_n) << x;
    EXPECT_NEAR(fa.fy_n, curve(c.dy_n, c.cy, c.by, c.ey, x), 1e-12 * c.dy_n) << x;
  }
}

TEST(MagicFormula, ForcesAndMomentAreOddInTheirSlips) {
  for (double k : {0.0, 0.01, 0.05, 0.15, 0.5, 1.0}) {
    for (double a : {0.0, 0.01, 0.05, 0.1, 0.3}) {
      const auto f = magic_formula(tyre(), 4500, k, a, 1.0);
      const auto fk = magic_formula(tyre(), 4500, -k, a, 1.0);
      const auto fa = magic_formula(tyre(), 4500, k, -a, 1.0);
      EXPECT_NEAR(fk.fx_n, -f.fx_n, 1e-9 * (1 + std::abs(f.fx_n))) << k << " " << a;
      EXPECT_NEAR(fk.fy_n, f.fy_n, 1e-9 * (1 + std::abs(f.fy_n))) << k << " " << a;
      EXPECT_NEAR(fa.fy_n, -f.fy_n, 1e-9 * (1 + std::abs(f.fy_n))) << k << " " << a;
      EXPECT_NEAR(fa.mz_nm, -f.mz_nm, 1e-9 * (1 + std::abs(f.mz_nm))) << k << " " << a;
      EXPECT_NEAR(fa.fx_n, f.fx_n, 1e-9 * (1 + std::abs(f.fx_n))) << k << " " << a;
    }
  }
}

TEST(MagicFormula, PeakFrictionFallsWithLoad) {
  double last_mux = 1e9, last_muy = 1e9, last_ky = 1e9;
  for (double fz = 1000; fz <= 9000; fz += 1000) {
    const double mux = find_peak([&](double k) { return fx(fz, k); }, 0, 0.6, 1e-4).value / fz;
    const double muy = find_peak([&](double a) { return fy(fz, a); }, 0, 0.6, 1e-4).value / fz;
    const double ky_per_n = ky_by_hand(fz) / fz;
    EXPECT_LT(mux, last_mux) << fz;
    EXPECT_LT(muy, last_muy) << fz;
    EXPECT_LT(ky_per_n, last_ky) << fz;  // cornering stiffness saturates with load
    last_mux = mux;
    last_muy = muy;
    last_ky = ky_per_n;
  }
  // From 2 kN to 8 kN the peak mu_x falls by PDX2·(8-2)/4 = 0.246.
  const double mu2 = find_peak([&](double k) { return fx(2000, k); }, 0, 0.6, 1e-5).value / 2000;
  const double mu8 = find_peak([&](double k) { return fx(8000, k); }, 0, 0.6, 1e-5).value / 8000;
  EXPECT_NEAR(mu2 - mu8, -tyre().lon.pdx2 * 1.5, 1e-5);
}

TEST(MagicFormula, RoadFrictionScalesThePeakNotTheSlipStiffness) {
  for (double mu : {0.1, 0.3, 0.6, 1.0}) {
    const double px = find_peak([&](double k) { return fx(4000, k, 0, mu); }, 0, 0.6, 1e-5).value;
    const double py = find_peak([&](double a) { return fy(4000, a, 0, mu); }, 0, 0.6, 1e-5).value;
    EXPECT_NEAR(px, dx_by_hand(4000, mu), 1e-5 * px) << mu;
    EXPECT_NEAR(py, dy_by_hand(4000, mu), 1e-5 * py) << mu;
    EXPECT_NEAR(fx(4000, 1e-7, 0, mu) / 1e-7, kx_by_hand(4000), 1e-3 * kx_by_hand(4000)) << mu;
  }
  // On ice the tyre saturates at a smaller slip.
  EXPECT_LT(peak_slip_ratio(tyre(), 4000, 0.2), 0.5 * peak_slip_ratio(tyre(), 4000, 1.0));
}

TEST(MagicFormula, PositiveSlipAngleGivesLeftForceAndAnAligningMoment) {
  const auto f = magic_formula(tyre(), 4000, 0.0, 0.03, 1.0);
  EXPECT_GT(f.fy_n, 0.0);   // alpha > 0 (contact moving right of the heading) → force to the left
  EXPECT_LT(f.mz_nm, 0.0);  // ... acting behind the contact centre: turns the wheel back
  // The trail at zero slip angle is Dt = Fz·R0/Fz0·(QDZ1 + QDZ2·dfz).
  const double a = 1e-5;
  const auto small = magic_formula(tyre(), 4000, 0.0, a, 1.0);
  const double dt = 4000 * tyre().dim.unloaded_radius_m / 4000 * tyre().align.qdz1;
  EXPECT_NEAR(-small.mz_nm / small.fy_n, dt, 1e-4 * dt);
  EXPECT_NEAR(dt, 0.0295, 0.0005);  // 29.5 mm: a passenger tyre's 20–40 mm
  // The aligning moment peaks well before the side force (the trail collapses as the rear of
  // the contact patch starts sliding): the driver feels the limit coming through the steering.
  const Peak mz = find_peak(
      [&](double x) { return -magic_formula(tyre(), 4000, 0.0, x, 1.0).mz_nm; }, 0, 0.4, 1e-4);
  const Peak fyp = find_peak([&](double x) { return fy(4000, x); }, 0, 0.4, 1e-4);
  EXPECT_LT(mz.at, 0.5 * fyp.at);
  EXPECT_GT(mz.value, 30.0);   // N·m
  EXPECT_LT(mz.value, 150.0);  // N·m
}

TEST(MagicFormula, CombinedSlipStaysInsideTheFrictionEllipse) {
  for (double fz : {1500.0, 4000.0, 8000.0}) {
    const double dx = dx_by_hand(fz, 1.0), dy = dy_by_hand(fz, 1.0);
    for (int i = -100; i <= 100; ++i) {
      for (int j = -60; j <= 60; ++j) {
        const double k = i * 0.01, a = j * 0.01;
        const auto f = magic_formula(tyre(), fz, k, a, 1.0);
        const double n = (f.fx_n / dx) * (f.fx_n / dx) + (f.fy_n / dy) * (f.fy_n / dy);
        ASSERT_LE(n, 1.0 + 1e-9) << fz << " " << k << " " << a;
      }
    }
  }
}

TEST(MagicFormula, SideForceFallsAsLongitudinalSlipGrows) {
  for (double a : {0.02, 0.05, 0.1, 0.2}) {
    double last = fy(4000, a, 0.0);
    for (double k = 0.005; k <= 1.0; k += 0.005) {
      const double now = fy(4000, a, k);
      const double now_braking = fy(4000, a, -k);
      EXPECT_LE(now, last + 1e-9) << a << " " << k;
      EXPECT_NEAR(now_braking, now, 1e-9 * std::abs(now));
      last = now;
    }
    // A real reduction: at the longitudinal peak slip the side force is down by more than
    // 10 %, and a locked (kappa = -1) or spinning wheel keeps less than a fifth of it, so the
    // car slides on straight.
    EXPECT_LT(fy(4000, a, 0.15), 0.9 * fy(4000, a, 0.0)) << a;
    EXPECT_LT(fy(4000, a, -1.0), 0.2 * fy(4000, a, 0.0)) << a;
  }
}

TEST(MagicFormula, TractionFallsAsSlipAngleGrows) {
  for (double k : {0.02, 0.05, 0.15}) {
    double last = fx(4000, k, 0.0);
    for (double a = 0.005; a <= 0.6; a += 0.005) {
      const double now = fx(4000, k, a);
      EXPECT_LE(now, last + 1e-9) << k << " " << a;
      EXPECT_GE(now, 0.0) << k << " " << a;  // the clipped weighting never reverses the force
      last = now;
    }
    EXPECT_LT(fx(4000, k, 0.2), 0.7 * fx(4000, k, 0.0)) << k;
  }
}

TEST(MagicFormula, NoLoadOrNoFrictionGivesNoForce) {
  for (double fz : {0.0, -100.0}) {
    const auto f = magic_formula(tyre(), fz, 0.1, 0.1, 1.0);
    EXPECT_EQ(f.fx_n, 0.0);
    EXPECT_EQ(f.fy_n, 0.0);
    EXPECT_EQ(f.mz_nm, 0.0);
  }
  const auto f = magic_formula(tyre(), 4000, 0.1, 0.1, 0.0);
  EXPECT_EQ(f.fx_n, 0.0);
  EXPECT_EQ(f.fy_n, 0.0);
  // Loads above max_load_n are evaluated at max_load_n.
  EXPECT_EQ(fx(20000, 0.1), fx(tyre().dim.max_load_n, 0.1));
}

TEST(MagicFormula, RadiiAndRollingResistance) {
  const auto& d = tyre().dim;
  EXPECT_DOUBLE_EQ(loaded_radius_m(tyre(), 4000), d.unloaded_radius_m - 4000 / 210000.0);
  // Re lies between the loaded and the free radius from moderate loads up (the MF 5.2 Re
  // formula falls faster than Rl at very light loads, below ~0.5·Fz0).
  EXPECT_LT(effective_rolling_radius_m(tyre(), 1000), d.unloaded_radius_m);
  for (double fz : {3000.0, 4000.0, 8000.0}) {
    const double re = effective_rolling_radius_m(tyre(), fz), rl = loaded_radius_m(tyre(), fz);
    EXPECT_GT(re, rl) << fz;
    EXPECT_LT(re, d.unloaded_radius_m) << fz;
  }
  EXPECT_NEAR(effective_rolling_radius_m(tyre(), 4000), 0.307, 0.001);
  // My = Fz·R0·qsy1 (rolling resistance coefficient 0.010).
  EXPECT_DOUBLE_EQ(rolling_resistance_moment_nm(tyre(), 4000, 10.0), 4000 * 0.316 * 0.010);
}

}  // namespace
