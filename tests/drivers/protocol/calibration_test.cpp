// Calibration tables and the cab file's [calibration] loader
// (drivers/protocol/src/calibration.cpp, config/cab/seed_cab.toml).
#include "drivesim/protocol/calibration.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "drivesim/config/reader.hpp"

namespace drivesim::protocol {
namespace {

const std::filesystem::path kSeed =
    std::filesystem::path(DRIVESIM_SOURCE_DIR) / "config/cab/seed_cab.toml";

CalibrationTable table(std::vector<double> c, std::vector<double> v) {
  CalibrationTable t;
  EXPECT_EQ(make_calibration(c, v, t), CalibrationError::kNone);
  return t;
}

TEST(Calibration, InterpolatesPiecewiseLinearAndClampsOutside) {
  const CalibrationTable t = table({0, 100, 300}, {0.0, 0.5, 1.0});
  EXPECT_DOUBLE_EQ(t.apply(0).value, 0.0);
  EXPECT_DOUBLE_EQ(t.apply(50).value, 0.25);
  EXPECT_DOUBLE_EQ(t.apply(100).value, 0.5);
  EXPECT_DOUBLE_EQ(t.apply(200).value, 0.75);
  EXPECT_DOUBLE_EQ(t.apply(300).value, 1.0);
  EXPECT_FALSE(t.apply(300).clamped);
  EXPECT_DOUBLE_EQ(t.apply(-5).value, 0.0);
  EXPECT_TRUE(t.apply(-5).clamped);
  EXPECT_DOUBLE_EQ(t.apply(1000).value, 1.0);
  EXPECT_TRUE(t.apply(1000).clamped);
}

TEST(Calibration, FallingTablesAndDeadBandsAreMonotonic) {
  const CalibrationTable falling = table({-10, 0, 10}, {2.0, 0.0, -2.0});
  EXPECT_DOUBLE_EQ(falling.apply(5).value, -1.0);
  const CalibrationTable dead = table({0, 400, 4000}, {0.0, 0.0, 1.0});
  EXPECT_DOUBLE_EQ(dead.apply(200).value, 0.0);
  EXPECT_DOUBLE_EQ(dead.apply(2200).value, 0.5);
}

TEST(Calibration, RawForInvertsTheTable) {
  const CalibrationTable t = table({0, 400, 4000, 4095}, {0.0, 0.0, 1.0, 1.0});
  EXPECT_EQ(t.raw_for(0.5), 2200);
  EXPECT_EQ(t.raw_for(0.0), 0);     // the dead band's first count
  EXPECT_EQ(t.raw_for(1e-9), 400);  // just past it
  EXPECT_EQ(t.raw_for(1.0), 4000);  // the flat tail's first count
  EXPECT_EQ(t.raw_for(7.0), 4000);
  EXPECT_EQ(t.raw_for(-1.0), 0);
  EXPECT_EQ(t.raw_for(NAN), 0);
  const CalibrationTable falling = table({-10, 0, 10}, {2.0, 0.0, -2.0});
  EXPECT_EQ(falling.raw_for(1.0), -5);
  EXPECT_EQ(falling.raw_for(-3.0), 10);
  EXPECT_EQ(falling.raw_for(3.0), -10);
  // apply(raw_for(v)) is v within one count's worth on a strictly monotonic stretch.
  const CalibrationTable steer = table({-20480, 0, 20480}, {-7.853982, 0.0, 7.853982});
  for (double v = -7.8; v < 7.8; v += 0.37)
    EXPECT_NEAR(steer.apply(steer.raw_for(v)).value, v, 7.853982 / 20480);
}

TEST(Calibration, RefusesBadTablesNamingThePoint) {
  CalibrationTable t;
  std::size_t bad = 99;
  const std::vector<double> c3{0, 1, 2};
  EXPECT_EQ(make_calibration(c3, std::vector<double>{0, 1}, t, &bad),
            CalibrationError::kSizeMismatch);
  EXPECT_EQ(make_calibration(std::vector<double>{0}, std::vector<double>{0}, t, &bad),
            CalibrationError::kTooFewPoints);
  EXPECT_EQ(make_calibration(std::vector<double>{0, 2, 2}, std::vector<double>{0, 1, 2}, t, &bad),
            CalibrationError::kCountsNotIncreasing);
  EXPECT_EQ(bad, 2u);
  EXPECT_EQ(make_calibration(std::vector<double>{0, 3, 1}, std::vector<double>{0, 1, 2}, t, &bad),
            CalibrationError::kCountsNotIncreasing);
  EXPECT_EQ(make_calibration(c3, std::vector<double>{0, 1, 0.5}, t, &bad),
            CalibrationError::kValuesNotMonotonic);
  EXPECT_EQ(bad, 2u);
  EXPECT_EQ(make_calibration(c3, std::vector<double>{1, 1, 1}, t, &bad),
            CalibrationError::kValuesNotMonotonic);
  EXPECT_EQ(make_calibration(c3, std::vector<double>{0, NAN, 1}, t, &bad),
            CalibrationError::kNotFinite);
  EXPECT_EQ(bad, 1u);
  std::vector<double> many(kCalibrationMaxPoints + 1);
  for (std::size_t i = 0; i < many.size(); ++i) many[i] = static_cast<double>(i);
  EXPECT_EQ(make_calibration(many, many, t, &bad), CalibrationError::kTooManyPoints);
  EXPECT_EQ(t.size(), 0u);  // untouched by every refusal
}

TEST(Calibration, SeedCabFileLoadsAndCalibratesInputs) {
  const CabCalibration cal = load_cab_calibration(kSeed);
  CabInputs in{};
  in.steering_counts = 16384;   // one turn left
  in.accelerator_counts = 450;  // at rest
  in.brake_counts = 2400;
  in.clutch_counts = 3700;
  const CalibratedInputs out = calibrate(in, cal);
  EXPECT_NEAR(out.steering_wheel_angle_rad, 2 * M_PI, 1e-5);
  EXPECT_DOUBLE_EQ(out.accelerator, 0.0);
  EXPECT_DOUBLE_EQ(out.brake, 0.6);
  EXPECT_DOUBLE_EQ(out.clutch, 1.0);
  EXPECT_EQ(out.clamped, 0);
  in.steering_counts = -40000;
  EXPECT_EQ(calibrate(in, cal).clamped, kClampedSteering);
  EXPECT_NEAR(calibrate(in, cal).steering_wheel_angle_rad, -7.853982, 1e-9);
}

class CalibrationFile : public ::testing::Test {
 protected:
  std::filesystem::path write(const std::string& text) {
    const auto dir =
        std::filesystem::temp_directory_path() / ("drivesim_cal_" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
    const auto p = dir / "cab.toml";
    std::ofstream(p) << text;
    return p;
  }
  void TearDown() override {
    std::filesystem::remove_all(std::filesystem::temp_directory_path() /
                                ("drivesim_cal_" + std::to_string(::getpid())));
  }
  // The message of the ConfigError loading `text` throws (fails the test if none).
  std::string error_of(const std::string& text) {
    try {
      load_cab_calibration(write(text));
    } catch (const config::ConfigError& e) {
      return e.what();
    }
    ADD_FAILURE() << "no error for:\n" << text;
    return {};
  }
};

const std::string kPedals = R"(
[calibration.accelerator]
counts = [0, 4095]
travel = [0.0, 1.0]
[calibration.brake]
counts = [0, 4095]
travel = [0.0, 1.0]
[calibration.clutch]
counts = [0, 4095]
travel = [0.0, 1.0]
)";

TEST_F(CalibrationFile, ErrorsNameFileLineAndKey) {
  std::string e = error_of(
      "[calibration.steering]\ncounts = [0, 10, 20]\n"
      "angle_rad = [0.0, 1.0, 0.5]\n" +
      kPedals);
  EXPECT_NE(e.find("cab.toml:3:"), std::string::npos) << e;
  EXPECT_NE(e.find("calibration.steering.angle_rad[2]"), std::string::npos) << e;
  EXPECT_NE(e.find("monotonic"), std::string::npos) << e;

  e = error_of("[calibration.steering]\ncounts = [0, 20, 10]\nangle_rad = [0.0, 1.0, 2.0]\n" +
               kPedals);
  EXPECT_NE(e.find("cab.toml:2:"), std::string::npos) << e;
  EXPECT_NE(e.find("calibration.steering.counts[2]"), std::string::npos) << e;
  EXPECT_NE(e.find("increasing"), std::string::npos) << e;

  e = error_of("[calibration.steering]\ncounts = [0, 20]\nangle_rad = [0.0, 1.0, 2.0]\n" + kPedals);
  EXPECT_NE(e.find("calibration.steering.angle_rad"), std::string::npos) << e;
  EXPECT_NE(e.find("3 points but counts has 2"), std::string::npos) << e;

  e = error_of("[calibration.steering]\ncounts = [0, 20.5]\nangle_rad = [0.0, 1.0]\n" + kPedals);
  EXPECT_NE(e.find("whole number"), std::string::npos) << e;

  e = error_of("[calibration.steering]\ncounts = [0, 20]\nangle_rad = [0.0, 1.0]\n" + kPedals +
               "offset = 3\n");
  EXPECT_NE(e.find("offset"), std::string::npos) << e;  // unknown key refused

  e = error_of(
      "[calibration.steering]\ncounts = [0, 20]\nangle_rad = [0.0, 1.0]\n"
      "[calibration.accelerator]\ncounts = [0, 70000]\ntravel = [0.0, 1.0]\n");
  EXPECT_NE(e.find("calibration.accelerator.counts"), std::string::npos) << e;

  e = error_of(
      "[calibration.steering]\ncounts = [0, 20]\nangle_rad = [0.0, 1.0]\n"
      "[calibration.accelerator]\ncounts = [0, 4095]\ntravel = [0.0, 1.5]\n");
  EXPECT_NE(e.find("calibration.accelerator.travel"), std::string::npos) << e;

  e = error_of("[calibration.steering]\ncounts = [0, 20]\nangle_rad = [0.0, 1.0]\n");
  EXPECT_NE(e.find("accelerator"), std::string::npos) << e;  // missing table
}

}  // namespace
}  // namespace drivesim::protocol
