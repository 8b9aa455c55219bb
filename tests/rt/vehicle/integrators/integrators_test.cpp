// The integrators on problems with known solutions: order of accuracy, stability limits on the
// real axis, phase and amplitude error on the harmonic oscillator against the theoretical
// principal root, start-up, reset and history restarts.

#include "drivesim/vehicle/integrators.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <cstring>
#include <string>
#include <vector>

using namespace drivesim::vehicle;

namespace {

using V1 = Eigen::Matrix<double, 1, 1>;
using V2 = Eigen::Matrix<double, 2, 1>;

std::string name_of(Integrator m) { return std::string(integrator_name(m)); }

// y' = -y from y(0) = 1 to t = T: error at T.
double decay_error(Integrator m, double T, int n) {
  IntegratorState<1> h;
  V1 y = V1::Constant(1.0);
  const double dt = T / n;
  for (int i = 0; i < n; ++i) integrate(m, h, y, dt, [](const V1& v) { return V1(-v); });
  return std::abs(y[0] - std::exp(-T));
}

// q' = ω p, p' = -ω q from (1, 0) for one period: error norm at the end.
double oscillator_error(Integrator m, int n) {
  const double T = 2.0 * M_PI;
  IntegratorState<2> h;
  V2 x(1.0, 0.0);
  const double dt = T / n;
  auto f = [](const V2& v) { return V2(v[1], -v[0]); };
  for (int i = 0; i < n; ++i) integrate(m, h, x, dt, f);
  return (x - V2(1.0, 0.0)).norm();
}

double observed_order(double e_coarse, double e_fine) { return std::log2(e_coarse / e_fine); }

TEST(Integrators, NamesRoundTripAndOrders) {
  for (Integrator m : kAllIntegrators) {
    const auto back = parse_integrator(integrator_name(m));
    ASSERT_TRUE(back.has_value()) << name_of(m);
    EXPECT_EQ(*back, m);
  }
  EXPECT_FALSE(parse_integrator("RK4").has_value());
  EXPECT_FALSE(parse_integrator("ab5").has_value());
  EXPECT_FALSE(parse_integrator("").has_value());
  EXPECT_EQ(integrator_order(Integrator::kEuler), 1);
  EXPECT_EQ(integrator_order(Integrator::kAb3), 3);
  EXPECT_EQ(evaluations_per_step(Integrator::kAb4), 1);
  EXPECT_EQ(max_evaluations_per_step(Integrator::kAb4), 4);
  EXPECT_EQ(evaluations_per_step(Integrator::kRk4), 4);
}

TEST(Integrators, OrderOfAccuracyOnExponentialDecay) {
  for (Integrator m : kAllIntegrators) {
    const int p = integrator_order(m);
    std::vector<double> e;
    for (int n : {20, 40, 80, 160}) e.push_back(decay_error(m, 2.0, n));
    for (std::size_t i = 0; i + 1 < e.size(); ++i) {
      // Halving dt divides the error by ~2^p.
      EXPECT_NEAR(observed_order(e[i], e[i + 1]), p, 0.15)
          << name_of(m) << " n=" << (20 << i) << " e=" << e[i] << " → " << e[i + 1];
    }
  }
}

TEST(Integrators, OrderOfAccuracyOnHarmonicOscillator) {
  for (Integrator m : kAllIntegrators) {
    const int p = integrator_order(m);
    std::vector<double> e;
    for (int n : {80, 160, 320, 640}) e.push_back(oscillator_error(m, n));
    for (std::size_t i = 0; i + 1 < e.size(); ++i) {
      EXPECT_NEAR(observed_order(e[i], e[i + 1]), p, 0.15)
          << name_of(m) << " n=" << (80 << i) << " e=" << e[i] << " → " << e[i + 1];
    }
  }
}

// Is y' = λy (λ = -1) stable with step h? Bounded after many steps from y = 1.
bool decay_stable(Integrator m, double h) {
  IntegratorState<1> st;
  V1 y = V1::Constant(1.0);
  for (int i = 0; i < 20000; ++i) {
    integrate(m, st, y, h, [](const V1& v) { return V1(-v); });
    if (!std::isfinite(y[0]) || std::abs(y[0]) > 1e6) return false;
  }
  return std::abs(y[0]) <= 1.0;
}

double real_axis_limit(Integrator m) {
  double lo = 0.01, hi = 0.01;
  while (decay_stable(m, hi)) {
    lo = hi;
    hi *= 2.0;
  }
  for (int i = 0; i < 50; ++i) {
    const double mid = 0.5 * (lo + hi);
    (decay_stable(m, mid) ? lo : hi) = mid;
  }
  return lo;
}

TEST(IntegratorStability, RealAxisLimitsMatchTheory) {
  struct Case {
    Integrator m;
    double limit;  // |hλ| on the negative real axis
  };
  // Euler and Heun |1 + z (+ z²/2)| ≤ 1 → 2; AB2 1; AB3 6/11; AB4 3/10; RK4 2.7853.
  const Case cases[] = {{Integrator::kEuler, 2.0},        {Integrator::kHeun, 2.0},
                        {Integrator::kAb2, 1.0},          {Integrator::kAb3, 6.0 / 11.0},
                        {Integrator::kAb4, 0.3},          {Integrator::kRk4, 2.785293563}};
  for (const Case& c : cases) {
    const double got = real_axis_limit(c.m);
    EXPECT_NEAR(got, c.limit, 0.05 * c.limit) << name_of(c.m);
    EXPECT_NEAR(got, c.limit, 0.01 * c.limit) << name_of(c.m) << " (within 1 % in fact)";
  }
}

// The principal root ζ(z) of the method's stability polynomial for z = hλ: one step multiplies
// an eigen-component by ζ.
std::complex<double> principal_root(Integrator m, std::complex<double> z) {
  using C = std::complex<double>;
  switch (m) {
    case Integrator::kEuler: return 1.0 + z;
    case Integrator::kHeun: return 1.0 + z + z * z / 2.0;
    case Integrator::kRk4: return 1.0 + z + z * z / 2.0 + z * z * z / 6.0 + z * z * z * z / 24.0;
    default: break;
  }
  std::vector<double> beta;
  if (m == Integrator::kAb2) beta = {3.0 / 2, -1.0 / 2};
  if (m == Integrator::kAb3) beta = {23.0 / 12, -16.0 / 12, 5.0 / 12};
  if (m == Integrator::kAb4) beta = {55.0 / 24, -59.0 / 24, 37.0 / 24, -9.0 / 24};
  const int k = static_cast<int>(beta.size());
  // ζ^k − ζ^{k−1} − z Σ β_j ζ^{k−1−j} = 0, Newton from e^z.
  C r = std::exp(z);
  for (int it = 0; it < 50; ++it) {
    C p = std::pow(r, k) - std::pow(r, k - 1);
    C dp = static_cast<double>(k) * std::pow(r, k - 1) -
           static_cast<double>(k - 1) * std::pow(r, k - 2);
    for (int j = 0; j < k; ++j) {
      const int e = k - 1 - j;
      p -= z * beta[j] * std::pow(r, e);
      if (e > 0) dp -= z * beta[j] * static_cast<double>(e) * std::pow(r, e - 1);
    }
    r -= p / dp;
  }
  return r;
}

TEST(Integrators, OscillatorPhaseAndAmplitudeMatchThePrincipalRoot) {
  const double theta = 0.1;  // ω·h [rad per step]
  const int steps = 1000;
  for (Integrator m : kAllIntegrators) {
    IntegratorState<2> h;
    V2 x(1.0, 0.0);  // q = cos, p = −sin: the angle atan2(−p, q) advances by θ per step
    auto f = [](const V2& v) { return V2(v[1], -v[0]); };
    double angle = 0.0;
    for (int i = 0; i < steps; ++i) {
      const double a0 = std::atan2(-x[1], x[0]);
      integrate(m, h, x, theta, f);
      angle += std::remainder(std::atan2(-x[1], x[0]) - a0, 2.0 * M_PI);
    }
    const std::complex<double> zeta = principal_root(m, {0.0, theta});
    const double lag_theory = steps * (theta - std::arg(zeta));  // phase error [rad], + = lags
    const double lag = steps * theta - angle;
    EXPECT_NEAR(lag, lag_theory, 0.02 * std::abs(lag_theory) + 1e-9)
        << name_of(m) << " lag " << lag << " rad, theory " << lag_theory;
    const double gain_theory = std::pow(std::abs(zeta), steps);
    EXPECT_NEAR(x.norm(), gain_theory, 0.02 * std::abs(gain_theory - 1.0) + 1e-9)
        << name_of(m) << " amplitude " << x.norm() << ", theory " << gain_theory;
  }
  // Signs worth knowing: explicit Euler lags and grows, RK4 lags and decays slightly.
  EXPECT_GT(0.1 - std::arg(principal_root(Integrator::kEuler, {0.0, 0.1})), 0.0);
  EXPECT_GT(std::abs(principal_root(Integrator::kEuler, {0.0, 0.1})), 1.0);
  EXPECT_LT(std::abs(principal_root(Integrator::kRk4, {0.0, 0.1})), 1.0);
}

// y' = -y: a reference RK4 step, as the start-up must take it.
V1 rk4_step(const V1& y, double h) {
  auto f = [](const V1& v) { return V1(-v); };
  const V1 k1 = f(y);
  const V1 k2 = f(V1(y + (0.5 * h) * k1));
  const V1 k3 = f(V1(y + (0.5 * h) * k2));
  const V1 k4 = f(V1(y + h * k3));
  return y + h * V1((k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0);
}

TEST(Integrators, AdamsBashforthStartsWithRk4ThenUsesItsFormula) {
  const double h = 0.1;
  auto f = [](const V1& v) { return V1(-v); };
  for (Integrator m : {Integrator::kAb2, Integrator::kAb3, Integrator::kAb4}) {
    const int k = history_length(m);
    IntegratorState<1> st;
    V1 y = V1::Constant(1.0);
    std::vector<double> ys{1.0};
    for (int i = 0; i < k - 1; ++i) {
      const V1 expect = rk4_step(y, h);
      integrate(m, st, y, h, f);
      EXPECT_EQ(y[0], expect[0]) << name_of(m) << " start-up step " << i;
      ys.push_back(y[0]);
    }
    EXPECT_EQ(st.startup_steps, static_cast<std::uint64_t>(k - 1)) << name_of(m);
    // Step k uses the AB formula on f = -y at the last k points.
    const auto fy = [&](int back) { return -ys[ys.size() - 1 - back]; };
    double slope = 0;
    if (k == 2) slope = (3 * fy(0) - fy(1)) / 2;
    if (k == 3) slope = (23 * fy(0) - 16 * fy(1) + 5 * fy(2)) / 12;
    if (k == 4) slope = (55 * fy(0) - 59 * fy(1) + 37 * fy(2) - 9 * fy(3)) / 24;
    const double expect = ys.back() + h * slope;
    integrate(m, st, y, h, f);
    EXPECT_NEAR(y[0], expect, 1e-15) << name_of(m);
    EXPECT_EQ(st.startup_steps, static_cast<std::uint64_t>(k - 1)) << name_of(m);
    EXPECT_EQ(st.steps, static_cast<std::uint64_t>(k)) << name_of(m);
  }
}

TEST(Integrators, StartUpKeepsFullOrderOnAShortHorizon) {
  // Only a few steps, so the start-up is a large part of the run: AB4 must still be 4th order.
  for (Integrator m : {Integrator::kAb3, Integrator::kAb4}) {
    const double e1 = decay_error(m, 0.5, 8);
    const double e2 = decay_error(m, 0.5, 16);
    EXPECT_GT(observed_order(e1, e2), integrator_order(m) - 0.3) << name_of(m);
  }
}

TEST(Integrators, ResetRestartsTheHistory) {
  auto f = [](const V1& v) { return V1(-v); };
  IntegratorState<1> st;
  V1 y = V1::Constant(1.0);
  for (int i = 0; i < 10; ++i) integrate(Integrator::kAb4, st, y, 0.01, f);
  EXPECT_EQ(st.startup_steps, 3u);
  y[0] = 5.0;  // discontinuous change, announced
  st.reset();
  EXPECT_EQ(st.resets, 1u);
  const V1 expect = rk4_step(y, 0.01);
  integrate(Integrator::kAb4, st, y, 0.01, f);
  EXPECT_EQ(y[0], expect[0]);  // the first step after a reset is an RK4 step
  for (int i = 0; i < 10; ++i) integrate(Integrator::kAb4, st, y, 0.01, f);
  EXPECT_EQ(st.startup_steps, 6u);
  EXPECT_EQ(st.state_restarts, 0u);  // reset() said so: not counted as an outside edit
  EXPECT_NEAR(y[0], 5.0 * std::exp(-0.11), 1e-8);  // AB4: ~0.35·h⁵ per step
}

TEST(Integrators, AnOutsideEditOfTheStateIsDetected) {
  auto f = [](const V1& v) { return V1(-v); };
  IntegratorState<1> st;
  V1 y = V1::Constant(1.0);
  for (int i = 0; i < 10; ++i) integrate(Integrator::kAb3, st, y, 0.01, f);
  y[0] = 0.0;  // e.g. the core zeroing velocities after a fault, without reset()
  integrate(Integrator::kAb3, st, y, 0.01, f);
  EXPECT_EQ(st.state_restarts, 1u);
  EXPECT_EQ(st.startup_steps, 3u);  // 2 at the start, 1 after the edit so far
  EXPECT_EQ(y[0], 0.0);
  for (int i = 0; i < 5; ++i) integrate(Integrator::kAb3, st, y, 0.01, f);
  // rebase() accepts an edit the caller vouches for (f does not see it) and keeps the history.
  y[0] += 1e-3;
  st.rebase(y);
  integrate(Integrator::kAb3, st, y, 0.01, f);
  EXPECT_EQ(st.state_restarts, 1u);
  EXPECT_EQ(st.startup_steps, 4u);
}

TEST(Integrators, ADtChangeRestartsTheHistoryAndIsCounted) {
  auto f = [](const V1& v) { return V1(-v); };
  IntegratorState<1> st;
  V1 y = V1::Constant(1.0);
  double t = 0;
  for (int i = 0; i < 20; ++i, t += 0.001) integrate(Integrator::kAb4, st, y, 0.001, f);
  EXPECT_EQ(st.dt_restarts, 0u);
  // An overrun: one step of three periods, then back to one period.
  integrate(Integrator::kAb4, st, y, 0.003, f);
  t += 0.003;
  EXPECT_EQ(st.dt_restarts, 1u);
  for (int i = 0; i < 20; ++i, t += 0.001) integrate(Integrator::kAb4, st, y, 0.001, f);
  EXPECT_EQ(st.dt_restarts, 2u);
  EXPECT_EQ(st.startup_steps, 3u + 1u + 3u);
  EXPECT_NEAR(y[0], std::exp(-t), 1e-12);  // still 4th-order accurate across the change
  // A dt equal within rounding (1 ms computed two ways) is not a change.
  integrate(Integrator::kAb4, st, y, 1e6 * 1e-9, f);
  EXPECT_EQ(st.dt_restarts, 2u);
}

TEST(Integrators, SwitchingMethodsNeedsNoRestart) {
  // Every method records f(x_n), so AB4 continues from an RK4 run without start-up.
  auto f = [](const V1& v) { return V1(-v); };
  IntegratorState<1> st;
  V1 y = V1::Constant(1.0);
  for (int i = 0; i < 5; ++i) integrate(Integrator::kRk4, st, y, 0.01, f);
  for (int i = 0; i < 5; ++i) integrate(Integrator::kAb4, st, y, 0.01, f);
  EXPECT_EQ(st.startup_steps, 0u);
  EXPECT_NEAR(y[0], std::exp(-0.1), 1e-9);
}

TEST(Integrators, SlopeIsTheStepsIncrement) {
  auto f = [](const V2& v) { return V2(v[1], -v[0]); };
  for (Integrator m : kAllIntegrators) {
    IntegratorState<2> st;
    V2 x(1.0, 0.0);
    for (int i = 0; i < 6; ++i) {
      const V2 before = x;
      const V2 k = integrate_slope(m, st, x, 0.05, f);
      EXPECT_LT((x - (before + 0.05 * k)).norm(), 1e-15) << name_of(m);
    }
  }
}

// The overload that takes f(x_n) from the caller (a model that has already evaluated its
// kinematics at x_n): the same steps bit for bit, and f is never called at x_n itself.
TEST(Integrators, ACallerSuppliedFirstStageGivesTheSameStepsWithOneEvaluationLess) {
  for (Integrator m : kAllIntegrators) {
    IntegratorState<2> sa, sb;
    V2 xa(1.0, 0.0), xb(1.0, 0.0);
    int calls_a = 0, calls_b = 0;
    auto fa = [&](const V2& v) {
      ++calls_a;
      return V2(v[1], -v[0]);
    };
    V2 at_xn = V2::Constant(std::nan(""));
    auto fb = [&](const V2& v) {
      ++calls_b;
      EXPECT_NE(v, at_xn) << name_of(m) << ": f evaluated at x_n";
      return V2(v[1], -v[0]);
    };
    for (int i = 0; i < 8; ++i) {
      if (i == 5) {  // a reset restarts both histories the same way
        sa.reset();
        sb.reset();
      }
      const V2 ka = integrate_slope(m, sa, xa, 0.05, fa);
      at_xn = xb;
      const V2 f_xn(xb[1], -xb[0]);
      const V2 kb = integrate_slope(m, sb, xb, 0.05, f_xn, fb);
      EXPECT_EQ(ka, kb) << name_of(m) << " step " << i;
      EXPECT_EQ(xa, xb) << name_of(m) << " step " << i;
    }
    EXPECT_EQ(calls_b, calls_a - 8) << name_of(m);
    // Field by field: IntegratorState<2> has tail padding (16-byte aligned vectors).
    for (std::uint32_t j = 0; j < IntegratorState<2>::kCapacity; ++j) {
      EXPECT_EQ(sa.f[j], sb.f[j]) << name_of(m);
    }
    EXPECT_EQ(sa.x_last, sb.x_last) << name_of(m);
    EXPECT_EQ(sa.head, sb.head) << name_of(m);
    EXPECT_EQ(sa.count, sb.count) << name_of(m);
    EXPECT_EQ(sa.steps, sb.steps) << name_of(m);
    EXPECT_EQ(sa.startup_steps, sb.startup_steps) << name_of(m);
    EXPECT_EQ(sa.resets, sb.resets) << name_of(m);
  }
}

TEST(Integrators, StateIsZeroInitialisedAndByteComparable) {
  IntegratorState<7> a, b;
  EXPECT_EQ(0, std::memcmp(&a, &b, sizeof a));
  // Doubles and 64/32-bit counters only: no padding, so memcmp compares values.
  EXPECT_EQ(sizeof a, (4 + 1) * 7 * sizeof(double) + sizeof(double) + 2 * 4 + 5 * 8);
}

}  // namespace
