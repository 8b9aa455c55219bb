// ALSA playback sink: interleaved FLOAT_LE (or S16_LE when the device refuses float), 48 kHz,
// small period and buffer (default 5 ms × 3 = 15 ms). Underruns are recovered and counted.

#include <alsa/asoundlib.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <vector>

#include "drivesim/audio/sink.hpp"
#include "drivesim/audio/synth.hpp"

namespace drivesim::audio {

namespace {

std::string ms(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.2f", v);
  return b;
}

class AlsaSinkImpl final : public AlsaSink {
 public:
  explicit AlsaSinkImpl(const AlsaOptions& o) : opt_(o) {
    if (o.channels < 1 || o.channels > 8) fail("channels must be 1 … 8", 0);
    if (!(o.period_ms >= 0.5 && o.period_ms <= 100.0)) fail("period must be 0.5 … 100 ms", 0);
    if (o.periods < 2 || o.periods > 16) fail("periods must be 2 … 16", 0);
    int rc = snd_pcm_open(&pcm_, o.device.c_str(), SND_PCM_STREAM_PLAYBACK, 0);
    if (rc < 0) fail("cannot open for playback", rc);

    snd_pcm_hw_params_t* hw = nullptr;
    snd_pcm_hw_params_alloca(&hw);
    check(snd_pcm_hw_params_any(pcm_, hw), "no hardware configuration");
    check(snd_pcm_hw_params_set_access(pcm_, hw, SND_PCM_ACCESS_RW_INTERLEAVED),
          "interleaved access refused");
    if (snd_pcm_hw_params_set_format(pcm_, hw, SND_PCM_FORMAT_FLOAT_LE) == 0) {
      float_ = true;
      cfg_.format = "FLOAT_LE";
    } else {
      check(snd_pcm_hw_params_set_format(pcm_, hw, SND_PCM_FORMAT_S16_LE),
            "neither FLOAT_LE nor S16_LE accepted");
      cfg_.format = "S16_LE";
    }
    check(snd_pcm_hw_params_set_channels(pcm_, hw, o.channels),
          std::to_string(o.channels) + " channels refused");
    check(snd_pcm_hw_params_set_rate_resample(pcm_, hw, 1), "cannot enable resampling");
    check(snd_pcm_hw_params_set_rate(pcm_, hw, static_cast<unsigned>(kSampleRateHz), 0),
          "48000 Hz refused");
    snd_pcm_uframes_t period =
        static_cast<snd_pcm_uframes_t>(std::lround(o.period_ms * kSampleRateHz / 1000.0));
    int dir = 0;
    check(snd_pcm_hw_params_set_period_size_near(pcm_, hw, &period, &dir), "period size refused");
    snd_pcm_uframes_t buffer = period * o.periods;
    check(snd_pcm_hw_params_set_buffer_size_near(pcm_, hw, &buffer), "buffer size refused");
    check(snd_pcm_hw_params(pcm_, hw), "hardware parameters refused");
    unsigned rate = 0;
    snd_pcm_hw_params_get_rate(hw, &rate, &dir);
    snd_pcm_hw_params_get_period_size(hw, &period, &dir);
    snd_pcm_hw_params_get_buffer_size(hw, &buffer);
    cfg_.rate_hz = rate;
    cfg_.channels = o.channels;
    cfg_.period_frames = period;
    cfg_.buffer_frames = buffer;

    snd_pcm_sw_params_t* sw = nullptr;
    snd_pcm_sw_params_alloca(&sw);
    check(snd_pcm_sw_params_current(pcm_, sw), "no software configuration");
    // Start once the buffer is full (no initial underrun); wake the writer per period.
    check(snd_pcm_sw_params_set_start_threshold(pcm_, sw, buffer), "start threshold refused");
    check(snd_pcm_sw_params_set_avail_min(pcm_, sw, period), "avail_min refused");
    check(snd_pcm_sw_params(pcm_, sw), "software parameters refused");
    check(snd_pcm_prepare(pcm_), "prepare failed");

    const std::size_t block = std::max<std::size_t>(o.max_block_frames, 1);
    if (float_) {
      fbuf_.resize(block * o.channels);
    } else {
      sbuf_.resize(block * o.channels);
    }
    block_ = block;
  }

