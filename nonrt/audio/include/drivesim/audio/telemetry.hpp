#pragma once
// A recorded run as the audio renderer reads it (not rt-safe: file I/O, allocation).
//
// CSV with a header row, one row per tick (or per N ticks), columns found by header name in
// any order; other columns are ignored. Required: t_s [s, strictly increasing], speed_mps,
// engine_rpm, throttle [0…1], brake [0…1], gear [-1 reverse, 0 neutral, 1…]. Optional:
// slip_ratio_max [-] and slip_angle_max_rad [rad] (max |κ|, |α| over the four tyres; without
// them there is no squeal), engine_load [0…1] (used instead of throttle when present),
// environment_level [0…1]. Plain comma-separated numbers; no quoting. `drivesim offline
// --out DIR` and `drivesim record --csv` write such a file (DIR/telemetry.csv), with many more
// columns, which are ignored.
//
// Time: a row at t_s is the state at the end of the tick that ends at t_s. When the first row
// lies within one row interval after 0 (the core's first tick ends at 1 ms), the run is the
// simulation from its start and is rendered from t = 0, the first row held before its time;
// otherwise (a recording that began mid-run) it is rendered from the first row.

#include <cstddef>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "drivesim/audio/synth.hpp"

namespace drivesim::audio {

class TelemetryError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct TelemetryRow {
  double t_s = 0.0;
  double speed_mps = 0.0;
  double engine_rpm = 0.0;
  double throttle = 0.0;
  double brake = 0.0;
  int gear = 0;
  double slip_ratio_max = 0.0;
  double slip_angle_max_rad = 0.0;
  double engine_load = 0.0;        // = throttle when the column is absent
  double environment_level = 0.0;  // only meaningful when has_environment
};

struct Telemetry {
  std::filesystem::path file;
  std::vector<TelemetryRow> rows;
  bool has_slip_ratio = false;
  bool has_slip_angle = false;
  bool has_engine_load = false;
  bool has_environment = false;
  double start_s = 0.0;  // rendering starts here: 0 or the first row's t_s (see above)
  double duration_s() const noexcept { return rows.size() < 2 ? 0.0 : rows.back().t_s - start_s; }
};

// Throws TelemetryError: "FILE: missing required column 'X'", "FILE:LINE: column 'X': …".
Telemetry read_telemetry_csv(const std::filesystem::path& file);
Telemetry parse_telemetry_csv(const std::string& text, const std::string& name);

// The inputs at time t_s (from start_s): linear interpolation of every
// continuous column, the gear of the row at or before t_s. `cursor` carries the search
// position between calls with increasing t_s (start at 0). rt-safe (no allocation).
AudioInputs inputs_at(const Telemetry& run, double t_s, std::size_t& cursor,
                      double environment_level) noexcept;

}  // namespace drivesim::audio
