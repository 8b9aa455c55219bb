#include "drivesim/visual/histogram.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace drivesim::visual {

void TimingHistogram::add(double ms) noexcept {
  if (!std::isfinite(ms)) return;
  ms = std::max(ms, 0.0);
  if (count_ == 0) {
    min_ = max_ = ms;
  } else {
    min_ = std::min(min_, ms);
    max_ = std::max(max_, ms);
  }
  ++count_;
  sum_ += ms;
  const auto b = static_cast<long>(ms / kBinMs);
  if (b >= kBins) {
    ++overflows_;
  } else {
    ++bins_[static_cast<std::size_t>(b)];
  }
}

double TimingHistogram::percentile_ms(double p) const noexcept {
  if (count_ == 0) return 0;
  const auto target =
      static_cast<std::uint64_t>(std::ceil(p / 100.0 * static_cast<double>(count_)));
  std::uint64_t acc = 0;
  for (int i = 0; i < kBins; ++i) {
    acc += bins_[static_cast<std::size_t>(i)];
    if (acc >= std::max<std::uint64_t>(target, 1)) return (i + 1) * kBinMs;
  }
  return max_;
}

std::string TimingHistogram::report(const std::string& name, bool with_bins) const {
  std::string out;
  char line[256];
  std::snprintf(line, sizeof line,
                "# %s [ms]: n %llu  min %.2f  avg %.2f  p50 %.1f  p99 %.1f  max %.2f  "
                "overflows(>%.0f ms) %llu\n",
                name.c_str(), static_cast<unsigned long long>(count_), min_ms(), mean_ms(),
                percentile_ms(50), percentile_ms(99), max_ms(), kBins * kBinMs,
                static_cast<unsigned long long>(overflows_));
  out += line;
  if (with_bins) {
    for (int i = 0; i < kBins; ++i) {
      if (bins_[static_cast<std::size_t>(i)] == 0) continue;
      std::snprintf(line, sizeof line, "%7.1f %llu\n", i * kBinMs,
                    static_cast<unsigned long long>(bins_[static_cast<std::size_t>(i)]));
      out += line;
    }
  }
  return out;
}

}  // namespace drivesim::visual
