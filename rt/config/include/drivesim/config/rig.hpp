#pragma once
// The rig file and the files it references (thread table, vehicle), loaded and validated as a
// whole before anything starts (not rt-safe).

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "drivesim/vehicle/single_track.hpp"

namespace drivesim::config {

// One row of the thread table (config/threads.toml), mirrored by the systemd units.
struct ThreadSpec {
  std::string name;
  int priority = 80;                 // SCHED_FIFO priority [1 … 99]
  std::int64_t period_ns = 1000000;  // loop period [ns]
  int cpu = -1;                      // CPU to pin to, -1 = not pinned
  std::size_t stack_bytes = 1024 * 1024;
};

struct RtSpec {
  bool require_rt = false;               // refuse to start when any RT step is not permitted
  bool lock_memory = true;               // mlockall(MCL_CURRENT | MCL_FUTURE)
  std::size_t heap_prefault_bytes = 64u << 20;
  std::size_t stack_prefault_bytes = 256u << 10;  // must fit in the thread stack
  bool cpu_dma_latency = true;           // hold /dev/cpu_dma_latency at 0 µs
};

struct IoSpec {
  std::int64_t input_timeout_ns = 50000000;  // no fresh driver input for this long → safe inputs
  double safe_brake = 0.3;                   // brake pedal applied while inputs are lost [0 … 1]
};

// [control_loading]: the steering feel the core adds to the tyres' torque through the rack, and
// the safety limits of the torque command it sends to the cab (rt/core control_loading.hpp).
// Tables over vehicle speed share the breakpoints speed_mps (linear between them, held beyond
// the ends). The defaults are a mid-size sedan with power steering on the seed cab.
struct ControlLoadingSpec {
  static constexpr std::size_t kMaxBreakpoints = 16;
  std::vector<double> speed_mps{0.0, 5.0, 10.0, 20.0, 30.0, 40.0};  // breakpoints [m/s]
  // Smoothed Coulomb friction amplitude [N·m]: highest when parking (scrub, seals), then less.
  std::vector<double> friction_nm{0.6, 0.5, 0.4, 0.35, 0.3, 0.3};
  // Viscous damping [N·m·s/rad]: a little more at speed, against wheel shimmy on the rig.
  std::vector<double> damping_nms_per_rad{0.10, 0.08, 0.08, 0.10, 0.12, 0.15};
  // Centring stiffness [N·m/rad], on top of the tyres' own (which is nil at standstill).
  std::vector<double> centring_nm_per_rad{1.0, 1.2, 1.5, 2.0, 2.5, 3.0};
  double friction_smoothing_radps = 0.1;  // friction = F·tanh(ω / this) [rad/s]
  double tyre_torque_gain = 1.0;          // scale on the tyres' torque through the rack [-]
  double max_torque_nm = 8.0;             // |command| never exceeds this [N·m]
  double slew_nm_per_s = 200.0;           // |d command/dt| never exceeds this [N·m/s]
  double fault_ramp_nm_per_s = 20.0;      // ramp to zero on non-finite input [N·m/s], ≤ slew
};

// The first rule a spec breaks: the key ("speed_mps", …), the element (for arrays) and the rule.
struct SpecViolation {
  std::string key;
  std::optional<std::size_t> index;
  std::string rule;
};
// Checks every rule of a ControlLoadingSpec (breakpoints strictly increasing and within
// kMaxBreakpoints, one table value per breakpoint, values finite and ≥ 0, limits > 0, the fault
// ramp not steeper than the slew). Used by the rig loader (which adds file and line) and by the
// core for specs built in code.
std::optional<SpecViolation> check_control_loading(const ControlLoadingSpec& spec);

struct RigConfig {
  std::filesystem::path file;
  std::string name;
  std::string instance = "default";
  std::filesystem::path threads_file;
  std::filesystem::path vehicle_file;
  std::filesystem::path scenario_file;  // default scenario for the virtual driver and batch runs
  ThreadSpec core_thread;
  RtSpec rt;
  IoSpec io;
  std::string vehicle_name;
  // The chassis model the vehicle file selects ([vehicle] model): "single_track", "lumped16" or
  // "multibody14". Only the single-track parameters are read here; the full models are loaded by
  // their own libraries (rt/core does it) from vehicle_file.
  std::string vehicle_model = "single_track";
  vehicle::SingleTrackParams vehicle;  // valid when vehicle_model == "single_track"
  std::filesystem::path platform_file;  // [motion] platform; empty: no motion platform
  bool rig_through_daq = false;          // [motion] rig = "daq": the actuators are behind the
                                         // servo-DAQ bridge; "simulated": in-process
  std::int64_t feedback_timeout_ns = 5000000;  // [motion] feedback_timeout_ms
  ControlLoadingSpec control_loading;          // [control_loading] (optional: the defaults)
};

// The [vehicle] name and model of a vehicle file, without reading the model's tables.
std::string vehicle_model_of(const std::filesystem::path& file, std::string* name);

// Loads the rig file and everything it references. Throws ConfigError naming file, line, key.
RigConfig load_rig(const std::filesystem::path& rig_file);

// [control_loading] of a rig file; every key optional (the spec's defaults). Throws ConfigError
// naming file, line, key and the rule.
class TableReader;
ControlLoadingSpec read_control_loading(TableReader& t);

// Individual parts, for tools that only need one of them.
vehicle::SingleTrackParams load_vehicle(const std::filesystem::path& file, std::string* name);
ThreadSpec load_thread(const std::filesystem::path& file, const std::string& thread_name);

bool valid_instance_name(const std::string& name);

// A shipped file by its path relative to the project (e.g. "config/daq/sim.toml"): in the
// working directory, else in the source tree the running program was built in
// (build/bin/PROGRAM), else installed (PREFIX/bin/PROGRAM → PREFIX/share/drivesim/). None found:
// `rel` itself, so the error names the path asked for.
std::filesystem::path find_shipped_file(const std::filesystem::path& rel);

// The rig file to use when none is given: $DRIVESIM_CONFIG, else config/rig.toml found as
// find_shipped_file() finds it.
std::filesystem::path default_rig_path();

}  // namespace drivesim::config
