// One wheel corner with a prescribed contact-point velocity (an infinitely heavy chassis):
// the transient model converges to the steady-state Magic Formula at speed, builds force over
// the relaxation length, has the stated signs, is exactly quiet at rest, its brake sticks at
// exactly omega = 0, it never allocates and it stays finite for any input.

#include "drivesim/vehicle/wheel.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>

#include "alloc_counter.hpp"
#include "drivesim/rt/cpu_features.hpp"

namespace {

using namespace drivesim::vehicle;

const MagicFormulaParams& tyre() {
  static const MagicFormulaParams p =
      load_tire(DRIVESIM_SOURCE_DIR "/config/tires/sedan_205_55r16.toml");
  return p;
}

constexpr double kDt = 0.001;  // [s]

struct Rig {
  WheelParams wp;
  WheelState s;
  WheelInput in;
  WheelOutput out;
  Rig() { in.fz_n = 4000; }
  void roll_at(double vx) { s.omega_radps = vx / effective_rolling_radius_m(tyre(), in.fz_n); }
  void run(double seconds, double dt = kDt) {
    const int n = static_cast<int>(std::lround(seconds / dt));
    for (int i = 0; i < n; ++i) {
      ASSERT_EQ(step_wheel(wp, tyre(), s, in, dt, out), WheelStatus::kOk);
    }
  }
  double kinematic_slip() const {
    return (s.omega_radps * out.effective_radius_m - in.vx_mps) / std::abs(in.vx_mps);
  }
};

TEST(Wheel, SteadyDriveAndBrakeRecoverTheMagicFormulaAtSpeed) {
  for (double torque : {400.0, -600.0}) {  // drive 400 N·m; brake capacity 600 N·m
    Rig r;
    r.in.vx_mps = 20;
    r.roll_at(20);
    if (torque > 0) {
      r.in.drive_torque_nm = torque;
    } else {
      r.in.brake_torque_capacity_nm = -torque;
    }
    r.run(4.0);
    const double kappa = r.kinematic_slip();
    const double mf = magic_formula(tyre(), 4000, kappa, 0.0, 1.0).fx_n;
    EXPECT_NEAR(r.out.fx_n, mf, 2e-3 * std::abs(mf)) << torque;
    EXPECT_NEAR(r.out.kappa, kappa, 1e-4) << torque;
    // And the wheel is in equilibrium: Rl·Fx balances the torque less the rolling resistance.
    const double rr = rolling_resistance_moment_nm(tyre(), 4000, 20);
    const double expect = (torque - rr) / r.out.loaded_radius_m;
    EXPECT_NEAR(r.out.fx_n, expect, 1e-3 * std::abs(expect)) << torque;
    EXPECT_GT(kappa * torque, 0.0) << torque;  // driving slip > 0, braking slip < 0
  }
}

TEST(Wheel, SteadyCorneringRecoversTheMagicFormulaAtSpeed) {
  Rig r;
  const double alpha = 0.05;
  r.in.vx_mps = 20;
  r.in.vy_mps = -20 * std::tan(alpha);  // contact moving to the right of the heading
  r.roll_at(20);
  r.run(3.0);
  const auto mf = magic_formula(tyre(), 4000, r.kinematic_slip(), alpha, 1.0);
  EXPECT_NEAR(r.out.alpha_rad, alpha, 1e-4);
  EXPECT_NEAR(r.out.fy_n, mf.fy_n, 2e-3 * mf.fy_n);
  EXPECT_NEAR(r.out.mz_nm, mf.mz_nm, 2e-3 * std::abs(mf.mz_nm));
  EXPECT_GT(r.out.fy_n, 0.0);
}

TEST(Wheel, SideForceBuildsOverTheRelaxationLength) {
  // First order in travelled distance: Fy(s) = Fy_ss·(1 − exp(−s/sigma_y)) in the linear range.
  // (The implicit decay lengthens it by dt·Vx/2 per sigma: 1.5 % at 20 m/s, 1 ms.)
  for (double vx : {5.0, 20.0}) {
    Rig r;
    r.in.vx_mps = vx;
    r.roll_at(vx);
    r.run(0.1);
    r.in.vy_mps = -vx * std::tan(0.004);
    double travelled = 0, at63 = -1, last_fy = 0;
    const double fy_ss = magic_formula(tyre(), 4000, 0.0, 0.004, 1.0).fy_n;
    const double target = (1 - std::exp(-1.0)) * fy_ss;
    const int n = static_cast<int>(6.0 / vx / kDt);  // ~9 relaxation lengths
    for (int i = 0; i < n; ++i) {
      ASSERT_EQ(step_wheel(r.wp, tyre(), r.s, r.in, kDt, r.out), WheelStatus::kOk);
      if (at63 < 0 && r.out.fy_n >= target) {  // interpolate within the step
        at63 = travelled + vx * kDt * (target - last_fy) / (r.out.fy_n - last_fy);
      }
      travelled += vx * kDt;
      last_fy = r.out.fy_n;
    }
    EXPECT_NEAR(r.out.fy_n, fy_ss, 2e-3 * fy_ss) << vx;
    EXPECT_NEAR(at63, r.out.relaxation_length_y_m, 0.03 * r.out.relaxation_length_y_m) << vx;
    EXPECT_NEAR(r.out.relaxation_length_y_m, 0.68, 0.01);  // Ky/Cy at 4 kN
  }
}

TEST(Wheel, SteeringLeftPushesLeftForwardsAndRightInReverse) {
  const double delta = 0.05;       // front wheel steered left [rad]
  for (double v : {15.0, -5.0}) {  // the car moves straight along its own x at v
    Rig r;
    // The car's velocity (v, 0) seen in the wheel frame rotated left by delta.
    r.in.vx_mps = v * std::cos(delta);
    r.in.vy_mps = -v * std::sin(delta);
    r.roll_at(r.in.vx_mps);
    r.run(3.0);
    if (v > 0) {
      EXPECT_GT(r.out.alpha_rad, 0.0);
      EXPECT_GT(r.out.fy_n, 0.0);   // to the left: the car turns left
      EXPECT_LT(r.out.mz_nm, 0.0);  // aligning: turns the wheel back to the right
      EXPECT_NEAR(r.out.alpha_rad, delta, 1e-3);
    } else {
      // Reversing: the contact slides to the left (vy > 0), the road pushes it right.
      EXPECT_GT(r.in.vy_mps, 0.0);
      EXPECT_LT(r.out.fy_n, 0.0);
      EXPECT_NEAR(r.out.alpha_rad, -delta, 1e-3);
      EXPECT_LT(r.s.omega_radps, 0.0);  // rolling backwards
    }
  }
}

TEST(Wheel, RestIsExactlyQuiet) {
  for (double brake : {0.0, 500.0}) {
    for (double fz : {0.0, 4000.0}) {
      Rig r;
      r.in.fz_n = fz;
      r.in.brake_torque_capacity_nm = brake;
      r.run(10.0);
      EXPECT_EQ(r.s.omega_radps, 0.0);
      EXPECT_EQ(r.s.deflection_x_m, 0.0);
      EXPECT_EQ(r.s.deflection_y_m, 0.0);
      EXPECT_EQ(r.out.fx_n, 0.0);
      EXPECT_EQ(r.out.fy_n, 0.0);
      EXPECT_EQ(r.out.mz_nm, 0.0);
      EXPECT_TRUE(r.out.stuck);
    }
  }
}

TEST(Wheel, BrakeHoldsAgainstTheDriveTorqueExactlyAndSlipsAboveItsCapacity) {
  // A car that cannot move (vx = 0): the brake holds the drive torque exactly, omega == 0.
  Rig r;
  r.in.drive_torque_nm = 200;
  r.in.brake_torque_capacity_nm = 300;
  for (int i = 0; i < 2000; ++i) {
    ASSERT_EQ(step_wheel(r.wp, tyre(), r.s, r.in, kDt, r.out), WheelStatus::kOk);
    ASSERT_EQ(r.out.omega_radps, 0.0) << i;
    ASSERT_TRUE(r.out.stuck) << i;
    ASSERT_NEAR(r.out.friction_torque_nm, -200.0, 1e-9) << i;
  }
  // Above the capacity the wheel turns forward (only), winding the tyre up until the tyre
  // carries the excess, then sticks again: T − Rl·Fx within the Coulomb capacity.
  r.in.drive_torque_nm = 500;
  double omega_max = 0;
  for (int i = 0; i < 2000; ++i) {
    ASSERT_EQ(step_wheel(r.wp, tyre(), r.s, r.in, kDt, r.out), WheelStatus::kOk);
    ASSERT_GE(r.out.omega_radps, 0.0) << i;
    omega_max = std::max(omega_max, r.out.omega_radps);
  }
  EXPECT_GT(omega_max, 0.0);
  EXPECT_TRUE(r.out.stuck);
  EXPECT_EQ(r.out.omega_radps, 0.0);
  // (A wheel at rest holds up to the static capacity, 1 % + 0.01 N·m above the kinetic one.)
  const double capacity = 300 + rolling_resistance_moment_nm(tyre(), 4000, 0);
  const double held = 500 - r.out.fx_n * r.out.loaded_radius_m;
  EXPECT_LE(held, capacity * 1.01 + 0.01 + 1e-6);
  EXPECT_GT(held, capacity - 1.0);  // it stuck as soon as the tyre took up the excess

  // In the air the excess torque spins the wheel up at (T − T_brake)/I exactly.
  Rig air;
  air.in.fz_n = 0;
  air.in.drive_torque_nm = 400;
  air.in.brake_torque_capacity_nm = 300;
  air.run(1.0);
  EXPECT_NEAR(air.s.omega_radps, (400 - 300) / air.wp.spin_inertia_kgm2 * 1.0, 1e-9);
  EXPECT_FALSE(air.out.stuck);
}

TEST(Wheel, BrakeStopsAFreeWheelAtExactlyZeroAndKeepsItThere) {
  // Wheel in the air (no load, no tyre force): I·domega/dt = −T_brake until it stops.
  Rig r;
  r.in.fz_n = 0;
  r.wp.spin_inertia_kgm2 = 1.0;
  r.s.omega_radps = 50;
  r.in.brake_torque_capacity_nm = 100;
  for (int i = 1; i <= 1500; ++i) {
    ASSERT_EQ(step_wheel(r.wp, tyre(), r.s, r.in, kDt, r.out), WheelStatus::kOk);
    const double t = i * kDt;
    if (t < 0.5 - 1e-9) {
      ASSERT_NEAR(r.out.omega_radps, 50 - 100 * t, 1e-9) << i;
      ASSERT_NEAR(r.out.friction_torque_nm, -100, 1e-9) << i;
    } else {
      ASSERT_EQ(r.out.omega_radps, 0.0) << i;  // exactly: no creep, no sign flip
      ASSERT_TRUE(r.out.stuck) << i;
    }
  }
}

TEST(Wheel, FreeWheelAcceleratesAtTorqueOverInertia) {
  Rig r;
  r.in.fz_n = 0;
  r.wp.spin_inertia_kgm2 = 0.8;
  r.in.drive_torque_nm = 10;
  r.run(2.0);
  EXPECT_NEAR(r.s.omega_radps, 10 / 0.8 * 2.0, 1e-9);
}

TEST(Wheel, ALoadedWheelAtRestWindsTheTyreUpAndSettles) {
  // Drive torque against a car that cannot move (vx = 0): the wheel turns until the tyre
  // spring carries the torque, then rests (rolling resistance sticks it at exactly 0).
  Rig r;
  r.in.drive_torque_nm = 100;
  r.run(1.0);
  EXPECT_EQ(r.out.omega_radps, 0.0);
  EXPECT_TRUE(r.out.stuck);
  // Rl·Fx balances the torque to within the static rolling-resistance capacity.
  const double rr_static = 1.01 * rolling_resistance_moment_nm(tyre(), 4000, 0) + 0.01;
  EXPECT_GE(r.out.fx_n * r.out.loaded_radius_m, 100 - rr_static - 1e-6);
  EXPECT_LE(r.out.fx_n * r.out.loaded_radius_m, 100 + rr_static + 1e-6);
  // The tyre spring: about Fx/Cx of deflection.
  EXPECT_NEAR(r.s.deflection_x_m, r.out.fx_n / tyre().tr.longitudinal_stiffness_n_per_m,
              0.02 * r.s.deflection_x_m);
}

TEST(Wheel, InvalidInputsLeaveTheStateUnchanged) {
  Rig r;
  r.in.vx_mps = 10;
  r.roll_at(10);
  r.run(0.2);
  const WheelState before = r.s;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  struct Case {
    WheelInput in;
    double dt;
  };
  WheelInput base = r.in;
  WheelInput a = base, b = base, c = base, d = base;
  a.fz_n = nan;
  b.vx_mps = inf;
  c.mu = nan;
  d.drive_torque_nm = -inf;
  for (const Case& k : {Case{a, kDt}, Case{b, kDt}, Case{c, kDt}, Case{d, kDt}, Case{base, 0.0},
                        Case{base, -kDt}, Case{base, 0.2}, Case{base, nan}}) {
    EXPECT_EQ(step_wheel(r.wp, tyre(), r.s, k.in, k.dt, r.out), WheelStatus::kInvalidInput);
    EXPECT_EQ(r.s.omega_radps, before.omega_radps);
    EXPECT_EQ(r.s.deflection_x_m, before.deflection_x_m);
    EXPECT_EQ(r.out.fx_n, 0.0);
  }
}

// Each of the nine inputs and state values checked for finiteness (one test of a sum in the
// step) rejects +inf, -inf and NaN on its own, and the state stays as it was.
TEST(Wheel, EachNonFiniteInputOrStateValueIsRejected) {
  Rig r;
  r.in.vx_mps = 10;
  r.roll_at(10);
  r.run(0.2);
  const WheelState before = r.s;
  for (double bad :
       {std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity(),
        std::numeric_limits<double>::quiet_NaN()}) {
    for (int field = 0; field < 9; ++field) {
      WheelInput in = r.in;
      WheelState s = before;
      double* const slots[9] = {&in.fz_n,
                                &in.vx_mps,
                                &in.vy_mps,
                                &in.drive_torque_nm,
                                &in.brake_torque_capacity_nm,
                                &in.mu,
                                &s.omega_radps,
                                &s.deflection_x_m,
                                &s.deflection_y_m};
      *slots[field] = bad;
      const WheelState given = s;
      EXPECT_EQ(step_wheel(r.wp, tyre(), s, in, kDt, r.out), WheelStatus::kInvalidInput)
          << field << " " << bad;
      // Unchanged to the bit (a NaN put into the state stays that NaN).
      EXPECT_EQ(std::memcmp(&s.omega_radps, &given.omega_radps, sizeof(double)), 0) << field;
      EXPECT_EQ(std::memcmp(&s.deflection_x_m, &given.deflection_x_m, sizeof(double)), 0) << field;
      EXPECT_EQ(std::memcmp(&s.deflection_y_m, &given.deflection_y_m, sizeof(double)), 0) << field;
      EXPECT_EQ(s.stuck, given.stuck) << field;
      EXPECT_EQ(r.out.fx_n, 0.0) << field;
      EXPECT_EQ(r.out.fy_n, 0.0) << field;
    }
  }
}

// A deterministic pseudo-random sequence (64-bit LCG).
struct Lcg {
  std::uint64_t x = 0x9E3779B97F4A7C15ull;
  double uniform(double lo, double hi) {
    x = x * 6364136223846793005ull + 1442695040888963407ull;
    return lo + (hi - lo) * static_cast<double>(x >> 11) / 9007199254740992.0;
  }
};

TEST(Wheel, AnyInputAtAnyStepStaysFiniteAndWithinFriction) {
  Lcg rnd;
  for (double dt : {1e-4, 1e-3, 1e-2, 0.1}) {
    Rig r;
    for (int i = 0; i < 20000; ++i) {
      if (i % 50 == 0) {  // hold each input for 50 steps
        r.in.fz_n = rnd.uniform(-1000, 2 * tyre().dim.max_load_n);
        r.in.vx_mps = rnd.uniform(-70, 70) * (rnd.uniform(0, 1) < 0.2 ? 0.0 : 1.0);
        r.in.vy_mps = rnd.uniform(-10, 10) * (rnd.uniform(0, 1) < 0.3 ? 0.0 : 1.0);
        r.in.drive_torque_nm = rnd.uniform(-3000, 3000);
        r.in.brake_torque_capacity_nm = rnd.uniform(-100, 5000);
        r.in.mu = rnd.uniform(-0.1, 1.5);
      }
      ASSERT_EQ(step_wheel(r.wp, tyre(), r.s, r.in, dt, r.out), WheelStatus::kOk) << dt << " " << i;
      const MfCoefficients c = mf_coefficients(tyre(), r.in.fz_n, r.in.mu);
      ASSERT_TRUE(std::isfinite(r.out.mz_nm) && std::isfinite(r.out.omega_radps));
      ASSERT_LE(std::abs(r.out.fx_n), c.dx_n * (1 + 1e-9) + 1e-9) << dt << " " << i;
      ASSERT_LE(std::abs(r.out.fy_n), c.dy_n * (1 + 1e-9) + 1e-9) << dt << " " << i;
    }
  }
}

TEST(Wheel, AvxAndBaselineVariantsOfTheStepGiveTheSameBits) {
  // step_wheel() runs its AVX2 variant where the CPU has it (rt::kUseAvx2) and the baseline
  // x86-64 one elsewhere. With the same libmvec functions (the baseline variant calls the 4-lane
  // ones through its AVX2 wrappers when kUseAvx2 is set) and no FMA, both give the same bits for
  // random inputs and states over the whole input range, rejections included.
  if (!drivesim::rt::kUseAvx2) {
    std::printf("no AVX2 here (or DRIVESIM_NO_AVX2=1): both calls run the baseline variant\n");
  }
  Lcg rnd;
  const auto bits = [](double v) {
    std::uint64_t b;
    std::memcpy(&b, &v, sizeof b);
    return b;
  };
  int compared = 0;
  for (double dt : {1e-4, 1e-3, 1e-2, 0.1}) {
    Rig a, b;
    for (int i = 0; i < 20000; ++i) {
      if (i % 50 == 0) {  // hold each input for 50 steps
        a.in.fz_n = rnd.uniform(-1000, 2 * tyre().dim.max_load_n);
        a.in.vx_mps = rnd.uniform(-70, 70) * (rnd.uniform(0, 1) < 0.2 ? 0.0 : 1.0);
        a.in.vy_mps = rnd.uniform(-10, 10) * (rnd.uniform(0, 1) < 0.3 ? 0.0 : 1.0);
        a.in.drive_torque_nm = rnd.uniform(-3000, 3000);
        a.in.brake_torque_capacity_nm = rnd.uniform(-100, 5000);
        a.in.mu = rnd.uniform(-0.1, 1.5);
        b.in = a.in;
      }
      const WheelStatus sa = detail::step_wheel_variant(a.wp, tyre(), a.s, a.in, dt, a.out, true);
      const WheelStatus sb = detail::step_wheel_variant(b.wp, tyre(), b.s, b.in, dt, b.out, false);
      ASSERT_EQ(sa, sb) << dt << " " << i;
      const double va[] = {
          a.out.fx_n,      a.out.fy_n,         a.out.mz_nm,       a.out.my_nm,
          a.out.kappa,     a.out.alpha_rad,    a.out.omega_radps, a.out.effective_radius_m,
          a.s.omega_radps, a.s.deflection_x_m, a.s.deflection_y_m};
      const double vb[] = {
          b.out.fx_n,      b.out.fy_n,         b.out.mz_nm,       b.out.my_nm,
          b.out.kappa,     b.out.alpha_rad,    b.out.omega_radps, b.out.effective_radius_m,
          b.s.omega_radps, b.s.deflection_x_m, b.s.deflection_y_m};
      for (std::size_t k = 0; k < std::size(va); ++k) {
        ASSERT_EQ(bits(va[k]), bits(vb[k])) << "dt " << dt << " step " << i << " value " << k;
      }
      ASSERT_EQ(a.s.stuck, b.s.stuck);
      ++compared;
    }
  }
  EXPECT_EQ(compared, 80000);
  // A rejected step (non-finite input) the same way in both.
  Rig a, b;
  a.in.vx_mps = b.in.vx_mps = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(detail::step_wheel_variant(a.wp, tyre(), a.s, a.in, kDt, a.out, true),
            WheelStatus::kInvalidInput);
  EXPECT_EQ(detail::step_wheel_variant(b.wp, tyre(), b.s, b.in, kDt, b.out, false),
            WheelStatus::kInvalidInput);
}

TEST(Wheel, TheStepNeverAllocates) {
  // Eigen is not used on this path; a malloc hook counts every heap allocation.
  Rig r;
  r.in.vx_mps = 12;
  r.roll_at(12);
  drivesim::test::alloc_counting(true);
  const std::uint64_t before = drivesim::test::alloc_count();
  for (int i = 0; i < 20000; ++i) {
    r.in.drive_torque_nm = (i / 1000) % 2 ? 300 : 0;
    r.in.brake_torque_capacity_nm = (i / 3000) % 2 ? 1500 : 0;
    r.in.vy_mps = 0.3 * std::sin(i * 1e-3);
    r.in.vx_mps = i > 15000 ? 0.0 : 12.0;
    step_wheel(r.wp, tyre(), r.s, r.in, kDt, r.out);
    const auto f = magic_formula(tyre(), 4000, 0.05, 0.02, 1.0);
    (void)f;
  }
  const std::uint64_t after = drivesim::test::alloc_count();
  drivesim::test::alloc_counting(false);
  EXPECT_EQ(after - before, 0u);
}

}  // namespace
