// Offline rendering of a recorded run (see offline.hpp).

#include "drivesim/audio/offline.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace drivesim::audio {

OfflineSummary summarise(const AudioState& s, std::uint64_t frames) noexcept {
  OfflineSummary sum;
  sum.duration_s = static_cast<double>(frames) / kSampleRateHz;
  sum.frames = frames;
  sum.peak = s.peak;
  sum.peak_dbfs = to_dbfs(s.peak);
  sum.rms_dbfs = output_rms_dbfs(s);
  sum.limited_samples = s.limited_samples;
  sum.nonfinite = s.nonfinite_inputs + s.nonfinite_samples;
  for (std::size_t c = 0; c < kComponents; ++c) {
    sum.component_rms_dbfs[c] = component_rms_dbfs(s, static_cast<Component>(c));
  }
  return sum;
}

OfflineSummary render_run(const AudioModel& model, const Telemetry& run,
                          std::span<AudioSink* const> sinks, const OfflineOptions& o) {
  const double block_ms = std::clamp(o.block_ms, 0.1, 100.0);
  const auto block = static_cast<std::size_t>(std::lround(block_ms * kSampleRateHz / 1000.0));
  const auto total = static_cast<std::uint64_t>(std::llround(run.duration_s() * kSampleRateHz));
  std::vector<float> buf(block);  // configure time: the only allocation
  AudioState s = make_state(model, o.seed);

  std::size_t cursor = 0;
  std::uint64_t done = 0;
  double next_report = 0.0;
  while (done < total) {
    const std::size_t n = static_cast<std::size_t>(std::min<std::uint64_t>(block, total - done));
    AudioInputs in = inputs_at(run, static_cast<double>(done) / kSampleRateHz, cursor,
                               o.default_environment_level);
    if (o.environment_level) in.environment_level = *o.environment_level;
    const std::span<float> out(buf.data(), n);
    render(model, s, in, out);
    for (AudioSink* sink : sinks) {
      if (!sink->write(out)) throw std::runtime_error(sink->error());
    }
    done += n;
    const double frac = static_cast<double>(done) / static_cast<double>(total);
    if (o.progress && (frac >= next_report || done == total)) {
      o.progress(frac);
      next_report = frac + 0.1;
    }
  }

  OfflineSummary sum = summarise(s, done);
  sum.squeal_possible = run.has_slip_ratio || run.has_slip_angle;
  return sum;
}

}  // namespace drivesim::audio
