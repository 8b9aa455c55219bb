// Micro-benchmarks of the actuation chain (run: build/bin/motion_actuation_bench). The figures
// are quoted in docs/motion/actuation.md. Per call, one 1 ms tick.
#include <benchmark/benchmark.h>

#include <array>
#include <cmath>

#include "drivesim/motion/homing.hpp"
#include "drivesim/motion/hydraulic_actuator.hpp"
#include "drivesim/motion/pid.hpp"
#include "drivesim/motion/supervisor.hpp"

namespace {

using namespace drivesim::motion;
constexpr double kDt = 1e-3;

void BM_PidStep(benchmark::State& st) {
  const PidParams p;
  PidState s;
  pid_enable(s);
  PidInput in;
  in.measured_m = 1.3;
  int k = 0;
  for (auto _ : st) {
    in.setpoint_m = 1.3 + 0.1 * std::sin(1e-3 * (k++ % 6283));
    in.measured_m += 0.3 * (in.setpoint_m - in.measured_m);
    benchmark::DoNotOptimize(pid_step(p, s, in, kDt));
  }
}
BENCHMARK(BM_PidStep);

void BM_ActuatorStep(benchmark::State& st) {
  const HydraulicActuatorParams p;
  HydraulicActuatorState s = actuator_rest_state(p, 1.3, -1500.0);
  int k = 0;
  for (auto _ : st) {
    const double u = 0.3 * std::sin(1e-2 * (k++ % 628));
    benchmark::DoNotOptimize(actuator_step(p, s, u, {200.0, -1500.0}, kDt));
  }
  st.counters["substeps"] = std::ceil(kDt / p.substep_s);
}
BENCHMARK(BM_ActuatorStep);

// The same over the derived model the simulated rig runs (constants hoisted, β from its table).
void BM_ActuatorStepDerivedModel(benchmark::State& st) {
  static const ActuatorModel m = make_actuator_model(HydraulicActuatorParams{});
  HydraulicActuatorState s = actuator_rest_state(m.params, 1.3, -1500.0);
  int k = 0;
  for (auto _ : st) {
    const double u = 0.3 * std::sin(1e-2 * (k++ % 628));
    benchmark::DoNotOptimize(actuator_step(m, s, u, {200.0, -1500.0}, kDt));
  }
  st.counters["substeps"] = std::ceil(kDt / m.params.substep_s);
}
BENCHMARK(BM_ActuatorStepDerivedModel);

// The six-strut step over the derived model (what the simulated rig runs each tick), the struts
// moving slowly enough (a few cm/s, as in the ISO 3888 run) that the friction's tanh/exp are
// evaluated on most sub-steps.
void BM_SixStrutStepDerivedModel(benchmark::State& st) {
  static const ActuatorModel m = make_actuator_model(HydraulicActuatorParams{});
  std::array<HydraulicActuatorState, 6> s;
  std::array<ActuatorLoad, 6> load;
  std::array<ActuatorOutput, 6> out;
  std::array<double, 6> u{};
  for (int i = 0; i < 6; ++i) {
    load[i] = {150.0 + 80.0 * i, -1300.0 - 20.0 * i};
    s[i] = actuator_rest_state(m.params, m.params.neutral_length_m, load[i].force_n);
  }
  int k = 0;
  for (auto _ : st) {
    const double t = kDt * (k++ % 6283);
    for (int i = 0; i < 6; ++i) {
      // A position loop around a slow sine (±2 cm/s), so the struts stay mid-stroke.
      const double target = m.params.neutral_length_m + 0.01 * std::sin(2.0 * t + i);
      u[i] = 20.0 * (target - s[i].length_m) - 0.5 * s[i].velocity_mps;
    }
    actuator_step(m, s, u, load, kDt, out);
    benchmark::DoNotOptimize(out);
  }
}
BENCHMARK(BM_SixStrutStepDerivedModel);

// The payload's loads on the struts (the rig's per-tick 6×6 inverse, diagonal mass, forces),
// over a well-conditioned Jacobian that changes each call.
void BM_StrutLoads(benchmark::State& st) {
  Matrix6d j, mass = Matrix6d::Identity() * 700.0;
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 6; ++c) j(r, c) = (r == c ? 1.0 : 0.0) + 0.3 * std::sin(7.0 * r + 3.0 * c);
  mass(0, 4) = mass(4, 0) = 420.0;
  mass(1, 3) = mass(3, 1) = -420.0;
  Vector6d g = Vector6d::Zero();
  g[2] = 700.0 * 9.81;
  Matrix6d jinv;
  int k = 0;
  for (auto _ : st) {
    j(0, 0) = 1.0 + 1e-3 * (k++ % 100);
    benchmark::DoNotOptimize(strut_loads(j, mass, g, &jinv));
    benchmark::DoNotOptimize(jinv);
  }
}
BENCHMARK(BM_StrutLoads);

