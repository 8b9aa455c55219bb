// Tests of nonrt/audio/src/live.cpp: rendering from a core's vehicle-state seqlock, with an
// in-process stand-in for the core (a segment this test creates and writes).

#include "drivesim/audio/live.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <numbers>
#include <string>
#include <thread>
#include <vector>

#include "audio_test_support.hpp"
#include "drivesim/shm/core_segment.hpp"

namespace drivesim::audio {
namespace {

class MemorySink final : public AudioSink {
 public:
  MemorySink() { samples.reserve(48000 * 4); }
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

// A core segment owned by this process (so its writer is alive), state kRunning.
struct FakeCore {
  FakeCore()
      : seg(shm::Segment::create(shm::core_segment_name("audiolive" + std::to_string(::getpid())),
                                 shm::kCoreMagic, shm::kLayoutVersion, sizeof(shm::CoreSegment))) {
    cs().driver_input.init(shm::OverflowPolicy::kOverwriteOldest);
    cs().telemetry.init(shm::OverflowPolicy::kOverwriteOldest);
    cs().vehicle_state.init();
    cs().status.run_state.store(static_cast<std::uint32_t>(shm::CoreRunState::kRunning));
    seg.mark_ready();
  }
  ~FakeCore() { shm::Segment::unlink(seg.name()); }
  shm::CoreSegment& cs() { return seg.as<shm::CoreSegment>(); }
  void stop() {
    cs().status.run_state.store(static_cast<std::uint32_t>(shm::CoreRunState::kStopped));
  }
  shm::Segment seg;
};

shm::VehicleState cruising(std::uint64_t tick) {
  shm::VehicleState v{};
  v.tick = tick;
  v.sim_time_ns = static_cast<std::int64_t>(tick) * 1'000'000;
  v.vx_mps = 20.0;
  v.vy_mps = -1.0;
  v.engine_speed_radps = 3000.0 * std::numbers::pi / 30.0;
  v.throttle = 0.4;
  v.brake = 0.0;
  v.gear = 4;
  v.slip_ratio_max = -0.02;
  v.slip_angle_max_rad = -0.01;
  return v;
}

TEST(AudioLive, StateMapsOntoTheSynthesisInputs) {
  const AudioInputs in = inputs_from_state(cruising(7), 0.25);
  EXPECT_DOUBLE_EQ(in.speed_mps, std::hypot(20.0, 1.0));
  EXPECT_DOUBLE_EQ(in.engine_speed_radps, 100.0 * std::numbers::pi);
  EXPECT_DOUBLE_EQ(in.engine_load, 0.4);
  EXPECT_EQ(in.gear, 4);
  EXPECT_DOUBLE_EQ(in.slip_ratio_max, 0.02);
  EXPECT_DOUBLE_EQ(in.slip_angle_max_rad, 0.01);
  EXPECT_DOUBLE_EQ(in.brake, 0.0);
  EXPECT_DOUBLE_EQ(in.environment_level, 0.25);
}

// The core's 1 kHz writer, until told to stop.
struct Writer {
  explicit Writer(FakeCore& c)
      : t([&c, this] {
          for (std::uint64_t k = 1; !done.load(); ++k) {
            c.cs().vehicle_state.store(cruising(k));
            std::this_thread::sleep_for(std::chrono::milliseconds(1));
          }
        }) {}
  ~Writer() {
    done.store(true);
    t.join();
  }
  std::atomic<bool> done{false};
  std::thread t;
};

TEST(AudioLive, RendersTheRequestedDurationPacedByTheClock) {
  FakeCore core;
  Writer w(core);
  MemorySink sink;
  AudioSink* sinks[] = {&sink};
  LiveOptions o;
  o.duration_s = 0.3;
  const LiveSummary s = render_live(test::sedan(), core.seg, sinks, o);
  EXPECT_EQ(s.end, LiveEnd::kDuration);
  EXPECT_EQ(s.audio.frames, 14400u);
  EXPECT_EQ(sink.samples.size(), 14400u);
  EXPECT_EQ(s.blocks, 60u);  // 5 ms blocks
  // Paced by CLOCK_MONOTONIC: not faster than real time (the last block is due at 295 ms).
  EXPECT_GE(s.wall_s, 0.29);
  EXPECT_GT(s.fresh_blocks, 10u);
  EXPECT_GT(s.last_tick, s.first_tick);
  EXPECT_GT(s.first_tick, 0u);
  EXPECT_NEAR(s.max_engine_speed_radps, 100.0 * std::numbers::pi, 1e-9);
  EXPECT_GT(s.audio.component_rms_dbfs[static_cast<std::size_t>(Component::kEngine)], -40.0);
  EXPECT_GT(s.audio.component_rms_dbfs[static_cast<std::size_t>(Component::kWind)], -60.0);
}

// A device that does not block (ALSA's null PCM) must not let the loop run ahead: the clock
// caps the lead at the device buffer plus two blocks.
TEST(AudioLive, ADeviceThatDoesNotBlockIsHeldToTheClock) {
  FakeCore core;
  Writer w(core);
  MemorySink sink;
  AudioSink* sinks[] = {&sink};
  LiveOptions o;
  o.duration_s = 0.3;
  o.pace_by_clock = false;
  o.device_buffer_s = 0.015;
  const LiveSummary s = render_live(test::sedan(), core.seg, sinks, o);
  EXPECT_EQ(s.end, LiveEnd::kDuration);
  EXPECT_EQ(s.audio.frames, 14400u);
  EXPECT_GE(s.wall_s, 0.3 - 0.025 - 0.005);
  EXPECT_GT(s.capped_blocks, 30u);
}

TEST(AudioLive, EndsWhenTheCoreStopsAndWhenSignalled) {
  {
    FakeCore core;
    Writer w(core);
    MemorySink sink;
    AudioSink* sinks[] = {&sink};
    std::thread stopper([&core] {
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
      core.stop();
    });
    const LiveSummary s = render_live(test::sedan(), core.seg, sinks, LiveOptions{});
    stopper.join();
    EXPECT_EQ(s.end, LiveEnd::kCoreStopped);
    EXPECT_GT(s.audio.frames, 4800u);        // more than 0.1 s
    EXPECT_LT(s.audio.frames, 48000u * 5u);  // and it did end
  }
  {
    FakeCore core;
    Writer w(core);
    MemorySink sink;
    AudioSink* sinks[] = {&sink};
    std::atomic<bool> stop{false};
    LiveOptions o;
    o.stop = &stop;
    std::thread stopper([&stop] {
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      stop.store(true);
    });
    const LiveSummary s = render_live(test::sedan(), core.seg, sinks, o);
    stopper.join();
    EXPECT_EQ(s.end, LiveEnd::kSignalled);
    EXPECT_LT(s.audio.frames, 48000u * 5u);
  }
}

TEST(AudioLive, AStoppedCoreGivesNoAudio) {
  FakeCore core;
  core.stop();
  MemorySink sink;
  AudioSink* sinks[] = {&sink};
  const LiveSummary s = render_live(test::sedan(), core.seg, sinks, LiveOptions{});
  EXPECT_EQ(s.end, LiveEnd::kCoreStopped);
  EXPECT_EQ(s.audio.frames, 0u);
}

TEST(AudioLive, WithoutAPublishedStateItRendersAtRestAndCountsIt) {
  FakeCore core;  // never writes a state
  MemorySink sink;
  AudioSink* sinks[] = {&sink};
  LiveOptions o;
  o.duration_s = 0.05;
  o.first_state_wait_s = 0.05;
  const LiveSummary s = render_live(test::sedan(), core.seg, sinks, o);
  EXPECT_EQ(s.end, LiveEnd::kDuration);
  EXPECT_EQ(s.audio.frames, 2400u);
  EXPECT_EQ(s.unpublished_blocks, s.blocks);
  EXPECT_EQ(s.max_engine_speed_radps, 0.0);
  EXPECT_LT(s.audio.component_rms_dbfs[static_cast<std::size_t>(Component::kEngine)], -150.0);
}

}  // namespace
}  // namespace drivesim::audio
