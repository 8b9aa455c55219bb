// Cost of one 1 ms step of the multibody 14-DOF model per integrator, in a cornering, driven
// state at 20 m/s (the usual case), and of one derivative-heavy standstill step.
// Run: build/bin/vehicle_multibody14_bench   (figures: docs/vehicle/multibody14.md)

#include <benchmark/benchmark.h>

#include <string>

#include "drivesim/vehicle/multibody14.hpp"

namespace {

using namespace drivesim::vehicle;

const Multibody14Model& tsx() {
  static const Multibody14Model m =
      load_multibody14(DRIVESIM_SOURCE_DIR "/config/vehicles/acura_tsx_multibody14.toml");
  return m;
}

const drivesim::road::Road& flat() {
  static const drivesim::road::Road r;
  return r;
}

// Steady cornering in D at ~20 m/s; the integrator from the benchmark's argument.
void BM_StepCornering(benchmark::State& st) {
  Multibody14Model m = tsx();
  m.integrator = kAllIntegrators[static_cast<std::size_t>(st.range(0))];
  Multibody14State s = initial_multibody14_state(m, flat(), 0, 0, 0, 20.0, Selector::D);
  Multibody14Inputs in;
  in.selector = Selector::D;
  in.throttle = 0.15;
  in.steering_wheel_angle_rad = 0.4;
  for (int i = 0; i < 2000; ++i) step(m, s, in, flat(), 0.001);  // settle into the turn
  for (auto _ : st) {
    benchmark::DoNotOptimize(in);
    const StepStatus r = step(m, s, in, flat(), 0.001);
    benchmark::DoNotOptimize(r);
    benchmark::DoNotOptimize(s.x);
  }
  st.SetLabel(std::string(integrator_name(m.integrator)));
}
BENCHMARK(BM_StepCornering)->DenseRange(0, 5);

// Held at rest with the brake on (the wheels' stick branch).
void BM_StepStandstillRk4(benchmark::State& st) {
  const Multibody14Model& m = tsx();
  Multibody14State s = initial_multibody14_state(m, flat(), 0, 0, 0, 0.0, Selector::N);
  Multibody14Inputs in;
  in.brake = 0.3;
  for (auto _ : st) {
    const StepStatus r = step(m, s, in, flat(), 0.001);
    benchmark::DoNotOptimize(r);
    benchmark::DoNotOptimize(s.x);
  }
}
BENCHMARK(BM_StepStandstillRk4);

}  // namespace

BENCHMARK_MAIN();
