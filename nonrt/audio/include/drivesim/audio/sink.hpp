#pragma once
// Where rendered audio goes: one interface, two backends. Opening a sink allocates and may
// block (configure time; throws std::runtime_error naming the file or device and the reason).
// write() runs on a non-real-time audio thread: it does not allocate, but it does I/O (a file
// write, or a blocking ALSA write that paces the caller at the device's rate).

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <string>

namespace drivesim::audio {

class AudioSink {
 public:
  virtual ~AudioSink() = default;
  // Writes mono 48 kHz samples (full scale ±1). Returns false on a failure that ends the
  // stream (error() says why); recoverable glitches (ALSA underruns) are counted instead.
  virtual bool write(std::span<const float> mono) noexcept = 0;
  // Flushes and closes; throws on failure. Idempotent; the destructor closes silently.
  virtual void close() = 0;
  virtual std::string describe() const = 0;  // one line: what, where, format
  virtual std::string error() const = 0;     // last failure, empty if none
  virtual std::uint64_t frames_written() const noexcept = 0;
};

// ---- WAV file (libsndfile) -----------------------------------------------------------------
enum class WavFormat { kPcm16, kFloat32 };
struct WavOptions {
  WavFormat format = WavFormat::kPcm16;
};
std::unique_ptr<AudioSink> open_wav_sink(const std::filesystem::path& file,
                                         const WavOptions& options = {});

// ---- ALSA playback -------------------------------------------------------------------------
struct AlsaOptions {
  std::string device = "default";       // PCM name: "default", "hw:0,0", "null", …
  unsigned channels = 2;                // the mono mix is copied to every channel
  double period_ms = 5.0;               // requested period (ms); the device may round it
  unsigned periods = 3;                 // buffer = periods × period; latency ≈ buffer
  std::size_t max_block_frames = 4800;  // largest write(); the interleave buffer is this big
};
struct AlsaConfig {  // what the device granted
  unsigned rate_hz = 0;
  unsigned channels = 0;
  std::uint64_t period_frames = 0;
  std::uint64_t buffer_frames = 0;
  std::string format;  // "FLOAT_LE" or "S16_LE"
  double latency_ms() const noexcept {
    return rate_hz ? 1000.0 * static_cast<double>(buffer_frames) / rate_hz : 0.0;
  }
};
class AlsaSink : public AudioSink {
 public:
  virtual const AlsaConfig& config() const noexcept = 0;
  virtual std::uint64_t underruns() const noexcept = 0;
};
std::unique_ptr<AlsaSink> open_alsa_sink(const AlsaOptions& options);

}  // namespace drivesim::audio
