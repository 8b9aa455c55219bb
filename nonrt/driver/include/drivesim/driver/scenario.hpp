#pragma once
// Scenario files (config/scenarios/*.toml, format in docs/scenarios.md): the road, the initial
// state, the environment and the driver, scripted (open loop) or virtual (closed loop).
// Loading is configure-time (not rt-safe); sampling is pure and allocation-free (rt-safe), so the
// same driver feeds a live core from its own process and a stepped batch run in-process.

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "drivesim/driver/virtual_driver.hpp"
#include "drivesim/road/road.hpp"
#include "drivesim/shm/messages.hpp"

namespace drivesim::driver {

struct DriverPoint {
  double t_s = 0;                     // time from scenario start [s]
  double steering_wheel_angle_rad = 0;
  double throttle = 0;                // [0 … 1]
  double brake = 0;                   // [0 … 1]
  shm::GearSelector gear = shm::GearSelector::kDrive;
  bool estop = false;
};

enum class SignalChannel : std::uint8_t { kSteeringWheel = 0, kThrottle = 1, kBrake = 2 };
enum class SignalKind : std::uint8_t { kStep = 0, kRamp = 1, kSine = 2 };

// A signal added to one channel of the script (summed with the point table and the other
// signals, then clamped to the channel's range). Zero before start_s.
//   step: amplitude, reached linearly over rise_s (0 = an ideal step), then held;
//   ramp: 0 at start_s to amplitude at end_s, then held;
//   sine: amplitude·sin(2π·f·(t − start_s)) for `cycles` periods (0 = until the end), then 0.
struct DriverSignal {
  SignalChannel channel = SignalChannel::kSteeringWheel;
  SignalKind kind = SignalKind::kStep;
  double start_s = 0;      // [s]
  double amplitude = 0;    // steering [rad], pedals [fraction]
  double rise_s = 0;       // step [s]
  double end_s = 0;        // ramp [s]
  double frequency_hz = 0; // sine [Hz]
  double cycles = 0;       // sine, 0 = endless
};
double signal_value(const DriverSignal& s, double t_s) noexcept;  // rt-safe

enum class DriverKind : std::uint8_t { kScript = 0, kVirtual = 1 };

// Where and how the car starts.
struct StartState {
  double s_m = 0;          // station [m]
  double offset_m = 0;     // lateral offset, positive left [m]
  double heading_rad = 0;  // relative to the road's heading [rad]
  double speed_mps = 0;    // [m/s]
  shm::GearSelector gear = shm::GearSelector::kDrive;
  // Resolved on the road (earth frame, CG): what a vehicle model is initialised to.
  double x_m = 0, y_m = 0, z_m = 0, yaw_rad = 0;
};

// Data for the visual system; nothing in the core reads it.
struct Environment {
  enum class TimeOfDay : std::uint8_t { kDay = 0, kNight = 1 };
  std::optional<double> fog_visibility_m;  // none: clear
  TimeOfDay time_of_day = TimeOfDay::kDay;
  // Environment sound (wind in trees, distant traffic, rain on the roof…) for the audio system,
  // as a level [0 … 1] of its ambience channel; none: the audio configuration's default.
  std::optional<double> ambience_level;
};

struct Scenario {
  std::filesystem::path file;
  std::string name;
  std::string description;
  double duration_s = 0;
  double driver_rate_hz = 500;        // how often the driver sends input [Hz]
  DriverKind driver_kind = DriverKind::kScript;
  std::vector<DriverPoint> points;    // script: strictly increasing t_s, first at 0
  std::vector<DriverSignal> signals;  // script: summed onto the points
  VirtualDriverParams virtual_driver; // kind = virtual
  road::Road road;                    // the flat infinite ground plane when there is no [road]
  StartState start;
  Environment environment;

  bool has_road() const noexcept { return !road.flat_plane(); }
  bool closed_loop() const noexcept { return driver_kind == DriverKind::kVirtual; }
};

// Throws config::ConfigError naming file, line and key.
Scenario load_scenario(const std::filesystem::path& file);
// The same from text (for tests and tools); `name` stands for the file in messages.
Scenario parse_scenario(std::string_view text, const std::string& name);

// The script's controls at time t: linear interpolation between points for the continuous
// controls, the last point at or before t for the discrete ones; held after the last point; plus
// the signals. A scenario with no script at all (a virtual driver's) samples as all-zero input
// with the selector in park: the open-loop player cannot drive a closed-loop scenario.
class ScriptedDriver {
 public:
  explicit ScriptedDriver(const Scenario& s)
      : points_(s.points), signals_(s.signals), gear_(s.start.gear) {}
  // rt-safe. `seq` and `source_time_ns` are the caller's.
  shm::DriverInput sample(double t_s) const noexcept;

 private:
  std::vector<DriverPoint> points_;
  std::vector<DriverSignal> signals_;
  shm::GearSelector gear_;
};

// Either driver behind one call: scripts ignore the observation; the virtual driver steps with
// the time since the previous sample. What a caller that owns the vehicle state should use.
class ScenarioDriver {
 public:
  explicit ScenarioDriver(const Scenario& s);
  bool closed_loop() const noexcept { return virtual_.has_value(); }
  // rt-safe.
  shm::DriverInput sample(double t_s, const VehicleObservation& obs) noexcept;
  const VirtualDriver* virtual_driver() const noexcept { return virtual_ ? &*virtual_ : nullptr; }

 private:
  ScriptedDriver script_;
  std::optional<VirtualDriver> virtual_;
  double last_t_s_ = 0;
  bool started_ = false;
};

}  // namespace drivesim::driver
