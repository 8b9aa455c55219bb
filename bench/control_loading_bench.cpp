// ns per control-loading step (rt/core control_loading.hpp) with the shipped rig's tables.
// Run: build/bin/control_loading_bench (declared in tests/rt/core/control_loading/CMakeLists.txt;
// figures in docs/cab.md).
#include <benchmark/benchmark.h>

#include <cmath>
#include <random>
#include <vector>

#include "drivesim/config/rig.hpp"
#include "drivesim/core/control_loading.hpp"

using namespace drivesim;

namespace {

// Inputs drawn in advance, so the benchmark times the step and not the generator.
std::vector<core::ControlLoadingInput> inputs(std::size_t n) {
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> tq(-12.0, 12.0), ang(-3.0, 3.0), rate(-4.0, 4.0),
      v(0.0, 50.0);
  std::vector<core::ControlLoadingInput> in(n);
  for (auto& i : in) i = {tq(rng), ang(rng), rate(rng), v(rng)};
  return in;
}

void BM_ControlLoadingStep(benchmark::State& st) {
  const core::ControlLoadingModel m = core::make_control_loading_model(
      config::load_rig(DRIVESIM_SOURCE_DIR "/config/rig.toml").control_loading);
  core::ControlLoadingState s;
  const auto in = inputs(4096);
  std::size_t i = 0;
  for (auto _ : st) {
    benchmark::DoNotOptimize(core::step(m, s, in[i], 1e-3));
    i = (i + 1) & 4095;
  }
}
BENCHMARK(BM_ControlLoadingStep);

// The longest table (16 breakpoints), speeds all over it.
void BM_ControlLoadingStep16Breakpoints(benchmark::State& st) {
  config::ControlLoadingSpec spec;
  spec.speed_mps.clear();
  spec.friction_nm.clear();
  spec.damping_nms_per_rad.clear();
  spec.centring_nm_per_rad.clear();
  for (int k = 0; k < 16; ++k) {
    spec.speed_mps.push_back(3.0 * k);
    spec.friction_nm.push_back(0.6 - 0.02 * k);
    spec.damping_nms_per_rad.push_back(0.1 + 0.005 * k);
    spec.centring_nm_per_rad.push_back(1.0 + 0.15 * k);
  }
  const core::ControlLoadingModel m = core::make_control_loading_model(spec);
  core::ControlLoadingState s;
  const auto in = inputs(4096);
  std::size_t i = 0;
  for (auto _ : st) {
    benchmark::DoNotOptimize(core::step(m, s, in[i], 1e-3));
    i = (i + 1) & 4095;
  }
}
BENCHMARK(BM_ControlLoadingStep16Breakpoints);

}  // namespace

BENCHMARK_MAIN();
