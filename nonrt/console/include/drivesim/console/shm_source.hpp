#pragma once
// The shared-memory data source: the core's segment (status counters, heartbeat, the
// vehicle-state, actuator-command and actuator-feedback seqlock slots, the latency histograms)
// and the header of every other `/drivesim.<instance>.*` segment. It never consumes a ring: the
// telemetry ring belongs to the recorder, and the plots sample the seqlock slots at the plot
// rate instead. Not rt-safe (it attaches, and checks pids with kill(2)).

#include <cstdint>
#include <map>
#include <optional>
#include <string>

#include "drivesim/console/data_source.hpp"
#include "drivesim/shm/core_segment.hpp"
#include "drivesim/shm/operator.hpp"

namespace drivesim::console {

// What the header of any drivesim segment says, read without knowing its layout.
struct SegmentProbe {
  std::string name;    // "/drivesim.<instance>.<what>"
  bool valid = false;  // a complete header (magic set, size sane)
  std::int32_t writer_pid = 0;
  std::uint32_t state = 0;  // shm::SegmentState
  std::uint64_t heartbeat = 0;
  std::uint32_t layout_version = 0;
};
// Maps the first 128 bytes of /dev/shm/<name> read-only; none when it does not exist.
std::optional<SegmentProbe> probe_segment(const std::string& name);

class ShmSource final : public DataSource {
 public:
  explicit ShmSource(std::string instance);
  std::string kind() const override { return "shm"; }
  std::vector<ProcessStatus> processes() override;
  std::optional<PlotSample> sample() override;
  std::vector<HistogramSnapshot> histograms() override;

  // The core's segment when attached (for the e-stop input path); refreshed by processes().
  shm::CoreSegment* core() noexcept;
  // Changes whenever a new core segment replaced the one before (pointers into it go stale).
  std::int64_t core_generation() const noexcept { return core_created_ns_; }
  // Attaches to the instance's (newest) core segment; processes() does it too.
  void refresh_core();

 private:
  // Seconds since `value` last changed for `key` (none until it has been seen to change once,
  // unless it was already non-zero: then since first seen).
  std::optional<double> age(const std::string& key, std::uint64_t value);

  std::string instance_;
  std::optional<shm::Segment> core_;
  std::int64_t core_created_ns_ = 0;
  struct Seen {
    std::uint64_t value = 0;
    std::int64_t since_ns = 0;
  };
  std::map<std::string, Seen> seen_;
};

}  // namespace drivesim::console
