// sincos_step (the chassis models' attitude at an integrator stage) against std::sin/std::cos of
// the new angle: the stated bound over every start angle and increment, the fallback beyond the
// series' range, and non-finite angles.

#include "drivesim/vehicle/sincos_step.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <random>

using namespace drivesim::vehicle;

namespace {

constexpr double kBound = 4.5e-16;  // the header's stated error bound (absolute)

struct Worst {
  double s = 0, c = 0;
};

void check(double a0, double a1, Worst& w) {
  const SinCos r = sincos_step(a0, sincos_of(a0), a1);
  w.s = std::max(w.s, std::abs(r.s - std::sin(a1)));
  w.c = std::max(w.c, std::abs(r.c - std::cos(a1)));
}

TEST(SincosStep, WithinTheStatedBoundOverEveryAngleAndIncrement) {
  Worst w;
  std::mt19937_64 gen(20261215);
  // Start angles over several turns (yaw before its wrap, roll and pitch near 0), increments
  // over the whole series range and beyond (the fallback), the smallest included.
  std::uniform_real_distribution<double> angle(-7.0, 7.0);
  std::uniform_real_distribution<double> frac(-1.0, 1.0);
  for (int i = 0; i < 2'000'000; ++i) {
    double a0 = angle(gen);
    if (i % 5 == 1) a0 *= 1e-4;  // near zero, where a0 and a1 can differ in sign
    const double scale = (i % 3 == 0) ? kSincosStepMaxRad : std::pow(10.0, -1.0 - (i % 14));
    const double d = frac(gen) * scale * (i % 7 == 0 ? 3.0 : 1.0);  // also past the range
    check(a0, a0 + d, w);
  }
  // The range's edges and zero.
  for (double a0 : {-M_PI, -1.0, -1e-9, 0.0, 1e-9, 0.5, M_PI_2, M_PI, 6.5}) {
    for (double d : {-kSincosStepMaxRad, -1e-300, 0.0, 1e-300, kSincosStepMaxRad,
                     std::nextafter(kSincosStepMaxRad, 1.0)}) {
      check(a0, a0 + d, w);
    }
  }
  std::printf("sincos_step: worst |error| sin %.3g, cos %.3g (bound %.3g)\n", w.s, w.c, kBound);
  EXPECT_LE(w.s, kBound);
  EXPECT_LE(w.c, kBound);
}

TEST(SincosStep, ExactBeyondTheSeriesRangeAndForNonFiniteAngles) {
  // Beyond the range (a yaw wrapped by 2π, a long step): sincos itself, bit for bit.
  for (double a1 : {0.3, -3.0, 2.0 * M_PI}) {
    const SinCos r = sincos_step(0.0, sincos_of(0.0), a1);
    EXPECT_EQ(r.s, std::sin(a1));
    EXPECT_EQ(r.c, std::cos(a1));
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(std::isnan(sincos_step(0.0, sincos_of(0.0), nan).s));
  // A non-finite start: the new angle's own sincos.
  EXPECT_EQ(sincos_step(nan, sincos_of(nan), 0.1).c, std::cos(0.1));
  // No increment: the known values themselves.
  const SinCos r0 = sincos_of(1.234);
  const SinCos r = sincos_step(1.234, r0, 1.234);
  EXPECT_EQ(r.s, r0.s);
  EXPECT_EQ(r.c, r0.c);
}

}  // namespace
