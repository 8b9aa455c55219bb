#pragma once
// The cab file (config/cab/seed_cab.toml, docs/cab.md): the serial link, the sensors'
// calibration, and the host's side of the link — send rates and the safety limits of the steering
// reaction torque. Loading is configure time (not rt-safe): it throws config::ConfigError naming
// FILE:LINE:COL and the key.

#include <filesystem>
#include <optional>
#include <string_view>
#include <vector>

#include "drivesim/protocol/calibration.hpp"
#include "drivesim/serial/port.hpp"

namespace drivesim::config {
class Document;
}

namespace drivesim::cab {

// How hard and how fast drivesim-cab lets the steering motor push (the last software between the
// core's reaction torque and the driver's hands).
struct TorqueLimits {
  double gain = 1.0;             // command = gain · the core's steering_torque_nm [-]
  double max_nm = 8.0;           // |command| never exceeds this [N·m]
  double slew_nm_per_s = 200.0;  // rate limit while the core is live [N·m/s]
  double ramp_down_nm_per_s =
      20.0;                      // rate to zero when the core stops or its state is stale [N·m/s]
  double stale_state_ms = 20.0;  // the core's vehicle state not advancing this long = stale [ms]
};

struct HostSettings {
  double torque_rate_hz = 1000.0;     // TorqueCommand rate [Hz]
  double instruments_rate_hz = 50.0;  // Instruments rate [Hz]
  double status_timeout_ms = 500.0;   // no CabStatus this long: the cab is reported faulty [ms]
  TorqueLimits torque;
  // [host.pedal_feel] (optional): the pedal actuators' force laws, sent on connect and at 1 Hz.
  // Each pedal is given as the law (preload_n, stiffness_n_per_m) or as a table of force over
  // travel (travel_m, force_n), reduced to its least-squares line (fit_pedal_line); a table the
  // line misses by more than fit_tolerance_n is refused, since the frame carries only the line.
  std::optional<protocol::PedalFeel> pedal_feel;
};

// The least-squares line F = preload + stiffness·x through a pedal's force-over-travel table
// (with preload ≥ 0: through the origin when the free fit's preload is negative), and how far it
// misses the table (largest |error| and where).
struct PedalLine {
  double preload_n = 0;          // [N]
  double stiffness_n_per_m = 0;  // [N/m]
  double max_error_n = 0;        // [N]
  std::size_t worst_point = 0;
};
// travel_m strictly increasing, same length as force_n, at least 2 points (the loader checks).
PedalLine fit_pedal_line(const std::vector<double>& travel_m, const std::vector<double>& force_n);

struct CabFile {
  std::filesystem::path path;
  serial::LinkSettings link;             // [link]
  protocol::CabCalibration calibration;  // [calibration]
  HostSettings host;                     // [host], [host.torque]
};

// Reads [link], [calibration] and [host] of a parsed cab file. The [emulator] table, if present,
// is left to drivesim-cab-emu (cab_emu::read_emulator_settings); any other table or key is refused.
CabFile read_cab_file(const config::Document& doc);
CabFile load_cab_file(const std::filesystem::path& file);
CabFile parse_cab_file(std::string_view text, const std::string& name);  // for tests

}  // namespace drivesim::cab
