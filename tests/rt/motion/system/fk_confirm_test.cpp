// The chain confirms the in-process rig's pose for the measured lengths with strut_lengths instead
// of a full forward_kinematics call (which also forms the Jacobian). That is only the same answer
// if strut_lengths forms each length with the same bits as FK's first evaluation: checked strut
// by strut over random poses of the shipped platform, through FK's reported error.

#include <gtest/gtest.h>

#include <cstring>
#include <random>

#include "drivesim/motion/motion_chain.hpp"

using namespace drivesim::motion;

TEST(FkConfirm, StrutLengthsAreFksFirstEvaluationBitForBit) {
  const MotionChainModel m =
      load_motion_chain(DRIVESIM_SOURCE_DIR "/config/platform/seed_6dof.toml");
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  FkOptions accept_first;  // accepts the initial pose whatever its error (below 1 m)
  accept_first.tolerance_m = 0.5;
  long checked = 0;
  for (int n = 0; n < 20000; ++n) {
    Pose q;
    q << 0.2 * u(rng), 0.2 * u(rng), 0.2 * u(rng), 0.3 * u(rng), 0.3 * u(rng), 0.3 * u(rng);
    const StrutLengths l = strut_lengths(m.kinematics, q);
    for (int i = 0; i < kActuatorCount; ++i) {
      // Strut i's target off by 0.1–0.2 m, the others exact: FK's max error is strut i's.
      StrutLengths target = l;
      target[i] += 0.1 + 0.1 * std::abs(u(rng));
      const FkResult fk = forward_kinematics(m.kinematics, target, q, accept_first);
      ASSERT_TRUE(fk.ok());
      ASSERT_EQ(fk.iterations, 0);
      const double mine = std::abs(l[i] - target[i]);
      ASSERT_EQ(std::memcmp(&mine, &fk.max_error_m, sizeof mine), 0)
          << "pose " << n << " strut " << i;
      ++checked;
    }
  }
  EXPECT_EQ(checked, 20000L * kActuatorCount);
}
