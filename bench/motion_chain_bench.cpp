// One tick of the motion chain (washout → IK → FK of the feedback → supervisor → 6 PIDs) and one
// tick of the simulated rig (6 hydraulic actuators, payload loads, FK), on the shipped platform.
#include <benchmark/benchmark.h>

#include <cmath>

#include "drivesim/motion/motion_chain.hpp"

namespace {
using namespace drivesim::motion;

const MotionChainModel& model() {
  static const MotionChainModel m =
      load_motion_chain(DRIVESIM_SOURCE_DIR "/config/platform/seed_6dof.toml");
  return m;
}

void BM_MotionChainTick(benchmark::State& st) {
  const MotionChainModel& m = model();
  MotionChainState s;
  RigPlantState plant;
  reset(m, plant, m.neutral_lengths_m);
  reset(m, s, WashoutInput{}, m.neutral_lengths_m);
  MotionChainInput in;
  MotionChainOutput out;
  // Park, then resume, so the measured ticks run the live path.
  for (int k = 0; k < 20000 && out.supervisor.state != MotionState::kRun; ++k) {
    in.time_s += 1e-3;
    ++in.core_heartbeat;
    in.resume_request = out.supervisor.state == MotionState::kParked;
    for (int i = 0; i < kActuatorCount; ++i) {
      in.measured_length_m[i] = plant.out[i].length_m;
      in.measured_force_n[i] = plant.out[i].force_n;
    }
    step(m, s, in, 1e-3, out);
    step(m, plant, out.valve_command, 1e-3);
  }
  in.resume_request = false;
  double t = 0;
  for (auto _ : st) {
    t += 1e-3;
    in.time_s += 1e-3;
    ++in.core_heartbeat;
    in.cue.specific_force_mps2.y() = 3.0 * std::sin(3.0 * t);
    step(m, s, in, 1e-3, out);
    benchmark::DoNotOptimize(out.valve_command);
  }
}
BENCHMARK(BM_MotionChainTick);

void BM_RigPlantTick(benchmark::State& st) {
  const MotionChainModel& m = model();
  RigPlantState plant;
  reset(m, plant, m.neutral_lengths_m);
  ActuatorArray u{};
  double t = 0;
  for (auto _ : st) {
    t += 1e-3;
    for (int i = 0; i < kActuatorCount; ++i) u[i] = 0.01 * std::sin(2.0 * t + i);
    step(m, plant, u, 1e-3);
    benchmark::DoNotOptimize(plant.out);
  }
}
BENCHMARK(BM_RigPlantTick);

}  // namespace

BENCHMARK_MAIN();
