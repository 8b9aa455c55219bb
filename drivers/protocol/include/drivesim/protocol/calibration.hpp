#pragma once
// Calibration of the cab's raw sensor counts to physical values: piecewise-linear tables
// (raw counts strictly increasing, values monotonic), and the cab file's [calibration] tables.
// Building a table (make_calibration, the loaders) is configure time and not rt-safe (the loaders
// allocate and throw config::ConfigError naming FILE:LINE:COL and the key); apply() and
// calibrate() are rt-safe.

#include <array>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <span>

#include "drivesim/protocol/cab.hpp"

namespace drivesim::config {
class TableReader;
}

namespace drivesim::protocol {

inline constexpr std::size_t kCalibrationMaxPoints = 64;

struct Calibrated {
  double value;  // the physical value (unit of the table)
  bool clamped;  // raw was outside the table: value held at the nearest end
};

enum class CalibrationError : std::uint8_t {
  kNone = 0,
  kSizeMismatch,         // counts and values differ in length
  kTooFewPoints,         // fewer than 2 points
  kTooManyPoints,        // more than kCalibrationMaxPoints
  kNotFinite,            // a count or value is NaN or infinite
  kCountsNotIncreasing,  // counts[i] <= counts[i-1]
  kValuesNotMonotonic,   // values change direction (flat stretches are allowed), or all equal
};
const char* to_string(CalibrationError e) noexcept;

class CalibrationTable;

// Builds `out`; on an error `bad_index` (if given) receives the offending point's index.
CalibrationError make_calibration(std::span<const double> counts, std::span<const double> values,
                                  CalibrationTable& out, std::size_t* bad_index = nullptr) noexcept;

// Piecewise-linear map raw counts → value, held at the end values outside the table.
// Fixed capacity, trivially copyable: safe to hand to the RT side by value.
class CalibrationTable {
 public:
  Calibrated apply(std::int64_t raw) const noexcept;  // rt-safe
  // The inverse, for a simulated cab: the raw count (rounded to the nearest) whose value is
  // `value`, held at the table's ends; on a flat stretch, its first count. NaN gives the first
  // count. rt-safe.
  std::int64_t raw_for(double value) const noexcept;
  std::size_t size() const noexcept { return n_; }
  std::span<const double> counts() const noexcept { return {counts_.data(), n_}; }
  std::span<const double> values() const noexcept { return {values_.data(), n_}; }

 private:
  friend CalibrationError make_calibration(std::span<const double>, std::span<const double>,
                                           CalibrationTable&, std::size_t*) noexcept;
  std::array<double, kCalibrationMaxPoints> counts_{};
  std::array<double, kCalibrationMaxPoints> values_{};
  std::size_t n_ = 0;
};

// The cab file's calibration: one table per sensor.
struct CabCalibration {
  CalibrationTable steering;     // steering_counts → steering-wheel angle, + left [rad]
  CalibrationTable accelerator;  // accelerator_counts → pedal travel [0 … 1]
  CalibrationTable brake;        // brake_counts → pedal travel [0 … 1]
  CalibrationTable clutch;       // clutch_counts → pedal travel, 0 = engaged [0 … 1]
};

// CabInputs in physical units.
struct CalibratedInputs {
  double steering_wheel_angle_rad;  // + turns the car left [rad]
  double accelerator;               // pedal travel [0 … 1]
  double brake;                     // pedal travel [0 … 1]
  double clutch;                    // pedal travel, 0 = engaged [0 … 1]
  std::uint8_t clamped;             // kClamped* bits: a raw value was outside its table
};
inline constexpr std::uint8_t kClampedSteering = 1u << 0;
inline constexpr std::uint8_t kClampedAccelerator = 1u << 1;
inline constexpr std::uint8_t kClampedBrake = 1u << 2;
inline constexpr std::uint8_t kClampedClutch = 1u << 3;

CalibratedInputs calibrate(const CabInputs& in, const CabCalibration& cal) noexcept;  // rt-safe

// Reads a [calibration] table: subtables steering (counts, angle_rad) and accelerator, brake,
// clutch (counts, travel). Unknown keys are refused. Throws config::ConfigError.
CabCalibration read_cab_calibration(config::TableReader& calibration);
// Loads FILE's [calibration] table (the cab file's other tables are left to their readers).
CabCalibration load_cab_calibration(const std::filesystem::path& file);

}  // namespace drivesim::protocol
