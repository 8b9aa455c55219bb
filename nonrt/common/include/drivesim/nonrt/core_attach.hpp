#pragma once
// Attaching a non-real-time peer to a running core's segment, and writing telemetry as CSV.
// Not rt-safe.

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <memory>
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
// One row's values in column order, as TelemetryCsv formats them, and which columns it writes as
// integers (the rest as %.9g): for checking the text against a reference formatter.
std::vector<double> telemetry_values(const shm::TelemetrySample& s, std::uint64_t gap_before);
std::vector<bool> telemetry_integer_columns();

// Writes v as printf's "%.9g" into [first, last) and returns the end of the text: byte for byte
// what std::to_chars(first, last, v, std::chars_format::general, 9) writes (-0, 1e-05, inf, -nan
// included), at about a fifth of its cost (~150 against ~690 instructions for a 9-digit value).
// For magnitudes ~1e-14 … 1e30 the nine digits come from one multiplication (or division) by an
// exact power of ten, correctly rounded, and an error bound that says when that cannot decide;
// then, and outside that range, the shortest round-trip digits from Dragonbox (libdragonbox-dev)
// are rounded to 9 as an integer. What neither decides (digits ending exactly on a rounding
// midpoint), subnormals, non-finite values and less than kG9MaxChars of room go to to_chars
// itself. Bytes between the returned end and first + kG9MaxChars may be overwritten (it copies
// fixed-size blocks).
inline constexpr std::ptrdiff_t kG9MaxChars = 24;
char* format_g9(char* first, char* last, double v) noexcept;

namespace detail {
// format_g9's digits: the nine decimal digits of 10^8 <= u < 10^9 into d[0, 9) (for its test).
void write_nine_digits(char* d, std::uint32_t u) noexcept;
}  // namespace detail

// One row per telemetry sample. `gap_before` is the number of ticks lost right before this row
// (a slow reader lapped by the ring), so a gap is recorded with its size, never silently.
class TelemetryCsv {
 public:
  explicit TelemetryCsv(const std::filesystem::path& file);  // throws std::runtime_error
  ~TelemetryCsv();
  TelemetryCsv(const TelemetryCsv&) = delete;
  TelemetryCsv& operator=(const TelemetryCsv&) = delete;
  // Throws std::runtime_error when the file cannot be written.
  void write(const shm::TelemetrySample& s, std::uint64_t gap_before);
  void flush();  // everything written so far reaches the file; throws on a write error
  std::uint64_t rows() const noexcept { return rows_; }
  std::uint64_t gaps() const noexcept { return gaps_; }
  std::uint64_t lost() const noexcept { return lost_; }

 private:
  struct CachedText;  // a column's last value and its text (most columns repeat row to row)
  bool drain() noexcept;

  std::FILE* f_ = nullptr;
  std::filesystem::path path_;
  // Rows are formatted straight into buf_ and written in large blocks (one fwrite per ~120 rows).
  std::unique_ptr<char[]> buf_;
  std::size_t used_ = 0;
  std::unique_ptr<CachedText[]> cache_;
  std::uint64_t rows_ = 0, gaps_ = 0, lost_ = 0;
};

}  // namespace drivesim::nonrt