// The simulated rig's tick: six PIDs and six actuators.
void BM_SixActuatorPidPlusActuatorStep(benchmark::State& st) {
  const HydraulicActuatorParams a;
  const PidParams p;
  std::array<HydraulicActuatorState, 6> s;
  std::array<PidState, 6> ps;
  std::array<ActuatorOutput, 6> out;
  for (int i = 0; i < 6; ++i) {
    s[i] = actuator_rest_state(a, 1.3, -1500.0);
    out[i] = actuator_output(a, s[i]);
    pid_enable(ps[i]);
  }
  int k = 0;
  for (auto _ : st) {
    const double t = kDt * (k++ % 2000);
    for (int i = 0; i < 6; ++i) {
      PidInput in;
      in.setpoint_m = 1.3 + 0.1 * std::sin(3.14159 * t + i);
      in.setpoint_rate_mps = 0.314 * std::cos(3.14159 * t + i);
      in.measured_m = out[i].length_m;
      in.measured_force_n = out[i].force_n;
      const PidOutput u = pid_step(p, ps[i], in, kDt);
      out[i] = actuator_step(a, s[i], u.command, {200.0, -1500.0}, kDt);
    }
    benchmark::DoNotOptimize(out);
  }
}
BENCHMARK(BM_SixActuatorPidPlusActuatorStep);

void BM_HomingPlanAndSample(benchmark::State& st) {
  const HomingParams p;
  ActuatorArray x0 = {1.1, 1.2, 1.35, 1.45, 1.5, 1.06}, v0 = {0.6, -0.3, 0.1, -0.6, 0.0, 0.2};
  ActuatorArray target;
  target.fill(1.3);
  HomingPlan plan;
  for (auto _ : st) {
    plan_homing(p, x0, v0, target, plan);
    benchmark::DoNotOptimize(homing_sample(plan, 1.234));
  }
}
BENCHMARK(BM_HomingPlanAndSample);

void BM_HomingSample(benchmark::State& st) {
  const HomingParams p;
  ActuatorArray x0 = {1.1, 1.2, 1.35, 1.45, 1.5, 1.06}, v0 = {0.6, -0.3, 0.1, -0.6, 0.0, 0.2};
  ActuatorArray target;
  target.fill(1.3);
  HomingPlan plan;
  plan_homing(p, x0, v0, target, plan);
  for (auto _ : st) benchmark::DoNotOptimize(homing_step(plan, 1e-6));
}
BENCHMARK(BM_HomingSample);

void BM_SupervisorStep(benchmark::State& st) {
  const SupervisorParams p;
  SupervisorState s;
  SupervisorInput in;
  for (auto _ : st) {
    in.time_s += kDt;
    ++in.core_heartbeat;
    benchmark::DoNotOptimize(supervisor_step(p, s, in));
  }
}
BENCHMARK(BM_SupervisorStep);

}  // namespace

BENCHMARK_MAIN();
