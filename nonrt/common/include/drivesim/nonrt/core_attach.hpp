#pragma once
// Attaching a non-real-time peer to a running core's segment, and writing telemetry as CSV.
// Not rt-safe.

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "drivesim/shm/core_segment.hpp"

namespace drivesim::nonrt {

// Opens /drivesim.<instance>.core, retrying while it does not exist or is not ready yet, for up
// to wait_s seconds (0: one try). Throws shm::SegmentError with a clear message otherwise.
shm::Segment attach_core(const std::string& instance, double wait_s, bool verbose);

// True while the core's writer is alive and its run state is not kStopped (syscall: not rt-safe).
bool core_running(const shm::Segment& seg);

// The telemetry CSV's columns, in order (docs/telemetry.md).
std::vector<std::string> telemetry_columns();

// One row per telemetry sample. `gap_before` is the number of ticks lost right before this row
// (a slow reader lapped by the ring), so a gap is recorded with its size, never silently.
class TelemetryCsv {
 public:
  explicit TelemetryCsv(const std::filesystem::path& file);  // throws std::runtime_error
  ~TelemetryCsv();
  TelemetryCsv(const TelemetryCsv&) = delete;
  TelemetryCsv& operator=(const TelemetryCsv&) = delete;
  void write(const shm::TelemetrySample& s, std::uint64_t gap_before);
  void flush();
  std::uint64_t rows() const noexcept { return rows_; }
  std::uint64_t gaps() const noexcept { return gaps_; }
  std::uint64_t lost() const noexcept { return lost_; }

 private:
  std::FILE* f_ = nullptr;
  std::filesystem::path path_;
  std::uint64_t rows_ = 0, gaps_ = 0, lost_ = 0;
};

}  // namespace drivesim::nonrt
