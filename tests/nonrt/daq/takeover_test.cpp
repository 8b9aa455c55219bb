// drivesim-daq's safe homing (daq::Takeover) in one process, closed over the simulated rig
// (motion::RigPlant) at 1 kHz: a stand-in core (six PIDs on a moving setpoint) that ticks, stops,
// ticks again far from the park and then near it; a core fault; lost feedback; no allocation.

#include "drivesim/daq/takeover.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>

#include "alloc_counter.hpp"
#include "drivesim/daq/status_segment.hpp"
#include "drivesim/motion/motion_chain.hpp"

using namespace drivesim;

namespace {

const std::string kPlatform = DRIVESIM_SOURCE_DIR "/config/platform/seed_6dof.toml";

const motion::MotionChainModel& model() {
  static const motion::MotionChainModel m = motion::load_motion_chain(kPlatform);
  return m;
}

// The rig, the bridge's take-over, and a stand-in core that tracks `setpoint` with its own PIDs.
struct Loop {
  const motion::MotionChainModel& m = model();
  daq::Takeover tk{m, daq::TakeoverParams{}};
  motion::RigPlantState plant;
  std::array<motion::PidState, 6> core_pid{};
  motion::ActuatorArray valve{};  // what the valves got
  shm::ActuatorCommand cmd{};
  daq::TakeoverOutput out;
  double t = 100.0;  // [s], CLOCK_MONOTONIC-like
  bool core_alive = false, core_fault = false, feedback = true;
  bool resume = false, safe_home = false;
  std::uint64_t seq = 0;

