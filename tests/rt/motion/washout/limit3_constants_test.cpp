// limit3_step with its constants computed beforehand (and the braking curve's lower bound that
// stands in for it) against a verbatim copy of the implementation that derived everything every
// step: bit for bit over random targets, limits and step sizes. And the bound itself.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>

#include "drivesim/motion/filters.hpp"

using namespace drivesim::motion;

namespace {

// The implementation before the constants were hoisted (braking_velocity is unchanged).
double ref_sqrt_controller(double e, double k_per_s, double accel, double h_s) {
  double v;
  if (accel <= 0.0 || k_per_s <= 0.0) {
    v = k_per_s * e;
  } else {
    const double linear = accel / (k_per_s * k_per_s);
    if (e > linear) {
      v = std::sqrt(2.0 * accel * (e - 0.5 * linear));
    } else if (e < -linear) {
      v = -std::sqrt(2.0 * accel * (-e - 0.5 * linear));
    } else {
      v = k_per_s * e;
    }
  }
  if (h_s > 0.0) {
    const double vmax = std::abs(e) / h_s;
    v = std::clamp(v, -vmax, vmax);
  }
  return v;
}

bool ref_limit3_step(const Limit3Params& p, Limit3State& s, double target, double target_rate,
                     double h_s) {
  if (!(h_s > 0.0)) return false;
  const double v0 = s.v;
  bool shaped = false;
  double vd = 0.0, e = 0.0, rate = 0.0;
  const bool valid = std::isfinite(target) && std::isfinite(target_rate);
  if (valid) {
    const double tgt = std::clamp(target, p.min, p.max);
    shaped = tgt != target;
    rate = shaped ? 0.0 : std::clamp(target_rate, -p.vmax, p.vmax);
    e = tgt - rate * h_s - s.x;
    vd = rate + ref_sqrt_controller(e, p.track_gain_per_s, p.track_accel, h_s);
  } else {
    shaped = true;
  }
  const bool rate_valid = valid && !shaped;
  const double ab = std::min(p.braking_accel, p.amax);
  const double far = p.vmax * p.vmax / (2.0 * ab) + p.vmax * h_s + ab * h_s * h_s;
  const double inf = std::numeric_limits<double>::infinity();
  const double pv_hi = p.max - s.x > far ? inf : braking_velocity(p.max - s.x, ab, h_s);
  const double pv_lo = s.x - p.min > far ? -inf : -braking_velocity(s.x - p.min, ab, h_s);
  const double dv = p.amax * h_s;
  double lo = 0.0, hi = 0.0;
  for (int pass = 0; pass < 2; ++pass) {
    lo = v0 - dv;
    hi = v0 + dv;
    if (pass == 0 && (s.off_target || !valid)) {
      const double dr = rate - s.rate_prev;
      const double ff = (rate_valid && s.rate_prev_valid && std::abs(dr) <= dv) ? dr : 0.0;
      const double c = std::clamp(v0 + ff, lo, hi);
      const double w = std::min(p.track_accel, p.amax) * h_s;
      lo = std::max(lo, c - w);
      hi = std::min(hi, c + w);
    }
    lo = std::max(lo, -p.vmax);
    hi = std::min(hi, p.vmax);
    if (lo > hi) {
      lo = hi = v0 > 0.0 ? std::max(v0 - dv, p.vmax) : std::min(v0 + dv, -p.vmax);
    }
    if (std::max(lo, pv_lo) <= std::min(hi, pv_hi)) break;
  }
  double wlo = std::max(lo, pv_lo);
  double whi = std::min(hi, pv_hi);
  if (wlo > whi) wlo = whi = (pv_hi < lo) ? lo : hi;
  const double v = std::clamp(vd, wlo, whi);
  shaped = shaped || v != vd;
  double x = s.x + v * h_s;
  if (x > p.max) x = p.max;
  if (x < p.min) x = p.min;
  s.a = (v - v0) / h_s;
  s.v = v;
  s.x = x;
  s.rate_prev = rate;
  s.rate_prev_valid = rate_valid;
  s.off_target = shaped || std::abs(e) > 1e-9 * (p.max - p.min);
  return shaped;
}

std::uint64_t bits(double x) {
  std::uint64_t b;
  static_assert(sizeof b == sizeof x);
  __builtin_memcpy(&b, &x, sizeof b);
  return b;
}

}  // namespace

