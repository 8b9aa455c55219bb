// The motion chain (washout → IK → supervisor → PID) on the simulated rig (six hydraulic
// actuators carrying the payload), with the DAQ's watchdog in between, as the core runs it.
#include "drivesim/motion/motion_chain.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "alloc_counter.hpp"

namespace drivesim::motion {
namespace {

constexpr double kDt = 1e-3;
constexpr double kPi = 3.14159265358979323846;

const MotionChainModel& model() {
  static const MotionChainModel m =
      load_motion_chain(DRIVESIM_SOURCE_DIR "/config/platform/seed_6dof.toml");
  return m;
}

// The core's chain, the DAQ watchdog and the plant, one 1 ms tick at a time.
struct SimRig {
  const MotionChainModel& m = model();
  MotionChainState chain;
  RigPlantState plant;
  DaqFailsafeState daq;
  MotionChainOutput out;
  DaqFailsafeOutput daq_out;
  double t = 0;
  std::uint64_t beat = 0;

  explicit SimRig(bool on_end_stops = true) {
    const ActuatorArray l = on_end_stops ? rest_on_end_stops(m) : m.neutral_lengths_m;
    reset(m, plant, l);
    reset(m, chain, WashoutInput{}, l);
    reset(daq);
  }
  ActuatorArray measured() const {
    ActuatorArray l;
    for (int i = 0; i < kActuatorCount; ++i) l[i] = plant.out[i].length_m;
    return l;
  }
  void tick(const WashoutInput& cue, bool core_alive = true, bool estop = false,
            bool resume = false) {
    t += kDt;
    MotionChainInput in;
    in.time_s = t;
    in.cue = cue;
    in.estop = estop;
    in.resume_request = resume;
    for (int i = 0; i < kActuatorCount; ++i) {
      in.measured_length_m[i] = plant.out[i].length_m;
      in.measured_force_n[i] = plant.out[i].force_n;
    }
    if (core_alive) {
      in.core_heartbeat = ++beat;
      step(m, chain, in, kDt, out);
    }
    daq_out = step(m, daq, t, beat, out.valve_command, in.measured_length_m, in.measured_force_n,
                   kDt);
    step(m, plant, daq_out.valve_command, kDt);
  }
  // Up to `seconds` of rest cue until the supervisor reaches `state`.
  bool run_until(MotionState state, double seconds, bool resume = false) {
    for (int k = 0; k < static_cast<int>(seconds / kDt); ++k) {
      tick(WashoutInput{}, true, false, resume && out.supervisor.state == MotionState::kParked);
      if (out.supervisor.state == state) return true;
    }
    return false;
  }
  double max_park_error() const {
    double e = 0;
    for (int i = 0; i < kActuatorCount; ++i)
      e = std::max(e, std::abs(plant.out[i].length_m - m.neutral_lengths_m[i]));
    return e;
  }
};

WashoutInput cue(double fx, double fy, double fz_dev = 0, double p = 0, double q = 0,
                 double r = 0) {
  WashoutInput c;
  c.specific_force_mps2 = Eigen::Vector3d(fx, fy, kStandardGravity + fz_dev);
  c.angular_rate_radps = Eigen::Vector3d(p, q, r);
  return c;
}

TEST(MotionChain, NeutralLengthsAreTheKinematicNeutralInsideTheStroke) {
  const MotionChainModel& m = model();
  for (int i = 0; i < kActuatorCount; ++i) {
    EXPECT_NEAR(m.neutral_lengths_m[i], 1.781, 0.002) << "strut " << i + 1;
    EXPECT_GT(m.neutral_lengths_m[i], m.actuation.actuator.min_length_m());
    EXPECT_LT(m.neutral_lengths_m[i], m.actuation.actuator.max_length_m());
  }
  EXPECT_DOUBLE_EQ(m.payload_gravity[2], 700.0 * kStandardGravity);
}

TEST(MotionChain, PowerUpOnTheEndStopsHomesToNeutralWithoutOvershoot) {
  SimRig rig;
  double highest_over_neutral = -1.0;
  ASSERT_TRUE(rig.run_until(MotionState::kParked, 10.0)) << to_string(rig.out.supervisor.state);
  // Hold a while, watching for any overshoot past neutral.
  for (int k = 0; k < 1000; ++k) {
    rig.tick(WashoutInput{});
    for (int i = 0; i < kActuatorCount; ++i)
      highest_over_neutral = std::max(
          highest_over_neutral, rig.plant.out[i].length_m - rig.m.neutral_lengths_m[i]);
  }
  std::printf("parked after %.2f s, error %.3f mm, highest over neutral %.3f mm\n", rig.t,
              1e3 * rig.max_park_error(), 1e3 * highest_over_neutral);
  EXPECT_LT(rig.max_park_error(), 1e-3);
  EXPECT_LT(highest_over_neutral, 1e-3);
  EXPECT_TRUE(rig.out.homing);
  EXPECT_FALSE(rig.daq_out.engaged);
}

// The seed paper's Fig. 7: the platform follows the washout's command closely. A lane-change-like
// lateral cue with surge, yaw and heave content.
TEST(MotionChain, RunTracksTheWashoutCommandWithinAMillimetre) {
  SimRig rig;
  ASSERT_TRUE(rig.run_until(MotionState::kRun, 20.0, true));
  std::vector<double> cmd, meas;  // strut 1 and all-strut errors
  double sq = 0;
  long n = 0;
  double peak_sp = 0;
  for (int k = 0; k < 20000; ++k) {
    const double t = k * kDt;
    const WashoutInput c = cue(1.5 * std::sin(2 * kPi * 0.2 * t), 3.0 * std::sin(2 * kPi * 0.5 * t),
                               0.8 * std::sin(2 * kPi * 1.0 * t), 0.0, 0.0,
                               0.3 * std::sin(2 * kPi * 0.5 * t));
    rig.tick(c);
    ASSERT_EQ(rig.out.supervisor.state, MotionState::kRun) << "t " << rig.t;
    if (k < 2000) continue;  // the settling of the washout's filters
    for (int i = 0; i < kActuatorCount; ++i) {
      const double e = rig.out.setpoint_m[i] - rig.plant.out[i].length_m;
      sq += e * e;
      ++n;
      peak_sp = std::max(peak_sp, std::abs(rig.out.setpoint_m[i] - rig.m.neutral_lengths_m[i]));
    }
    cmd.push_back(rig.out.setpoint_m[0]);
    meas.push_back(rig.plant.out[0].length_m);
  }
  const double rms = std::sqrt(sq / static_cast<double>(n));
  // Lag: the shift (whole ticks) that best aligns the measured length with the command.
  int best = 0;
  double best_err = 1e300;
  for (int lag = 0; lag <= 30; ++lag) {
    double e = 0;
    for (std::size_t k = static_cast<std::size_t>(lag); k < cmd.size(); ++k) {
      const double d = meas[k] - cmd[k - static_cast<std::size_t>(lag)];
      e += d * d;
    }
    if (e < best_err) {
      best_err = e;
      best = lag;
    }
  }
  std::printf("tracking: rms %.3f mm over all struts (strokes up to %.0f mm), lag %d ms\n",
              1e3 * rms, 1e3 * peak_sp, best);
  EXPECT_GT(peak_sp, 0.02);  // the cue really moved the platform
  EXPECT_LT(rms, 1e-3);
  EXPECT_LT(best, 10);
}

// The plant's pose (FK from its predictor) is the FK of its lengths, and the Jacobian it keeps
// for the next load mapping is the one at that pose, bit for bit, on every tick of a lively run.
TEST(RigPlant, PoseAndJacobianFollowTheLengths) {
  SimRig rig;
  ASSERT_TRUE(rig.run_until(MotionState::kRun, 20.0, true));
  double worst_pose = 0;
  for (int k = 0; k < 5000; ++k) {
    const double t = k * kDt;
    rig.tick(cue(2.0 * std::sin(2 * kPi * 0.3 * t), 3.0 * std::sin(2 * kPi * 0.7 * t),
                 1.0 * std::sin(2 * kPi * 1.3 * t), 0.3 * std::sin(2 * kPi * 0.4 * t), 0.0,
                 0.3 * std::sin(2 * kPi * 0.5 * t)));
    ASSERT_TRUE(rig.plant.jacobian_valid);
    ASSERT_EQ(rig.plant.jacobian, strut_jacobian(rig.m.kinematics, rig.plant.pose)) << k;
    StrutLengths l;
    for (int i = 0; i < kActuatorCount; ++i) l[i] = rig.plant.out[i].length_m;
    // FK from the neutral pose, not from the plant's: an independent solution.
    const FkResult fk = forward_kinematics(rig.m.kinematics, l, Pose::Zero(), rig.m.fk);
    ASSERT_TRUE(fk.ok());
    worst_pose = std::max(worst_pose, (fk.pose - rig.plant.pose).cwiseAbs().maxCoeff());
  }
  std::printf("rig plant: pose vs independent FK ≤ %.2g (m or rad)\n", worst_pose);
  EXPECT_LT(worst_pose, 1e-8);
  EXPECT_EQ(rig.plant.load_failures, 0u);
}

// Random steps and sweeps well beyond 1 g and 1 rad/s: the platform stays inside the envelope
// and every strut inside its stroke, on every tick.
TEST(MotionChain, HarshInputNeverLeavesTheEnvelopeOrTheStroke) {
  SimRig rig;
  ASSERT_TRUE(rig.run_until(MotionState::kRun, 20.0, true));
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> f(-25.0, 25.0), w(-2.0, 2.0), hold(0.05, 1.5);
  WashoutInput c = cue(0, 0);
  double next = 0, worst_margin = 1e9, worst_pose_ratio = 0;
  const auto& env = rig.m.washout.envelope;
  const double lo = rig.m.kinematics.limits.stroke_min_m, hi = rig.m.kinematics.limits.stroke_max_m;
  int faults = 0;
  double fastest_mps = 0;
  ActuatorArray prev = rig.measured();
  for (int k = 0; k < 30000; ++k) {
    const double t = k * kDt;
    if (t >= next) {
      c = cue(f(rng), f(rng), f(rng), w(rng), w(rng), w(rng));
      next = t + hold(rng);
    }
    rig.tick(c, true, false, rig.out.supervisor.state == MotionState::kParked);
    if (rig.out.supervisor.state == MotionState::kFault) ++faults;
    for (std::size_t a = 0; a < 6; ++a)
      worst_pose_ratio =
          std::max(worst_pose_ratio, std::abs(rig.out.washout.pose[a]) / env.axis[a].position);
    for (int i = 0; i < kActuatorCount; ++i) {
      const double l = rig.plant.out[i].length_m;
      worst_margin = std::min({worst_margin, l - lo, hi - l});
      fastest_mps = std::max(fastest_mps, std::abs(l - prev[i]) / kDt);
    }
    prev = rig.measured();
  }
  std::printf("harsh input: pose at most %.3f of its limit, stroke margin ≥ %.1f mm, strut speed "
              "≤ %.3f m/s, %d faults\n",
              worst_pose_ratio, 1e3 * worst_margin, fastest_mps, faults);
  // Strut speed in actuator space: bounded through the Jacobian by the envelope's velocity
  // limits, below the supervisor's breach speed and the valve's no-load speed.
  EXPECT_LT(fastest_mps, rig.m.actuation.supervisor.max_speed_mps);
  EXPECT_LE(worst_pose_ratio, 1.0 + 1e-9);
  // The strut limiter keeps clear of the supervisor's margin, so it never has to fault.
  EXPECT_GT(worst_margin, rig.m.actuation.supervisor.limit_margin_m);
  EXPECT_EQ(faults, 0);
  EXPECT_GT(rig.chain.strut_limited_ticks, 0u);  // the input really drove the struts to it
}

TEST(MotionChain, EstopInMidMotionParksWithoutASetpointJump) {
  SimRig rig;
  ASSERT_TRUE(rig.run_until(MotionState::kRun, 20.0, true));
  for (int k = 0; k < 3000; ++k) rig.tick(cue(0, 4.0 * std::sin(2 * kPi * 0.5 * k * kDt)));
  ActuatorArray prev = rig.out.setpoint_m;
  double worst_rate = 0;
  bool parked = false;
  for (int k = 0; k < 10000 && !parked; ++k) {
    rig.tick(cue(0, 4.0), true, k < 200);
    for (int i = 0; i < kActuatorCount; ++i)
      worst_rate = std::max(worst_rate, std::abs(rig.out.setpoint_m[i] - prev[i]) / kDt);
    prev = rig.out.setpoint_m;
    parked = rig.out.supervisor.state == MotionState::kParked;
  }
  std::printf("e-stop: parked %.2f s later, setpoint rate ≤ %.3f m/s, error %.3f mm\n",
              rig.t - rig.out.supervisor.latched_time_s, worst_rate, 1e3 * rig.max_park_error());
  EXPECT_TRUE(parked);
  EXPECT_EQ(rig.out.supervisor.latched_cause, FaultCause::kEStop);
  EXPECT_LT(worst_rate, 1.0);
  EXPECT_LT(rig.max_park_error(), 1e-3);
}

TEST(MotionChain, NonFiniteCueLatchesAFaultAndParks) {
  SimRig rig;
  ASSERT_TRUE(rig.run_until(MotionState::kRun, 20.0, true));
  for (int k = 0; k < 500; ++k) rig.tick(cue(2.0, 1.0));
  rig.tick(cue(std::nan(""), 0));
  EXPECT_EQ(rig.out.supervisor.latched_cause, FaultCause::kNonFinite);
  ASSERT_TRUE(rig.run_until(MotionState::kParked, 10.0));
  EXPECT_LT(rig.max_park_error(), 1e-3);
}

// The core stops (its heartbeat freezes, its commands stop changing): the DAQ takes over
// bumplessly and parks the platform on its own.
TEST(MotionChain, CoreStallTheDaqTakesOverAndParks) {
  SimRig rig;
  ASSERT_TRUE(rig.run_until(MotionState::kRun, 20.0, true));
  for (int k = 0; k < 2000; ++k) rig.tick(cue(0, 4.0 * std::sin(2 * kPi * 0.5 * k * kDt)));
  ActuatorArray prev_cmd = rig.daq_out.valve_command;
  double worst_jump = 0, engaged_at = -1;
  for (int k = 0; k < 10000; ++k) {
    rig.tick(WashoutInput{}, false);
    for (int i = 0; i < kActuatorCount; ++i)
      worst_jump = std::max(worst_jump, std::abs(rig.daq_out.valve_command[i] - prev_cmd[i]));
    prev_cmd = rig.daq_out.valve_command;
    if (rig.daq_out.engaged && engaged_at < 0) engaged_at = rig.t;
    if (rig.daq_out.parked) break;
  }
  // Settle on the parked setpoint a little.
  for (int k = 0; k < 500; ++k) rig.tick(WashoutInput{}, false);
  std::printf("core stall: DAQ engaged, parked, valve step ≤ %.3f, error %.3f mm\n", worst_jump,
              1e3 * rig.max_park_error());
  EXPECT_GT(engaged_at, 0.0);
  EXPECT_TRUE(rig.daq_out.parked);
  EXPECT_LT(rig.max_park_error(), 1e-3);
  EXPECT_LT(worst_jump, 0.05);  // no bang of the valves at the take-over (bumpless)
}

// A measurement link that delivers late (the servo-DAQ bus): samples that arrive every fifth
// tick, each over its own interval, give the struts' true speed, not five ticks of motion over
// one tick (a false speed-limit breach), and the stale ticks between keep the last rate.
TEST(MotionChain, MeasuredRatesSpanTheSamplesOwnInterval) {
  const MotionChainModel& m = model();
  MotionChainState chain;
  reset(m, chain, WashoutInput{}, m.neutral_lengths_m);
  MotionChainOutput out;
  const double v = 0.6;  // [m/s], below the supervisor's 0.8 m/s limit
  ActuatorArray delivered = m.neutral_lengths_m;
  double t_delivered = 0, peak = 0;
  for (int k = 1; k <= 60; ++k) {
    const double t = k * kDt;
    MotionChainInput in;
    in.time_s = t;
    in.core_heartbeat = static_cast<std::uint64_t>(k);
    in.measurement_fresh = k % 5 == 0;
    if (in.measurement_fresh) {
      for (int i = 0; i < kActuatorCount; ++i) delivered[i] = m.neutral_lengths_m[i] + v * t;
      in.measurement_dt_s = t - t_delivered;
      t_delivered = t;
    }
    in.measured_length_m = delivered;
    step(m, chain, in, kDt, out);
    if (k >= 10) {
      peak = std::max(peak, chain.measured_rate_mps[0]);
      EXPECT_NEAR(chain.measured_rate_mps[0], v, 1e-9) << "tick " << k;
    }
  }
  std::printf("samples every 5 ticks at %.2f m/s: measured rate peak %.3f m/s\n", v, peak);
  EXPECT_NE(out.supervisor.latched_cause, FaultCause::kLimitBreach);
}

TEST(MotionChain, NoHeapAllocationInTheSteps) {
  SimRig rig;
  ASSERT_TRUE(rig.run_until(MotionState::kRun, 20.0, true));
  drivesim::test::alloc_counting(true);
  const std::uint64_t before = drivesim::test::alloc_count();
  for (int k = 0; k < 2000; ++k) rig.tick(cue(1.0, 2.0), k < 1500, k == 1000);
  const std::uint64_t after = drivesim::test::alloc_count();
  drivesim::test::alloc_counting(false);
  EXPECT_EQ(after - before, 0u);
}

}  // namespace
}  // namespace drivesim::motion
