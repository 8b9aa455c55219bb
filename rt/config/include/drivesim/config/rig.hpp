#pragma once
// The rig file and the files it references (thread table, vehicle), loaded and validated as a
// whole before anything starts (not rt-safe).

#include <cstdint>
#include <filesystem>
#include <string>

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
};

// The [vehicle] name and model of a vehicle file, without reading the model's tables.
std::string vehicle_model_of(const std::filesystem::path& file, std::string* name);

// Loads the rig file and everything it references. Throws ConfigError naming file, line, key.
RigConfig load_rig(const std::filesystem::path& rig_file);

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