TEST(Limit3Constants, BitIdenticalToDerivingThemEveryStep) {
  std::mt19937_64 rng(20261215);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  long steps = 0, bound_used = 0;
  for (int run = 0; run < 400; ++run) {
    Limit3Params p;
    const double range = std::pow(10.0, -1.0 + 2.0 * u01(rng));  // 0.1 … 10
    p.min = -range * (0.5 + u01(rng));
    p.max = range * (0.5 + u01(rng));
    p.vmax = range * std::pow(10.0, -2.0 + 2.5 * u01(rng));
    p.amax = p.vmax * std::pow(10.0, -1.0 + 2.5 * u01(rng));
    p.braking_accel = p.amax * (0.1 + u01(rng));  // sometimes above amax
    p.track_gain_per_s = 0.5 + 10.0 * u01(rng);
    p.track_accel = p.amax * u01(rng);
    // Mostly 1 ms; sometimes long steps, where dv may exceed vmax (no bound then).
    const double h = run % 5 == 4 ? 0.001 + 0.05 * u01(rng) : 0.001;
    const Limit3Constants c = limit3_constants(p, h);
    bound_used += c.bound_ok ? 1 : 0;
    Limit3State a, b;
    a.x = b.x = p.min + (p.max - p.min) * u01(rng);
    double target = 0.0;
    for (int k = 0; k < 3000; ++k) {
      const double r = u01(rng);
      double rate = 0.0;
      if (r < 0.002) {
        target = std::numeric_limits<double>::quiet_NaN();
      } else if (r < 0.02) {
        target = (p.min + (p.max - p.min) * u01(rng)) * 1.3;  // a jump, maybe out of range
      } else {
        // A sine-ish wander with its own rate, reaching the ends now and then.
        rate = p.vmax * 2.0 * (u01(rng) - 0.5) * (run % 3 == 0 ? 3.0 : 0.8);
        if (!std::isfinite(target)) target = a.x;
        target += rate * h;
      }
      const bool sa = ref_limit3_step(p, a, target, rate, h);
      const bool sb = limit3_step(p, c, b, target, rate);
      ASSERT_EQ(sa, sb) << "run " << run << " step " << k;
      ASSERT_EQ(bits(a.x), bits(b.x)) << "run " << run << " step " << k;
      ASSERT_EQ(bits(a.v), bits(b.v)) << "run " << run << " step " << k;
      ASSERT_EQ(bits(a.a), bits(b.a)) << "run " << run << " step " << k;
      ASSERT_EQ(a.off_target, b.off_target);
      ASSERT_EQ(bits(a.rate_prev), bits(b.rate_prev));
      ASSERT_EQ(a.rate_prev_valid, b.rate_prev_valid);
      // The one-call form gives the same too.
      Limit3State c1 = a;
      Limit3State c2 = a;
      ref_limit3_step(p, c1, target, rate, h);
      limit3_step(p, c2, target, rate, h);
      ASSERT_EQ(bits(c1.v), bits(c2.v));
      ++steps;
    }
  }
  EXPECT_GT(bound_used, 200);
  std::printf("limit3: %ld steps bit-identical, %ld of 400 parameter sets with the bound\n", steps,
              bound_used);
}

TEST(Limit3Constants, BrakingBoundNeverOverstatesTheCurve) {
  // Wherever braking_velocity_at_least says so, the curve is at least v — sampled on the
  // threshold itself (d just above the bound's distance) and everywhere beyond, K = v/(a·h)
  // from 1e-3 to 1e6.
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  long checked = 0;
  double worst_margin = std::numeric_limits<double>::infinity();  // (curve − v)/(a·h)
  for (int i = 0; i < 200000; ++i) {
    const double a = std::pow(10.0, -3.0 + 6.0 * u01(rng));
    const double h = std::pow(10.0, -5.0 + 3.0 * u01(rng));
    const double k = std::pow(10.0, -3.0 + 9.0 * u01(rng));
    const double v = k * a * h;
    const double d_bound = v * v / (2.0 * a) + v * h + a * h * h;
    const double d =
        i % 2 ? std::nextafter(d_bound, 2 * d_bound) : d_bound * (1.0 + 3.0 * u01(rng));
    if (!detail::braking_velocity_at_least(d, v, a, h)) continue;
    const double curve = braking_velocity(d, a, h);
    ASSERT_GE(curve, v) << "a " << a << " h " << h << " v " << v << " d " << d;
    worst_margin = std::min(worst_margin, (curve - v) / (a * h));
    ++checked;
  }
  EXPECT_GT(checked, 150000);
  EXPECT_TRUE(detail::braking_velocity_at_least(0.0, 0.0, 1.0, 1e-3));  // v ≤ 0: always
  EXPECT_TRUE(detail::braking_velocity_at_least(0.0, -1.0, 1.0, 1e-3));
  EXPECT_FALSE(detail::braking_velocity_at_least(1e-9, 1.0, 1.0, 1e-3));
  std::printf("braking bound: %ld cases, smallest margin %.3f·a·h\n", checked, worst_margin);
}
