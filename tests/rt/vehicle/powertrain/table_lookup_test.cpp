// The hinted table look-ups the driveline step uses (Curve with a segment hint, Map with a
// located row, EngineTorqueAt, torque_converter with a speed-ratio hint) give the same results
// as the plain look-ups, bit for bit (and converter_pump_torque / converter_turbine_torque the
// converter's two torques), whatever the hint and over the whole input range.
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>

#include "drivesim/vehicle/driveline.hpp"
#include "drivesim/vehicle/engine.hpp"
#include "drivesim/vehicle/powertrain_config.hpp"

using namespace drivesim::vehicle;

namespace {

const PowertrainConfig& sedan() {
  static const PowertrainConfig c =
      load_powertrain(std::string(DRIVESIM_SOURCE_DIR) + "/config/powertrain/sedan_2_4l_5at.toml",
                      ChassisGeometry{2.670, 1.55});
  return c;
}

// Same bits (NaN compares equal to NaN).
bool same(double a, double b) {
  return (std::isnan(a) && std::isnan(b)) ||
         std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b);
}

// Arguments across and beyond a curve's range, on breakpoints and a hair either side of them,
// plus NaN and ±∞.
template <class F>
void sweep(const Curve& c, double margin, F&& f) {
  const double lo = c.x[0] - margin, hi = c.x[c.n - 1] + margin;
  for (int k = 0; k <= 4000; ++k) f(lo + (hi - lo) * k / 4000.0);
  for (std::size_t i = 0; i < c.n; ++i) {
    f(c.x[i]);
    f(std::nextafter(c.x[i], -1e300));
    f(std::nextafter(c.x[i], 1e300));
  }
  f(std::numeric_limits<double>::quiet_NaN());
  f(std::numeric_limits<double>::infinity());
  f(-std::numeric_limits<double>::infinity());
}

}  // namespace

TEST(TableLookup, HintedCurveIsTheCurveBitForBitWithAnyHint) {
  const EngineParams& e = sedan().driveline.engine;
  const TorqueConverterParams& tc = sedan().driveline.converter;
  int checked = 0;
  for (const Curve* c :
       {&e.full_load_nm, &e.closed_throttle_nm, &tc.inverse_capacity, &tc.torque_ratio}) {
    ASSERT_GE(c->n, 2u);
    // A run (the hint carried, as in the step) and a fresh, wrong or out-of-range hint.
    std::size_t run = 0;
    sweep(*c, 0.2 * (c->x[c->n - 1] - c->x[0]), [&](double v) {
      EXPECT_TRUE(same((*c)(v, run), (*c)(v))) << v;
      for (std::size_t h : {std::size_t{0}, c->n / 2, c->n - 2, c->n - 1, c->n + 5}) {
        std::size_t hint = h;
        EXPECT_TRUE(same((*c)(v, hint), (*c)(v))) << v << " hint " << h;
      }
      ++checked;
    });
  }
  EXPECT_GT(checked, 16000);
  // Degenerate curves: empty (0) and one point (a constant).
  Curve empty, one;
  one.n = 1;
  one.y[0] = 3.5;
  std::size_t h = 7;
  EXPECT_EQ(empty(1.0, h), 0.0);
  EXPECT_EQ(one(-4.0, h), 3.5);
}

TEST(TableLookup, MapAtALocatedRowIsTheMapBitForBit) {
  const Map& m = sedan().driveline.engine.load_fraction;
  Curve speeds;  // the map's column axis, for the sweep
  speeds.n = m.cols;
  for (std::size_t j = 0; j < m.cols; ++j) speeds.x[j] = m.col[j];
  for (double r : {-0.1, 0.0, 0.01, 0.02, 0.049, 0.3, 0.777, 1.0, 1.2}) {
    std::size_t fresh = 0, wrong = m.rows + 2;
    const Map::RowAt ra = m.locate_row(r, fresh);
    const Map::RowAt rb = m.locate_row(r, wrong);
    EXPECT_EQ(ra.i, rb.i);
    EXPECT_TRUE(same(ra.t, rb.t));
    std::size_t run = 3;
    sweep(speeds, 100.0,
          [&](double c) { EXPECT_TRUE(same(m.at_row(ra, c, run), m(r, c))) << r << ", " << c; });
  }
}

TEST(TableLookup, EngineTorqueAtIsEngineTorqueBitForBit) {
  const EngineParams& e = sedan().driveline.engine;
  EngineTableHints hints;  // carried across throttles too, as across steps
  for (bool fuelled : {true, false}) {
    for (double throttle : {-0.5, 0.0, 0.03, 0.15, 0.5, 0.99, 1.0, 2.0, 0.07}) {
      EngineTorqueAt at(e, throttle, fuelled, hints);
      for (double w = -10.0; w <= 900.0; w += 0.37) {
        // The step's pattern: a speed and its probe 0.01 rad/s above.
        EXPECT_TRUE(same(at(w), engine_torque(e, w, throttle, fuelled))) << w;
        EXPECT_TRUE(same(at(w + 0.01), engine_torque(e, w + 0.01, throttle, fuelled))) << w;
      }
    }
  }
}

TEST(TableLookup, HintedTorqueConverterAndItsTwoTorquesAreTheConverterBitForBit) {
  const TorqueConverterParams& p = sedan().driveline.converter;
  std::size_t hint = 0;
  int checked = 0;
  for (double wp = 0.0; wp <= 700.0; wp += 13.7) {
    for (double wt = -100.0; wt <= 900.0; wt += 3.1) {
      for (double d : {0.0, 0.01}) {
        const TorqueConverterOutput a = torque_converter(p, wp, wt + d, hint);
        const TorqueConverterOutput b = torque_converter(p, wp, wt + d);
        EXPECT_TRUE(same(a.pump_torque_nm, b.pump_torque_nm)) << wp << ", " << wt + d;
        EXPECT_TRUE(same(a.turbine_torque_nm, b.turbine_torque_nm)) << wp << ", " << wt + d;
        EXPECT_TRUE(same(a.speed_ratio, b.speed_ratio));
        EXPECT_TRUE(same(a.torque_ratio, b.torque_ratio));
        std::size_t pump_hint = hint + 3;
        EXPECT_TRUE(same(converter_pump_torque(p, wp, wt + d, pump_hint), b.pump_torque_nm));
        EXPECT_TRUE(same(converter_turbine_torque(p, wp, wt + d, pump_hint), b.turbine_torque_nm));
        ++checked;
      }
    }
  }
  EXPECT_GT(checked, 30000);
}
