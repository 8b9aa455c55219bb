#pragma once
// Where the console's numbers come from, behind one small interface so that the shared-memory
// source and the DDS source (the topics drivesim-bridge publishes; docs/console.md) are
// interchangeable. A source is polled by the console's publisher thread only: no method needs to
// be thread-safe.

#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "drivesim/shm/messages.hpp"

namespace drivesim::console {

// One process of the rig as a source sees it.
struct ProcessStatus {
  std::string name;                       // "drivesim-core", "drivesim-daq", "driver input", …
  std::string state;                      // "alive", "stopped" (ended cleanly), "dead", "unknown"
  std::int32_t pid = 0;                   // 0: not known
  std::optional<double> heartbeat_age_s;  // since the heartbeat last advanced [s]
  std::uint64_t heartbeat = 0;            // the heartbeat counter itself
  std::vector<std::string> faults;        // short words: "input timeout", "e-stop", …
  std::vector<std::pair<std::string, double>> counters;  // name → value, in display order
  std::string detail;  // one line for a person (why unknown, what the segment is)
};

// One sample for the live plots, taken from the latest-value slots (never from a ring).
struct PlotSample {
  double t_s = 0;                       // the core's simulated time [s]
  std::uint64_t tick = 0;               // core tick
  double speed_mps = 0;                 // vx [m/s]
  double steering_wheel_angle_rad = 0;  // [rad], + left
  double road_wheel_angle_rad = 0;      // [rad], + left
  double ay_mps2 = 0;                   // lateral acceleration, vehicle frame [m/s²]
  double head_fy_mps2 = 0;              // lateral specific force at the head [m/s²]
  double throttle = 0, brake = 0;       // [0 … 1]
  bool have_struts = false;             // actuator command slot written
  double strut_setpoint_m[6] = {};      // strut length setpoints the PIDs track [m]
  bool have_measured = false;           // actuator feedback slot written (DAQ link)
  double strut_measured_m[6] = {};      // strut lengths the DAQ measured [m]
  int motion_state = -1;                // supervisor state (motion::MotionState), -1 unknown
  std::uint32_t vehicle_status = 0;     // shm::kState* bits
  bool have_pose = false;               // the platform's pose is known (DDS: MotionState)
  double platform_pose[6] = {};         // from neutral: x, y, z [m], roll, pitch, yaw [rad]
};

// The vehicle part of a sample, whichever source the state came from.
inline PlotSample plot_sample_of(const shm::VehicleState& vs) {
  PlotSample s;
  s.t_s = 1e-9 * static_cast<double>(vs.sim_time_ns);
  s.tick = vs.tick;
  s.speed_mps = vs.vx_mps;
  s.steering_wheel_angle_rad = vs.steering_wheel_angle_rad;
  s.road_wheel_angle_rad = vs.road_wheel_angle_rad;
  s.ay_mps2 = vs.ay_mps2;
  s.head_fy_mps2 = vs.head_fy_mps2;
  s.throttle = vs.throttle;
  s.brake = vs.brake;
  s.vehicle_status = vs.status;
  return s;
}

// A timing histogram, reduced to its non-empty 1 µs bins.
struct HistogramSnapshot {
  std::string name;         // "wake_latency", "compute_time"
  std::uint64_t count = 0;  // samples
  std::uint64_t overflow = 0;
  double min_us = 0, max_us = 0, mean_us = 0;
  std::vector<std::pair<std::uint32_t, std::uint64_t>> bins;  // (bin [µs], count), ascending
  // Percentiles when the source has them but not the bins (DDS: LatencyStats) [µs].
  std::optional<double> p50_us, p99_us, p999_us;
};

// Something that happened, for the console's event log.
struct SourceEvent {
  std::string level;  // "info", "warn", "alarm"
  std::string text;
};

class DataSource {
 public:
  virtual ~DataSource() = default;
  virtual std::string kind() const = 0;  // "shm"
  // Every process the source knows of (10 Hz).
  virtual std::vector<ProcessStatus> processes() = 0;
  // The newest plot sample, or none when there is no running core (50 Hz).
  virtual std::optional<PlotSample> sample() = 0;
  // The core's timing histograms, empty when there is no core (1 Hz).
  virtual std::vector<HistogramSnapshot> histograms() = 0;
  // What happened since the call before (10 Hz); the shm source has no event stream.
  virtual std::vector<SourceEvent> events() { return {}; }
};

}  // namespace drivesim::console
