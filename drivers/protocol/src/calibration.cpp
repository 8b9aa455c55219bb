#include "drivesim/protocol/calibration.hpp"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "drivesim/config/reader.hpp"

namespace drivesim::protocol {

const char* to_string(CalibrationError e) noexcept {
  switch (e) {
    case CalibrationError::kNone:
      return "ok";
    case CalibrationError::kSizeMismatch:
      return "counts and values differ in length";
    case CalibrationError::kTooFewPoints:
      return "fewer than 2 points";
    case CalibrationError::kTooManyPoints:
      return "more points than the table holds (64)";
    case CalibrationError::kNotFinite:
      return "not a finite number";
    case CalibrationError::kCountsNotIncreasing:
      return "counts must be strictly increasing";
    case CalibrationError::kValuesNotMonotonic:
      return "values must be monotonic (all rising or all falling, flat stretches allowed) and "
             "not all equal";
  }
  return "?";
}

CalibrationError make_calibration(std::span<const double> counts, std::span<const double> values,
                                  CalibrationTable& out, std::size_t* bad_index) noexcept {
  auto bad = [&](CalibrationError e, std::size_t i) {
    if (bad_index) *bad_index = i;
    return e;
  };
  if (counts.size() != values.size())
    return bad(CalibrationError::kSizeMismatch, std::min(counts.size(), values.size()));
  if (counts.size() < 2) return bad(CalibrationError::kTooFewPoints, counts.size());
  if (counts.size() > kCalibrationMaxPoints)
    return bad(CalibrationError::kTooManyPoints, kCalibrationMaxPoints);
  int direction = 0;  // +1 rising, −1 falling, 0 not known yet
  for (std::size_t i = 0; i < counts.size(); ++i) {
    if (!std::isfinite(counts[i]) || !std::isfinite(values[i]))
      return bad(CalibrationError::kNotFinite, i);
    if (i == 0) continue;
    if (!(counts[i] > counts[i - 1])) return bad(CalibrationError::kCountsNotIncreasing, i);
    const double dv = values[i] - values[i - 1];
    const int d = dv > 0 ? 1 : (dv < 0 ? -1 : 0);
    if (d != 0 && direction != 0 && d != direction)
      return bad(CalibrationError::kValuesNotMonotonic, i);
    if (d != 0) direction = d;
  }
  if (direction == 0) return bad(CalibrationError::kValuesNotMonotonic, counts.size() - 1);
  CalibrationTable t;
  std::copy(counts.begin(), counts.end(), t.counts_.begin());
  std::copy(values.begin(), values.end(), t.values_.begin());
  t.n_ = counts.size();
  out = t;
  return CalibrationError::kNone;
}

Calibrated CalibrationTable::apply(std::int64_t raw) const noexcept {
  if (n_ < 2) return {0.0, true};  // an unbuilt table
  const double x = static_cast<double>(raw);
  if (x <= counts_[0]) return {values_[0], x < counts_[0]};
  if (x >= counts_[n_ - 1]) return {values_[n_ - 1], x > counts_[n_ - 1]};
  // First point above x (counts are strictly increasing).
  const auto* hi = std::upper_bound(counts_.data(), counts_.data() + n_, x);
  const auto i = static_cast<std::size_t>(hi - counts_.data());
  const double f = (x - counts_[i - 1]) / (counts_[i] - counts_[i - 1]);
  return {values_[i - 1] + f * (values_[i] - values_[i - 1]), false};
}

std::int64_t CalibrationTable::raw_for(double value) const noexcept {
  if (n_ < 2) return 0;
  const bool rising = values_[n_ - 1] > values_[0];
  const auto to_raw = [](double c) { return static_cast<std::int64_t>(std::llround(c)); };
  // Past the first end (or NaN): the first count; past the last end: the last count.
  if (!(rising ? value > values_[0] : value < values_[0])) return to_raw(counts_[0]);
  if (rising ? value >= values_[n_ - 1] : value <= values_[n_ - 1]) {
    // The first count reaching the end value (a flat tail keeps its first point).
    std::size_t i = n_ - 1;
    while (i > 0 && values_[i - 1] == values_[n_ - 1]) --i;
    return to_raw(counts_[i]);
  }
  for (std::size_t i = 1; i < n_; ++i) {
    const double v0 = values_[i - 1], v1 = values_[i];
    if (rising ? value <= v1 : value >= v1) {
      if (v1 == v0) return to_raw(counts_[i - 1]);
      const double f = (value - v0) / (v1 - v0);
      return to_raw(counts_[i - 1] + f * (counts_[i] - counts_[i - 1]));
    }
  }
  return to_raw(counts_[n_ - 1]);
}

CalibratedInputs calibrate(const CabInputs& in, const CabCalibration& cal) noexcept {
  const Calibrated s = cal.steering.apply(in.steering_counts);
  const Calibrated a = cal.accelerator.apply(in.accelerator_counts);
  const Calibrated b = cal.brake.apply(in.brake_counts);
  const Calibrated c = cal.clutch.apply(in.clutch_counts);
  CalibratedInputs out{};
  out.steering_wheel_angle_rad = s.value;
  out.accelerator = a.value;
  out.brake = b.value;
  out.clutch = c.value;
  out.clamped = static_cast<std::uint8_t>(
      (s.clamped ? kClampedSteering : 0) | (a.clamped ? kClampedAccelerator : 0) |
      (b.clamped ? kClampedBrake : 0) | (c.clamped ? kClampedClutch : 0));
  return out;
}

namespace {

// Encoder counts of a 32-bit signed field; pedal sensors are 16-bit unsigned.
constexpr config::Range kSteeringCounts{-2147483648.0, 2147483647.0};
constexpr config::Range kPedalCounts{0, 65535};

CalibrationTable read_table(config::TableReader& t, config::Range count_range,
                            std::string_view value_key, config::Range value_range,
                            std::string_view value_unit) {
  const std::vector<double> counts =
      t.numbers("counts", count_range, "counts", 2, kCalibrationMaxPoints);
  const std::vector<double> values =
      t.numbers(value_key, value_range, value_unit, 2, kCalibrationMaxPoints);
  for (std::size_t i = 0; i < counts.size(); ++i)
    if (counts[i] != std::floor(counts[i]))
      t.fail_element("counts", i, "must be a whole number of counts");
  CalibrationTable table;
  std::size_t bad = 0;
  const CalibrationError e = make_calibration(counts, values, table, &bad);
  switch (e) {
    case CalibrationError::kNone:
      break;
    case CalibrationError::kSizeMismatch:
      t.fail(value_key, "has " + std::to_string(values.size()) + " points but counts has " +
                            std::to_string(counts.size()));
    case CalibrationError::kCountsNotIncreasing:
      t.fail_element("counts", bad, to_string(e));
    case CalibrationError::kValuesNotMonotonic:
      t.fail_element(value_key, bad, to_string(e));
    default:
      t.fail(value_key, to_string(e));
  }
  t.finish();
  return table;
}

}  // namespace

CabCalibration read_cab_calibration(config::TableReader& calibration) {
  CabCalibration c;
  {
    config::TableReader t = calibration.table("steering");
    c.steering = read_table(t, kSteeringCounts, "angle_rad", {-50.0, 50.0}, "rad");
  }
  {
    config::TableReader t = calibration.table("accelerator");
    c.accelerator = read_table(t, kPedalCounts, "travel", {0.0, 1.0}, "-");
  }
  {
    config::TableReader t = calibration.table("brake");
    c.brake = read_table(t, kPedalCounts, "travel", {0.0, 1.0}, "-");
  }
  {
    config::TableReader t = calibration.table("clutch");
    c.clutch = read_table(t, kPedalCounts, "travel", {0.0, 1.0}, "-");
  }
  calibration.finish();
  return c;
}

CabCalibration load_cab_calibration(const std::filesystem::path& file) {
  const config::Document doc = config::Document::load(file);
  config::TableReader root(doc);
  config::TableReader cal = root.table("calibration");
  return read_cab_calibration(cal);
}

}  // namespace drivesim::protocol
