#include "drivesim/driver/scenario.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>

#include "drivesim/config/reader.hpp"

namespace fs = std::filesystem;
using namespace drivesim;

namespace {

const fs::path kScenarios = fs::path(DRIVESIM_SOURCE_DIR) / "config/scenarios";

fs::path write_tmp(const std::string& text) {
  const fs::path p = fs::temp_directory_path() /
                     ("drivesim-scenario-" + std::to_string(::getpid()) + ".toml");
  std::ofstream(p) << text;
  return p;
}

std::string error_of(const std::string& text) {
  const fs::path p = write_tmp(text);
  try {
    driver::load_scenario(p);
  } catch (const config::ConfigError& e) {
    fs::remove(p);
    return e.what();
  }
  fs::remove(p);
  return "";
}

// The message of parsing `text` as "t.toml", or "" when it loads.
std::string parse_error(const std::string& text) {
  try {
    driver::parse_scenario(text, "t.toml");
  } catch (const config::ConfigError& e) {
    return e.what();
  }
  return "";
}

const std::string kHead = "[scenario]\nname='t'\nduration_s=3\n";  // lines 1–3

TEST(Scenario, ShippedScenariosLoad) {
  for (const char* f : {"demo.toml", "step_steer.toml"}) {
    const auto s = driver::load_scenario(kScenarios / f);
    EXPECT_GT(s.duration_s, 0.0) << f;
    EXPECT_FALSE(s.points.empty()) << f;
  }
}

TEST(Scenario, EveryShippedScenarioLoadsAndValidates) {
  const std::set<std::string> expected = {
      "demo.toml", "step_steer.toml", "iso4138-steady-state.toml", "iso7401-step-steer.toml",
      "iso3888-1-double-lane-change.toml", "j-turn.toml", "accel-brake.toml", "hill-hold.toml",
      "city-stop-and-go.toml"};
  std::set<std::string> found;
  for (const auto& e : fs::directory_iterator(kScenarios)) {
    if (e.path().extension() != ".toml") continue;
    const std::string name = e.path().filename().string();
    driver::Scenario s;
    ASSERT_NO_THROW(s = driver::load_scenario(e.path())) << name;
    found.insert(name);
    EXPECT_FALSE(s.name.empty()) << name;
    EXPECT_GT(s.duration_s, 0.0) << name;
    // drivesim-core starts every car at the earth origin heading +X; the files agree with it.
    EXPECT_NEAR(s.start.x_m, 0.0, 1e-9) << name;
    EXPECT_NEAR(s.start.y_m, 0.0, 1e-9) << name;
    EXPECT_NEAR(s.start.yaw_rad, 0.0, 1e-12) << name;
    if (s.closed_loop()) {
      EXPECT_TRUE(s.points.empty() && s.signals.empty()) << name;
      EXPECT_TRUE(s.has_road()) << name;
    } else {
      EXPECT_FALSE(s.points.empty() && s.signals.empty()) << name;
    }
  }
  for (const auto& n : expected) EXPECT_TRUE(found.count(n)) << n << " is not shipped";
}

TEST(Scenario, ShippedFilesSayWhatTheyAre) {
  const auto dlc = driver::load_scenario(kScenarios / "iso3888-1-double-lane-change.toml");
  EXPECT_TRUE(dlc.closed_loop());
  EXPECT_NEAR(dlc.virtual_driver.target_speed_mps, 80 / 3.6, 1e-12);
  ASSERT_EQ(dlc.virtual_driver.offset_profile.size(), 6u);  // both ends of the three gates
  EXPECT_NEAR(dlc.virtual_driver.offset_profile[2].offset_m, dlc.road.gates()[1].centre_m(), 1e-12);

  const auto circle = driver::load_scenario(kScenarios / "iso4138-steady-state.toml");
  EXPECT_NEAR(circle.road.segments().at(0).k0_1pm, 0.01, 1e-12);  // R = 100 m
  EXPECT_GT(circle.virtual_driver.speed_profile.back().speed_mps,
            circle.virtual_driver.speed_profile.front().speed_mps);

  const auto hill = driver::load_scenario(kScenarios / "hill-hold.toml");
  road::RoadHint h;
  EXPECT_NEAR(hill.road.pose_at(250, 0, h).grade, 0.10, 1e-12);
  ASSERT_FALSE(hill.virtual_driver.stops.empty());
  EXPECT_DOUBLE_EQ(hill.virtual_driver.stops[0].wait_s, 12.0);
  EXPECT_TRUE(hill.environment.fog_visibility_m.has_value());
  ASSERT_TRUE(hill.environment.ambience_level.has_value());
  EXPECT_DOUBLE_EQ(*hill.environment.ambience_level, 0.2);

  const auto step = driver::load_scenario(kScenarios / "iso7401-step-steer.toml");
  EXPECT_FALSE(step.has_road());  // a vehicle-dynamics area: the flat ground plane
  const driver::ScriptedDriver d(step);
  EXPECT_NEAR(d.sample(10.05).steering_wheel_angle_rad, 20 * M_PI / 180, 1e-9);
  EXPECT_NEAR(d.sample(12.0).steering_wheel_angle_rad, 40 * M_PI / 180, 1e-12);

  const auto city = driver::load_scenario(kScenarios / "city-stop-and-go.toml");
  EXPECT_EQ(city.environment.time_of_day, driver::Environment::TimeOfDay::kNight);
  EXPECT_NEAR(city.virtual_driver.offset_m, -1.625, 1e-12);  // lane 1 of two 3.25 m lanes
  // A 90° left turn onto the side street (heading +Y), a 90° right turn back to +X.
  const road::RoadPose end = city.road.pose_at(city.road.length_m(), 0);
  EXPECT_NEAR(end.heading_rad, 0.0, 1e-9);
  EXPECT_NEAR(city.road.pose_at(300, 0).heading_rad, M_PI / 2, 1e-9);
}

TEST(Scenario, InterpolatesContinuousControlsAndHoldsDiscreteOnes) {
  const fs::path p = write_tmp(
      "[scenario]\nname='t'\nduration_s=3\n[driver]\n"
      "[[driver.point]]\nt_s=0\nthrottle=0\nsteering_wheel_deg=0\n"
      "[[driver.point]]\nt_s=2\nthrottle=1\nsteering_wheel_deg=90\ngear='reverse'\n");
  const auto s = driver::load_scenario(p);
  fs::remove(p);
  const driver::ScriptedDriver d(s);
  EXPECT_DOUBLE_EQ(d.sample(0).throttle, 0.0);
  EXPECT_DOUBLE_EQ(d.sample(1).throttle, 0.5);
  EXPECT_NEAR(d.sample(1).steering_wheel_angle_rad, M_PI / 4, 1e-12);
  EXPECT_EQ(d.sample(1.9).gear, shm::GearSelector::kDrive);
  EXPECT_EQ(d.sample(2).gear, shm::GearSelector::kReverse);
  EXPECT_DOUBLE_EQ(d.sample(10).throttle, 1.0);  // held after the last point
}

TEST(Scenario, SignalsAreSummedWithTheTableAndClamped) {
  const auto s = driver::parse_scenario(
      kHead +
          "[driver]\n"
          "[[driver.point]]\nt_s=0\nthrottle=0.2\n"
          "[[driver.signal]]\nchannel='throttle'\nkind='ramp'\nstart_s=1\nend_s=3\namplitude=0.6\n"
          "[[driver.signal]]\nchannel='steering_wheel_deg'\nkind='sine'\nstart_s=2\n"
          "amplitude=10\nfrequency_hz=0.5\ncycles=1\n"
          "[[driver.signal]]\nchannel='steering_wheel_deg'\nkind='step'\nstart_s=5\n"
          "amplitude=30\nrise_s=0.2\n"
          "[[driver.signal]]\nchannel='brake'\nkind='step'\nstart_s=6\namplitude=-0.5\n",
      "t.toml");
  const driver::ScriptedDriver d(s);
  EXPECT_DOUBLE_EQ(d.sample(0.5).throttle, 0.2);
  EXPECT_NEAR(d.sample(2.0).throttle, 0.5, 1e-12);  // 0.2 + half the ramp
  EXPECT_NEAR(d.sample(9.0).throttle, 0.8, 1e-12);  // ramp held at its amplitude
  EXPECT_NEAR(d.sample(2.5).steering_wheel_angle_rad, 10 * M_PI / 180, 1e-12);  // sine crest
  EXPECT_NEAR(d.sample(3.5).steering_wheel_angle_rad, -10 * M_PI / 180, 1e-12);
  EXPECT_NEAR(d.sample(4.5).steering_wheel_angle_rad, 0.0, 1e-12);  // one cycle only
  EXPECT_NEAR(d.sample(5.1).steering_wheel_angle_rad, 15 * M_PI / 180, 1e-12);  // mid-rise
  EXPECT_DOUBLE_EQ(d.sample(7.0).brake, 0.0);  // clamped at 0, not −0.5
}

TEST(Scenario, SignalOnlyScriptDrivesInTheStartGear) {
  const auto s = driver::parse_scenario(
      kHead + "[start]\ngear='reverse'\n[driver]\n"
              "[[driver.signal]]\nchannel='throttle'\nkind='step'\nstart_s=1\namplitude=0.3\n",
      "t.toml");
  const driver::ScriptedDriver d(s);
  EXPECT_EQ(d.sample(0).gear, shm::GearSelector::kReverse);
  EXPECT_DOUBLE_EQ(d.sample(0).throttle, 0.0);
  EXPECT_DOUBLE_EQ(d.sample(2).throttle, 0.3);
}

TEST(Scenario, RoadStartAndEnvironmentAreRead) {
  const auto s = driver::parse_scenario(
      kHead +
          "[road]\nlanes=3\nlane_width_m=3.0\n[road.start]\nx_m=10\ny_m=-4\nheading_deg=90\n"
          "[[road.segment]]\nkind='straight'\nlength_m=100\n"
          "[[road.segment]]\nkind='arc'\nradius_m=-50\nlength_m=20\n"
          "[[road.segment]]\nkind='clothoid'\nlength_m=30\ncurvature_end_1pm=0\n"
          "[start]\ns_m=20\nlane=3\nspeed_kph=36\n"
          "[environment]\nfog_visibility_m=120\ntime_of_day='night'\n"
          "[driver]\nkind='virtual'\n[driver.speed]\ntarget_mps=10\n",
      "t.toml");
  ASSERT_EQ(s.road.segments().size(), 3u);
  EXPECT_NEAR(s.road.segments()[1].k0_1pm, -0.02, 1e-15);
  // The clothoid starts at the arc's curvature by default (curvature continuity).
  EXPECT_NEAR(s.road.segments()[2].k0_1pm, -0.02, 1e-15);
  // Lane 3 of 3 is the leftmost: +3 m from the reference line, which heads +Y from (10, −4).
  EXPECT_NEAR(s.start.offset_m, 3.0, 1e-12);
  EXPECT_NEAR(s.start.x_m, 10 - 3.0, 1e-9);
  EXPECT_NEAR(s.start.y_m, -4 + 20, 1e-9);
  EXPECT_NEAR(s.start.yaw_rad, M_PI / 2, 1e-12);
  EXPECT_NEAR(s.start.speed_mps, 10.0, 1e-12);
  EXPECT_EQ(*s.environment.fog_visibility_m, 120.0);
  // The virtual driver keeps the lane it starts in unless told otherwise.
  EXPECT_NEAR(s.virtual_driver.offset_m, 3.0, 1e-12);
}

TEST(Scenario, ScriptedPlayerIdlesInParkOnAClosedLoopScenario) {
  const auto s = driver::load_scenario(kScenarios / "hill-hold.toml");
  const driver::ScriptedDriver d(s);
  const shm::DriverInput in = d.sample(5.0);
  EXPECT_EQ(in.gear, shm::GearSelector::kPark);
  EXPECT_DOUBLE_EQ(in.throttle, 0.0);
  // The one-call driver closes the loop instead.
  driver::ScenarioDriver sd(s);
  EXPECT_TRUE(sd.closed_loop());
  sd.sample(0.0, {s.start.x_m, s.start.y_m, s.start.yaw_rad, 0, 0});
  const shm::DriverInput a = sd.sample(0.002, {s.start.x_m, s.start.y_m, s.start.yaw_rad, 0, 0});
  EXPECT_EQ(a.gear, shm::GearSelector::kDrive);
  EXPECT_GT(a.throttle, 0.0);  // pulling away
  driver::ScenarioDriver demo(driver::load_scenario(kScenarios / "demo.toml"));
  EXPECT_FALSE(demo.closed_loop());
  EXPECT_DOUBLE_EQ(demo.sample(0.0, {}).brake, 0.4);
}

TEST(Scenario, TimesMustIncrease) {
  const std::string m = error_of(
      "[scenario]\nname='t'\nduration_s=3\n[driver]\n"
      "[[driver.point]]\nt_s=0\n[[driver.point]]\nt_s=2\n[[driver.point]]\nt_s=1\n");
  EXPECT_NE(m.find(":10:"), std::string::npos) << m;
  EXPECT_NE(m.find("'driver.point[2].t_s'"), std::string::npos) << m;
  EXPECT_NE(m.find("strictly increasing"), std::string::npos) << m;
}

TEST(Scenario, PedalOutOfRangeIsRefused) {
  const std::string m = error_of(
      "[scenario]\nname='t'\nduration_s=3\n[driver]\n[[driver.point]]\nt_s=0\nthrottle=1.5\n");
  EXPECT_NE(m.find(":7:"), std::string::npos) << m;
  EXPECT_NE(m.find("outside the allowed range [0, 1]"), std::string::npos) << m;
}

TEST(Scenario, FirstPointAtZero) {
  const std::string m =
      error_of("[scenario]\nname='t'\nduration_s=3\n[driver]\n[[driver.point]]\nt_s=1\n");
  EXPECT_NE(m.find("first point must be at t_s = 0"), std::string::npos) << m;
}

// Parse errors name the file, the line and the key.
TEST(Scenario, RoadErrorsNameFileLineAndKey) {
  const std::string seg = kHead + "[road]\n[[road.segment]]\nkind='straight'\nlength_m=50\n";
  // A key that does not belong to the segment's kind (line 8).
  std::string m = parse_error(seg + "radius_m=20\n[driver]\n[[driver.point]]\nt_s=0\n");
  EXPECT_NE(m.find("t.toml:8:"), std::string::npos) << m;
  EXPECT_NE(m.find("'road.segment[0].radius_m'"), std::string::npos) << m;
  EXPECT_NE(m.find("unknown key"), std::string::npos) << m;
  // A bad kind (line 6).
  m = parse_error(kHead + "[road]\n[[road.segment]]\nkind='spiral'\nlength_m=5\n"
                  "[driver]\n[[driver.point]]\nt_s=0\n");
  EXPECT_NE(m.find("t.toml:6:"), std::string::npos) << m;
  EXPECT_NE(m.find("'road.segment[0].kind'"), std::string::npos) << m;
  EXPECT_NE(m.find("'straight', 'arc', 'clothoid'"), std::string::npos) << m;
  // An arc needs a curvature (the table's own line, 5).
  m = parse_error(kHead + "[road]\n[[road.segment]]\nkind='arc'\nlength_m=5\n"
                  "[driver]\n[[driver.point]]\nt_s=0\n");
  EXPECT_NE(m.find("t.toml:5:"), std::string::npos) << m;
  EXPECT_NE(m.find("'curvature_1pm' or 'radius_m'"), std::string::npos) << m;
  // A radius under a metre (line 8).
  m = parse_error(kHead + "[road]\n[[road.segment]]\nkind='arc'\nlength_m=5\nradius_m=0.5\n"
                  "[driver]\n[[driver.point]]\nt_s=0\n");
  EXPECT_NE(m.find("t.toml:8:"), std::string::npos) << m;
  EXPECT_NE(m.find("'road.segment[0].radius_m'"), std::string::npos) << m;
  // Grades out of order: the second starts inside the first's transition (line 13).
  m = parse_error(seg + "[[road.grade]]\ns_m=40\ngrade_pct=5\ntransition_m=20\n"
                  "[[road.grade]]\ns_m=50\ngrade_pct=0\n[driver]\n[[driver.point]]\nt_s=0\n");
  EXPECT_NE(m.find("t.toml:13:"), std::string::npos) << m;
  EXPECT_NE(m.find("'road.grade[1].s_m'"), std::string::npos) << m;
  // A misspelt road key gets a hint.
  m = parse_error(kHead + "[road]\nlane_widht_m=3\n[driver]\n[[driver.point]]\nt_s=0\n");
  EXPECT_NE(m.find("t.toml:5:"), std::string::npos) << m;
  EXPECT_NE(m.find("did you mean 'lane_width_m'"), std::string::npos) << m;
}

TEST(Scenario, StartDriverAndEnvironmentErrorsNameFileLineAndKey) {
  const std::string road = kHead + "[road]\nlanes=2\n[[road.segment]]\nkind='straight'\nlength_m=50\n";
  // Lane 3 on a two-lane road (line 10).
  std::string m = parse_error(road + "[start]\nlane=3\n[driver]\n[[driver.point]]\nt_s=0\n");
  EXPECT_NE(m.find("t.toml:10:"), std::string::npos) << m;
  EXPECT_NE(m.find("'start.lane'"), std::string::npos) << m;
  EXPECT_NE(m.find("2 lane(s)"), std::string::npos) << m;
  // Lanes without a road (line 5).
  m = parse_error(kHead + "[start]\nlane=1\n[driver]\n[[driver.point]]\nt_s=0\n");
  EXPECT_NE(m.find("t.toml:5:"), std::string::npos) << m;
  EXPECT_NE(m.find("lanes need a [road]"), std::string::npos) << m;
  // follow = iso3888 with no gates (line 12).
  m = parse_error(road + "[driver]\nkind='virtual'\n[driver.path]\nfollow='iso3888'\n"
                  "[driver.speed]\ntarget_kph=50\n");
  EXPECT_NE(m.find("t.toml:12:"), std::string::npos) << m;
  EXPECT_NE(m.find("'driver.path.follow'"), std::string::npos) << m;
  // Both speed forms (line 12).
  m = parse_error(road + "[driver]\nkind='virtual'\n[driver.speed]\ntarget_kph=50\ntarget_mps=3\n");
  EXPECT_NE(m.find("t.toml:12:"), std::string::npos) << m;
  EXPECT_NE(m.find("not both"), std::string::npos) << m;
  // A script key in a virtual driver is unknown (line 11).
  m = parse_error(road + "[driver]\nkind='virtual'\n[[driver.point]]\nt_s=0\n"
                  "[driver.speed]\ntarget_kph=50\n");
  EXPECT_NE(m.find("t.toml:11:"), std::string::npos) << m;
  EXPECT_NE(m.find("'driver.point'"), std::string::npos) << m;
  // A ramp that ends before it starts (line 10).
  m = parse_error(kHead + "[driver]\n[[driver.signal]]\nchannel='brake'\nkind='ramp'\n"
                  "start_s=2\namplitude=1\nend_s=1\n");
  EXPECT_NE(m.find("t.toml:10:"), std::string::npos) << m;
  EXPECT_NE(m.find("'driver.signal[0].end_s'"), std::string::npos) << m;
  // A sine without its frequency (the table's line, 5), and a script with nothing in it.
  m = parse_error(kHead + "[driver]\n[[driver.signal]]\nchannel='brake'\nkind='sine'\namplitude=1\n");
  EXPECT_NE(m.find("t.toml:5:"), std::string::npos) << m;
  EXPECT_NE(m.find("frequency_hz"), std::string::npos) << m;
  m = parse_error(kHead + "[driver]\nkind='script'\n");
  EXPECT_NE(m.find("a script needs"), std::string::npos) << m;
  // time_of_day (line 5).
  m = parse_error(kHead + "[environment]\ntime_of_day='dusk'\n[driver]\n[[driver.point]]\nt_s=0\n");
  EXPECT_NE(m.find("t.toml:5:"), std::string::npos) << m;
  EXPECT_NE(m.find("'environment.time_of_day'"), std::string::npos) << m;
  // And through a real file, the path is in the message.
  const std::string f = error_of(kHead + "[environment]\nfog_visibility_m=0\n[driver]\n"
                                         "[[driver.point]]\nt_s=0\n");
  EXPECT_NE(f.find(".toml:5:"), std::string::npos) << f;
  EXPECT_NE(f.find("drivesim-scenario-"), std::string::npos) << f;
}

}  // namespace
