#pragma once
// Per-frame timing (render time, state age at display) as a histogram with 0.5 ms bins, printed
// in the style of cyclictest's (# Total, # Min/Avg/Max, # Histogram Overflows). rt-safe add().

#include <array>
#include <cstdint>
#include <string>

namespace drivesim::visual {

class TimingHistogram {
 public:
  static constexpr int kBins = 400;  // 0 … 200 ms
  static constexpr double kBinMs = 0.5;
  void add(double ms) noexcept;
  std::uint64_t count() const noexcept { return count_; }
  std::uint64_t overflows() const noexcept { return overflows_; }
  double min_ms() const noexcept { return count_ ? min_ : 0; }
  double max_ms() const noexcept { return count_ ? max_ : 0; }
  double mean_ms() const noexcept { return count_ ? sum_ / static_cast<double>(count_) : 0; }
  double percentile_ms(double p) const noexcept;  // upper edge of the bin holding it
  // "# name: n=… min … avg … p50 … p99 … max … ms" and the non-empty bins.
  std::string report(const std::string& name, bool bins) const;

 private:
  std::array<std::uint64_t, kBins> bins_{};
  std::uint64_t count_ = 0, overflows_ = 0;
  double min_ = 0, max_ = 0, sum_ = 0;
};

}  // namespace drivesim::visual
