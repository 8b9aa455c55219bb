#pragma once
// The camera: field of view, resolution, the driver's eye point and the channels.
//
// A channel is one view rendered into its own tile, side by side in the output image, each
// `fov_h_deg` wide and turned by `channel_yaw_deg` (default: adjacent, left to right, so three
// channels of 42° cover 126° without overlap). Image rows count from the top.

#include <Eigen/Core>
#include <vector>

#include "drivesim/visual/pose.hpp"

namespace drivesim::visual {

struct CameraConfig {
  double fov_h_deg = 42.0;  // horizontal field of view of one channel [deg] (the seed paper's)
  double fov_v_deg = 32.0;  // vertical [deg]
  int width_px = 640;       // one channel [px]
  int height_px = 480;      // [px]
  int channels = 1;         // 1 … 8
  std::vector<double> channel_yaw_deg;       // per channel, positive left; empty: adjacent tiles
  Eigen::Vector3d eye_m{-0.55, 0.37, 0.65};  // driver's eye from the CG, vehicle frame [m]
  int msaa_samples = 0;  // multisample anti-aliasing: 0 or 1 off, else 2 … 16 (clamped to the GL's)
  double near_m = 0.1;
  double far_m = 30000.0;

  int image_width_px() const noexcept { return width_px * channels; }
  double channel_yaw_rad(int channel) const noexcept;
  // Focal lengths in pixels: (W/2)/tan(fov_h/2) and (H/2)/tan(fov_v/2).
  double focal_x_px() const noexcept;
  double focal_y_px() const noexcept;
  void validate() const;  // throws std::invalid_argument
};

// Earth-from-vehicle rotation of a pose (R = Rz(yaw)·Ry(pitch)·Rx(roll)).
Eigen::Matrix3d vehicle_rotation(const Pose& p) noexcept;
// The eye in the earth frame.
Eigen::Vector3d eye_position(const CameraConfig& c, const Pose& p) noexcept;
// OpenGL view (camera-from-earth, camera looking down −z, y up) and projection matrices.
Eigen::Matrix4f view_matrix(const CameraConfig& c, const Pose& p, int channel) noexcept;
Eigen::Matrix4f projection_matrix(const CameraConfig& c) noexcept;

}  // namespace drivesim::visual
