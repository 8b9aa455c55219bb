#include "drivesim/visual/histogram.hpp"

#include <gtest/gtest.h>

namespace drivesim::visual {
namespace {

TEST(TimingHistogram, CountsBinsPercentilesAndOverflows) {
  TimingHistogram h;
  for (int i = 0; i < 99; ++i) h.add(10.2);
  h.add(250.0);  // beyond 200 ms
  EXPECT_EQ(h.count(), 100u);
  EXPECT_EQ(h.overflows(), 1u);
  EXPECT_DOUBLE_EQ(h.min_ms(), 10.2);
  EXPECT_DOUBLE_EQ(h.max_ms(), 250.0);
  EXPECT_DOUBLE_EQ(h.percentile_ms(50), 10.5);  // upper edge of the 0.5 ms bin
  EXPECT_NEAR(h.mean_ms(), (99 * 10.2 + 250) / 100, 1e-9);
  const std::string r = h.report("render time", true);
  EXPECT_NE(r.find("# render time [ms]: n 100"), std::string::npos) << r;
  EXPECT_NE(r.find("   10.0 99"), std::string::npos) << r;
}

}  // namespace
}  // namespace drivesim::visual
