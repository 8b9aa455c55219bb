#pragma once
// Live rendering from a running core's vehicle state (its seqlock in shared memory, or the
// VehicleState DDS topic: drivesim/dds/state_source.hpp), paced at the
// display rate by absolute CLOCK_MONOTONIC sleeps, with transport-delay compensation: each frame
// draws the pose predicted for its display time from the latest state's velocities and
// accelerations (pose.hpp), the lead being the state's age + the smoothed render time + the
// display latency. The core is never slowed: the seqlock read is wait-free for the writer, and
// DDS samples come from drivesim-bridge, never from the core's thread.
// Not rt-safe (GL, the per-frame callback); the loop itself allocates nothing per frame.

#include <atomic>
#include <cstdint>
#include <functional>

#include "drivesim/dds/state_source.hpp"
#include "drivesim/shm/segment.hpp"
#include "drivesim/visual/histogram.hpp"
#include "drivesim/visual/renderer.hpp"

namespace drivesim::visual {

struct LiveFrame {
  shm::VehicleState state;    // the latest state read
  Pose drawn;                 // the pose the frame was drawn from (predicted or as read)
  double state_age_s = 0;     // now − the state's time stamp when the frame started [s]
  double lead_s = 0;          // how far the pose was predicted ahead [s] (0 without prediction)
  double render_s = 0;        // render time of this frame [s]
  double display_time_s = 0;  // CLOCK_MONOTONIC estimate of when the frame is seen [s]
};

struct LiveOptions {
  double fps = 30;                // display rate [Hz]
  double duration_s = 0;          // 0: until the core stops or *stop
  bool predict = true;            // transport-delay compensation
  double display_latency_s = -1;  // scan-out; < 0: one frame (1/fps)
  double first_state_wait_s = 5;  // wait this long for the core's first state
  const std::atomic<bool>* stop = nullptr;
  std::function<void(const LiveFrame&, const Image&)> on_frame;  // e.g. save a PNG, progress
};

enum class LiveEnd : std::uint8_t { kCoreStopped, kDuration, kSignalled, kNoState };
const char* live_end_name(LiveEnd e) noexcept;

struct LiveSummary {
  std::uint64_t frames = 0;
  std::uint64_t repeated_states = 0;  // frames drawn from the same tick as the previous one
  std::uint64_t busy_reads = 0;       // seqlock reads that gave up (writer mid-store)
  std::uint64_t late_frames = 0;      // frames that started more than one period late
  double wall_s = 0;
  double mean_lead_ms = 0;
  TimingHistogram render_ms;          // render time per frame
  TimingHistogram age_at_display_ms;  // state age at display: age + render + display latency
  LiveEnd end = LiveEnd::kCoreStopped;
};

// The state's time stamp on CLOCK_MONOTONIC [s]: the core's first deadline (status.start_time_ns)
// plus the state's simulated time.
double state_stamp_s(const shm::Segment& core, const shm::VehicleState& s) noexcept;
double monotonic_s() noexcept;

// Until the source is no longer alive (the core stopped, or no DDS sample within its timeout),
// the duration, or *stop.
LiveSummary render_live(Renderer& r, dds::VehicleStateSource& src, const LiveOptions& o);
// The same from an attached core segment.
LiveSummary render_live(Renderer& r, const shm::Segment& core, const LiveOptions& o);

}  // namespace drivesim::visual
