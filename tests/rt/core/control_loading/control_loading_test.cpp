// The control-loading step (rt/core control_loading.hpp): table look-up over speed, the feel's
// signs, the torque and slew limits under adversarial inputs, the non-finite ramp-down, no
// allocation; and the rig file's [control_loading] errors naming the key and the rule.
#include "drivesim/core/control_loading.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <random>
#include <string>

#include "alloc_counter.hpp"
#include "drivesim/config/reader.hpp"
#include "drivesim/config/rig.hpp"

using namespace drivesim;
namespace fs = std::filesystem;

namespace {

const fs::path kSrc = DRIVESIM_SOURCE_DIR;
constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
constexpr double kDt = 1e-3;

// A model with one feel term at a time (the others zero), over three breakpoints.
config::ControlLoadingSpec only(const char* term) {
  config::ControlLoadingSpec c;
  c.speed_mps = {0.0, 10.0, 30.0};
  c.friction_nm = {0, 0, 0};
  c.damping_nms_per_rad = {0, 0, 0};
  c.centring_nm_per_rad = {0, 0, 0};
  const std::string t = term;
  if (t == "friction") c.friction_nm = {1.0, 0.6, 0.4};
  if (t == "damping") c.damping_nms_per_rad = {0.1, 0.2, 0.4};
  if (t == "centring") c.centring_nm_per_rad = {1.0, 2.0, 4.0};
  return c;
}

// Steps until the slew limiter has reached its target (constant input).
double settle(const core::ControlLoadingModel& m, core::ControlLoadingState& s,
              const core::ControlLoadingInput& in, int ticks = 200) {
  double t = 0;
  for (int i = 0; i < ticks; ++i) t = core::step(m, s, in, kDt);
  return t;
}

TEST(ControlLoadingTable, InterpolatesLinearlyAndHoldsTheEnds) {
  const double x[] = {0.0, 10.0, 30.0};
  const double y[] = {1.0, 2.0, 4.0};
  EXPECT_DOUBLE_EQ(core::interpolate(x, y, 3, 0.0), 1.0);
  EXPECT_DOUBLE_EQ(core::interpolate(x, y, 3, 10.0), 2.0);
  EXPECT_DOUBLE_EQ(core::interpolate(x, y, 3, 30.0), 4.0);
  EXPECT_DOUBLE_EQ(core::interpolate(x, y, 3, 5.0), 1.5);
  EXPECT_DOUBLE_EQ(core::interpolate(x, y, 3, 25.0), 3.5);
  EXPECT_DOUBLE_EQ(core::interpolate(x, y, 3, -3.0), 1.0);   // held below
  EXPECT_DOUBLE_EQ(core::interpolate(x, y, 3, 120.0), 4.0);  // held above
  EXPECT_DOUBLE_EQ(core::interpolate(x, y, 3, kNan), 1.0);
  EXPECT_DOUBLE_EQ(core::interpolate(x, y, 1, 50.0), 1.0);  // one breakpoint: a constant
  // Continuous across every breakpoint.
  for (double v : {10.0, 30.0}) {
    EXPECT_NEAR(core::interpolate(x, y, 3, v - 1e-9), core::interpolate(x, y, 3, v + 1e-9), 1e-8);
  }
}

TEST(ControlLoadingTable, TheShippedDefaultsAreTheRigFilesAndValid) {
  const config::RigConfig rig = config::load_rig(kSrc / "config/rig.toml");
  const config::ControlLoadingSpec def;
  EXPECT_EQ(rig.control_loading.speed_mps, def.speed_mps);
  EXPECT_EQ(rig.control_loading.centring_nm_per_rad, def.centring_nm_per_rad);
  EXPECT_DOUBLE_EQ(rig.control_loading.max_torque_nm, def.max_torque_nm);
  EXPECT_DOUBLE_EQ(rig.control_loading.slew_nm_per_s, def.slew_nm_per_s);
  EXPECT_FALSE(config::check_control_loading(def).has_value());
  const core::ControlLoadingModel m = core::default_control_loading_model();
  EXPECT_EQ(m.n, def.speed_mps.size());
}

TEST(ControlLoading, CentringGrowsWithSpeedPerTheTable) {
  const auto m = core::make_control_loading_model(only("centring"));
  core::ControlLoadingInput in;
  in.steering_wheel_angle_rad = 0.5;  // left
  double last = 0;
  std::printf("centring at 0.5 rad:");
  for (double v : {0.0, 5.0, 10.0, 20.0, 30.0, 45.0}) {
    core::ControlLoadingState s;
    in.speed_mps = v;
    const double t = settle(m, s, in);
    const double k = core::interpolate(m.speed_mps.data(), m.centring_nm_per_rad.data(), m.n, v);
    EXPECT_NEAR(t, -k * 0.5, 1e-12) << v;
    EXPECT_LT(t, 0.0) << "a wheel turned left is pulled back right";
    if (v > 0.0 && v <= 30.0) {
      EXPECT_LT(t, last) << "stronger at " << v << " m/s";
    }
    if (v > 30.0) {
      EXPECT_DOUBLE_EQ(t, last) << "held beyond the last breakpoint";
    }
    last = t;
    std::printf(" %.0f m/s %.3f N·m;", v, t);
  }
  std::printf("\n");
  // Odd in the angle: the same pull the other way.
  core::ControlLoadingState s;
  in.steering_wheel_angle_rad = -0.5;
  in.speed_mps = 10.0;
  EXPECT_NEAR(settle(m, s, in), 1.0, 1e-12);
}

TEST(ControlLoading, FrictionAndDampingOpposeTheMotion) {
  const auto mf = core::make_control_loading_model(only("friction"));
  const auto md = core::make_control_loading_model(only("damping"));
  for (double rate : {-2.0, -0.3, -0.02, 0.02, 0.3, 2.0}) {
    for (double v : {0.0, 10.0, 25.0}) {
      core::ControlLoadingInput in;
      in.steering_wheel_rate_radps = rate;
      in.speed_mps = v;
      core::ControlLoadingState sf, sd;
      const double tf = settle(mf, sf, in);
      const double td = settle(md, sd, in);
      EXPECT_LT(tf * rate, 0.0) << "friction at " << rate << " rad/s, " << v << " m/s";
      EXPECT_LT(td * rate, 0.0) << "damping at " << rate << " rad/s, " << v << " m/s";
      const double F = core::interpolate(mf.speed_mps.data(), mf.friction_nm.data(), mf.n, v);
      const double b =
          core::interpolate(md.speed_mps.data(), md.damping_nms_per_rad.data(), md.n, v);
      EXPECT_NEAR(tf, -F * std::tanh(rate / mf.friction_smoothing_radps), 1e-12);
      EXPECT_NEAR(td, -b * rate, 1e-12);
      EXPECT_LE(std::abs(tf), F) << "Coulomb: never more than the table's amplitude";
    }
  }
  // At rest, friction is zero (smoothed: no chatter around zero rate).
  core::ControlLoadingState s;
  EXPECT_EQ(settle(mf, s, core::ControlLoadingInput{}), 0.0);
}

TEST(ControlLoading, TheTyreTorqueIsAddedWithItsGain) {
  auto spec = only("none");
  spec.tyre_torque_gain = 0.5;
  const auto m = core::make_control_loading_model(spec);
  core::ControlLoadingState s;
  core::ControlLoadingInput in;
  in.rack_torque_nm = -3.0;
  EXPECT_NEAR(settle(m, s, in), -1.5, 1e-12);
  EXPECT_DOUBLE_EQ(s.last.rack_nm, -1.5);
}

// Adversarial: random rack torque steps far beyond the limit, random angles, rates, speeds and
// time steps (late ticks included). The command never leaves ±max and never moves faster than
// the slew limit allows over the (capped) step.
TEST(ControlLoading, TorqueAndSlewLimitsHoldForRandomRackTorqueSteps) {
  const auto m = core::default_control_loading_model();
  core::ControlLoadingState s;
  std::mt19937_64 rng(7401);
  std::uniform_real_distribution<double> torque(-100.0, 100.0), angle(-8.0, 8.0), rate(-20.0, 20.0),
      speed(0.0, 60.0), u(0.0, 1.0);
  core::ControlLoadingInput in;
  double peak = 0, peak_slew = 0, prev = 0;
  int limited = 0;
  for (int i = 0; i < 200000; ++i) {
    if (u(rng) < 0.05) in.rack_torque_nm = torque(rng);  // a step every ~20 ticks
    if (u(rng) < 0.01) in.steering_wheel_angle_rad = angle(rng);
    if (u(rng) < 0.01) in.steering_wheel_rate_radps = rate(rng);
    if (u(rng) < 0.01) in.speed_mps = speed(rng);
    const double dt = u(rng) < 0.001 ? 0.5 : (u(rng) < 0.01 ? 10e-3 : kDt);  // overruns
    const double t = core::step(m, s, in, dt);
    ASSERT_LE(std::abs(t), m.max_torque_nm) << "tick " << i;
    const double allowed = m.slew_nm_per_s * std::min(dt, 0.1);
    ASSERT_LE(std::abs(t - prev), allowed * (1 + 1e-12)) << "tick " << i;
    peak = std::max(peak, std::abs(t));
    peak_slew = std::max(peak_slew, std::abs(t - prev) / dt);
    if (s.last.torque_limited) ++limited;
    prev = t;
  }
  EXPECT_GT(limited, 0) << "the steps must reach the limit, or the test shows nothing";
  EXPECT_GT(s.slew_limited, 0u);
  EXPECT_NEAR(peak, m.max_torque_nm, 1e-9) << "the limit is reached";
  std::printf(
      "random steps ±100 N·m: peak |τ| %.3f N·m (limit %.1f), peak slew %.1f N·m/s "
      "(limit %.0f; a 0.5 s late tick is capped at 0.1 s worth), clamped %d ticks, "
      "slewed %llu ticks\n",
      peak, m.max_torque_nm, peak_slew, m.slew_nm_per_s, limited,
      static_cast<unsigned long long>(s.slew_limited));
}

TEST(ControlLoading, AStepInTheTyreTorqueIsRampedNeverStepped) {
  const auto m = core::default_control_loading_model();
  core::ControlLoadingState s;
  core::ControlLoadingInput in;
  in.rack_torque_nm = 6.0;
  const double first = core::step(m, s, in, kDt);
  EXPECT_NEAR(first, m.slew_nm_per_s * kDt, 1e-12);  // 0.3 N·m, not 6
  int ticks = 1;
  while (core::step(m, s, in, kDt) < 6.0 - 1e-9 && ticks < 1000) ++ticks;
  EXPECT_EQ(ticks + 1, static_cast<int>(std::ceil(6.0 / (m.slew_nm_per_s * kDt))));
}

TEST(ControlLoading, NonFiniteInputRampsToZeroAndIsCounted) {
  const auto m = core::default_control_loading_model();
  core::ControlLoadingState s;
  core::ControlLoadingInput in;
  in.rack_torque_nm = 8.0;
  settle(m, s, in);
  ASSERT_NEAR(s.torque_nm, 8.0, 1e-9);
  for (int field = 0; field < 5; ++field) {
    core::ControlLoadingInput bad = in;
    double dt = kDt;
    switch (field) {
      case 0:
        bad.rack_torque_nm = kNan;
        break;
      case 1:
        bad.steering_wheel_angle_rad = std::numeric_limits<double>::infinity();
        break;
      case 2:
        bad.steering_wheel_rate_radps = kNan;
        break;
      case 3:
        bad.speed_mps = kNan;
        break;
      case 4:
        dt = kNan;
        break;
    }
    const std::uint64_t before = s.nonfinite_inputs;
    const double t0 = s.torque_nm;
    const double t1 = core::step(m, s, bad, dt);
    EXPECT_EQ(s.nonfinite_inputs, before + 1) << field;
    EXPECT_TRUE(s.last.fault);
    EXPECT_NEAR(t0 - t1, m.fault_ramp_nm_per_s * kDt, 1e-12) << "the gentle ramp, " << field;
  }
  // Persisting: down to zero at the fault ramp, and held there.
  core::ControlLoadingInput bad = in;
  bad.rack_torque_nm = kNan;
  int ticks = 0;
  while (core::step(m, s, bad, kDt) > 0.0 && ticks < 100000) ++ticks;
  EXPECT_NEAR(ticks, (8.0 - 5 * m.fault_ramp_nm_per_s * kDt) / (m.fault_ramp_nm_per_s * kDt), 2);
  EXPECT_EQ(core::step(m, s, bad, kDt), 0.0);
  // Back: from zero, slewed.
  EXPECT_NEAR(core::step(m, s, in, kDt), m.slew_nm_per_s * kDt, 1e-12);
  EXPECT_FALSE(s.last.fault);
}

TEST(ControlLoading, AStepDoesNotAllocate) {
  const auto m = core::default_control_loading_model();
  core::ControlLoadingState s;
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> d(-5.0, 5.0);
  core::ControlLoadingInput in;
  test::alloc_counting(true);
  const std::uint64_t before = test::alloc_count();
  // The counter sees an allocation, so the zero below means something.
  auto probe_alloc = std::make_unique<double>(1.0);
  const std::uint64_t probe = test::alloc_count() - before;
  double sum = 0;
  for (int i = 0; i < 100000; ++i) {
    in.rack_torque_nm = d(rng);
    in.steering_wheel_angle_rad = d(rng);
    in.steering_wheel_rate_radps = d(rng);
    in.speed_mps = std::abs(d(rng)) * 8;
    if (i % 1000 == 0) in.rack_torque_nm = kNan;
    sum += core::step(m, s, in, kDt);
  }
  const std::uint64_t allocs = test::alloc_count() - before - probe;
  test::alloc_counting(false);
  EXPECT_GE(probe, 1u);
  EXPECT_EQ(*probe_alloc, 1.0);
  EXPECT_EQ(allocs, 0u);
  EXPECT_TRUE(std::isfinite(sum));
}

// ---- The rig file's [control_loading] ----------------------------------------------------------

class RigFile {
 public:
  RigFile() {
    char tmpl[] = "/tmp/drivesim-feel-XXXXXX";
    dir_ = mkdtemp(tmpl);
  }
  ~RigFile() { fs::remove_all(dir_); }
  // A rig file on the shipped thread table and vehicle with `table` appended.
  fs::path write(const std::string& table) const {
    const fs::path p = dir_ / "rig.toml";
    std::ofstream(p) << "[rig]\nname = \"t\"\nthreads = \""
                     << (kSrc / "config/threads.toml").string() << "\"\nvehicle = \""
                     << (kSrc / "config/vehicles/acura_tsx_lumped16.toml").string()
                     << "\"\n[control_loading]\n"
                     << table;
    return p;
  }

