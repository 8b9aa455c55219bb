// ns per step of the vehicle models with each integrator: the lumped 16-DOF model
// (rt/vehicle/lumped16, its 20-state ODE) and the single-track model, as the core calls them
// (80 km/h, a 0.5 Hz weave, 1 ms steps). Run: build/bin/vehicle_models_bench. This VM's timing is
// noisy (host jitter, a shared machine): run with --benchmark_repetitions=10
// --benchmark_report_aggregates_only=true and read the medians. Figures: docs/vehicle/lumped16.md.

#include <benchmark/benchmark.h>

#include <cmath>
#include <string>

#include "drivesim/vehicle/integrators.hpp"
#include "drivesim/vehicle/lumped16.hpp"
#include "drivesim/vehicle/single_track.hpp"

using namespace drivesim::vehicle;

namespace {

constexpr double kDt = 1e-3;  // [s]

const Lumped16Model& tsx() {
  static const Lumped16Model m =
      load_lumped16(DRIVESIM_SOURCE_DIR "/config/vehicles/acura_tsx_lumped16.toml");
  return m;
}

const drivesim::road::Road& flat() {
  static const drivesim::road::Road r;
  return r;
}

// Steering-wheel weave, 0.5 Hz, ±15 deg at the wheel (~0.2 g at 22 m/s) [rad].
double weave(long i) noexcept {
  return 0.26 * std::sin(static_cast<double>(i & 2047) * (M_PI / 1024.0));
}

// lumped16 step(): driveline in D holding ~22 m/s, steady state (the AB-k start-up is behind it
// after the first few iterations).
void BM_Lumped16Step(benchmark::State& state) {
  Lumped16Model m = tsx();
  m.integrator = static_cast<Integrator>(state.range(0));
  const Lumped16State s0 = initial_lumped16_state(m, flat(), 0, 0, 0, 22.2, Selector::D);
  Lumped16State s = s0;
  Lumped16Inputs in;
  in.selector = Selector::D;
  in.throttle = 0.12;
  long i = 0, bad = 0;
  for (auto _ : state) {
    in.steering_wheel_angle_rad = weave(i++);
    if (step(m, s, in, flat(), kDt) != StepStatus::kOk) ++bad;
    benchmark::ClobberMemory();
    if (s.time_s > 120.0) s = s0;  // keep the run near its operating point
  }
  state.SetLabel(std::string(integrator_name(m.integrator)) + (bad ? " (refused steps!)" : ""));
}

// The same with the integrator's worst case: the history restarted every step (the cost of an
// AB-k step after a reset, a dt change or an outside edit of the state).
void BM_Lumped16StepRestartEveryStep(benchmark::State& state) {
  Lumped16Model m = tsx();
  m.integrator = static_cast<Integrator>(state.range(0));
  const Lumped16State s0 = initial_lumped16_state(m, flat(), 0, 0, 0, 22.2, Selector::D);
  Lumped16State s = s0;
  Lumped16Inputs in;
  in.selector = Selector::D;
  in.throttle = 0.12;
  in.steering_wheel_angle_rad = 0.26;
  for (auto _ : state) {
    s.integrator.reset();
    benchmark::DoNotOptimize(step(m, s, in, flat(), kDt));
    benchmark::ClobberMemory();
    if (s.time_s > 120.0) s = s0;
  }
  state.SetLabel(std::string(integrator_name(m.integrator)));
}

// Single-track step() on the equivalent single-track model of the same car.
void BM_SingleTrackStep(benchmark::State& state) {
  SingleTrackParams p = equivalent_single_track(tsx());
  p.integrator = static_cast<Integrator>(state.range(0));
  SingleTrackState s;
  s.vx_mps = 22.2;
  SingleTrackControls u;
  u.throttle = 0.06;
  long i = 0;
  for (auto _ : state) {
    u.road_wheel_angle_rad = weave(i++) / p.steering_ratio;
    benchmark::DoNotOptimize(step(p, s, u, kDt));
    benchmark::ClobberMemory();
    if (s.x_m > 1e6) s = SingleTrackState{.vx_mps = 22.2};  // not reached in practice
  }
  state.SetLabel(std::string(integrator_name(p.integrator)));
}

void all_methods(benchmark::internal::Benchmark* b) {
  for (Integrator m : kAllIntegrators) b->Arg(static_cast<int>(m));
}

}  // namespace

BENCHMARK(BM_Lumped16Step)->Apply(all_methods);
BENCHMARK(BM_Lumped16StepRestartEveryStep)->Apply(all_methods);
BENCHMARK(BM_SingleTrackStep)->Apply(all_methods);

BENCHMARK_MAIN();
