#pragma once
// A command-line option's number, checked: the whole text a finite number in [lo, hi]. The
// programs' own `number()` wrappers turn a refusal into their usage error, naming the option.

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <string>

namespace drivesim::nonrt {

inline std::optional<double> parse_number(const char* s, double lo, double hi) {
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(s, &end);
  if (end == s || *end || errno || !std::isfinite(v) || v < lo || v > hi) return std::nullopt;
  return v;
}

// "lo .. hi", for the message.
inline std::string range_text(double lo, double hi) {
  char b[64];
  std::snprintf(b, sizeof b, "%g .. %g", lo, hi);
  return b;
}

}  // namespace drivesim::nonrt