  Loop() {
    motion::reset(m, plant, m.neutral_lengths_m);
    for (auto& p : core_pid) motion::pid_enable(p);
  }
  // One 1 ms cycle: the core ticks (if alive) on its setpoint; the bridge decides; the rig moves.
  void cycle(const motion::ActuatorArray& setpoint) {
    if (core_alive) {
      cmd.seq = ++seq;
      cmd.enable = 1;
      cmd.flags = core_fault ? shm::kCommandCoreFault : 0u;
      for (int i = 0; i < 6; ++i) {
        motion::PidInput pi;
        pi.setpoint_m = setpoint[i];
        pi.measured_m = plant.out[i].length_m;
        pi.measured_force_n = plant.out[i].force_n;
        cmd.valve[i] = motion::pid_step(m.actuation.pid, core_pid[i], pi, 1e-3).command;
        cmd.setpoint_m[i] = setpoint[i];
      }
    }
    daq::TakeoverInput in;
    in.time_s = t;
    in.have_command = seq > 0;
    in.command = cmd;
    in.feedback_fresh = feedback;
    in.new_sample = feedback;
    in.sample_dt_s = 1e-3;
    for (int i = 0; i < 6; ++i) {
      in.length_m[i] = plant.out[i].length_m;
      in.force_n[i] = plant.out[i].force_n;
    }
    in.resume = resume;
    in.safe_home = safe_home;
    resume = safe_home = false;
    tk.step(in, out);
    // A pair sent replaces what the valves get; none sent: they keep the last (the rig's own
    // watchdog would close them after 50 ms, not modelled here).
    if (out.send)
      for (int i = 0; i < 6; ++i) valve[i] = out.enable ? out.valve[i] : 0.0;
    motion::step(m, plant, valve, 1e-3);
    t += 1e-3;
  }
  // The core homes again itself (its supervisor HOLD → HOMING): its PIDs, wound up against a
  // platform they did not drive, are enabled afresh from a zero output.
  void core_rehome() {
    for (int i = 0; i < 6; ++i) {
      motion::PidInput pi;
      pi.setpoint_m = m.neutral_lengths_m[i];
      pi.measured_m = plant.out[i].length_m;
      pi.measured_force_n = plant.out[i].force_n;
      motion::pid_disable(core_pid[i]);
      motion::pid_enable(m.actuation.pid, core_pid[i], pi, 0.0);
    }
  }
  motion::ActuatorArray moving(double phase_s) const {
    motion::ActuatorArray r{};
    for (int i = 0; i < 6; ++i)
      r[i] = m.neutral_lengths_m[i] + 0.06 * std::sin(2 * M_PI * 0.5 * phase_s + i);
    return r;
  }
  double neutral_error() const {
    double e = 0;
    for (int i = 0; i < 6; ++i)
      e = std::max(e, std::abs(plant.out[i].length_m - m.neutral_lengths_m[i]));
    return e;
  }
  double speed() const {
    double v = 0;
    for (int i = 0; i < 6; ++i) v = std::max(v, std::abs(plant.out[i].velocity_mps));
    return v;
  }
};

TEST(DaqTakeover, ACoreThatStopsTickingIsTakenOverBumplesslyHomedParkedAndHandedBackOnlyWhenNear) {
  Loop L;
  // No core yet: the bridge waits and sends nothing (a platform the core is about to home).
  for (int k = 0; k < 200; ++k) L.cycle(L.m.neutral_lengths_m);
  EXPECT_EQ(L.tk.state(), daq::HostState::kWaiting);
  EXPECT_FALSE(L.out.send);
  // The core runs the platform along a moving setpoint: relayed, a pair per tick.
  L.core_alive = true;
  for (int k = 0; k < 2500; ++k) {
    L.cycle(L.moving(1e-3 * k));
    ASSERT_NE(L.tk.state(), daq::HostState::kHoming) << k;
    ASSERT_TRUE(L.out.send);
    for (int i = 0; i < 6; ++i) ASSERT_EQ(L.out.valve[i], L.cmd.valve[i]);
  }
  EXPECT_EQ(L.tk.state(), daq::HostState::kRelay);
  EXPECT_GT(L.speed(), 0.05);  // in motion
  // The core stops: the bridge takes over after the heartbeat timeout (10 ms).
  L.core_alive = false;
  const motion::ActuatorArray last_valve = L.valve;
  const double stopped_at = L.t;
  int k = 0;
  for (; k < 100 && L.tk.state() == daq::HostState::kRelay; ++k) L.cycle({});
  ASSERT_EQ(L.tk.state(), daq::HostState::kHoming);
  EXPECT_EQ(L.tk.reason(), daq::TakeoverReason::kHeartbeat);
  EXPECT_GE(k, 10);
  EXPECT_LE(k, 12);
  const int takeover_ms = k;
  double step = 0;
  for (int i = 0; i < 6; ++i) step = std::max(step, std::abs(L.out.valve[i] - last_valve[i]));
  const double v0 = L.speed();
  // Homed and parked, the struts no faster than the homing profile (or their speed at the take-
  // over, which it brakes from), and no step in the valve commands along the way.
  double vmax = 0, max_dvalve = 0;
  motion::ActuatorArray prev = L.valve;
  for (k = 0; k < 10000 && L.tk.state() != daq::HostState::kParked; ++k) {
    L.cycle({});
    vmax = std::max(vmax, L.speed());
    for (int i = 0; i < 6; ++i) max_dvalve = std::max(max_dvalve, std::abs(L.valve[i] - prev[i]));
    prev = L.valve;
  }
  ASSERT_EQ(L.tk.state(), daq::HostState::kParked);
  const double park_s = L.t - stopped_at;
  for (int n = 0; n < 500; ++n) L.cycle({});
  EXPECT_LT(L.neutral_error(), 1e-3);
  EXPECT_LT(vmax, std::max(v0, 0.15) * 1.3);
  EXPECT_LT(step, 0.05);
  EXPECT_LT(max_dvalve, 0.05);
  std::printf(
      "[ figures ] take-over after %d ms at %.3f m/s, valve step %.4f, largest valve "
      "change per ms while homing %.4f, fastest strut %.3f m/s, parked %.3f s after the "
      "stop, %.3f mm from neutral\n",
      takeover_ms, v0, step, max_dvalve, vmax, park_s, L.neutral_error() * 1e3);

  // The core ticks again, far from the park: the bridge keeps the platform parked.
  L.core_alive = true;
  for (int n = 0; n < 1000; ++n) L.cycle(L.moving(0.5));
  EXPECT_EQ(L.tk.state(), daq::HostState::kParked);
  EXPECT_LT(L.neutral_error(), 1e-3);
  // Told to resume: it waits while the core's setpoints are far …
  L.resume = true;
  for (int n = 0; n < 1000; ++n) L.cycle(L.moving(0.5));
  EXPECT_EQ(L.tk.state(), daq::HostState::kParked);
  EXPECT_TRUE(L.tk.resume_pending());
  EXPECT_EQ(L.tk.resume_block(), daq::ResumeBlock::kSetpointFar);
  // Its setpoints at the parked lengths are not enough while its PIDs are wound up against the
  // parked platform: the valve commands disagree, and handing back would jolt it.
  for (int n = 0; n < 2000; ++n) L.cycle(L.m.neutral_lengths_m);
  EXPECT_EQ(L.tk.state(), daq::HostState::kParked);
  EXPECT_EQ(L.tk.resume_block(), daq::ResumeBlock::kValveFar);
  // A core that homed again (fresh PIDs) gets it back.
  L.core_rehome();
  bool handed = false;
  double hand_step = -1;
  for (int n = 0; n < 20000 && !handed; ++n) {
    L.cycle(L.m.neutral_lengths_m);
    if (L.out.handed_back) {
      handed = true;
      hand_step = L.out.hand_back_step;
    }
  }
  ASSERT_TRUE(handed) << daq::to_string(L.tk.resume_block());
  EXPECT_EQ(L.tk.state(), daq::HostState::kRelay);
  EXPECT_LE(hand_step, L.tk.params().resume_valve_tolerance);
  for (int n = 0; n < 500; ++n) L.cycle(L.m.neutral_lengths_m);
  EXPECT_EQ(L.tk.state(), daq::HostState::kRelay);
  EXPECT_LT(L.neutral_error(), 1e-3);
  EXPECT_EQ(L.tk.counters().takeovers, 1u);
  EXPECT_EQ(L.tk.counters().resumes, 1u);
  std::printf("[ figures ] hand-back valve step %.4f\n", hand_step);
}

TEST(DaqTakeover, ACoreFaultTakesOverAtOnceAndAResumeNobodyCanCarryOutIsRefused) {
  Loop L;
  L.core_alive = true;
  for (int k = 0; k < 500; ++k) L.cycle(L.moving(1e-3 * k));
  EXPECT_EQ(L.tk.state(), daq::HostState::kRelay);
  L.core_fault = true;
  L.cycle(L.moving(0.5));
  EXPECT_EQ(L.tk.state(), daq::HostState::kHoming);
  EXPECT_EQ(L.tk.reason(), daq::TakeoverReason::kCoreFault);
  for (int k = 0; k < 10000 && L.tk.state() != daq::HostState::kParked; ++k) L.cycle(L.moving(0.5));
  ASSERT_EQ(L.tk.state(), daq::HostState::kParked);
  // The flag stays up in the core (latched): no second take-over from it; a resume while the
  // core stays far waits resume_wait_s (30 s), then is refused.
  L.resume = true;
  bool refused = false;
  for (int k = 0; k < 31000 && !refused; ++k) {
    L.cycle(L.moving(0.5));
    refused = L.out.resume_refused;
  }
  EXPECT_TRUE(refused);
  EXPECT_FALSE(L.tk.resume_pending());
  EXPECT_EQ(L.tk.counters().resumes_refused, 1u);
  EXPECT_EQ(L.tk.counters().takeovers, 1u);
  EXPECT_EQ(L.tk.state(), daq::HostState::kParked);
}

TEST(DaqTakeover, OperatorSafeHomeAndLostFeedbackClosesTheValvesThenPlansAgain) {
  Loop L;
  L.core_alive = true;
  for (int k = 0; k < 1500; ++k) L.cycle(L.moving(1e-3 * k));
  L.safe_home = true;
  L.cycle(L.moving(1.5));
  EXPECT_EQ(L.tk.state(), daq::HostState::kHoming);
  EXPECT_EQ(L.tk.reason(), daq::TakeoverReason::kOperator);
  for (int k = 0; k < 300; ++k) L.cycle(L.moving(1.5));
  // Feedback lost while homing: no loop to close, the valves close (every cycle still sends).
  L.feedback = false;
  for (int k = 0; k < 100; ++k) {
    L.cycle(L.moving(1.5));
    ASSERT_TRUE(L.out.send);
    ASSERT_FALSE(L.out.enable);
  }
  EXPECT_EQ(L.tk.counters().no_feedback_cycles, 100u);
  L.feedback = true;
  for (int k = 0; k < 10000 && L.tk.state() != daq::HostState::kParked; ++k) L.cycle(L.moving(1.5));
  EXPECT_EQ(L.tk.state(), daq::HostState::kParked);
  for (int n = 0; n < 500; ++n) L.cycle(L.moving(1.5));
  EXPECT_LT(L.neutral_error(), 1e-3);
}

TEST(DaqTakeover, ACoreFaultWithoutFeedbackTakesOverWithTheValvesClosedThenHomesWhenItReturns) {
  Loop L;
  L.core_alive = true;
  for (int k = 0; k < 1000; ++k) L.cycle(L.moving(1e-3 * k));
  L.feedback = false;
  for (int k = 0; k < 20; ++k) L.cycle(L.moving(1.0));
  EXPECT_EQ(L.tk.state(), daq::HostState::kRelay);  // the core alive: relayed, blind
  L.core_fault = true;
  L.cycle(L.moving(1.0));
  EXPECT_EQ(L.tk.state(), daq::HostState::kHoming);
  EXPECT_EQ(L.tk.reason(), daq::TakeoverReason::kCoreFault);
  EXPECT_TRUE(L.out.send);
  EXPECT_FALSE(L.out.enable);
  L.feedback = true;
  for (int k = 0; k < 10000 && L.tk.state() != daq::HostState::kParked; ++k) L.cycle(L.moving(1.0));
  EXPECT_EQ(L.tk.state(), daq::HostState::kParked);
  for (int n = 0; n < 500; ++n) L.cycle(L.moving(1.0));
  EXPECT_LT(L.neutral_error(), 1e-3);
}

TEST(DaqTakeover, AStalledCoreWithoutFeedbackIsTakenOverWithTheValvesClosed) {
  Loop L;
  L.core_alive = true;
  for (int k = 0; k < 500; ++k) L.cycle(L.moving(1e-3 * k));
  L.feedback = false;
  L.core_alive = false;
  int k = 0;
  for (; k < 100 && L.tk.state() == daq::HostState::kRelay; ++k) L.cycle({});
  EXPECT_EQ(L.tk.state(), daq::HostState::kHoming);
  EXPECT_EQ(L.tk.reason(), daq::TakeoverReason::kHeartbeat);
  EXPECT_GE(k, 10);
  EXPECT_FALSE(L.out.enable);
}

TEST(DaqTakeover, StepDoesNotAllocate) {
  Loop L;
  L.core_alive = true;
  for (int k = 0; k < 200; ++k) L.cycle(L.moving(1e-3 * k));
  test::alloc_counting(true);
  for (int k = 0; k < 300; ++k) L.cycle(L.moving(0.2));
  L.core_alive = false;
  for (int k = 0; k < 3000; ++k) L.cycle({});
  L.resume = true;
  for (int k = 0; k < 100; ++k) L.cycle({});
  test::alloc_counting(false);
  EXPECT_EQ(test::alloc_count(), 0u);
  EXPECT_NE(L.tk.state(), daq::HostState::kRelay);
}

TEST(DaqSegment, PercentilesAreTheUpperEdgeOfTheBinHoldingThem) {
  auto h = std::make_unique<shm::LatencyHistogram>();
  h->reset();
  EXPECT_EQ(daq::histogram_percentile_us(*h, 0.5), -1);
  for (int i = 0; i < 100; ++i) h->record((i < 90 ? 400 : 1200) * 1000 + 500);  // [ns]
  EXPECT_EQ(daq::histogram_percentile_us(*h, 0.5), 401);
  EXPECT_EQ(daq::histogram_percentile_us(*h, 0.9), 401);
  EXPECT_EQ(daq::histogram_percentile_us(*h, 0.99), 1201);
  h->record(60'000'000);  // beyond the bins: the overflow
  EXPECT_EQ(daq::histogram_percentile_us(*h, 1.0),
            static_cast<std::int64_t>(shm::LatencyHistogram::kBins));
}

}  // namespace