 private:
  fs::path dir_;
};

std::string rig_error(const std::string& table) {
  RigFile f;
  try {
    config::load_rig(f.write(table));
  } catch (const config::ConfigError& e) {
    return e.what();
  }
  return "";
}

const std::string kTables =
    "friction_nm = [0.5, 0.4, 0.3]\ndamping_nms_per_rad = [0.1, 0.1, 0.1]\n"
    "centring_nm_per_rad = [1, 2, 3]\n";

TEST(ControlLoadingConfig, AGoodTableLoads) {
  RigFile f;
  const config::RigConfig rig = config::load_rig(
      f.write("speed_mps = [0, 10, 30]\n" + kTables + "max_torque_nm = 6\nslew_nm_per_s = 150\n"));
  EXPECT_EQ(rig.control_loading.speed_mps, (std::vector<double>{0, 10, 30}));
  EXPECT_DOUBLE_EQ(rig.control_loading.max_torque_nm, 6.0);
  const auto m = core::make_control_loading_model(rig.control_loading);
  EXPECT_EQ(m.n, 3u);
  EXPECT_DOUBLE_EQ(m.centring_nm_per_rad[2], 3.0);
  EXPECT_EQ(rig_error("max_torque_nm = 5\n"), "") << "the defaults' tables with a new limit";
}

TEST(ControlLoadingConfig, ErrorsNameTheFieldAndTheRule) {
  struct Case {
    std::string table, key, rule;
  };
  const Case cases[] = {
      {"speed_mps = [0, 10, 10]\n" + kTables, "'control_loading.speed_mps[2]'",
       "strictly increasing"},
      {"speed_mps = [0, 20, 10]\n" + kTables, "'control_loading.speed_mps[2]'",
       "strictly increasing"},
      {"speed_mps = [0, 10]\n" + kTables, "'control_loading.friction_nm'",
       "one value per breakpoint"},
      {"speed_mps = [0, 10, 30]\nfriction_nm = [0.5, 0.4, 0.3]\n"
       "damping_nms_per_rad = [0.1, 0.1, 0.1]\ncentring_nm_per_rad = [1, 2]\n",
       "'control_loading.centring_nm_per_rad'", "one value per breakpoint"},
      {"speed_mps = [0, 10, 30]\nfriction_nm = [0.5, -0.4, 0.3]\n"
       "damping_nms_per_rad = [0.1, 0.1, 0.1]\ncentring_nm_per_rad = [1, 2, 3]\n",
       "'control_loading.friction_nm[1]'", "[0, 20]"},
      {"speed_mps = [-1, 10, 30]\n" + kTables, "'control_loading.speed_mps[0]'", "[0, 150]"},
      {"speed_mps = [0, 10, 30]\nfriction_nm = [0.5, 0.4, 0.3]\n", "damping_nms_per_rad",
       "missing required key"},
      {"centring_nm_per_rad = [1, 2, 3, 4, 5, 6]\n", "'control_loading.centring_nm_per_rad'",
       "needs speed_mps"},
      {"max_torque_nm = 0\n", "'control_loading.max_torque_nm'", "> 0"},
      {"max_torque_nm = 60\n", "'control_loading.max_torque_nm'", "[0, 50]"},
      {"slew_nm_per_s = 0\n", "'control_loading.slew_nm_per_s'", "> 0"},
      {"friction_smoothing_radps = 0\n", "'control_loading.friction_smoothing_radps'", "> 0"},
      {"slew_nm_per_s = 10\nfault_ramp_nm_per_s = 20\n", "'control_loading.fault_ramp_nm_per_s'",
       "must not exceed slew_nm_per_s"},
      {"tyre_torque_gain = -1\n", "'control_loading.tyre_torque_gain'", "[0, 10]"},
      {"max_torque = 5\n", "control_loading.max_torque", "unknown"},
  };
  for (const Case& c : cases) {
    const std::string m = rig_error(c.table);
    EXPECT_NE(m.find("rig.toml:"), std::string::npos) << m;
    EXPECT_NE(m.find(c.key), std::string::npos) << c.table << " → " << m;
    EXPECT_NE(m.find(c.rule), std::string::npos) << c.table << " → " << m;
  }
  std::printf("e.g. %s\n", rig_error(cases[0].table).c_str());
  std::printf("e.g. %s\n", rig_error(cases[2].table).c_str());
  // The line of the offending key, not just the file.
  const std::string m = rig_error("max_torque_nm = 7\nslew_nm_per_s = 0\n");
  EXPECT_NE(m.find("rig.toml:7:"), std::string::npos) << m;
}

TEST(ControlLoadingConfig, ASpecBuiltInCodeIsCheckedToo) {
  config::ControlLoadingSpec c;
  c.speed_mps = {0, 5, 4, 20, 30, 40};
  try {
    core::make_control_loading_model(c);
    FAIL() << "not refused";
  } catch (const config::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("control_loading.speed_mps[2]"), std::string::npos)
        << e.what();
  }
  c = {};
  c.speed_mps.assign(17, 0.0);
  for (std::size_t i = 0; i < c.speed_mps.size(); ++i) c.speed_mps[i] = static_cast<double>(i);
  EXPECT_THROW(core::make_control_loading_model(c), config::ConfigError);  // > 16 breakpoints
}

}  // namespace
