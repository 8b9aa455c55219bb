// Pedal feel by table (the cab file's [host.pedal_feel], nonrt/cab cab_file.hpp): a pedal given as
// force over travel is reduced to the PedalFeel frame's linear law (least squares), and a table
// that law cannot carry within fit_tolerance_n is refused, naming the point. (Here with the
// control loading it belongs to; tests/nonrt/cab keeps the cab file's other tests.)
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "drivesim/cab/cab_file.hpp"
#include "drivesim/config/reader.hpp"

using namespace drivesim;

namespace {

const std::string kHead = R"([link]
backend = "termios"
port = "/dev/ttyS9"
baud = 115200
[calibration.steering]
counts = [-100, 100]
angle_rad = [-1.0, 1.0]
[calibration.accelerator]
counts = [0, 100]
travel = [0.0, 1.0]
[calibration.brake]
counts = [0, 100]
travel = [0.0, 1.0]
[calibration.clutch]
counts = [0, 100]
travel = [0.0, 1.0]
[host]
[host.torque]
max_nm = 5
slew_nm_per_s = 100
ramp_down_nm_per_s = 10
[host.pedal_feel.accelerator]
preload_n = 20
stiffness_n_per_m = 2500
damping_ns_per_m = 8
friction_n = 3
[host.pedal_feel.clutch]
preload_n = 60
stiffness_n_per_m = 4000
damping_ns_per_m = 20
friction_n = 10
[host.pedal_feel.brake]
)";

cab::CabFile parse(const std::string& brake) {
  return cab::parse_cab_file(kHead + brake, "cab.toml");
}

