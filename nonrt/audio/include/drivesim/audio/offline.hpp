#pragma once
// Rendering a recorded run into sinks, block by block (not rt-safe: drives I/O). The render
// loop itself allocates nothing: the block buffer is allocated once before it starts.

#include <cstdint>
#include <functional>
#include <optional>
#include <span>

#include "drivesim/audio/sink.hpp"
#include "drivesim/audio/synth.hpp"
#include "drivesim/audio/telemetry.hpp"

namespace drivesim::audio {

struct OfflineOptions {
  std::uint64_t seed = 1;
  double block_ms = 5.0;                    // inputs are sampled once per block
  std::optional<double> environment_level;  // overrides the run's column and the default
  double default_environment_level = 0.3;   // when the run has no environment_level column
  // Called after each block with the fraction done (0…1); may be empty.
  std::function<void(double)> progress;
};

struct OfflineSummary {
  double duration_s = 0.0;
  std::uint64_t frames = 0;
  double peak = 0.0;  // max |sample|
  double peak_dbfs = -200.0;
  double rms_dbfs = -200.0;
  std::uint64_t limited_samples = 0;
  std::uint64_t nonfinite = 0;  // input fields + output samples replaced
  std::array<double, kComponents> component_rms_dbfs{};
  bool squeal_possible = false;  // the run has a slip column
};

// The meters of a rendering (state) after `frames` samples; squeal_possible is left false.
OfflineSummary summarise(const AudioState& state, std::uint64_t frames) noexcept;

// Throws std::runtime_error when a sink fails (its error() text).
OfflineSummary render_run(const AudioModel& model, const Telemetry& run,
                          std::span<AudioSink* const> sinks, const OfflineOptions& options);

}  // namespace drivesim::audio
