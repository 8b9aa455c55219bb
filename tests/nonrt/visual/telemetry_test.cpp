#include "drivesim/visual/telemetry.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <numbers>

namespace drivesim::visual {
namespace {

namespace fs = std::filesystem;

fs::path write(const std::string& name, const std::string& text) {
  const fs::path p = fs::temp_directory_path() / ("drivesim_visual_" + name);
  std::ofstream(p) << text;
  return p;
}

TEST(Telemetry, ColumnsByNameInAnyOrderAndInterpolation) {
  const auto p = write("a.csv",
                       "tick,yaw_rad,t_s,x_m,y_m,z_m,pitch_rad,roll_rad,vx_mps\n"
                       "1,0,0.001,0,0,0.5,0,0,10\n"
                       "2,0.2,1.001,10,2,0.5,0.02,0,10\n");
  const PoseTrack t = read_pose_track(p);
  ASSERT_EQ(t.samples.size(), 2u);
  EXPECT_EQ(t.samples[0].motion.vx_mps, 10);
  std::size_t cur = 0;
  const Pose m = t.at(0.501, cur);
  EXPECT_NEAR(m.x_m, 5, 1e-12);
  EXPECT_NEAR(m.y_m, 1, 1e-12);
  EXPECT_NEAR(m.yaw_rad, 0.1, 1e-12);
  EXPECT_NEAR(m.pitch_rad, 0.01, 1e-12);
  EXPECT_EQ(t.at(-1, cur).x_m, 0);  // held before
  EXPECT_EQ(t.at(5, cur).x_m, 10);  // and after
}

TEST(Telemetry, YawIsUnwrappedAcrossPi) {
  const double a = std::numbers::pi - 0.05, b = -std::numbers::pi + 0.05;
  const auto p =
      write("b.csv", "t_s,x_m,y_m,z_m,roll_rad,pitch_rad,yaw_rad\n0,0,0,0,0,0," +
                         std::to_string(a) + "\n1,0,0,0,0,0," + std::to_string(b) + "\n");
  const PoseTrack t = read_pose_track(p);
  std::size_t cur = 0;
  EXPECT_NEAR(t.at(0.5, cur).yaw_rad, std::numbers::pi, 1e-6);
}

TEST(Telemetry, MissingColumnAndBadValueAreNamed) {
  try {
    (void)read_pose_track(write("c.csv", "t_s,x_m,y_m,z_m,roll_rad,pitch_rad\n0,0,0,0,0,0\n"));
    FAIL();
  } catch (const TelemetryError& e) {
    EXPECT_NE(std::string(e.what()).find("missing column 'yaw_rad'"), std::string::npos)
        << e.what();
  }
  try {
    (void)read_pose_track(write(
        "d.csv", "t_s,x_m,y_m,z_m,roll_rad,pitch_rad,yaw_rad\n0,0,0,0,0,0,0\n1,x,0,0,0,0,0\n"));
    FAIL();
  } catch (const TelemetryError& e) {
    EXPECT_NE(std::string(e.what()).find(":3: column 'x_m'"), std::string::npos) << e.what();
  }
  EXPECT_THROW(
      (void)read_pose_track(write(
          "e.csv", "t_s,x_m,y_m,z_m,roll_rad,pitch_rad,yaw_rad\n1,0,0,0,0,0,0\n1,0,0,0,0,0,0\n")),
      TelemetryError);
}

}  // namespace
}  // namespace drivesim::visual
