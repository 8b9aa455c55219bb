// Tests of nonrt/audio/src/offline.cpp: a recorded run rendered into a sink.

#include "drivesim/audio/offline.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "audio_test_support.hpp"
#include "spectrum.hpp"

namespace drivesim::audio {
namespace {

class MemorySink final : public AudioSink {
 public:
  bool write(std::span<const float> x) noexcept override {
    samples.insert(samples.end(), x.begin(), x.end());
    return true;
  }
  void close() override {}
  std::string describe() const override { return "memory"; }
  std::string error() const override { return {}; }
  std::uint64_t frames_written() const noexcept override { return samples.size(); }
  std::vector<float> samples;
};

// A pull-away: idle, then full throttle, a squeal when slip columns are given.
std::string run_csv(bool slip) {
  std::string s = "t_s,speed_mps,engine_rpm,throttle,brake,gear";
  s += slip ? ",slip_ratio_max\n" : "\n";
  for (int i = 0; i <= 20; ++i) {
    const double t = 0.1 * i;
    const double thr = t < 1.0 ? 0.0 : 1.0;
    const double v = t < 1.0 ? 0.0 : 6.0 * (t - 1.0);
    const double rpm = 800 + (t < 1.0 ? 0.0 : 3000.0 * (t - 1.0));
    s += std::to_string(t) + "," + std::to_string(v) + "," + std::to_string(rpm) + "," +
         std::to_string(thr) + ",0,1";
    s += slip ? (t > 1.2 ? ",0.25\n" : ",0.0\n") : "\n";
  }
  return s;
}

TEST(AudioOffline, RendersTheRunsDurationAndReports) {
  const AudioModel m = test::sedan();
  const Telemetry run = parse_telemetry_csv(run_csv(true), "run.csv");
  MemorySink sink;
  AudioSink* sinks[] = {&sink};
  std::vector<double> progress;
  OfflineOptions o;
  o.progress = [&](double f) { progress.push_back(f); };
  const OfflineSummary sum = render_run(m, run, sinks, o);
  EXPECT_EQ(sum.frames, 96000u);  // 2.0 s at 48 kHz
  EXPECT_EQ(sink.samples.size(), 96000u);
  EXPECT_DOUBLE_EQ(sum.duration_s, 2.0);
  EXPECT_TRUE(sum.squeal_possible);
  EXPECT_GT(sum.component_rms_dbfs[static_cast<std::size_t>(Component::kSqueal)], -60.0);
  EXPECT_GT(sum.peak, 0.0);
  EXPECT_LE(sum.peak, 1.0);
  ASSERT_FALSE(progress.empty());
  EXPECT_DOUBLE_EQ(progress.back(), 1.0);
  // The first second is idle (no throttle, at rest): quieter than the pull-away.
  double e1 = 0.0, e2 = 0.0;
  for (std::size_t i = 0; i < 48000; ++i) e1 += double(sink.samples[i]) * sink.samples[i];
  for (std::size_t i = 48000; i < 96000; ++i) e2 += double(sink.samples[i]) * sink.samples[i];
  EXPECT_GT(10.0 * std::log10(e2 / e1), 6.0);
}

TEST(AudioOffline, NoSlipColumnsMeansNoSqueal) {
  const AudioModel m = test::sedan();
  const Telemetry run = parse_telemetry_csv(run_csv(false), "run.csv");
  MemorySink sink;
  AudioSink* sinks[] = {&sink};
  const OfflineSummary sum = render_run(m, run, sinks, {});
  EXPECT_FALSE(sum.squeal_possible);
  EXPECT_EQ(sum.component_rms_dbfs[static_cast<std::size_t>(Component::kSqueal)], -200.0);
}

TEST(AudioOffline, FiringFrequencyTracksTheRecordedEngineSpeed) {
  // Rows every 0.5 s of a 1000 → 4000 rpm ramp: between rows the renderer interpolates, so
  // the firing line (rpm/60 · 2 for four cylinders) follows the ramp, not the rows' steps.
  const AudioModel m = test::sedan(bit(Component::kEngine));
  std::string csv = "t_s,speed_mps,engine_rpm,throttle,brake,gear\n";
  for (int i = 0; i <= 6; ++i) {
    csv += std::to_string(0.5 * i) + ",10," + std::to_string(1000 + 1000 * i * 0.5) + ",0.3,0,2\n";
  }
  const Telemetry run = parse_telemetry_csv(csv, "ramp.csv");
  MemorySink sink;
  AudioSink* sinks[] = {&sink};
  render_run(m, run, sinks, {});
  for (double t : {0.75, 1.25, 1.9, 2.6}) {
    const double rpm = 1000.0 + 1000.0 * t;
    const double f_expected = rpm / 60.0 * 2.0;
    // 0.1 s around t (the ramp moves the line by ±1.7 Hz inside it).
    const auto at = static_cast<std::size_t>((t - 0.05) * 48000.0);
    const std::span<const float> piece(sink.samples.data() + at, 4800);
    const double f = test::peak_frequency(piece, 20.0, 400.0, 0.5);
    EXPECT_NEAR(f, f_expected, 3.0) << "t = " << t << " s";
  }
}

TEST(AudioOffline, SameSeedSameFile) {
  const AudioModel m = test::sedan();
  const Telemetry run = parse_telemetry_csv(run_csv(true), "run.csv");
  MemorySink a, b;
  AudioSink* sa[] = {&a};
  AudioSink* sb[] = {&b};
  render_run(m, run, sa, {});
  render_run(m, run, sb, {});
  EXPECT_EQ(a.samples, b.samples);
}

}  // namespace
}  // namespace drivesim::audio
