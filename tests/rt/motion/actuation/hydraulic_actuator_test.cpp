// The hydraulic actuator model: open-loop behaviour against hand calculations, bounds, end stops,
// static equilibrium, robustness of the sub-stepped integration, and the load mapping.
#include "drivesim/motion/hydraulic_actuator.hpp"

#include <gtest/gtest.h>

#include <Eigen/LU>
#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <random>

#include "rig.hpp"

namespace drivesim::motion {
namespace {

using test::kDt;

const HydraulicActuatorParams& params() {
  static const HydraulicActuatorParams p = test::shipped().actuator;
  return p;
}

// Steady velocity under a constant command from rest, no load: the orifice equation's q/A.
TEST(HydraulicActuator, StepCommandMovesAtTheNoLoadVelocity) {
  const HydraulicActuatorParams& p = params();
  for (double u : {1.0, 0.5, 0.2, -0.2, -0.5, -1.0}) {
    // Start at the end the rod moves away from.
    HydraulicActuatorState s =
        actuator_rest_state(p, u > 0 ? p.min_length_m() + 0.02 : p.max_length_m() - 0.02, 0.0);
    double v_sum = 0;
    int n = 0;
    ActuatorOutput o;
    for (int k = 0; k < 200; ++k) {
      o = actuator_step(p, s, u, {}, kDt);
      ASSERT_EQ(o.status, ActuatorStatus::kOk);
      if (k >= 150) {
        v_sum += o.velocity_mps;
        ++n;
      }
    }
    const double v = v_sum / n;
    const double expected = no_load_velocity_mps(p, u);
    // The expectation by hand: k·xv·sqrt(p_s − p_t) with the area balance (see the header).
    const double k = valve_flow_gain(p) * std::abs(u);
    const double aa = cap_area_m2(p), ab = rod_area_m2(p);
    const double by_hand = k * std::sqrt((p.supply_pressure_pa - p.tank_pressure_pa) *
                                         (u > 0 ? aa : ab) / (aa * aa * aa + ab * ab * ab));
    EXPECT_NEAR(std::abs(expected), by_hand, 1e-12);
    EXPECT_NEAR(v, expected, 0.10 * std::abs(expected)) << "u = " << u;
    // And it is the flow through the open metering edge divided by the area it fills.
    const double pin = u > 0 ? o.pressure_a_pa : o.pressure_b_pa;
    const double q_in = k * std::sqrt(p.supply_pressure_pa - pin);
    EXPECT_NEAR(std::abs(v), q_in / (u > 0 ? aa : ab), 0.05 * std::abs(v)) << "u = " << u;
    std::printf("u = %+.1f: v = %+.4f m/s, q/A = %+.4f m/s (%.1f %%)\n", u, v, expected,
                100.0 * (v - expected) / expected);
  }
}

TEST(HydraulicActuator, PressuresStayBetweenZeroAndSupplyUnderStepCommands) {
  const HydraulicActuatorParams& p = params();
  for (double u : {1.0, 0.3, 0.05, -0.05, -0.3, -1.0}) {
    for (double load : {0.0, -1500.0, -4000.0}) {
      HydraulicActuatorState s = actuator_rest_state(p, p.neutral_length_m, load);
      double lo = 1e30, hi = -1e30;
      // 1.5 s: the rod travels into the end stop and stays there.
      for (int k = 0; k < 1500; ++k) {
        const ActuatorOutput o = actuator_step(p, s, u, {150.0, load}, kDt);
        lo = std::min({lo, o.pressure_a_pa, o.pressure_b_pa});
        hi = std::max({hi, o.pressure_a_pa, o.pressure_b_pa});
      }
      EXPECT_GE(lo, 0.0) << "u " << u << " load " << load;
      EXPECT_LE(hi, p.supply_pressure_pa) << "u " << u << " load " << load;
    }
  }
}

// An abrupt reversal at full speed decelerates the load on the oil: the braking chamber goes above
// supply (bounded by the relief valves) and the other cavitates (bounded at 0).
TEST(HydraulicActuator, ReversalAtFullSpeedIsBoundedByReliefAndCavitation) {
  const HydraulicActuatorParams& p = params();
  HydraulicActuatorState s = actuator_rest_state(p, p.min_length_m() + 0.01, -1500.0);
  double lo = 1e30, hi = -1e30;
  for (int k = 0; k < 600; ++k) {
    const ActuatorOutput o = actuator_step(p, s, k < 200 ? 1.0 : -1.0, {150.0, -1500.0}, kDt);
    ASSERT_EQ(o.status, ActuatorStatus::kOk);
    lo = std::min({lo, o.pressure_a_pa, o.pressure_b_pa});
    hi = std::max({hi, o.pressure_a_pa, o.pressure_b_pa});
  }
  EXPECT_GE(lo, 0.0);
  EXPECT_LE(hi, p.relief_pressure_pa);
  EXPECT_GT(hi, p.supply_pressure_pa);  // the physics is there: this is not a clamp at supply
}

TEST(HydraulicActuator, EndStopsHoldAgainstFullCommandAndLoad) {
  const HydraulicActuatorParams& p = params();
  const double stall_out = p.supply_pressure_pa * cap_area_m2(p);
  for (double u : {1.0, -1.0}) {
    for (double load : {0.0, -3000.0, 3000.0}) {
      HydraulicActuatorState s = actuator_rest_state(p, p.neutral_length_m, load);
      double worst_past = 0.0, impact_speed = 0.0;
      for (int k = 0; k < 3000; ++k) {
        const ActuatorOutput o = actuator_step(p, s, u, {150.0, load}, kDt);
        worst_past =
            std::max({worst_past, o.length_m - p.max_length_m(), p.min_length_m() - o.length_m});
        if (worst_past <= 0.0) impact_speed = std::abs(o.velocity_mps);
      }
      const ActuatorOutput o = actuator_output(p, s);
      EXPECT_GT(impact_speed, 0.5);  // it hit the stop at speed
      // Through the impact the cushion never gives more than the spring alone would to absorb
      // the kinetic energy (½·m·v² = ½·k·x²) …
      const double m = p.rod_mass_kg + 150.0;
      const double spring_only = std::sqrt(m / p.end_stop_stiffness_n_per_m) * impact_speed;
      EXPECT_LE(worst_past, spring_only + 1e-3) << "u " << u << " load " << load;
      // … and it settles at the static deflection under full stall force plus the load.
      const double stall = u > 0 ? stall_out : p.supply_pressure_pa * rod_area_m2(p);
      const double past = u > 0 ? o.length_m - p.max_length_m() : p.min_length_m() - o.length_m;
      EXPECT_NEAR(past, (stall + (u > 0 ? load : -load)) / p.end_stop_stiffness_n_per_m, 2e-5)
          << "u " << u << " load " << load;
      EXPECT_LT(std::abs(o.velocity_mps), 1e-6);
      // At rest against the stop the forces balance.
      EXPECT_NEAR(o.force_n + load + o.end_stop_force_n - o.friction_force_n, 0.0, 1.0);
      if (u > 0)
        EXPECT_NEAR(o.pressure_a_pa, p.supply_pressure_pa, 0.02e6);
      else
        EXPECT_NEAR(o.pressure_b_pa, p.supply_pressure_pa, 0.02e6);
    }
  }
}

// Under the PID (in the test) the strut comes to rest at its setpoint carrying the payload: the
// hydraulic force equals the load and the velocity vanishes.
TEST(HydraulicActuator, StaticEquilibriumUnderLoad) {
  const ActuationConfig cfg = test::shipped();
  for (double load : {-1500.0, -4000.0, 2000.0}) {
    for (double length : {cfg.actuator.min_length_m() + 0.05, cfg.actuator.neutral_length_m,
                          cfg.actuator.max_length_m() - 0.05}) {
      test::Channel c = test::make_channel(cfg.actuator, length, 0.0);  // not pre-balanced
      pid_enable(c.pid);
      for (int k = 0; k < 4000; ++k) test::tick(cfg, c, length, 0.0, {200.0, load});
      EXPECT_NEAR(c.out.length_m, length, 2e-5) << load << " at " << length;
      EXPECT_LT(std::abs(c.out.velocity_mps), 1e-5);
      EXPECT_NEAR(c.out.force_n, -load, 0.02 * std::abs(load)) << load << " at " << length;
      // Pressures as a hand calculation gives them: p_a·A_a − p_b·A_b = −load.
      const double net = c.out.pressure_a_pa * cap_area_m2(cfg.actuator) -
                         c.out.pressure_b_pa * rod_area_m2(cfg.actuator);
      EXPECT_NEAR(net, c.out.force_n, 1e-6);
    }
  }
}

// With the valve at null the oil column holds the load; only leakage lets it creep.
TEST(HydraulicActuator, NullSpoolHoldsTheLoadUpToLeakageCreep) {
  const HydraulicActuatorParams& p = params();
  HydraulicActuatorState s = actuator_rest_state(p, p.neutral_length_m, -1500.0);
  for (int k = 0; k < 2000; ++k) actuator_step(p, s, 0.0, {200.0, -1500.0}, kDt);
  EXPECT_LT(std::abs(s.velocity_mps), 2e-3);  // mm/s, not a fall
  EXPECT_LT(std::abs(s.length_m - p.neutral_length_m), 5e-3);
}

// The natural frequency of the oil column against a hand calculation.
TEST(HydraulicActuator, HydraulicNaturalFrequencyMatchesHandCalculation) {
  const HydraulicActuatorParams& p = params();
  const double aa = cap_area_m2(p), ab = rod_area_m2(p);
  const double va = p.dead_volume_a_m3 + aa * 0.5 * p.stroke_m;
  const double vb = p.dead_volume_b_m3 + ab * 0.5 * p.stroke_m;
  const double beta = effective_bulk_modulus_pa(p, 7.1e6);
  const double w = std::sqrt(beta * (aa * aa / va + ab * ab / vb) / 212.0);
  EXPECT_NEAR(hydraulic_natural_frequency_radps(p, p.neutral_length_m, 212.0), w, 1e-9 * w);
  EXPECT_GT(w, 150.0);  // 24 Hz …
  EXPECT_LT(w, 300.0);  // … 48 Hz: in the range of motion-platform actuators
  // Entrained air softens the oil at low pressure, not at working pressure.
  EXPECT_LT(effective_bulk_modulus_pa(p, 0.2e6), 0.2e9);
  EXPECT_GT(effective_bulk_modulus_pa(p, 7e6), 1.3e9);
  EXPECT_LE(effective_bulk_modulus_pa(p, 20e6), p.oil_bulk_modulus_pa);
}

// The sub-stepping: a coarse call (5 ms) agrees with five 1 ms calls, and the shipped sub-step
// keeps the stiffest mode well inside the stability limit.
TEST(HydraulicActuator, SubSteppingIsStableAndConsistent) {
  const HydraulicActuatorParams& p = params();
  EXPECT_LE(stiffest_mode_radps(p) * p.substep_s, 0.5);
  HydraulicActuatorState a = actuator_rest_state(p, 1.2, -1500.0), b = a;
  for (int k = 0; k < 400; ++k) {
    const double u = 0.6 * std::sin(0.01 * k * 5);
    actuator_step(p, a, u, {200.0, -1500.0}, 5 * kDt);
    for (int j = 0; j < 5; ++j) actuator_step(p, b, u, {200.0, -1500.0}, kDt);
    ASSERT_NEAR(a.length_m, b.length_m, 2e-4) << k;
  }
  // The same 5 ms calls without sub-steps (one step of 5 ms) go wild: the sub-steps are what
  // makes it work.
  HydraulicActuatorParams coarse = p;
  coarse.substep_s = 5e-3;
  EXPECT_GT(stiffest_mode_radps(coarse) * coarse.substep_s, 2.0);
  HydraulicActuatorState c = actuator_rest_state(coarse, 1.2, -1500.0);
  bool wild = false;
  for (int k = 0; k < 400 && !wild; ++k) {
    const ActuatorOutput o =
        actuator_step(coarse, c, 0.6 * std::sin(0.05 * k), {200.0, -1500.0}, 5 * kDt);
    wild = o.status != ActuatorStatus::kOk || std::abs(o.velocity_mps) > 2.0 ||
           std::abs(o.length_m - a.length_m) > 0.01;
    actuator_step(p, a, 0.6 * std::sin(0.05 * k), {200.0, -1500.0}, 5 * kDt);
  }
  EXPECT_TRUE(wild);
}

TEST(HydraulicActuator, NonFiniteInputsAreSafe) {
  const HydraulicActuatorParams& p = params();
  HydraulicActuatorState s = actuator_rest_state(p, 1.3, -1500.0);
  s.spool = 0.5;
  ActuatorOutput o = actuator_step(p, s, std::nan(""), {200.0, -1500.0}, kDt);
  EXPECT_EQ(o.status, ActuatorStatus::kNonFiniteInput);
  EXPECT_LT(std::abs(s.spool), 0.5);  // heading for null
  o = actuator_step(p, s, 0.0, {std::nan(""), 1.0}, kDt);
  EXPECT_EQ(o.status, ActuatorStatus::kNonFiniteInput);
  EXPECT_TRUE(std::isfinite(s.length_m) && std::isfinite(s.pressure_a_pa));
  // A corrupted state is not propagated.
  HydraulicActuatorState bad = s;
  bad.velocity_mps = std::nan("");
  const HydraulicActuatorState kept = bad;
  o = actuator_step(p, bad, 0.0, {}, kDt);
  EXPECT_EQ(o.status, ActuatorStatus::kNonFiniteState);
  EXPECT_EQ(bad.length_m, kept.length_m);
}

// ---- The derived model the simulated rig runs ------------------------------------------------

// The tabulated bulk modulus against the exact formula over the whole chamber range [0, relief],
// for the shipped oil and for air contents and polytropic indices around it. The bound stated in
// the header: 1e-8 relative (the shipped oil: ~4e-10).
TEST(BulkModulusTable, WithinItsErrorBoundOverTheWholeRange) {
  for (double a0 : {0.005, 0.001, 0.02, 0.1}) {
    for (double n : {1.0, 1.2, 1.4}) {
      HydraulicActuatorParams p = params();
      p.entrained_air_fraction = a0;
      p.air_polytropic_index = n;
      const ActuatorModel m = make_actuator_model(p);
      ASSERT_TRUE(m.bulk.built);
      double worst = 0, at = 0;
      constexpr int kSamples = 400000;  // ~390 per interval, plus every node below
      for (int i = 0; i <= kSamples; ++i) {
        const double pr = p.relief_pressure_pa * i / kSamples;
        const double e =
            std::abs(bulk_modulus_tabulated_pa(m, pr) / effective_bulk_modulus_pa(p, pr) - 1.0);
        if (e > worst) worst = e, at = pr;
      }
      for (int i = 0; i <= BulkModulusTable::kIntervals; ++i) {  // the nodes themselves
        const double w = m.bulk.w0 + i / m.bulk.inv_dw;
        const double pr = std::clamp(w * w - p.atmospheric_pressure_pa, 0.0, p.relief_pressure_pa);
        worst = std::max(
            worst,
            std::abs(bulk_modulus_tabulated_pa(m, pr) / effective_bulk_modulus_pa(p, pr) - 1.0));
      }
      EXPECT_LT(worst, 1e-8) << "air " << a0 << ", n " << n << ", worst at " << at << " Pa";
      if (a0 == 0.005 && n == 1.4) {
        EXPECT_LT(worst, 1e-9);
        std::printf("bulk-modulus table, shipped oil: max relative error %.2g (at %.0f Pa)\n",
                    worst, at);
      }
    }
  }
  // Outside the range (only a state set from outside), and without air: the exact formula.
  const ActuatorModel m = make_actuator_model(params());
  for (double pr : {-1e5, params().relief_pressure_pa * 1.5})
    EXPECT_EQ(bulk_modulus_tabulated_pa(m, pr), effective_bulk_modulus_pa(params(), pr));
  HydraulicActuatorParams no_air = params();
  no_air.entrained_air_fraction = 0.0;
  const ActuatorModel ma = make_actuator_model(no_air);
  EXPECT_FALSE(ma.bulk.built);
  EXPECT_EQ(bulk_modulus_tabulated_pa(ma, 5e6), no_air.oil_bulk_modulus_pa);
}

// The friction shortcuts (tanh saturated, Stribeck peak below a quarter ulp) give exactly the
// full formula's force, just beyond the speeds where they start and far beyond.
TEST(DerivedModel, FrictionShortcutsAreBitIdentical) {
  const HydraulicActuatorParams& p = params();
  const ActuatorConstants k = derive_actuator_constants(p);
  ASSERT_GT(k.tanh_saturated_mps, 0.0);
  ASSERT_GT(k.stribeck_negligible_m2ps2, 0.0);
  const double vst = p.stribeck_velocity_m_per_s;
  for (double v : {k.tanh_saturated_mps, 1.0000001 * k.tanh_saturated_mps,
                   std::sqrt(k.stribeck_negligible_m2ps2), 0.05, 0.3, 1.5}) {
    for (double sv : {v, -v}) {
      HydraulicActuatorState s = actuator_rest_state(p, 1.8, -1500.0);
      s.velocity_mps = sv;
      const double full = p.viscous_friction_n_s_per_m * sv +
                          (p.coulomb_friction_n + (p.static_friction_n - p.coulomb_friction_n) *
                                                      std::exp(-(sv * sv) / (vst * vst))) *
                              std::tanh(sv / p.friction_smoothing_m_per_s);
      EXPECT_EQ(actuator_output(p, s).friction_force_n, full) << "v = " << sv;
    }
  }
}

// The rig's step over the derived model (tabulated β) follows the exact step: 20 s of a
// closed-loop-like command history with load changes, from both ends of the stroke.
TEST(DerivedModel, StepFollowsTheExactStep) {
  const HydraulicActuatorParams& p = params();
  const ActuatorModel m = make_actuator_model(p);
  double worst_len = 0, worst_p = 0;
  for (double start : {p.min_length_m() + 0.05, p.max_length_m() - 0.05}) {
    HydraulicActuatorState exact = actuator_rest_state(p, start, -1500.0), fast = exact;
    for (int k = 0; k < 20000; ++k) {
      // Position feedback towards a slow sine (open loop the rod would drift into a stop).
      const double target = p.neutral_length_m + 0.25 * std::sin(0.0015 * k);
      const double u = std::clamp(25.0 * (target - exact.length_m), -1.0, 1.0);
      const ActuatorLoad load{200.0, -1500.0 - 500.0 * std::sin(0.01 * k)};
      const ActuatorOutput a = actuator_step(p, exact, u, load, kDt);
      const ActuatorOutput b = actuator_step(m, fast, u, load, kDt);
      ASSERT_EQ(a.status, b.status);
      worst_len = std::max(worst_len, std::abs(a.length_m - b.length_m));
      worst_p = std::max({worst_p, std::abs(a.pressure_a_pa - b.pressure_a_pa),
                          std::abs(a.pressure_b_pa - b.pressure_b_pa)});
    }
  }
  std::printf("derived-model step vs exact: length %.2g m, pressure %.2g Pa\n", worst_len, worst_p);
  EXPECT_LT(worst_len, 1e-9);
  EXPECT_LT(worst_p, 1.0);
}

// The six-strut step (structure of arrays, vectorised) gives every strut exactly the bits of the
// one-strut step over the same model: random commands (saturated, small, exactly null), loads,
// both end stops and beyond, tick and non-tick steps, a non-finite command and load in one lane,
// chamber pressures set outside the β table's range.
TEST(DerivedModel, SixStrutStepIsBitIdenticalToOneByOne) {
  const HydraulicActuatorParams& p = params();
  const ActuatorModel m = make_actuator_model(p);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  const auto bits = [](double x) { return std::bit_cast<std::uint64_t>(x); };
  std::array<HydraulicActuatorState, kActuatorCount> six;
  for (int i = 0; i < kActuatorCount; ++i) {
    // Spread over the stroke and a little beyond both ends (in the cushions).
    const double len = p.min_length_m() - 0.004 + (p.stroke_m + 0.008) * i / (kActuatorCount - 1);
    six[i] = actuator_rest_state(p, len, -1500.0);
  }
  std::array<HydraulicActuatorState, kActuatorCount> one = six;
  int compared = 0, nonfinite_seen = 0;
  for (int k = 0; k < 6000; ++k) {
    std::array<double, kActuatorCount> u;
    std::array<ActuatorLoad, kActuatorCount> load;
    for (int i = 0; i < kActuatorCount; ++i) {
      const double r = unit(rng);
      // Saturating, small, and exactly null commands (the spool then decays towards 0).
      u[i] = k % 500 < 40 ? 0.0 : (k / 250 + i) % 3 == 0 ? 1.5 * r : 0.05 * r;
      load[i] = {300.0 + 250.0 * unit(rng), -1500.0 + 800.0 * unit(rng)};
    }
    if (k % 997 == 5) u[2] = std::nan("");
    if (k % 991 == 7) load[4].force_n = INFINITY;
    // Pressures set from outside the β table's range [0, relief] (the exact formula's path).
    if (k % 1009 == 13) {
      six[1].pressure_a_pa = one[1].pressure_a_pa = 1.1 * p.relief_pressure_pa;
      six[3].pressure_b_pa = one[3].pressure_b_pa = -2e5;
    }
    const double dt = k % 7 == 3 ? 2.5e-3 : (k % 1000 == 11 ? 0.0 : kDt);
    std::array<ActuatorOutput, kActuatorCount> out6;
    actuator_step(m, six, u, load, dt, out6);
    for (int i = 0; i < kActuatorCount; ++i) {
      const ActuatorOutput o = actuator_step(m, one[i], u[i], load[i], dt);
      if (o.status != ActuatorStatus::kOk) ++nonfinite_seen;
      ASSERT_EQ(out6[i].status, o.status) << "tick " << k << " strut " << i;
      const double a[] = {out6[i].length_m,         out6[i].velocity_mps, out6[i].pressure_a_pa,
                          out6[i].pressure_b_pa,    out6[i].force_n,      out6[i].friction_force_n,
                          out6[i].end_stop_force_n, out6[i].spool,        six[i].spool,
                          six[i].pressure_a_pa,     six[i].pressure_b_pa, six[i].length_m,
                          six[i].velocity_mps};
      const double b[] = {
          o.length_m,         o.velocity_mps,       o.pressure_a_pa,      o.pressure_b_pa,
          o.force_n,          o.friction_force_n,   o.end_stop_force_n,   o.spool,
          one[i].spool,       one[i].pressure_a_pa, one[i].pressure_b_pa, one[i].length_m,
          one[i].velocity_mps};
      for (std::size_t f = 0; f < std::size(a); ++f)
        ASSERT_EQ(bits(a[f]), bits(b[f])) << "tick " << k << " strut " << i << " field " << f;
      ++compared;
    }
  }
  EXPECT_GT(nonfinite_seen, 0);  // the non-finite paths were exercised
  std::printf("six-strut step: %d strut steps compared bit for bit\n", compared);
}

// The derived model's friction table against the exact formula (libm's tanh and exp) over the
// whole speed range: inside the table (|v| < v_max) and beyond it (the exact saturated values,
// bit for bit), for the shipped seals and two others; the bound each is held to is stated.
TEST(FrictionTable, WithinItsErrorBoundOverTheWholeRange) {
  struct Case {
    double vs, vst, fc, fs, force_bound_n, slope_bound;
  };
  const HydraulicActuatorParams shipped = params();
  for (const Case c : {Case{shipped.friction_smoothing_m_per_s, shipped.stribeck_velocity_m_per_s,
                            shipped.coulomb_friction_n, shipped.static_friction_n, 5e-9, 2e-5},
                       Case{0.002, 0.01, 300.0, 500.0, 1e-8, 2e-5},
                       Case{0.0005, 0.002, 80.0, 120.0, 5e-9, 2e-5}}) {
    HydraulicActuatorParams p = shipped;
    p.friction_smoothing_m_per_s = c.vs;
    p.stribeck_velocity_m_per_s = c.vst;
    p.coulomb_friction_n = c.fc;
    p.static_friction_n = c.fs;
    const ActuatorModel m = make_actuator_model(p);
    ASSERT_TRUE(m.friction.built);
    const double b = p.viscous_friction_n_s_per_m;
    double worst_f = 0.0, worst_s = 0.0;
    constexpr int kPoints = 1000000;
    for (int k = 0; k <= kPoints; ++k) {
      // Both signs, finest near 0 (where tanh bends), out to 1.5 × the table's end.
      const double r = static_cast<double>(k) / kPoints;
      const double v = (k % 2 == 0 ? 1.0 : -1.0) * 1.5 * m.friction.v_max * r * r;
      const FrictionForce f = friction_tabulated(m, v);
      const double th = std::tanh(v / c.vs);
      const double level = c.fc + (c.fs - c.fc) * std::exp(-(v * v) / (c.vst * c.vst));
      const double exact_f = b * v + level * th;
      const double exact_s =
          b + (std::abs(v) >= m.k.tanh_saturated_mps ? 0.0 : level * (1.0 - th * th) / c.vs);
      if (std::abs(v) >= m.friction.v_max) {
        ASSERT_EQ(f.force_n, b * v + std::copysign(c.fc, v)) << "v = " << v;
        ASSERT_EQ(f.slope_n_s_per_m, b) << "v = " << v;
      }
      worst_f = std::max(worst_f, std::abs(f.force_n - exact_f));
      worst_s = std::max(worst_s, std::abs(f.slope_n_s_per_m - exact_s));
    }
    std::printf(
        "friction table (v_s %.4g, v_st %.4g, F_c %g, F_s %g): worst %.2g N, slope %.2g N·s/m\n",
        c.vs, c.vst, c.fc, c.fs, worst_f, worst_s);
    EXPECT_LT(worst_f, c.force_bound_n);
    EXPECT_LT(worst_s, c.slope_bound);
  }
}

// ---- Load mapping ----------------------------------------------------------------------------

TEST(StrutForces, SolveTheStaticsThroughTheJacobian) {
  const test::Platform pl = test::representative_platform();
  Vector6d qdd;
  qdd << 1.0, -0.5, 2.0, 0.3, -0.2, 0.1;
  Vector6d f;
  ASSERT_TRUE(strut_forces(pl.J, pl.M, pl.gravity, qdd, f));
  // J^T·F = M·q̈ + g: the strut forces deliver the wrench.
  EXPECT_LT((pl.J.transpose() * f - (pl.M * qdd + pl.gravity)).norm(), 1e-9);
  // At rest each strut carries an equal share of the weight along its axis.
  ASSERT_TRUE(strut_forces(pl.J, pl.M, pl.gravity, Vector6d::Zero(), f));
  const double nz = pl.J(0, 2);  // vertical component of a strut's unit vector
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(f[i], pl.mass_kg * test::kG0 / (6 * nz), 1e-6);
  // Singular Jacobian (two equal rows): refused.
  Matrix6d js = pl.J;
  js.row(1) = js.row(0);
  EXPECT_FALSE(strut_forces(js, pl.M, pl.gravity, qdd, f));
  EXPECT_EQ(f.norm(), 0.0);
  Matrix6d jn = pl.J;
  jn(2, 2) = std::nan("");
  EXPECT_FALSE(strut_forces(jn, pl.M, pl.gravity, qdd, f));
}

TEST(StrutForces, LoadsPerStrutForTheActuatorModel) {
  const test::Platform pl = test::representative_platform();
  ASSERT_TRUE(pl.loads.ok);
  for (int i = 0; i < 6; ++i) {
    EXPECT_GT(pl.loads.effective_mass_kg[i], 50.0);
    EXPECT_LT(pl.loads.effective_mass_kg[i], 1000.0);
    EXPECT_LT(pl.loads.force_n[i], -1000.0);  // the weight pushes the struts in
    EXPECT_GT(pl.loads.force_n[i], -2500.0);
  }
  // Consistency with strut_forces: −F at rest, and the strut-space mass for a pure heave.
  Vector6d f;
  ASSERT_TRUE(strut_forces(pl.J, pl.M, pl.gravity, Vector6d::Zero(), f));
  EXPECT_LT((pl.loads.force_n + f).norm(), 1e-9);
  std::printf("representative platform: effective mass %.0f kg, load %.0f N per strut\n",
              pl.loads.effective_mass_kg[0], pl.loads.force_n[0]);
  EXPECT_FALSE(strut_loads(Matrix6d::Zero(), pl.M, pl.gravity).ok);
}

// strut_loads against the formula written out (J^{-T}·M·J^{-1} and −J^{-T}·g through Eigen's
// inverse), and the J^{-1} it hands back; a singular J (two equal rows) is refused.
TEST(StrutForces, LoadsMatchTheWrittenOutFormula) {
  const test::Platform pl = test::representative_platform();
  Matrix6d jinv;
  const StrutLoads l = strut_loads(pl.J, pl.M, pl.gravity, &jinv);
  ASSERT_TRUE(l.ok);
  const Matrix6d ref_inv = pl.J.inverse();
  const Matrix6d ms = ref_inv.transpose() * pl.M * ref_inv;
  const Vector6d f = -(ref_inv.transpose() * pl.gravity);
  for (int i = 0; i < 6; ++i) {
    EXPECT_NEAR(l.effective_mass_kg[i], ms(i, i), 1e-9 * ms(i, i));
    EXPECT_NEAR(l.force_n[i], f[i], 1e-9 * std::abs(f[i]));
  }
  EXPECT_LT((jinv * pl.J - Matrix6d::Identity()).cwiseAbs().maxCoeff(), 1e-12);
  Matrix6d js = pl.J;
  js.row(1) = js.row(0);
  EXPECT_FALSE(strut_loads(js, pl.M, pl.gravity).ok);
  js = pl.J;
  js.row(1) = js.row(0) + 1e-14 * js.row(2);  // nearly singular: below 1e-12 reciprocal condition
  EXPECT_FALSE(strut_loads(js, pl.M, pl.gravity).ok);
}

// strut_loads' own Gauss–Jordan inverse against Eigen's full-pivoting LU over random Jacobians
// that need row exchanges (a permutation times a well-conditioned matrix, plus ill-conditioned
// ones), and its refusal of non-finite input in J, M or g.
TEST(StrutForces, InverseMatchesEigenOverRandomJacobians) {
  const test::Platform pl = test::representative_platform();
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  double worst = 0.0;
  int refused = 0;
  for (int k = 0; k < 2000; ++k) {
    Matrix6d a;
    for (int r = 0; r < 6; ++r)
      for (int c = 0; c < 6; ++c) a(r, c) = unit(rng);
    if (k % 2 == 0) a += 3.0 * Matrix6d::Identity();  // well conditioned
    Eigen::PermutationMatrix<6> perm;
    perm.setIdentity();
    std::shuffle(perm.indices().data(), perm.indices().data() + 6, rng);
    const Matrix6d j = perm * a;
    Matrix6d jinv;
    const StrutLoads l = strut_loads(j, pl.M, pl.gravity, &jinv);
    const Eigen::FullPivLU<Matrix6d> lu(j);
    if (!l.ok) {
      ++refused;
      EXPECT_LT(lu.rcond(), 1e-9) << "refused a well-conditioned J at " << k;
      continue;
    }
    const Matrix6d ref = lu.inverse();
    const double scale =
        ref.cwiseAbs().maxCoeff() * j.cwiseAbs().maxCoeff() * ref.cwiseAbs().maxCoeff();
    worst = std::max(worst, (jinv - ref).cwiseAbs().maxCoeff() / scale);
    ASSERT_LT((jinv * j - Matrix6d::Identity()).cwiseAbs().maxCoeff(),
              1e-12 * j.cwiseAbs().maxCoeff() * jinv.cwiseAbs().maxCoeff())
        << "at " << k;
  }
  EXPECT_LT(worst, 1e-13);
  std::printf(
      "strut_loads inverse vs Eigen FullPivLU: worst %.2g (relative to |J^-1|^2 |J|), %d refused\n",
      worst, refused);
  const double inf = std::numeric_limits<double>::infinity();
  for (const double bad : {std::nan(""), inf, -inf}) {
    Matrix6d j = pl.J, m = pl.M;
    Vector6d g = pl.gravity;
    j(3, 2) = bad;
    EXPECT_FALSE(strut_loads(j, pl.M, pl.gravity).ok);
    m(1, 4) = bad;
    EXPECT_FALSE(strut_loads(pl.J, m, pl.gravity).ok);
    g[5] = bad;
    EXPECT_FALSE(strut_loads(pl.J, pl.M, g).ok);
  }
}

}  // namespace
}  // namespace drivesim::motion
