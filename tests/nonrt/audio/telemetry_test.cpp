// Tests of nonrt/audio/src/telemetry.cpp: columns by name, refusals, interpolation.

#include "drivesim/audio/telemetry.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <string>

namespace drivesim::audio {
namespace {

std::string message(const std::string& text) {
  try {
    parse_telemetry_csv(text, "run.csv");
  } catch (const TelemetryError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(AudioTelemetry, ColumnsAreFoundByNameInAnyOrder) {
  const auto run = parse_telemetry_csv(
      "tick,gear,brake,throttle,engine_rpm,speed_mps,x_m,t_s\n"
      "0,1,0.0,0.5,1000,0.0,9,0.0\n"
      "1,2,0.2,0.7,3000,10.0,9,1.0\n",
      "run.csv");
  ASSERT_EQ(run.rows.size(), 2u);
  EXPECT_DOUBLE_EQ(run.rows[1].engine_rpm, 3000.0);
  EXPECT_DOUBLE_EQ(run.rows[1].speed_mps, 10.0);
  EXPECT_EQ(run.rows[1].gear, 2);
  EXPECT_FALSE(run.has_slip_ratio);
  EXPECT_FALSE(run.has_slip_angle);
  EXPECT_DOUBLE_EQ(run.rows[1].engine_load, 0.7);  // throttle stands in for load
  EXPECT_DOUBLE_EQ(run.duration_s(), 1.0);
}

TEST(AudioTelemetry, MissingRequiredColumnIsNamedWithTheFile) {
  for (const std::string col : {"t_s", "speed_mps", "engine_rpm", "throttle", "brake", "gear"}) {
    std::string header = "t_s,speed_mps,engine_rpm,throttle,brake,gear";
    header.replace(header.find(col), col.size(), "other");
    const std::string e = message(header + "\n0,0,0,0,0,0\n1,0,0,0,0,0\n");
    EXPECT_NE(e.find("run.csv: missing required column '" + col + "'"), std::string::npos) << e;
  }
}

TEST(AudioTelemetry, BadCellsNameLineAndColumn) {
  const std::string h = "t_s,speed_mps,engine_rpm,throttle,brake,gear\n";
  EXPECT_NE(message(h + "0,0,0,0,0,0\n1,x,0,0,0,0\n").find("run.csv:3: column 'speed_mps'"),
            std::string::npos);
  EXPECT_NE(message(h + "0,0,0,0,0,0\n1,0,0,1.5,0,0\n").find("run.csv:3: column 'throttle'"),
            std::string::npos);
  EXPECT_NE(message(h + "0,0,0,0,0,0\n0,0,0,0,0,0\n").find("run.csv:3: column 't_s'"),
            std::string::npos);
  EXPECT_NE(message(h + "0,0,0,0,0,0\n1,0,0\n").find("no value for column 'throttle'"),
            std::string::npos);
  EXPECT_NE(message(h + "0,0,0,0,0,0\n").find("at least two data rows"), std::string::npos);
  EXPECT_NE(message("").find("no header"), std::string::npos);
}

TEST(AudioTelemetry, InterpolatesBetweenRowsAndHoldsTheGear) {
  const auto run = parse_telemetry_csv(
      "t_s,speed_mps,engine_rpm,throttle,brake,gear,slip_ratio_max,slip_angle_max_rad\n"
      "10.0,0,1000,0,0,1,0.0,-0.2\n"
      "10.5,5,2000,1,0.5,2,0.2,0.0\n"
      "11.0,10,3000,0,0,3,0.0,0.0\n",
      "run.csv");
  EXPECT_TRUE(run.has_slip_ratio);
  std::size_t cursor = 0;
  const AudioInputs a = inputs_at(run, 0.25, cursor, 0.3);  // times from the first row
  EXPECT_DOUBLE_EQ(a.speed_mps, 2.5);
  EXPECT_NEAR(a.engine_speed_radps, 1500.0 * std::numbers::pi / 30.0, 1e-9);
  EXPECT_DOUBLE_EQ(a.engine_load, 0.5);
  EXPECT_DOUBLE_EQ(a.brake, 0.25);
  EXPECT_EQ(a.gear, 1);
  EXPECT_DOUBLE_EQ(a.slip_ratio_max, 0.1);
  EXPECT_DOUBLE_EQ(a.slip_angle_max_rad, 0.1);  // magnitudes
  EXPECT_DOUBLE_EQ(a.environment_level, 0.3);   // no column: the default
  const AudioInputs b = inputs_at(run, 0.75, cursor, 0.3);
  EXPECT_EQ(b.gear, 2);
  EXPECT_DOUBLE_EQ(b.speed_mps, 7.5);
  const AudioInputs c = inputs_at(run, 5.0, cursor, 0.3);  // past the end: the last row
  EXPECT_DOUBLE_EQ(c.speed_mps, 10.0);
  EXPECT_EQ(c.gear, 3);
}

}  // namespace
}  // namespace drivesim::audio

namespace drivesim::audio {
namespace {

// The core's telemetry: the first row is the end of the first tick (1 ms). Such a run is the
// simulation from its start and renders from 0; a recording begun mid-run from its first row.
TEST(AudioTelemetry, ARunFromTheSimulationStartRendersFromZero) {
  const std::string head = "t_s,speed_mps,engine_rpm,throttle,brake,gear\n";
  const auto core = parse_telemetry_csv(head +
                                            "0.001,1,800,0,0,1\n0.002,2,900,0,0,1\n"
                                            "0.003,3,1000,0,0,1\n",
                                        "core.csv");
  EXPECT_DOUBLE_EQ(core.start_s, 0.0);
  EXPECT_DOUBLE_EQ(core.duration_s(), 0.003);
  std::size_t cursor = 0;
  EXPECT_DOUBLE_EQ(inputs_at(core, 0.0, cursor, 0.0).speed_mps, 1.0);  // first row held
  EXPECT_DOUBLE_EQ(inputs_at(core, 0.0025, cursor, 0.0).speed_mps, 2.5);
  const auto mid =
      parse_telemetry_csv(head + "37.001,1,800,0,0,1\n37.002,2,900,0,0,1\n", "mid.csv");
  EXPECT_DOUBLE_EQ(mid.start_s, 37.001);
  EXPECT_NEAR(mid.duration_s(), 0.001, 1e-12);
  cursor = 0;
  EXPECT_NEAR(inputs_at(mid, 0.0005, cursor, 0.0).speed_mps, 1.5, 1e-9);
}

}  // namespace
}  // namespace drivesim::audio
