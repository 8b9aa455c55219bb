// WAV file sink through libsndfile: mono, 48 kHz, 16-bit PCM or 32-bit float.

#include <sndfile.h>

#include <stdexcept>
#include <string>

#include "drivesim/audio/sink.hpp"
#include "drivesim/audio/synth.hpp"

namespace drivesim::audio {

namespace {

class WavSink final : public AudioSink {
 public:
  WavSink(const std::filesystem::path& file, const WavOptions& o) : path_(file), opt_(o) {
    SF_INFO info{};
    info.samplerate = static_cast<int>(kSampleRateHz);
    info.channels = 1;
    info.format =
        SF_FORMAT_WAV | (o.format == WavFormat::kFloat32 ? SF_FORMAT_FLOAT : SF_FORMAT_PCM_16);
    f_ = sf_open(file.c_str(), SFM_WRITE, &info);
    if (!f_) {
      throw std::runtime_error(file.string() + ": cannot write WAV: " + sf_strerror(nullptr));
    }
    // Float → int16 saturates instead of wrapping (the limiter keeps |x| < 1 anyway).
    sf_command(f_, SFC_SET_CLIPPING, nullptr, SF_TRUE);
  }
  ~WavSink() override {
    if (f_) sf_close(f_);
  }

  bool write(std::span<const float> mono) noexcept override {
    if (!f_) return false;
    const sf_count_t n = static_cast<sf_count_t>(mono.size());
    const sf_count_t w = sf_writef_float(f_, mono.data(), n);
    frames_ += static_cast<std::uint64_t>(w > 0 ? w : 0);
    if (w != n) {
      err_ = sf_strerror(f_);
      return false;
    }
    return true;
  }

  void close() override {
    if (!f_) return;
    const int rc = sf_close(f_);
    f_ = nullptr;
    if (rc != 0) {
      throw std::runtime_error(path_.string() + ": closing WAV failed: " + sf_error_number(rc));
    }
  }

  std::string describe() const override {
    return path_.string() + " (WAV, 48000 Hz, mono, " +
           (opt_.format == WavFormat::kFloat32 ? "32-bit float" : "16-bit PCM") + ")";
  }
  std::string error() const override { return err_ ? path_.string() + ": " + err_ : std::string(); }
  std::uint64_t frames_written() const noexcept override { return frames_; }

 private:
  std::filesystem::path path_;
  WavOptions opt_;
  SNDFILE* f_ = nullptr;
  std::uint64_t frames_ = 0;
  const char* err_ = nullptr;  // libsndfile's static message
};

}  // namespace

std::unique_ptr<AudioSink> open_wav_sink(const std::filesystem::path& file,
                                         const WavOptions& options) {
  return std::make_unique<WavSink>(file, options);
}

}  // namespace drivesim::audio
