#pragma once
// Reading config/audio/*.toml into an AudioModel (configure time only; not rt-safe). Every key
// is typed and ranged; a bad, missing or unknown key throws config::ConfigError naming
// FILE:LINE:COL and the key. The returned model is finalized.

#include <filesystem>

#include "drivesim/audio/synth.hpp"
#include "drivesim/config/reader.hpp"

namespace drivesim::audio {

AudioModel read_audio_model(const config::Document& doc);
AudioModel load_audio_model(const std::filesystem::path& file);

}  // namespace drivesim::audio
