#pragma once
// Live rendering from a running drivesim-core (not rt-safe: drives I/O and sleeps; the core is
// never touched beyond reading its vehicle-state seqlock slot, which never blocks the writer).
//
// Once per block the renderer reads the latest VehicleState from its source (the core's seqlock,
// or the VehicleState DDS topic: drivesim/dds/state_source.hpp), turns it
// into AudioInputs (inputs_from_state) and renders the block into the sinks. The pace comes
// from the audio clock: a blocking ALSA write returns once the device has room, so the loop
// runs at the device's rate. Without a device (WAV only) each block waits for its own deadline
// on CLOCK_MONOTONIC (absolute clock_nanosleep, so the file's length follows the wall clock and
// the error does not accumulate; a block that starts late is counted and rendered at once).
// A device that does not block (ALSA's "null" PCM) would let the loop run ahead of real time,
// so with a device the clock still caps the lead: the audio may run ahead of the wall clock by
// the device buffer plus two blocks, re-anchored to the device each time a write blocks (so
// the device's clock, not CLOCK_MONOTONIC, paces a real card and drift between them never
// causes a sleep).
// The loop ends when the source is no longer alive (the core's run state is kStopped or its
// writer died; over DDS also when no sample arrived within the source's timeout), at the
// requested duration, or when the stop flag is set (SIGINT/SIGTERM in the program).

#include <atomic>
#include <cstdint>
#include <functional>
#include <optional>
#include <span>

#include "drivesim/audio/offline.hpp"
#include "drivesim/audio/sink.hpp"
#include "drivesim/audio/synth.hpp"
#include "drivesim/dds/state_source.hpp"
#include "drivesim/shm/messages.hpp"
#include "drivesim/shm/segment.hpp"

namespace drivesim::audio {

// The synthesis inputs for one published vehicle state. Speed over ground from vx and vy; the
// throttle stands in for the engine load (as offline without an engine_load column); slips are
// taken as magnitudes. rt-safe.
AudioInputs inputs_from_state(const shm::VehicleState& state, double environment_level) noexcept;

enum class LiveEnd {
  kCoreStopped,  // the core's run state became kStopped, or its writer process died
  kDuration,     // the requested duration was rendered
  kSignalled,    // the stop flag was set
};
const char* live_end_name(LiveEnd e) noexcept;

struct LiveOptions {
  std::uint64_t seed = 1;
  double block_ms = 5.0;           // the state is read once per block
  double environment_level = 0.3;  // ambience level 0…1 (the core publishes none)
  double duration_s = 0.0;         // stop after this much audio; 0: until the core stops
  bool pace_by_clock = true;       // false when a sink paces the loop (ALSA blocking writes)
  double device_buffer_s = 0.015;  // with pace_by_clock false: the device's buffer (latency)
  // Before the clock starts, wait up to this long for the core's first published state (a
  // core that has just created its segment publishes once its loop runs).
  double first_state_wait_s = 10.0;
  const std::atomic<bool>* stop = nullptr;  // polled once per block; may be null
  // Called about once a second of audio with the audio time and the latest state; may be empty.
  std::function<void(double, const shm::VehicleState&)> progress;
};

struct LiveSummary {
  OfflineSummary audio;  // length, peak, RMS, meters (squeal_possible: always true)
  LiveEnd end = LiveEnd::kCoreStopped;
  std::uint64_t blocks = 0;
  std::uint64_t fresh_blocks = 0;        // blocks that saw a newer tick than the block before
  std::uint64_t busy_reads = 0;          // seqlock reads that gave up (writer mid-store): held
  std::uint64_t unpublished_blocks = 0;  // no state published yet: rendered at rest
  std::uint64_t late_blocks = 0;         // clock pacing: the block started after its deadline
  double max_lateness_ms = 0.0;          // clock pacing: the worst of those
  std::uint64_t capped_blocks = 0;       // device pacing: blocks the clock held back (no blocking)
  std::uint64_t first_tick = 0, last_tick = 0;  // core ticks seen (0 when none)
  double max_engine_speed_radps = 0.0;          // 0 when the core's vehicle model has no engine
  double wall_s = 0.0;                          // wall-clock time of the loop
};

// Renders the running core's sound until it stops (see above). `core` is the attached segment
// (nonrt::attach_core). Throws std::runtime_error when a sink fails (its error() text).
LiveSummary render_live(const AudioModel& model, const shm::Segment& core,
                        std::span<AudioSink* const> sinks, const LiveOptions& options);
// The same from any vehicle-state source (shm or DDS).
LiveSummary render_live(const AudioModel& model, dds::VehicleStateSource& src,
                        std::span<AudioSink* const> sinks, const LiveOptions& options);

}  // namespace drivesim::audio
