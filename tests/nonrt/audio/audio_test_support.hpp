#pragma once
// Shared helpers of the audio tests.

#include <vector>

#include "drivesim/audio/config.hpp"
#include "drivesim/audio/synth.hpp"

namespace drivesim::audio::test {

inline AudioModel sedan(std::uint32_t enabled = kAllComponents) {
  AudioModel m = load_audio_model(DRIVESIM_SOURCE_DIR "/config/audio/sedan.toml");
  m.enabled = enabled;
  return m;
}

// Renders `seconds` of audio for constant inputs in blocks of `block` samples.
inline std::vector<float> render_for(const AudioModel& m, AudioState& s, const AudioInputs& in,
                                     double seconds, std::size_t block = 480) {
  std::vector<float> out(static_cast<std::size_t>(seconds * kSampleRateHz));
  for (std::size_t i = 0; i < out.size(); i += block) {
    const std::size_t n = std::min(block, out.size() - i);
    render(m, s, in, std::span<float>(out.data() + i, n));
  }
  return out;
}

inline double rpm_to_radps(double rpm) { return rpm * 3.14159265358979323846 / 30.0; }

}  // namespace drivesim::audio::test