  ~AlsaSinkImpl() override {
    if (pcm_) snd_pcm_close(pcm_);
  }

  bool write(std::span<const float> mono) noexcept override {
    if (!pcm_) return false;
    const unsigned ch = cfg_.channels;
    while (!mono.empty()) {
      const std::size_t n = std::min(mono.size(), block_);
      for (std::size_t i = 0; i < n; ++i) {
        const float x = std::clamp(mono[i], -1.0f, 1.0f);
        for (unsigned c = 0; c < ch; ++c) {
          if (float_) {
            fbuf_[i * ch + c] = x;
          } else {
            sbuf_[i * ch + c] = static_cast<std::int16_t>(std::lround(x * 32767.0f));
          }
        }
      }
      std::size_t done = 0;
      while (done < n) {
        const void* p = float_ ? static_cast<const void*>(fbuf_.data() + done * ch)
                               : static_cast<const void*>(sbuf_.data() + done * ch);
        const snd_pcm_sframes_t w =
            snd_pcm_writei(pcm_, p, static_cast<snd_pcm_uframes_t>(n - done));
        if (w >= 0) {
          done += static_cast<std::size_t>(w);
          continue;
        }
        if (w == -EPIPE || w == -ESTRPIPE || w == -EINTR) {
          if (w != -EINTR) ++underruns_;
          if (snd_pcm_recover(pcm_, static_cast<int>(w), 1) == 0) continue;
        }
        err_ = snd_strerror(static_cast<int>(w));
        return false;
      }
      frames_ += n;
      mono = mono.subspan(n);
    }
    return true;
  }

  void close() override {
    if (!pcm_) return;
    snd_pcm_drain(pcm_);
    const int rc = snd_pcm_close(pcm_);
    pcm_ = nullptr;
    if (rc < 0) fail("close failed", rc);
  }

  std::string describe() const override {
    return "ALSA '" + opt_.device + "' (" + std::to_string(cfg_.rate_hz) + " Hz, " +
           std::to_string(cfg_.channels) + " ch, " + cfg_.format + ", period " +
           std::to_string(cfg_.period_frames) + " frames, buffer " +
           std::to_string(cfg_.buffer_frames) + " frames = " + ms(cfg_.latency_ms()) + " ms)";
  }
  std::string error() const override {
    return err_ ? "ALSA '" + opt_.device + "': " + err_ : std::string();
  }
  std::uint64_t frames_written() const noexcept override { return frames_; }
  const AlsaConfig& config() const noexcept override { return cfg_; }
  std::uint64_t underruns() const noexcept override { return underruns_; }

 private:
  [[noreturn]] void fail(const std::string& what, int rc) {
    if (pcm_) {
      snd_pcm_close(pcm_);
      pcm_ = nullptr;
    }
    throw std::runtime_error("ALSA '" + opt_.device + "': " + what +
                             (rc < 0 ? std::string(": ") + snd_strerror(rc) : std::string()));
  }
  void check(int rc, const std::string& what) {
    if (rc < 0) fail(what, rc);
  }

  AlsaOptions opt_;
  AlsaConfig cfg_;
  snd_pcm_t* pcm_ = nullptr;
  bool float_ = false;
  std::size_t block_ = 0;
  std::vector<float> fbuf_;
  std::vector<std::int16_t> sbuf_;
  std::uint64_t frames_ = 0;
  std::uint64_t underruns_ = 0;
  const char* err_ = nullptr;
};

}  // namespace

std::unique_ptr<AlsaSink> open_alsa_sink(const AlsaOptions& options) {
  return std::make_unique<AlsaSinkImpl>(options);
}

}  // namespace drivesim::audio
