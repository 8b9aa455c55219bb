#pragma once
// The link's round trip as the cab sees it: from sending CabInputs seq N to receiving the first
// TorqueCommand whose echo_seq is N (host decode, its loop, its torque period, the way back, and
// the cab's own polling period). Histogram of 10 µs bins up to 100 ms (beyond: counted as
// overflow). Construction allocates (configure time); sent()/echoed() are rt-safe.

#include <cstdint>
#include <vector>

namespace drivesim::cab_emu {

class RoundTrip {
 public:
  static constexpr std::int64_t kBinNs = 10'000;
  static constexpr std::size_t kBins = 10'000;  // 100 ms
  RoundTrip();
  void sent(std::uint16_t seq, std::int64_t now_ns) noexcept;
  // Records the first echo of a seq sent within the last second; later echoes are ignored.
  void echoed(std::uint16_t seq, std::int64_t now_ns) noexcept;
  std::uint64_t count() const noexcept { return count_; }
  std::uint64_t overflow() const noexcept { return overflow_; }
  // The p-quantile (0 … 1) as the upper edge of its bin [µs]; 0 without samples.
  double percentile_us(double p) const noexcept;
  double max_us() const noexcept { return static_cast<double>(max_ns_) * 1e-3; }

 private:
  std::vector<std::int64_t> sent_ns_;  // by seq; −1: none pending
  std::vector<std::uint64_t> bins_;
  std::uint64_t count_ = 0, overflow_ = 0;
  std::int64_t max_ns_ = 0;
};

}  // namespace drivesim::cab_emu
