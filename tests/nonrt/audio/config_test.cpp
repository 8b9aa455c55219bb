// Tests of nonrt/audio/src/config.cpp: the shipped file loads; errors name file:line and key.

#include "drivesim/audio/config.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <sstream>
#include <string>

namespace drivesim::audio {
namespace {

const std::string kSedan = DRIVESIM_SOURCE_DIR "/config/audio/sedan.toml";

std::string sedan_text() {
  std::ifstream f(kSedan);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// The message for the sedan file with `from` replaced by `to`.
std::string error_for(const std::string& from, const std::string& to) {
  std::string t = sedan_text();
  const auto at = t.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  t.replace(at, from.size(), to);
  try {
    read_audio_model(config::Document::parse(t, "bad.toml"));
  } catch (const config::ConfigError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(AudioConfig, ShippedSedanLoads) {
  const AudioModel m = load_audio_model(kSedan);
  EXPECT_EQ(m.engine.cylinders, 4);
  EXPECT_GE(m.engine.harmonics, 8);
  EXPECT_LT(m.engine.slope_full_load, m.engine.slope_no_load);
  EXPECT_GT(m.squeal.slip_ratio_full, m.squeal.slip_ratio_threshold);
  EXPECT_GE(m.wind.power_exponent, 2.0);
  EXPECT_LE(m.wind.power_exponent, 3.0);
  EXPECT_GT(m.d.rolling_norm, 0.0);  // finalized
}

TEST(AudioConfig, OutOfRangeValueNamesFileLineAndKey) {
  const std::string e = error_for("cylinders = 4", "cylinders = 40");
  EXPECT_NE(e.find("bad.toml:"), std::string::npos) << e;
  EXPECT_NE(e.find("engine.cylinders"), std::string::npos) << e;
  // The line of the key in the file.
  std::istringstream in(sedan_text());
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    if (line.rfind("cylinders", 0) == 0) break;
  }
  EXPECT_NE(e.find("bad.toml:" + std::to_string(n) + ":"), std::string::npos) << e;
}

TEST(AudioConfig, UnknownMissingAndInconsistentKeysAreRefused) {
  EXPECT_NE(error_for("q = 30", "qq = 30").find("squeal"), std::string::npos);
  const std::string missing = error_for("power_exponent = 3.0", "");
  EXPECT_NE(missing.find("bad.toml:"), std::string::npos) << missing;
  EXPECT_NE(missing.find("'wind'"), std::string::npos) << missing;
  EXPECT_NE(missing.find("power_exponent"), std::string::npos) << missing;
  EXPECT_NE(error_for("slope_full_load = 0.7", "slope_full_load = 2.0")
                .find("must not exceed slope_no_load"),
            std::string::npos);
  EXPECT_NE(
      error_for("sample_rate_hz = 48000", "sample_rate_hz = 44100").find("audio.sample_rate_hz"),
      std::string::npos);
}

}  // namespace
}  // namespace drivesim::audio
