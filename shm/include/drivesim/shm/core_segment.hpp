#pragma once
// The layout of the core's shared-memory segment, `/drivesim.<instance>.core`. The core creates
// it and is its one writer of everything but the driver-input ring, whose producer is the cab
// process (or the virtual driver). Every field is reached by offset from the mapping: no
// pointers are stored.

#include <atomic>
#include <cstdint>
#include <string>
#include <type_traits>

#include "drivesim/shm/latency_histogram.hpp"
#include "drivesim/shm/messages.hpp"
#include "drivesim/shm/segment.hpp"
#include "drivesim/shm/seqlock.hpp"
#include "drivesim/shm/spsc_ring.hpp"

namespace drivesim::shm {

inline constexpr std::uint64_t kCoreMagic = 0x45524f434d495344ull;  // "DSIMCORE" little-endian

enum class CoreRunState : std::uint32_t {
  kStarting = 0,  // configured, loop not yet running
  kRunning = 1,   // loop ticking
  kStopped = 2,   // loop ended cleanly
};

// Counters the loop keeps; single writer (the RT thread), read live by tools.
struct CoreStatus {
  std::atomic<std::uint32_t> run_state;         // CoreRunState
  std::atomic<std::uint32_t> rt_active;         // 1 if SCHED_FIFO and mlockall took effect
  std::atomic<std::int64_t> period_ns;          // loop period [ns]
  std::atomic<std::int64_t> start_time_ns;      // CLOCK_MONOTONIC of the first deadline [ns]
  std::atomic<std::uint64_t> ticks;             // ticks run
  std::atomic<std::uint64_t> overruns;          // deadlines missed (ticks skipped)
  std::atomic<std::uint64_t> input_timeouts;    // ticks run on safe inputs
  std::atomic<std::uint64_t> inputs_received;   // driver inputs popped
  std::atomic<std::uint64_t> inputs_lost;       // driver inputs overwritten before the core read them
  std::atomic<std::uint64_t> model_faults;      // non-finite model states caught
  std::atomic<std::uint64_t> telemetry_dropped; // telemetry samples the ring refused
  std::atomic<std::int32_t> rt_priority;        // SCHED_FIFO priority in effect, 0 if none
  std::atomic<std::int32_t> rt_cpu;             // CPU the loop is pinned to, -1 if none
};

struct CoreSegment {
  SegmentHeader header;  // must be first
  CoreStatus status;
  SpscRing<DriverInput, 256> driver_input;      // overwrite-oldest: the newest input matters
  SeqlockSlot<VehicleState> vehicle_state;      // latest state for renderers and the console
  SpscRing<TelemetrySample, 8192> telemetry;    // overwrite-oldest: a late reader loses the oldest
  SeqlockSlot<ActuatorCommand> actuator_command;    // core → servo-DAQ bridge, every tick
  SeqlockSlot<ActuatorFeedback> actuator_feedback;  // servo-DAQ bridge → core
  LatencyHistogram wake_latency;                // actual wake-up minus deadline
  LatencyHistogram compute_time;                // work per tick
};
static_assert(std::is_standard_layout_v<CoreSegment>);
static_assert(offsetof(CoreSegment, header) == 0);

// "/drivesim.<instance>.core"; instance names are [A-Za-z0-9_-]{1,32}.
inline std::string core_segment_name(const std::string& instance) {
  return "/drivesim." + instance + ".core";
}

}  // namespace drivesim::shm
