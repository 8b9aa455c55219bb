#include "drivesim/cab_emu/round_trip.hpp"

#include <algorithm>
#include <cmath>

namespace drivesim::cab_emu {

RoundTrip::RoundTrip() : sent_ns_(65536, -1), bins_(kBins, 0) {}

void RoundTrip::sent(std::uint16_t seq, std::int64_t now_ns) noexcept { sent_ns_[seq] = now_ns; }

void RoundTrip::echoed(std::uint16_t seq, std::int64_t now_ns) noexcept {
  const std::int64_t t0 = sent_ns_[seq];
  if (t0 < 0) return;
  sent_ns_[seq] = -1;
  const std::int64_t d = now_ns - t0;
  if (d < 0 || d > 1'000'000'000) return;  // a stale seq from before a wrap or a restart
  ++count_;
  max_ns_ = std::max(max_ns_, d);
  const auto bin = static_cast<std::size_t>(d / kBinNs);
  if (bin < kBins)
    ++bins_[bin];
  else
    ++overflow_;
}

double RoundTrip::percentile_us(double p) const noexcept {
  if (count_ == 0) return 0.0;
  const auto want =
      static_cast<std::uint64_t>(std::ceil(std::clamp(p, 0.0, 1.0) * static_cast<double>(count_)));
  std::uint64_t seen = 0;
  for (std::size_t i = 0; i < kBins; ++i) {
    seen += bins_[i];
    if (seen >= std::max<std::uint64_t>(want, 1))
      return static_cast<double>((i + 1) * kBinNs) * 1e-3;
  }
  return max_us();
}

}  // namespace drivesim::cab_emu
