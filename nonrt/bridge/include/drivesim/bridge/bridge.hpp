#pragma once
// The DDS bridge's pure parts: shm message → DDS sample conversions, the rig status and latency
// statistics built from the core's segment, the events derived from consecutive ticks, and the
// gap accounting of the telemetry ring. Not rt-safe (the bridge is a non-real-time process).

#include <cstdint>
#include <string>
#include <vector>

#include "drivesim/latency/report.hpp"
#include "drivesim/shm/core_segment.hpp"
#include "drivesim_topics.h"

namespace drivesim::bridge {

// The DDS types that mirror a shm message have its layout (tests/shm/dds/idl_mirror_test.cpp).
drivesim_dds_VehicleState to_dds(const shm::VehicleState& s) noexcept;
drivesim_dds_MotionState to_dds(const shm::MotionState& s) noexcept;
drivesim_dds_Telemetry to_dds(const shm::TelemetrySample& s) noexcept;
drivesim_dds_ActuatorState actuator_state(const shm::TelemetrySample& s,
                                          const shm::ActuatorFeedback& fb) noexcept;

// Gaps in the telemetry ring: the ring's own lost count (a lapped reader) and the tick numbers.
struct GapCounter {
  std::uint64_t gaps = 0;       // gaps seen
  std::uint64_t lost = 0;       // ticks lost in them
  std::uint64_t samples = 0;    // samples seen
  std::uint64_t last_tick = 0;  // valid when samples > 0
  // Returns the ticks lost right before `tick` (0: contiguous). A tick that goes backwards
  // (a restarted core) starts a new sequence and is not counted as lost.
  std::uint64_t see(std::uint64_t tick) noexcept;
};

// The rig status from the segment's counters and the newest sample.
drivesim_dds_RigStatus rig_status(const std::string& instance, const shm::CoreStatus& st,
                                  const shm::TelemetrySample* newest, bool core_alive,
                                  const GapCounter& gaps) noexcept;

// One histogram's figures [ns].
drivesim_dds_LatencyFigures latency_figures(const latency::HistogramSeries& s);
drivesim_dds_LatencyStats latency_stats(const latency::LatencySnapshot& snap, std::uint64_t tick);

// Events between the previous tick (nullptr: none yet) and this one.
std::vector<drivesim_dds_ExperimentEvent> tick_events(const shm::TelemetrySample* prev,
                                                      const shm::TelemetrySample& cur);
drivesim_dds_ExperimentEvent make_event(drivesim_dds_EventKind kind, std::uint64_t tick,
                                        std::int64_t sim_time_ns, std::int64_t code,
                                        const std::string& text) noexcept;

}  // namespace drivesim::bridge
