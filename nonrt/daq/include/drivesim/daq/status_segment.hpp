#pragma once
// drivesim-daq's own shared-memory segment, `/drivesim.<instance>.daq` (docs/daq.md): its status
// for the console (state, take-over reason and times, counters, the end-to-end latency) and a
// command mailbox the operator writes (`drivesim-daq --resume | --safe-home --instance NAME`).
// drivesim-daq creates it and is the one writer of everything but the mailbox's request word.

#include <atomic>
#include <cstdint>
#include <string>
#include <type_traits>

#include "drivesim/shm/latency_histogram.hpp"
#include "drivesim/shm/segment.hpp"

namespace drivesim::daq {

inline constexpr std::uint64_t kDaqMagic = 0x5f5141444d495344ull;  // "DSIMDAQ_" little-endian
inline constexpr std::uint32_t kDaqLayoutVersion = 1;

enum class DaqRequest : std::uint32_t { kNone = 0, kResume = 1, kSafeHome = 2 };

// One request word: (sequence << 8) | DaqRequest. A sender increments the sequence with a
// compare-exchange (several senders cannot lose each other's increment); the bridge acts on each
// new sequence once, in its next cycle, and echoes it in `ack_seq` with the outcome.
struct DaqMailbox {
  std::atomic<std::uint64_t> request;
  std::atomic<std::uint64_t> ack_seq;     // the last sequence the bridge took
  std::atomic<std::uint32_t> ack_result;  // 0 taken; 1 nothing to resume / already relaying
};

struct DaqStatus {
  std::atomic<std::uint32_t> state;           // daq::HostState
  std::atomic<std::uint32_t> reason;          // daq::TakeoverReason of the current take-over
  std::atomic<std::uint32_t> resume_pending;  // 1 while a resume waits for its conditions
  std::atomic<std::uint32_t> resume_block;    // daq::ResumeBlock: why it waits / was refused
  std::atomic<std::uint32_t> link_up;         // 1 while DAQ feedback arrives
  std::atomic<std::uint32_t> daq_state;       // protocol::daq::DaqState of the servo DAQ
  std::atomic<std::int64_t> took_over_ns;     // CLOCK_MONOTONIC of the last take-over [ns]
  std::atomic<std::int64_t> parked_ns;        // …of the last park [ns]
  std::atomic<std::int64_t> handed_back_ns;   // …of the last hand-back [ns]
  std::atomic<std::uint64_t> takeovers, parks, resumes, resumes_refused;
  std::atomic<std::uint64_t> cycles, command_pairs, samples, no_answer;
  // The newest end-to-end figures (µs) from `end_to_end`, refreshed every 100 cycles.
  std::atomic<std::int64_t> e2e_p50_us, e2e_p99_us, e2e_max_us;
};

struct DaqSegment {
  shm::SegmentHeader header;  // must be first; heartbeat bumped every cycle
  DaqStatus status;
  DaqMailbox mailbox;
  // A cab frame's arrival (DriverInput.source_time_ns, carried in ActuatorCommand.input_time_ns)
  // → the first valve frames on the bus carrying that input.
  shm::LatencyHistogram end_to_end;
};
static_assert(std::is_standard_layout_v<DaqSegment>);
static_assert(offsetof(DaqSegment, header) == 0);

inline std::string daq_segment_name(const std::string& instance) {
  return "/drivesim." + instance + ".daq";
}

// p in [0, 1] as the upper edge of the bin holding it [µs]; −1 without samples. Not rt-safe in
// the sense of its cost (scans 10 000 bins): call it rarely.
inline std::int64_t histogram_percentile_us(const shm::LatencyHistogram& h, double p) noexcept {
  const std::uint64_t n = h.count.load(std::memory_order_acquire);
  if (n == 0) return -1;
  auto want = static_cast<std::uint64_t>(p * static_cast<double>(n) + 0.999999);
  if (want < 1) want = 1;
  std::uint64_t acc = 0;
  for (std::size_t i = 0; i < shm::LatencyHistogram::kBins; ++i) {
    acc += h.bins[i].load(std::memory_order_relaxed);
    if (acc >= want) return static_cast<std::int64_t>(i + 1);
  }
  return static_cast<std::int64_t>(shm::LatencyHistogram::kBins);
}

}  // namespace drivesim::daq
