// Live rendering from a running core's vehicle-state seqlock (see live.hpp).

#include "drivesim/audio/live.hpp"

#include <time.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <stdexcept>
#include <vector>

#include "drivesim/nonrt/core_attach.hpp"
#include "drivesim/shm/core_segment.hpp"

namespace drivesim::audio {

namespace {

std::int64_t now_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

bool stopped(const std::atomic<bool>* stop) noexcept {
  return stop && stop->load(std::memory_order_relaxed);
}

// Sleeps until the absolute CLOCK_MONOTONIC time t_ns (or the stop flag, via EINTR).
void sleep_until(std::int64_t t_ns, const std::atomic<bool>* stop) noexcept {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(t_ns / 1'000'000'000);
  ts.tv_nsec = static_cast<long>(t_ns % 1'000'000'000);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
    if (stopped(stop)) return;
  }
}

}  // namespace

AudioInputs inputs_from_state(const shm::VehicleState& v, double environment_level) noexcept {
  AudioInputs in;
  in.speed_mps = std::hypot(v.vx_mps, v.vy_mps);
  in.engine_speed_radps = v.engine_speed_radps;
  in.engine_load = std::clamp(v.throttle, 0.0, 1.0);
  in.gear = v.gear;
  in.slip_ratio_max = std::abs(v.slip_ratio_max);
  in.slip_angle_max_rad = std::abs(v.slip_angle_max_rad);
  in.brake = std::clamp(v.brake, 0.0, 1.0);
  in.environment_level = environment_level;
  return in;
}

const char* live_end_name(LiveEnd e) noexcept {
  switch (e) {
    case LiveEnd::kCoreStopped:
      return "the core stopped (or its state stopped arriving)";
    case LiveEnd::kDuration:
      return "duration reached";
    case LiveEnd::kSignalled:
      return "signalled";
  }
  return "?";
}

LiveSummary render_live(const AudioModel& model, const shm::Segment& core,
                        std::span<AudioSink* const> sinks, const LiveOptions& o) {
  dds::ShmStateSource src(core);
  return render_live(model, src, sinks, o);
}

LiveSummary render_live(const AudioModel& model, dds::VehicleStateSource& src,
                        std::span<AudioSink* const> sinks, const LiveOptions& o) {
  dds::StateSample ss;
  const double block_ms = std::clamp(o.block_ms, 0.1, 100.0);
  const auto block = static_cast<std::size_t>(std::lround(block_ms * kSampleRateHz / 1000.0));
  const auto block_ns =
      static_cast<std::int64_t>(std::llround(static_cast<double>(block) * 1e9 / kSampleRateHz));
  const std::uint64_t total =
      o.duration_s > 0.0 ? static_cast<std::uint64_t>(std::llround(o.duration_s * kSampleRateHz))
                         : UINT64_MAX;
  std::vector<float> buf(block);  // configure time: the only allocation
  AudioState s = make_state(model, o.seed);
  LiveSummary sum;

  // Wait for the first published state, so the sound starts with the core's loop.
  shm::ReadStatus rs = src.latest(ss);
  const std::int64_t wait_until =
      now_ns() + static_cast<std::int64_t>(std::max(0.0, o.first_state_wait_s) * 1e9);
  while (rs == shm::ReadStatus::kNeverWritten && src.alive() && !stopped(o.stop) &&
         now_ns() < wait_until) {
    sleep_until(now_ns() + 2'000'000, o.stop);
    rs = src.latest(ss);
  }
  const shm::VehicleState& vs = ss.state;
  bool have_state = rs == shm::ReadStatus::kOk;
  AudioInputs in = have_state ? inputs_from_state(vs, o.environment_level)
                              : inputs_from_state(shm::VehicleState{}, o.environment_level);
  if (have_state) sum.first_tick = sum.last_tick = vs.tick;
  std::uint64_t prev_tick = have_state ? vs.tick : 0;

  const std::int64_t start = now_ns();
  // Device pacing: the wall-clock time at which the device has played everything written so
  // far minus its buffer (re-anchored whenever a write blocks), and the lead allowed over it.
  std::int64_t anchor = start;
  const auto buffer_ns = static_cast<std::int64_t>(std::max(0.0, o.device_buffer_s) * 1e9);
  const std::int64_t lead_ns = buffer_ns + 2 * block_ns;
  std::uint64_t done = 0;
  std::uint64_t next_report = 0;
  for (;;) {
    if (stopped(o.stop)) {
      sum.end = LiveEnd::kSignalled;
      break;
    }
    if (done >= total) {
      sum.end = LiveEnd::kDuration;
      break;
    }
    if (!src.alive()) {
      sum.end = LiveEnd::kCoreStopped;
      break;
    }
    if (o.pace_by_clock) {
      // Block k is due at start + k·block; render it then (at once when already late).
      const std::int64_t due = start + static_cast<std::int64_t>(sum.blocks) * block_ns;
      const std::int64_t t = now_ns();
      if (t < due) {
        sleep_until(due, o.stop);
        if (stopped(o.stop)) continue;
      } else if (t - due > block_ns) {
        ++sum.late_blocks;
        sum.max_lateness_ms = std::max(sum.max_lateness_ms, 1e-6 * static_cast<double>(t - due));
      }
    }
    if (!o.pace_by_clock) {
      const auto audio_ns =
          static_cast<std::int64_t>(static_cast<double>(done) * 1e9 / kSampleRateHz);
      if (now_ns() - anchor < audio_ns - lead_ns) {
        ++sum.capped_blocks;
        sleep_until(anchor + audio_ns - lead_ns, o.stop);
        if (stopped(o.stop)) continue;
      }
    }
    // The latest state: a read that gives up (writer mid-store) keeps the previous inputs.
    switch (src.latest(ss)) {
      case shm::ReadStatus::kOk:
        in = inputs_from_state(vs, o.environment_level);
        if (!have_state) sum.first_tick = vs.tick;
        if (!have_state || vs.tick != prev_tick) ++sum.fresh_blocks;
        have_state = true;
        prev_tick = sum.last_tick = vs.tick;
        if (std::isfinite(vs.engine_speed_radps)) {
          sum.max_engine_speed_radps = std::max(sum.max_engine_speed_radps, vs.engine_speed_radps);
        }
        break;
      case shm::ReadStatus::kBusy:
        ++sum.busy_reads;
        break;
      case shm::ReadStatus::kNeverWritten:
        ++sum.unpublished_blocks;
        break;
    }
    const auto n = static_cast<std::size_t>(std::min<std::uint64_t>(block, total - done));
    const std::span<float> out(buf.data(), n);
    render(model, s, in, out);
    const std::int64_t before_write = now_ns();
    for (AudioSink* sink : sinks) {
      if (!sink->write(out)) throw std::runtime_error(sink->error());
    }
    done += n;
    ++sum.blocks;
    if (!o.pace_by_clock) {
      const std::int64_t after = now_ns();
      if (after - before_write > block_ns / 2) {
        // The write blocked: the device's buffer is full, it has played all but buffer_ns.
        anchor = after -
                 static_cast<std::int64_t>(static_cast<double>(done) * 1e9 / kSampleRateHz) +
                 buffer_ns;
      }
    }
    if (o.progress && done >= next_report) {
      o.progress(static_cast<double>(done) / kSampleRateHz, vs);
      next_report = done + static_cast<std::uint64_t>(kSampleRateHz);
    }
  }
  sum.wall_s = 1e-9 * static_cast<double>(now_ns() - start);
  sum.audio = summarise(s, done);
  sum.audio.squeal_possible = true;
  return sum;
}

}  // namespace drivesim::audio
