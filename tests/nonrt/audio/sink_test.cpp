// Tests of nonrt/audio/src/wav_sink.cpp and alsa_sink.cpp.

#include "drivesim/audio/sink.hpp"

#include <gtest/gtest.h>
#include <sndfile.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "audio_test_support.hpp"

namespace drivesim::audio {
namespace {

namespace fs = std::filesystem;

std::vector<float> some_audio(std::size_t n) {
  const AudioModel m = test::sedan();
  AudioState s = make_state(m, 11);
  AudioInputs in;
  in.engine_speed_radps = test::rpm_to_radps(3000);
  in.engine_load = 0.6;
  in.speed_mps = 20.0;
  in.gear = 3;
  std::vector<float> x(n);
  render(m, s, in, x);
  return x;
}

fs::path temp_file(const std::string& name) {
  return fs::temp_directory_path() / ("drivesim_audio_" + std::to_string(::getpid()) + "_" + name);
}

void round_trip(WavFormat format, double tolerance) {
  const auto x = some_audio(48000 / 2 + 123);
  const fs::path file = temp_file(format == WavFormat::kFloat32 ? "f.wav" : "i.wav");
  {
    auto sink = open_wav_sink(file, {format});
    ASSERT_TRUE(sink->write(std::span<const float>(x.data(), 1000)));
    ASSERT_TRUE(sink->write(std::span<const float>(x.data() + 1000, x.size() - 1000)));
    EXPECT_EQ(sink->frames_written(), x.size());
    sink->close();
  }
  SF_INFO info{};
  SNDFILE* f = sf_open(file.c_str(), SFM_READ, &info);
  ASSERT_NE(f, nullptr) << sf_strerror(nullptr);
  EXPECT_EQ(info.samplerate, 48000);
  EXPECT_EQ(info.channels, 1);
  EXPECT_EQ(info.frames, static_cast<sf_count_t>(x.size()));
  EXPECT_EQ(info.format & SF_FORMAT_TYPEMASK, SF_FORMAT_WAV);
  EXPECT_EQ(info.format & SF_FORMAT_SUBMASK,
            format == WavFormat::kFloat32 ? SF_FORMAT_FLOAT : SF_FORMAT_PCM_16);
  std::vector<float> y(x.size());
  EXPECT_EQ(sf_readf_float(f, y.data(), static_cast<sf_count_t>(y.size())),
            static_cast<sf_count_t>(y.size()));
  sf_close(f);
  double worst = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i) worst = std::max(worst, double(std::abs(x[i] - y[i])));
  EXPECT_LE(worst, tolerance);
  fs::remove(file);
}

TEST(AudioWavSink, Float32RoundTripsExactly) { round_trip(WavFormat::kFloat32, 0.0); }
TEST(AudioWavSink, Pcm16RoundTripsWithinOneStep) { round_trip(WavFormat::kPcm16, 1.0 / 32768.0); }

TEST(AudioWavSink, UnwritablePathIsNamed) {
  try {
    open_wav_sink("/nonexistent-dir/x.wav");
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent-dir/x.wav"), std::string::npos);
  }
}

TEST(AudioAlsaSink, NullDeviceTakesSmallBuffersAt48kHz) {
  AlsaOptions o;
  o.device = "null";
  o.channels = 2;
  o.period_ms = 5.0;
  o.periods = 3;
  o.max_block_frames = 480;
  std::unique_ptr<AlsaSink> sink;
  try {
    sink = open_alsa_sink(o);
  } catch (const std::exception& e) {
    GTEST_SKIP() << "ALSA's \"null\" PCM does not open here (" << e.what()
                 << "); the ALSA sink is untested on this machine";
  }
  const AlsaConfig& c = sink->config();
  std::printf("[ figures  ] %s\n", sink->describe().c_str());
  EXPECT_EQ(c.rate_hz, 48000u);
  EXPECT_EQ(c.channels, 2u);
  EXPECT_GT(c.period_frames, 0u);
  EXPECT_GE(c.buffer_frames, 2 * c.period_frames);
  EXPECT_LT(c.latency_ms(), 20.0);
  const auto x = some_audio(48000 / 5);
  EXPECT_TRUE(sink->write(x)) << sink->error();
  EXPECT_EQ(sink->frames_written(), x.size());
  sink->close();
}

TEST(AudioAlsaSink, UnknownDeviceIsNamed) {
  AlsaOptions o;
  o.device = "drivesim_no_such_pcm";
  try {
    open_alsa_sink(o);
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("drivesim_no_such_pcm"), std::string::npos);
  }
}

}  // namespace
}  // namespace drivesim::audio
