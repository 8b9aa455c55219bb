#pragma once
// Scaled-integer wire fields: a physical value v [SI unit] travels as the integer round(v · scale).
// Conversions are range-checked: a non-finite value, or one whose scaled integer does not fit the
// field, is refused (never wrapped, never silently saturated). rt-safe.

#include <cmath>
#include <concepts>
#include <cstdint>
#include <limits>

namespace drivesim::protocol {

// round(v · scale) into `out`; false (out untouched) when v is not finite or does not fit in
// [lo, hi] (by default the whole range of T).
template <std::integral T>
constexpr bool to_scaled(double v, double scale, T& out, T lo = std::numeric_limits<T>::min(),
                         T hi = std::numeric_limits<T>::max()) noexcept {
  if (!std::isfinite(v)) return false;
  const double s = std::round(v * scale);
  if (!(s >= static_cast<double>(lo) && s <= static_cast<double>(hi))) return false;
  out = static_cast<T>(s);
  return true;
}

template <std::integral T>
constexpr double from_scaled(T raw, double scale) noexcept {
  return static_cast<double>(raw) / scale;
}

}  // namespace drivesim::protocol
