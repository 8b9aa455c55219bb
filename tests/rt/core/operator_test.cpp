// The operator's commands (the console's mailbox, shm/operator.hpp) as the core's pipeline acts
// on them: e-stop parks the platform and brakes the car, resume hands the platform back, safe
// home parks it without a fault and keeps it parked, clear only clears the latch.

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <vector>

#include "drivesim/config/rig.hpp"
#include "drivesim/core/batch.hpp"
#include "drivesim/core/pipeline.hpp"
#include "drivesim/driver/scenario.hpp"
#include "drivesim/shm/operator.hpp"

namespace drivesim {
namespace {

const std::filesystem::path kSrc = DRIVESIM_SOURCE_DIR;
using K = shm::OperatorCommandKind;
using MS = motion::MotionState;

struct Command {
  double time_s;
  K kind;
};

struct OpRun {
  std::vector<shm::TelemetrySample> s;
  core::CoreModel model;
};

OpRun run(const std::vector<Command>& commands, double duration_s) {
  const config::RigConfig rig = config::load_rig(kSrc / "config/rig.toml");
  const driver::Scenario sc = driver::load_scenario(kSrc / "config/scenarios/j-turn.toml");
  core::ModelChoices ch;
  ch.vehicle_file = kSrc / "config/vehicles/acura_tsx_lumped16.toml";
  OpRun r;
  r.model = core::build_core_model(rig, &sc, ch);
  r.model.motion_start_parked = true;
  auto seg = std::make_unique<shm::CoreSegment>();
  core::init_core_segment(*seg, r.model.period_ns);
  core::CorePipeline pipe(r.model, *seg);
  std::atomic<bool> stop{false};
  std::size_t next = 0;
  core::run_batch(pipe, *seg, sc, duration_s, stop,
                  [&](const shm::TelemetrySample& t, std::uint64_t) {
                    r.s.push_back(t);
                    const double now = static_cast<double>(t.state.sim_time_ns) * 1e-9;
                    while (next < commands.size() && now >= commands[next].time_s)
                      pipe.operator_command(commands[next++].kind);
                  });
  return r;
}

double t_of(const shm::TelemetrySample& s) { return static_cast<double>(s.state.sim_time_ns) * 1e-9; }
MS state_of(const shm::TelemetrySample& s) { return static_cast<MS>(s.motion.supervisor_state); }

// The first time at or after t0 that the supervisor is in `st`, or −1.
double first_in(const OpRun& r, double t0, MS st) {
  for (const auto& s : r.s)
    if (t_of(s) >= t0 && state_of(s) == st) return t_of(s);
  return -1;
}

double peak_strut_speed(const OpRun& r) {
  double v = 0;
  for (std::size_t k = 1; k < r.s.size(); ++k)
    for (int i = 0; i < 6; ++i)
      v = std::max(v, std::abs(r.s[k].motion.length_meas_m[i] - r.s[k - 1].motion.length_meas_m[i]) /
                          1e-3);
  return v;
}

const shm::TelemetrySample& at(const OpRun& r, double t) {
  for (const auto& s : r.s)
    if (t_of(s) >= t) return s;
  return r.s.back();
}

TEST(OperatorCommands, EstopThenResumeThenSafeHome) {
  const OpRun r = run({{6.0, K::kEstop}, {13.0, K::kResume}, {20.0, K::kSafeHome}}, 30.0);
  ASSERT_FALSE(r.s.empty());
  EXPECT_EQ(state_of(at(r, 5.9)), MS::kRun);

  // E-stop: the platform homes at once and parks with the e-stop latched; the car brakes.
  const double homing = first_in(r, 6.0, MS::kHoming);
  const double parked = first_in(r, 6.0, MS::kParked);
  EXPECT_GE(homing, 6.0);
  EXPECT_LT(homing, 6.1);
  ASSERT_GT(parked, homing);
  EXPECT_LT(parked, 13.0);
  const auto& held = at(r, 12.9);
  EXPECT_TRUE(held.state.status & shm::kStateEstop);
  EXPECT_EQ(held.motion.latched_fault, static_cast<std::uint8_t>(motion::FaultCause::kEStop));
  EXPECT_EQ(held.state.throttle, 0.0);
  EXPECT_GE(held.state.brake, r.model.safe_brake);

  // Resume: the latch clears and the platform ramps back to the washout.
  const double resuming = first_in(r, 13.0, MS::kResuming);
  const double running = first_in(r, 13.0, MS::kRun);
  EXPECT_GE(resuming, 13.0);
  EXPECT_LT(resuming, 13.1);
  ASSERT_GT(running, resuming);
  EXPECT_LT(running, 20.0);
  EXPECT_FALSE(at(r, 13.1).state.status & shm::kStateEstop);

  // Safe home: parks without a fault and stays parked (no automatic resume).
  const double home = first_in(r, 20.0, MS::kHoming);
  const double parked2 = first_in(r, 20.0, MS::kParked);
  EXPECT_GE(home, 20.0);
  EXPECT_LT(home, 20.1);
  ASSERT_GT(parked2, home);
  const auto& last = r.s.back();
  EXPECT_EQ(state_of(last), MS::kParked);
  EXPECT_EQ(last.motion.latched_fault, static_cast<std::uint8_t>(motion::FaultCause::kNone));
  EXPECT_FALSE(last.state.status & shm::kStateEstop);

  const double speed = peak_strut_speed(r);
  std::printf("operator: e-stop at 6 s → homing %.3f s, parked %.3f s; resume at 13 s → RUN "
              "%.3f s; safe home at 20 s → parked %.3f s, still parked at %.1f s; peak strut "
              "speed %.2f m/s\n",
              homing, parked, running, parked2, t_of(last), speed);
  EXPECT_LT(speed, 1.0);  // no jolt anywhere
}

TEST(OperatorCommands, ResumeGivenWhileHomingWaitsForThePark) {
  const OpRun r = run({{6.0, K::kEstop}, {6.2, K::kResume}}, 20.0);
  const double parked = first_in(r, 6.0, MS::kParked);
  const double resuming = first_in(r, 6.0, MS::kResuming);
  ASSERT_GT(parked, 6.2);  // still homing when RESUME came
  EXPECT_GE(resuming, parked);
  EXPECT_EQ(state_of(r.s.back()), MS::kRun);
}

TEST(OperatorCommands, ClearReleasesTheCarButKeepsThePlatformParked) {
  const OpRun r = run({{6.0, K::kEstop}, {12.0, K::kClear}}, 18.0);
  EXPECT_TRUE(at(r, 11.9).state.status & shm::kStateEstop);
  EXPECT_FALSE(at(r, 12.1).state.status & shm::kStateEstop);
  EXPECT_EQ(state_of(r.s.back()), MS::kParked);  // only RESUME hands the platform back
}

TEST(OperatorCommands, StartUpStillResumesByItselfWithoutCommands) {
  const OpRun r = run({}, 8.0);
  EXPECT_EQ(state_of(r.s.back()), MS::kRun);
}

}  // namespace
}  // namespace drivesim