std::string error(const std::string& brake) {
  try {
    parse(brake);
  } catch (const config::ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(PedalFeelTable, ALinearTableIsTheSameLawAsItsParameters) {
  // 30 N + 12000 N/m·x, the shipped brake's law, as a table.
  const cab::CabFile f = parse(
      "travel_m = [0.0, 0.02, 0.04, 0.06]\nforce_n = [30, 270, 510, 750]\n"
      "damping_ns_per_m = 40\nfriction_n = 6\n");
  ASSERT_TRUE(f.host.pedal_feel);
  EXPECT_EQ(f.host.pedal_feel->brake.preload_n_x10, 300);
  EXPECT_EQ(f.host.pedal_feel->brake.stiffness_n_per_m, 12000);
  EXPECT_EQ(f.host.pedal_feel->brake.damping_ns_per_m_x10, 400);
  EXPECT_EQ(f.host.pedal_feel->brake.friction_n_x10, 60);
  EXPECT_EQ(f.host.pedal_feel->accelerator.stiffness_n_per_m, 2500);  // the others untouched
}

TEST(PedalFeelTable, AMeasuredTableIsReducedToItsBestLine) {
  // A measured pedal: near-linear with ±1 N of scatter.
  const std::vector<double> x = {0.0, 0.01, 0.02, 0.03, 0.04, 0.05};
  const std::vector<double> F = {31.0, 149.0, 271.0, 389.0, 511.0, 629.0};
  const cab::PedalLine l = cab::fit_pedal_line(x, F);
  // Least squares by hand: slope Σ(x−x̄)(F−F̄)/Σ(x−x̄)², intercept F̄ − k·x̄.
  double xm = 0, Fm = 0;
  for (std::size_t i = 0; i < x.size(); ++i) xm += x[i] / 6, Fm += F[i] / 6;
  double sxy = 0, sxx = 0;
  for (std::size_t i = 0; i < x.size(); ++i)
    sxy += (x[i] - xm) * (F[i] - Fm), sxx += (x[i] - xm) * (x[i] - xm);
  EXPECT_NEAR(l.stiffness_n_per_m, sxy / sxx, 1e-6);
  EXPECT_NEAR(l.preload_n, Fm - sxy / sxx * xm, 1e-9);
  EXPECT_LT(l.max_error_n, 1.5);
  // A table whose free line would need a negative force at rest: the line through the origin.
  const cab::PedalLine o = cab::fit_pedal_line({0.02, 0.04}, {0.0, 400.0});
  EXPECT_EQ(o.preload_n, 0.0);
  EXPECT_NEAR(o.stiffness_n_per_m, (0.04 * 400.0) / (0.02 * 0.02 + 0.04 * 0.04), 1e-9);
  EXPECT_NEAR(o.max_error_n, 160.0, 1e-9);
  EXPECT_EQ(o.worst_point, 0u);
  const cab::CabFile f = parse(
      "travel_m = [0.0, 0.01, 0.02, 0.03, 0.04, 0.05]\n"
      "force_n = [31, 149, 271, 389, 511, 629]\ndamping_ns_per_m = 40\nfriction_n = 6\n");
  EXPECT_EQ(f.host.pedal_feel->brake.stiffness_n_per_m,
            static_cast<std::uint16_t>(std::lround(l.stiffness_n_per_m)));
  EXPECT_EQ(f.host.pedal_feel->brake.preload_n_x10,
            static_cast<std::uint16_t>(std::lround(l.preload_n * 10)));
}

TEST(PedalFeelTable, ATableTheFrameCannotCarryIsRefusedNamingThePoint) {
  // A progressive brake (stiffening 4×): its best line misses the ends by tens of newtons.
  const std::string progressive = error(
      "travel_m = [0.0, 0.02, 0.04, 0.06, 0.08]\nforce_n = [30, 90, 210, 450, 930]\n"
      "damping_ns_per_m = 40\nfriction_n = 6\n");
  std::printf("progressive brake: %s\n", progressive.c_str());
  EXPECT_NE(progressive.find("cab.toml:"), std::string::npos) << progressive;
  EXPECT_NE(progressive.find("host.pedal_feel.brake.force_n["), std::string::npos) << progressive;
  EXPECT_NE(progressive.find("linear law"), std::string::npos) << progressive;
  EXPECT_NE(progressive.find("fit_tolerance_n"), std::string::npos) << progressive;
  // … unless the tolerance is widened on purpose.
  EXPECT_EQ(error("travel_m = [0.0, 0.02, 0.04, 0.06, 0.08]\nforce_n = [30, 90, 210, 450, 930]\n"
                  "fit_tolerance_n = 200\ndamping_ns_per_m = 40\nfriction_n = 6\n"),
            "");
  struct Case {
    std::string table, key, rule;
  };
  const std::string tail = "damping_ns_per_m = 40\nfriction_n = 6\n";
  const Case cases[] = {
      {"travel_m = [0.0, 0.02, 0.02]\nforce_n = [30, 270, 510]\n" + tail,
       "host.pedal_feel.brake.travel_m[2]", "strictly increasing"},
      {"travel_m = [0.0, 0.02, 0.04]\nforce_n = [30, 270, 200]\n" + tail,
       "host.pedal_feel.brake.force_n[2]", "must not decrease"},
      {"travel_m = [0.0, 0.02, 0.04]\nforce_n = [30, 270]\n" + tail,
       "host.pedal_feel.brake.force_n", "one force per travel"},
      {"travel_m = [0.0]\nforce_n = [30]\n" + tail, "host.pedal_feel.brake.travel_m", ""},
      {"travel_m = [0.0, 0.02]\nforce_n = [30, 270]\npreload_n = 30\n" + tail,
       "host.pedal_feel.brake.preload_n", "not both"},
      {"travel_m = [0.02, 0.04]\nforce_n = [0, 400]\n" + tail, "host.pedal_feel.brake.force_n",
       "misses this point"},
      {"force_n = [30, 270]\n" + tail, "travel_m", "missing required key"},
  };
  for (const Case& c : cases) {
    const std::string m = error(c.table);
    EXPECT_NE(m.find(c.key), std::string::npos) << c.table << " → " << m;
    EXPECT_NE(m.find(c.rule), std::string::npos) << c.table << " → " << m;
  }
}

}  // namespace
