// Render cost of the audio synthesis per block (1 ms = 48 samples, 10 ms = 480 samples), all
// sources on, inputs changing every block. Run: build/bin/audio_bench; figures in docs/audio.md.
// "x_realtime" is seconds of audio rendered per second of CPU.

#include <benchmark/benchmark.h>

#include <vector>

#include "drivesim/audio/config.hpp"
#include "drivesim/audio/synth.hpp"

namespace {

using namespace drivesim::audio;

void BM_Render(benchmark::State& st) {
  const auto frames = static_cast<std::size_t>(st.range(0));
  const AudioModel m = load_audio_model(DRIVESIM_SOURCE_DIR "/config/audio/sedan.toml");
  AudioState s = make_state(m, 1);
  std::vector<float> buf(frames);
  AudioInputs in;
  in.gear = 3;
  in.environment_level = 0.4;
  std::uint64_t i = 0;
  for (auto _ : st) {
    const double u = static_cast<double>(i++ % 1000) / 1000.0;
    in.speed_mps = 5.0 + 30.0 * u;
    in.engine_speed_radps = (1000.0 + 5000.0 * u) * 3.14159265358979 / 30.0;
    in.engine_load = u;
    in.slip_angle_max_rad = 0.25 * u;
    in.brake = 1.0 - u;
    render(m, s, in, buf);
    benchmark::DoNotOptimize(buf.data());
    benchmark::ClobberMemory();
  }
  const double block_s = static_cast<double>(frames) / kSampleRateHz;
  st.counters["x_realtime"] = benchmark::Counter(block_s * static_cast<double>(st.iterations()),
                                                 benchmark::Counter::kIsRate);
  st.SetLabel(std::to_string(frames) +
              " samples = " + std::to_string(block_s * 1000.0).substr(0, 4) + " ms of audio");
}
BENCHMARK(BM_Render)->Arg(48)->Arg(480)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
