// Camera maths: the seed paper's default field of view, focal lengths, where a known point lands
// on the image, the eye point riding with the car, and channel layout.

#include "drivesim/visual/camera.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace drivesim::visual {
namespace {

constexpr double kDeg = std::numbers::pi / 180;

// Pixel (column, row from the top) of an earth point.
Eigen::Vector2d pixel(const CameraConfig& c, const Pose& p, const Eigen::Vector3d& w, int ch = 0) {
  const Eigen::Vector4f clip = projection_matrix(c) * view_matrix(c, p, ch) *
                               Eigen::Vector4f(static_cast<float>(w.x()), static_cast<float>(w.y()),
                                               static_cast<float>(w.z()), 1.0f);
  const double nx = clip.x() / clip.w(), ny = clip.y() / clip.w();
  return {(nx + 1) * 0.5 * c.width_px, (1 - ny) * 0.5 * c.height_px};
}

TEST(Camera, DefaultsAreTheSeedPapersSingleChannel) {
  CameraConfig c;
  EXPECT_EQ(c.fov_h_deg, 42.0);
  EXPECT_EQ(c.fov_v_deg, 32.0);
  EXPECT_EQ(c.channels, 1);
  EXPECT_NEAR(c.focal_x_px(), 320 / std::tan(21 * kDeg), 1e-9);
  EXPECT_NEAR(c.focal_y_px(), 240 / std::tan(16 * kDeg), 1e-9);
}

TEST(Camera, APointAheadProjectsWhereThePinholeModelSays) {
  CameraConfig c;
  c.eye_m = {0, 0, 1.2};
  const Pose p;  // at the origin, heading +X
  // 20 m ahead, 2 m to the left, on the ground: left of centre, below the horizon.
  const Eigen::Vector2d px = pixel(c, p, {20, 2, 0});
  EXPECT_NEAR(px.x(), 320 - c.focal_x_px() * 2 / 20, 1e-2);
  EXPECT_NEAR(px.y(), 240 + c.focal_y_px() * 1.2 / 20, 1e-2);
}

TEST(Camera, EyeRidesWithTheCar) {
  CameraConfig c;
  c.eye_m = {-0.5, 0.4, 0.6};
  Pose p{10, 5, 0.5, 0, 0, std::numbers::pi / 2};  // heading +Y
  const Eigen::Vector3d e = eye_position(c, p);
  EXPECT_NEAR(e.x(), 10 - 0.4, 1e-12);
  EXPECT_NEAR(e.y(), 5 - 0.5, 1e-12);
  EXPECT_NEAR(e.z(), 1.1, 1e-12);
}

TEST(Camera, PitchDownMovesTheHorizonUpByFTanTheta) {
  CameraConfig c;
  c.eye_m = {0, 0, 1.2};
  for (double theta_deg : {-4.0, 2.0, 6.0}) {
    Pose p;
    p.pitch_rad = theta_deg * kDeg;  // positive nose down (ISO 8855)
    // A point on the horizon: far ahead at eye height.
    const Eigen::Vector2d px = pixel(c, p, {20000, 0, 1.2});
    EXPECT_NEAR(px.y(), 240 - c.focal_y_px() * std::tan(theta_deg * kDeg), 0.05) << theta_deg;
  }
}

TEST(Camera, ChannelsAreAdjacentTilesLeftToRight) {
  CameraConfig c;
  c.channels = 3;
  EXPECT_NEAR(c.channel_yaw_rad(0), 42 * kDeg, 1e-12);  // leftmost looks left
  EXPECT_NEAR(c.channel_yaw_rad(1), 0, 1e-12);
  EXPECT_NEAR(c.channel_yaw_rad(2), -42 * kDeg, 1e-12);
  EXPECT_EQ(c.image_width_px(), 3 * 640);
  c.channel_yaw_deg = {30, 0, -30};
  EXPECT_NEAR(c.channel_yaw_rad(0), 30 * kDeg, 1e-12);
  c.channel_yaw_deg = {30, 0};
  EXPECT_THROW(c.validate(), std::invalid_argument);
}

TEST(Camera, ValidateRefusesNonsense) {
  CameraConfig c;
  c.fov_h_deg = 0;
  EXPECT_THROW(c.validate(), std::invalid_argument);
  c = {};
  c.width_px = 2;
  EXPECT_THROW(c.validate(), std::invalid_argument);
  c = {};
  c.channels = 9;
  EXPECT_THROW(c.validate(), std::invalid_argument);
}

}  // namespace
}  // namespace drivesim::visual
