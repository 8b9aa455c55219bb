// Telemetry CSV for the offline renderer (not rt-safe).

#include "drivesim/audio/telemetry.hpp"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <fstream>
#include <numbers>
#include <optional>
#include <sstream>

namespace drivesim::audio {

namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r'))
    s.remove_suffix(1);
  return s;
}

std::vector<std::string_view> split(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t start = 0;
  for (;;) {
    const std::size_t comma = line.find(',', start);
    out.push_back(
        trim(line.substr(start, comma == std::string_view::npos ? line.npos : comma - start)));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  return out;
}

enum Col : std::size_t {
  kT,
  kSpeed,
  kRpm,
  kThrottle,
  kBrake,
  kGear,
  kSlipRatio,
  kSlipAngle,
  kLoad,
  kEnv,
  kCols
};
constexpr std::array<const char*, kCols> kNames = {
    "t_s",  "speed_mps",      "engine_rpm",         "throttle",    "brake",
    "gear", "slip_ratio_max", "slip_angle_max_rad", "engine_load", "environment_level"};
constexpr std::size_t kRequired = kSlipRatio;  // columns before this one are required

}  // namespace

Telemetry parse_telemetry_csv(const std::string& text, const std::string& name) {
  Telemetry run;
  run.file = name;
  std::istringstream in(text);
  std::string line;
  std::size_t line_no = 0;
  // Header: skip leading blank lines and '#' comments.
  while (std::getline(in, line)) {
    ++line_no;
    const auto t = trim(line);
    if (!t.empty() && t.front() != '#') break;
    line.clear();
  }
  if (trim(line).empty()) throw TelemetryError(name + ": empty file (no header row)");
  const auto header = split(line);
  std::array<std::optional<std::size_t>, kCols> idx{};
  for (std::size_t i = 0; i < header.size(); ++i) {
    for (std::size_t c = 0; c < kCols; ++c) {
      if (header[i] == kNames[c]) {
        if (idx[c]) {
          throw TelemetryError(name + ":" + std::to_string(line_no) + ": column '" + kNames[c] +
                               "' appears twice in the header");
        }
        idx[c] = i;
      }
    }
  }
  for (std::size_t c = 0; c < kRequired; ++c) {
    if (!idx[c]) {
      throw TelemetryError(name + ": missing required column '" + kNames[c] +
                           "' (required: t_s, speed_mps, engine_rpm, throttle, brake, gear)");
    }
  }
  run.has_slip_ratio = idx[kSlipRatio].has_value();
  run.has_slip_angle = idx[kSlipAngle].has_value();
  run.has_engine_load = idx[kLoad].has_value();
  run.has_environment = idx[kEnv].has_value();

  while (std::getline(in, line)) {
    ++line_no;
    const auto t = trim(line);
    if (t.empty() || t.front() == '#') continue;
    const auto cells = split(t);
    const std::string at = name + ":" + std::to_string(line_no) + ": ";
    std::array<double, kCols> v{};
    for (std::size_t c = 0; c < kCols; ++c) {
      if (!idx[c]) continue;
      if (*idx[c] >= cells.size()) {
        throw TelemetryError(at + "row has " + std::to_string(cells.size()) +
                             " fields, no value for column '" + kNames[c] + "'");
      }
      const auto cell = cells[*idx[c]];
      double x = 0.0;
      const auto [p, ec] = std::from_chars(cell.data(), cell.data() + cell.size(), x);
      if (ec != std::errc() || p != cell.data() + cell.size() || !std::isfinite(x)) {
        throw TelemetryError(at + "column '" + kNames[c] + "': '" + std::string(cell) +
                             "' is not a finite number");
      }
      v[c] = x;
    }
    auto ranged = [&](std::size_t c, double lo, double hi) {
      if (idx[c] && (v[c] < lo || v[c] > hi)) {
        std::ostringstream os;
        os << at << "column '" << kNames[c] << "': " << v[c] << " is outside [" << lo << ", " << hi
           << "]";
        throw TelemetryError(os.str());
      }
    };
    ranged(kThrottle, 0.0, 1.0);
    ranged(kBrake, 0.0, 1.0);
    ranged(kLoad, 0.0, 1.0);
    ranged(kEnv, 0.0, 1.0);
    ranged(kRpm, 0.0, 30000.0);
    ranged(kGear, -1.0, 20.0);
    if (!run.rows.empty() && !(v[kT] > run.rows.back().t_s)) {
      std::ostringstream os;
      os << at << "column 't_s': " << v[kT] << " s does not follow " << run.rows.back().t_s
         << " s (time must increase)";
      throw TelemetryError(os.str());
    }
    TelemetryRow r;
    r.t_s = v[kT];
    r.speed_mps = v[kSpeed];
    r.engine_rpm = v[kRpm];
    r.throttle = v[kThrottle];
    r.brake = v[kBrake];
    r.gear = static_cast<int>(std::lround(v[kGear]));
    r.slip_ratio_max = std::abs(v[kSlipRatio]);
    r.slip_angle_max_rad = std::abs(v[kSlipAngle]);
    r.engine_load = idx[kLoad] ? v[kLoad] : v[kThrottle];
    r.environment_level = v[kEnv];
    run.rows.push_back(r);
  }
  if (run.rows.size() < 2) {
    throw TelemetryError(name + ": needs at least two data rows, has " +
                         std::to_string(run.rows.size()));
  }
  // A run that starts with the simulation (its first row within one row interval after 0) is
  // rendered from 0; a recording that began mid-run from its first row.
  const double t0 = run.rows[0].t_s, dt = run.rows[1].t_s - t0;
  run.start_s = t0 > 0.0 && t0 <= dt * (1.0 + 1e-6) ? 0.0 : t0;
  return run;
}

Telemetry read_telemetry_csv(const std::filesystem::path& file) {
  std::ifstream f(file, std::ios::binary);
  if (!f) throw TelemetryError(file.string() + ": cannot read telemetry");
  std::ostringstream ss;
  ss << f.rdbuf();
  return parse_telemetry_csv(ss.str(), file.string());
}

AudioInputs inputs_at(const Telemetry& run, double t_s, std::size_t& cursor,
                      double environment_level) noexcept {
  const auto& r = run.rows;
  AudioInputs in;
  if (r.empty()) return in;
  const double t = run.start_s + t_s;
  if (cursor >= r.size()) cursor = r.size() - 1;
  while (cursor > 0 && r[cursor].t_s > t) --cursor;
  while (cursor + 1 < r.size() && r[cursor + 1].t_s <= t) ++cursor;
  const TelemetryRow& a = r[cursor];
  const TelemetryRow& b = cursor + 1 < r.size() ? r[cursor + 1] : a;
  const double u = b.t_s > a.t_s ? std::clamp((t - a.t_s) / (b.t_s - a.t_s), 0.0, 1.0) : 0.0;
  auto lerp = [u](double x, double y) { return x + u * (y - x); };
  in.speed_mps = lerp(a.speed_mps, b.speed_mps);
  in.engine_speed_radps = lerp(a.engine_rpm, b.engine_rpm) * std::numbers::pi / 30.0;
  in.engine_load = lerp(a.engine_load, b.engine_load);
  in.gear = a.gear;
  in.slip_ratio_max = lerp(a.slip_ratio_max, b.slip_ratio_max);
  in.slip_angle_max_rad = lerp(a.slip_angle_max_rad, b.slip_angle_max_rad);
  in.brake = lerp(a.brake, b.brake);
  in.environment_level =
      run.has_environment ? lerp(a.environment_level, b.environment_level) : environment_level;
  return in;
}

}  // namespace drivesim::audio
