#pragma once
// A recorded run's poses (drivesim offline's DIR/telemetry.csv or drivesim record's CSV), read by
// header name: t_s, x_m, y_m, z_m, roll_rad, pitch_rad, yaw_rad required; vx_mps, vy_mps,
// vz_mps, roll/pitch/yaw_rate_radps, cg_ax/ay/az_mps2 optional (for prediction tests). Not
// rt-safe (file I/O).

#include <filesystem>
#include <stdexcept>
#include <vector>

#include "drivesim/visual/pose.hpp"

namespace drivesim::visual {

class TelemetryError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct PoseSample {
  double t_s = 0;
  Pose pose;
  Motion motion;
};

struct PoseTrack {
  std::vector<PoseSample> samples;  // strictly increasing t_s
  double start_s() const noexcept { return samples.empty() ? 0 : samples.front().t_s; }
  double end_s() const noexcept { return samples.empty() ? 0 : samples.back().t_s; }
  // Linear interpolation (angles unwrapped), held outside the record. rt-safe; `cursor` carries
  // the search position between calls with increasing t.
  Pose at(double t_s, std::size_t& cursor) const noexcept;
};

// Throws TelemetryError: "FILE: missing column 'x_m'", "FILE:LINE: …".
PoseTrack read_pose_track(const std::filesystem::path& csv);

}  // namespace drivesim::visual
