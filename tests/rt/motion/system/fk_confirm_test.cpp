// The chain confirms the in-process rig's pose for the measured lengths with strut_lengths instead
// of a full forward_kinematics call (which also forms the Jacobian). That is only the same answer
// if strut_lengths forms each length with the same bits as FK's first evaluation: checked strut
// by strut over random poses of the shipped platform, through FK's reported error.

#include <gtest/gtest.h>

#include <cmath>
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

// The in-process rig tells the chain its own FK's residual for the lengths it measured; the chain
// then takes the rig's pose without confirming it. Two chains on the same rig, one told and one
// confirming, give the same output bit for bit through a lively manoeuvre (and the rig's FK did
// converge on most ticks, so the told path was the one taken).
TEST(FkConfirm, TheRigsResidualGivesTheChainTheSameAnswerAsConfirming) {
  const MotionChainModel m =
      load_motion_chain(DRIVESIM_SOURCE_DIR "/config/platform/seed_6dof.toml");
  constexpr double kDt = 1e-3;
  RigPlantState plant;
  MotionChainState told, confirming;
  const ActuatorArray start = rest_on_end_stops(m);
  reset(m, plant, start);
  reset(m, told, WashoutInput{}, start);
  reset(m, confirming, WashoutInput{}, start);
  MotionChainOutput a, b;
  long solved = 0, compared = 0;
  for (int k = 0; k < 12000; ++k) {
    const double t = k * kDt;
    MotionChainInput in;
    in.time_s = t;
    // Rest until the start-up park, then a weave of lateral and longitudinal cues with yaw.
    in.cue.specific_force_mps2 =
        Eigen::Vector3d(t > 4 ? 2.0 * std::sin(1.3 * t) : 0.0,
                        t > 4 ? 3.0 * std::sin(2.1 * t) : 0.0, kStandardGravity);
    in.cue.angular_rate_radps = Eigen::Vector3d(0, 0, t > 4 ? 0.3 * std::cos(0.9 * t) : 0.0);
    in.core_heartbeat = static_cast<std::uint64_t>(k + 1);
    in.resume_request = a.supervisor.state == MotionState::kParked;
    for (int i = 0; i < kActuatorCount; ++i) {
      in.measured_length_m[i] = plant.out[i].length_m;
      in.measured_force_n[i] = plant.out[i].force_n;
    }
    in.measured_pose_hint = &plant.pose;
    MotionChainInput in_told = in;
    if (plant.pose_solved) {
      in_told.measured_pose_error_m = &plant.pose_error_m;
      ++solved;
    }
    step(m, told, in_told, kDt, a);
    step(m, confirming, in, kDt, b);
    ASSERT_EQ(std::memcmp(a.valve_command.data(), b.valve_command.data(), sizeof a.valve_command),
              0)
        << "tick " << k;
    ASSERT_EQ(std::memcmp(a.measured_pose.data(), b.measured_pose.data(), sizeof(Pose)), 0)
        << "tick " << k;
    ASSERT_EQ(a.fk_status, b.fk_status) << "tick " << k;
    ASSERT_EQ(a.supervisor.state, b.supervisor.state) << "tick " << k;
    ++compared;
    step(m, plant, a.valve_command, kDt);
  }
  EXPECT_EQ(compared, 12000);
  EXPECT_GT(solved, 11000);
  EXPECT_EQ(a.supervisor.state, MotionState::kRun);  // it did follow the weave
}
