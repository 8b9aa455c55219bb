#include "drivesim/visual/camera.hpp"

#include <Eigen/Geometry>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

namespace drivesim::visual {

namespace {
constexpr double kDeg = std::numbers::pi / 180.0;
}

double CameraConfig::channel_yaw_rad(int channel) const noexcept {
  if (channel >= 0 && static_cast<std::size_t>(channel) < channel_yaw_deg.size()) {
    return channel_yaw_deg[static_cast<std::size_t>(channel)] * kDeg;
  }
  // Adjacent tiles, left to right: the leftmost channel is turned left the most.
  return (0.5 * (channels - 1) - channel) * fov_h_deg * kDeg;
}

double CameraConfig::focal_x_px() const noexcept {
  return 0.5 * width_px / std::tan(0.5 * fov_h_deg * kDeg);
}
double CameraConfig::focal_y_px() const noexcept {
  return 0.5 * height_px / std::tan(0.5 * fov_v_deg * kDeg);
}

void CameraConfig::validate() const {
  auto bad = [](const std::string& what) { throw std::invalid_argument("camera: " + what); };
  if (!(fov_h_deg >= 1 && fov_h_deg <= 170)) bad("fov_h_deg must be in 1 … 170");
  if (!(fov_v_deg >= 1 && fov_v_deg <= 170)) bad("fov_v_deg must be in 1 … 170");
  if (width_px < 8 || width_px > 8192 || height_px < 8 || height_px > 8192) {
    bad("size must be 8 … 8192 px each way");
  }
  if (channels < 1 || channels > 8) bad("channels must be 1 … 8");
  if (!channel_yaw_deg.empty() && channel_yaw_deg.size() != static_cast<std::size_t>(channels)) {
    bad("channel_yaw_deg needs one angle per channel");
  }
  if (!eye_m.allFinite()) bad("eye point must be finite");
  if (msaa_samples < 0 || msaa_samples > 16) bad("msaa_samples must be 0 … 16");
  if (!(near_m > 0 && far_m > near_m)) bad("need 0 < near < far");
}

Eigen::Matrix3d vehicle_rotation(const Pose& p) noexcept {
  return (Eigen::AngleAxisd(p.yaw_rad, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(p.pitch_rad, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(p.roll_rad, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

Eigen::Vector3d eye_position(const CameraConfig& c, const Pose& p) noexcept {
  return Eigen::Vector3d(p.x_m, p.y_m, p.z_m) + vehicle_rotation(p) * c.eye_m;
}

Eigen::Matrix4f view_matrix(const CameraConfig& c, const Pose& p, int channel) noexcept {
  // Camera axes in the vehicle frame: x_cam = −y (right), y_cam = z (up), z_cam = −x (back).
  Eigen::Matrix3d cam_to_vehicle;
  cam_to_vehicle << 0, 0, -1,  //
      -1, 0, 0,                //
      0, 1, 0;
  const Eigen::Matrix3d r_wc =
      vehicle_rotation(p) *
      Eigen::AngleAxisd(c.channel_yaw_rad(channel), Eigen::Vector3d::UnitZ()).toRotationMatrix() *
      cam_to_vehicle;
  const Eigen::Vector3d eye = eye_position(c, p);
  Eigen::Matrix4d v = Eigen::Matrix4d::Identity();
  v.topLeftCorner<3, 3>() = r_wc.transpose();
  v.topRightCorner<3, 1>() = -r_wc.transpose() * eye;
  return v.cast<float>();
}

Eigen::Matrix4f projection_matrix(const CameraConfig& c) noexcept {
  const double fx = 1.0 / std::tan(0.5 * c.fov_h_deg * kDeg);
  const double fy = 1.0 / std::tan(0.5 * c.fov_v_deg * kDeg);
  const double n = c.near_m, f = c.far_m;
  Eigen::Matrix4d m = Eigen::Matrix4d::Zero();
  m(0, 0) = fx;
  m(1, 1) = fy;
  m(2, 2) = -(f + n) / (f - n);
  m(2, 3) = -2 * f * n / (f - n);
  m(3, 2) = -1;
  return m.cast<float>();
}

}  // namespace drivesim::visual
