// One core tick, whole pipeline (input ring → vehicle on the road → washout → IK → PID → the
// simulated rig → state slot and telemetry ring), per chassis model, with and without the motion
// chain. The inverse of the per-tick cost at 1 ms is the best real-time factor of a batch run.
#include <benchmark/benchmark.h>

#include <memory>
#include <string>

#include "drivesim/core/batch.hpp"

namespace {
using namespace drivesim;

const char* const kVehicles[] = {"acura_tsx.toml", "acura_tsx_lumped16.toml",
                                 "acura_tsx_multibody14.toml"};

void BM_CoreTick(benchmark::State& st) {
  const std::string vehicle = kVehicles[st.range(0)];
  const bool with_motion = st.range(1) != 0;
  const config::RigConfig rig = config::load_rig(DRIVESIM_SOURCE_DIR "/config/rig.toml");
  const driver::Scenario sc =
      driver::load_scenario(DRIVESIM_SOURCE_DIR "/config/scenarios/iso3888-1-double-lane-change.toml");
  core::ModelChoices ch;
  ch.vehicle_file = std::string(DRIVESIM_SOURCE_DIR "/config/vehicles/") + vehicle;
  ch.motion = with_motion;
  core::CoreModel model = core::build_core_model(rig, &sc, ch);
  model.motion_start_parked = true;
  auto seg = std::make_unique<shm::CoreSegment>();
  core::init_core_segment(*seg, model.period_ns);
  core::CorePipeline pipe(model, *seg);
  pipe.init_vehicle(0, 0, 0, 22.0, shm::GearSelector::kDrive);
  pipe.begin(0);
  shm::RingProducer<shm::DriverInput, 256> in(seg->driver_input);
  shm::RingConsumer<shm::TelemetrySample, 8192> out(seg->telemetry);
  std::int64_t t = 0;
  std::uint64_t seq = 0;
  shm::TelemetrySample s;
  for (auto _ : st) {
    shm::DriverInput d{};
    d.seq = ++seq;
    d.throttle = 0.2;
    d.steering_wheel_angle_rad = 0.3 * ((seq / 2000) % 2 ? 1 : -1);  // a slalom of sorts
    d.gear = shm::GearSelector::kDrive;
    in.push(d);
    pipe.tick(shm::TickTiming{t, 0, 0, 0});
    t += model.period_ns;
    while (out.pop(s)) benchmark::DoNotOptimize(s);
  }
  st.SetLabel(vehicle + (with_motion ? " + motion" : ""));
  st.counters["realtime_factor"] = benchmark::Counter(
      static_cast<double>(st.iterations()) * 1e-3, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_CoreTick)->ArgsProduct({{0, 1, 2}, {0, 1}})->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
