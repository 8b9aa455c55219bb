// drivesim-daq's conversions (the core's command → valve-command frames, the DAQ's frames →
// actuator feedback) and drivesim-rig-sim's simulated DAQ (frames in, watchdog + plant, frames
// out), without processes: frame by frame, then the two ends closed over a simulated bus pair.

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>

#include "alloc_counter.hpp"
#include "drivesim/can/sim_bus.hpp"
#include "drivesim/daq/bridge.hpp"
#include "drivesim/motion/motion_chain.hpp"
#include "drivesim/rig_sim/sim_daq.hpp"

using namespace drivesim;
namespace pd = protocol::daq;

namespace {

const std::string kPlatform = DRIVESIM_SOURCE_DIR "/config/platform/seed_6dof.toml";

const motion::MotionChainModel& model() {
  static const motion::MotionChainModel m = motion::load_motion_chain(kPlatform);
  return m;
}

daq::CylinderAreas areas() {
  return {motion::cap_area_m2(model().actuation.actuator),
          motion::rod_area_m2(model().actuation.actuator)};
}

shm::ActuatorCommand command(std::uint64_t seq, double base, std::uint32_t enable = 1) {
  shm::ActuatorCommand c{};
  c.seq = seq;
  for (int i = 0; i < 6; ++i) c.valve[i] = base + 0.1 * i;
  c.enable = enable;
  return c;
}

can::Frame position(std::uint8_t group, std::uint8_t counter, double l0) {
  pd::PositionFrame p;
  p.group = group;
  for (int s = 0; s < 3; ++s) p.length_m[static_cast<std::size_t>(s)] = l0 + 0.01 * s;
  p.counter = counter;
  p.enabled = 0x07;
  can::Frame f;
  EXPECT_EQ(pd::encode(p, f), pd::DaqError::kNone);
  return f;
}

can::Frame pressure(std::uint8_t group, pd::Chamber ch, std::uint8_t counter, double p0) {
  pd::PressureFrame p;
  p.group = group;
  p.chamber = ch;
  for (int s = 0; s < 3; ++s) p.pressure_pa[static_cast<std::size_t>(s)] = p0 + 1e5 * s;
  p.counter = counter;
  can::Frame f;
  EXPECT_EQ(pd::encode(p, f), pd::DaqError::kNone);
  return f;
}

can::Frame status(pd::DaqState state, std::uint16_t faults, std::uint8_t counter) {
  pd::StatusFrame s;
  s.state = state;
  s.enabled_mask = state == pd::DaqState::kEnabled ? 0x3F : 0;
  s.faults = faults;
  s.counter = counter;
  s.supply_pressure_pa = 14e6;
  can::Frame f;
  EXPECT_EQ(pd::encode(s, f), pd::DaqError::kNone);
  return f;
}

// All four pressure frames once, so the assembler can compute forces.
void feed_pressures(daq::FeedbackAssembler& a, std::uint8_t counter, double pa, double pb) {
  for (std::uint8_t g = 0; g < 2; ++g) {
    EXPECT_EQ(a.accept(pressure(g, pd::Chamber::kA, counter, pa), 0), pd::DaqError::kNone);
    EXPECT_EQ(a.accept(pressure(g, pd::Chamber::kB, static_cast<std::uint8_t>(counter + 1), pb), 0),
              pd::DaqError::kNone);
  }
}

// ---- command → frames ----------------------------------------------------------------------

TEST(CommandEncoder, SixValvesIntoTwoFramesWithAnAdvancingCounter) {
  daq::CommandEncoder enc;
  std::array<can::Frame, 2> out;
  enc.encode(command(1, -0.25), true, out);
  EXPECT_EQ(out[0].id, pd::kValveCommandId0);
  EXPECT_EQ(out[1].id, pd::kValveCommandId1);
  pd::ValveCommandFrame v0, v1;
  ASSERT_EQ(pd::decode(out[0], v0), pd::DaqError::kNone);
  ASSERT_EQ(pd::decode(out[1], v1), pd::DaqError::kNone);
  EXPECT_EQ(v0.counter, v1.counter);
  EXPECT_TRUE(v0.enable && v1.enable);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(v0.command[static_cast<std::size_t>(i)], -0.25 + 0.1 * i, 0.5 / 32767);
    EXPECT_NEAR(v1.command[static_cast<std::size_t>(i)], -0.25 + 0.1 * (i + 3), 0.5 / 32767);
  }
  const std::uint8_t first = v0.counter;
  for (int k = 0; k < 300; ++k)
    enc.encode(command(2 + static_cast<std::uint64_t>(k), 0.0), true, out);
  ASSERT_EQ(pd::decode(out[0], v0), pd::DaqError::kNone);
  EXPECT_EQ(v0.counter, static_cast<std::uint8_t>(first + 300));  // wraps
  EXPECT_EQ(enc.counters().cycles, 301u);
  EXPECT_EQ(enc.counters().refused, 0u);
}

TEST(CommandEncoder, ValvesClosedOrNotAllowedClearTheEnableFlag) {
  daq::CommandEncoder enc;
  std::array<can::Frame, 2> out;
  pd::ValveCommandFrame v;
  enc.encode(command(1, 0.1, 0), true, out);  // the core closed the valves
  ASSERT_EQ(pd::decode(out[1], v), pd::DaqError::kNone);
  EXPECT_FALSE(v.enable);
  enc.encode(command(2, 0.1, 1), false, out);  // the bridge does not allow enabling
  ASSERT_EQ(pd::decode(out[0], v), pd::DaqError::kNone);
  EXPECT_FALSE(v.enable);
}

TEST(CommandEncoder, ACommandTheProtocolRefusesIsSentAsNulledValvesAndCounted) {
  daq::CommandEncoder enc;
  std::array<can::Frame, 2> out;
  for (const double bad : {std::numeric_limits<double>::quiet_NaN(), 1.5, -1.0001}) {
    shm::ActuatorCommand c = command(1, 0.2);
    c.valve[4] = bad;
    enc.encode(c, true, out);
    for (const can::Frame& f : out) {
      pd::ValveCommandFrame v;
      ASSERT_EQ(pd::decode(f, v), pd::DaqError::kNone);
      EXPECT_FALSE(v.enable);
      for (double u : v.command) EXPECT_EQ(u, 0.0);
    }
  }
  EXPECT_EQ(enc.counters().refused, 3u);
  EXPECT_EQ(enc.counters().cycles, 3u);  // the counter still advanced: the heartbeat goes on
}

TEST(CommandEncoder, ControlFramesAddressAllSixActuators) {
  daq::CommandEncoder enc;
  pd::ControlFrame c;
  ASSERT_EQ(pd::decode(enc.control(pd::DaqCommand::kEnable), c), pd::DaqError::kNone);
  EXPECT_EQ(c.command, pd::DaqCommand::kEnable);
  EXPECT_EQ(c.actuator_mask, 0x3F);
  ASSERT_EQ(pd::decode(enc.control(pd::DaqCommand::kClearFaults), c), pd::DaqError::kNone);
  EXPECT_EQ(c.command, pd::DaqCommand::kClearFaults);
}

// ---- frames → feedback ---------------------------------------------------------------------

TEST(FeedbackAssembler, ACompleteSampleNeedsBothPositionGroupsOfOneCounterAndThePressures) {
  daq::FeedbackAssembler a(areas());
  shm::ActuatorFeedback fb{};
  EXPECT_EQ(a.accept(position(0, 10, 1.5), 1), pd::DaqError::kNone);
  EXPECT_EQ(a.accept(position(1, 10, 1.6), 2), pd::DaqError::kNone);
  EXPECT_FALSE(a.sample_ready());  // no pressures yet: no force
  feed_pressures(a, 10, 8e6, 7e6);
  ASSERT_TRUE(a.sample_ready());
  ASSERT_TRUE(a.take(fb, 123));
  EXPECT_FALSE(a.take(fb, 124));  // consumed
  EXPECT_EQ(fb.time_ns, 123);
  const daq::CylinderAreas ar = areas();
  for (int i = 0; i < 6; ++i) {
    const double l = (i < 3 ? 1.5 : 1.6) + 0.01 * (i % 3);
    EXPECT_NEAR(fb.length_m[i], l, 10e-6) << i;
    const double pa = 8e6 + 1e5 * (i % 3), pb = 7e6 + 1e5 * (i % 3);
    EXPECT_NEAR(fb.force_n[i], pa * ar.cap_m2 - pb * ar.rod_m2, 250 * (ar.cap_m2 + ar.rod_m2)) << i;
  }
  // The next counter's group 0 alone is not a sample; a group 1 of another counter is not its
  // partner.
  EXPECT_EQ(a.accept(position(0, 11, 1.5), 3), pd::DaqError::kNone);
  EXPECT_FALSE(a.sample_ready());
  EXPECT_EQ(a.accept(position(1, 12, 1.6), 4), pd::DaqError::kNone);
  EXPECT_FALSE(a.sample_ready());
  EXPECT_EQ(a.accept(position(0, 12, 1.5), 5), pd::DaqError::kNone);
  EXPECT_TRUE(a.sample_ready());
  EXPECT_GE(a.counters().incomplete, 1u);
  a.update_counter_totals();
  EXPECT_EQ(a.counters().gaps, 1u);  // group 1: 10 → 12
  EXPECT_EQ(a.counters().lost, 1u);
}

TEST(FeedbackAssembler, StaleAndInvalidFramesAreRefusedAndCounted) {
  daq::FeedbackAssembler a(areas());
  feed_pressures(a, 0, 1e6, 1e6);
  EXPECT_EQ(a.accept(position(0, 50, 1.5), 0), pd::DaqError::kNone);
  EXPECT_EQ(a.accept(position(1, 50, 1.5), 0), pd::DaqError::kNone);
  shm::ActuatorFeedback fb{};
  ASSERT_TRUE(a.take(fb, 0));
  // The DAQ resends the same sample (its cycle did not advance): not new, not published.
  EXPECT_EQ(a.accept(position(0, 50, 1.5), 0), pd::DaqError::kStale);
  EXPECT_EQ(a.accept(position(1, 49, 1.5), 0), pd::DaqError::kStale);
  EXPECT_FALSE(a.sample_ready());
  can::Frame bad = position(0, 51, 1.5);
  bad.dlc = 7;
  EXPECT_EQ(a.accept(bad, 0), pd::DaqError::kWrongDlc);
  can::Frame other;
  other.id = 0x123;
  other.dlc = 8;
  EXPECT_EQ(a.accept(other, 0), pd::DaqError::kWrongId);
  can::Frame valve;  // a host → DAQ frame echoed back is not feedback
  valve.id = pd::kValveCommandId0;
  valve.dlc = 8;
  EXPECT_EQ(a.accept(valve, 0), pd::DaqError::kWrongId);
  EXPECT_EQ(a.counters().stale, 2u);
  EXPECT_EQ(a.counters().refused, 1u);
  EXPECT_EQ(a.counters().unknown, 2u);
  EXPECT_EQ(a.counters().samples, 1u);
}

TEST(FeedbackAssembler, StatusAndFaultFramesSetTheDaqBits) {
  daq::FeedbackAssembler a(areas());
  EXPECT_EQ(a.status_bits(0), 0u);
  ASSERT_EQ(a.accept(status(pd::DaqState::kEnabled, 0, 10), 0), pd::DaqError::kNone);
  EXPECT_EQ(a.status_bits(1'000'000), shm::kDaqEnabled);
  // The watchdog takes over: a Fault frame (bit 2), then the status says so.
  pd::FaultFrame ff;
  ff.faults = pd::kFaultCommandTimeout;
  ff.code = 2;
  can::Frame f;
  ASSERT_EQ(pd::encode(ff, f), pd::DaqError::kNone);
  ASSERT_EQ(a.accept(f, 2'000'000), pd::DaqError::kNone);
  EXPECT_EQ(a.status_bits(2'000'000), shm::kDaqEnabled | shm::kDaqFault);
  ASSERT_EQ(a.accept(status(pd::DaqState::kWatchdogHold, pd::kFaultCommandTimeout, 20), 3'000'000),
            pd::DaqError::kNone);
  EXPECT_EQ(a.status_bits(3'000'000), shm::kDaqWatchdogEngaged | shm::kDaqFault);
  // Cleared and re-enabled.
  ASSERT_EQ(a.accept(status(pd::DaqState::kEnabled, 0, 30), 4'000'000), pd::DaqError::kNone);
  EXPECT_EQ(a.status_bits(4'000'000), shm::kDaqEnabled);
  // A status repeating its counter is stale; the status stopping is a fault.
  EXPECT_EQ(a.accept(status(pd::DaqState::kFault, 1, 30), 5'000'000), pd::DaqError::kStale);
  EXPECT_EQ(a.status_bits(4'000'000 + pd::kStatusTimeoutNs), shm::kDaqEnabled);
  EXPECT_EQ(a.status_bits(4'000'001 + pd::kStatusTimeoutNs), shm::kDaqFault);
  // The bits travel with the feedback.
  feed_pressures(a, 0, 1e6, 1e6);
  a.accept(position(0, 7, 1.5), 0);
  a.accept(position(1, 7, 1.5), 0);
  shm::ActuatorFeedback fb{};
  ASSERT_TRUE(a.take(fb, 4'500'000));
  EXPECT_EQ(fb.status, shm::kDaqEnabled);
}

TEST(FeedbackAssembler, ASensorFaultGivesNaNLengthAndForce) {
  daq::FeedbackAssembler a(areas());
  feed_pressures(a, 0, 1e6, 1e6);
  pd::PressureFrame p;
  p.group = 1;
  p.chamber = pd::Chamber::kB;
  p.pressure_pa = {1e6, std::numeric_limits<double>::quiet_NaN(), 1e6};
  p.counter = 9;
  can::Frame f;
  ASSERT_EQ(pd::encode(p, f), pd::DaqError::kNone);
  ASSERT_EQ(a.accept(f, 0), pd::DaqError::kNone);
  pd::PositionFrame q;
  q.group = 0;
  q.length_m = {1.5, std::numeric_limits<double>::quiet_NaN(), 1.5};
  q.counter = 3;
  ASSERT_EQ(pd::encode(q, f), pd::DaqError::kNone);
  a.accept(f, 0);
  a.accept(position(1, 3, 1.5), 0);
  shm::ActuatorFeedback fb{};
  ASSERT_TRUE(a.take(fb, 0));
  EXPECT_TRUE(std::isnan(fb.length_m[1]));
  EXPECT_TRUE(std::isnan(fb.force_n[4]));
  EXPECT_TRUE(std::isfinite(fb.force_n[3]));
}

TEST(Bridge, ConversionsDoNotAllocate) {
  daq::CommandEncoder enc;
  daq::FeedbackAssembler a(areas());
  std::array<can::Frame, 2> out;
  const can::Frame p0 = position(0, 1, 1.5), p1 = position(1, 1, 1.5);
  const can::Frame pa = pressure(0, pd::Chamber::kA, 1, 1e6);
  const can::Frame st = status(pd::DaqState::kEnabled, 0, 1);
  shm::ActuatorFeedback fb{};
  test::alloc_counting(true);
  for (int k = 0; k < 100; ++k) {
    enc.encode(command(static_cast<std::uint64_t>(k), 0.1), true, out);
    a.accept(p0, k);
    a.accept(p1, k);
    a.accept(pa, k);
    a.accept(st, k);
    a.take(fb, k);
    (void)a.status_bits(k);
  }
  test::alloc_counting(false);
  EXPECT_EQ(test::alloc_count(), 0u);
}

// ---- the simulated DAQ ---------------------------------------------------------------------

struct Far {
  explicit Far(const motion::ActuatorArray& start = motion::rest_on_end_stops(model()))
      : daq(model(), start) {}
  rig_sim::SimulatedDaq daq;
  std::array<can::Frame, rig_sim::kMaxFramesPerCycle> out{};
  std::size_t n = 0;
  double t = 0;
  void cycle() {
    n = daq.step(t, 1e-3, out);
    t += 1e-3;
  }
};

TEST(SimulatedDaq, DisabledUntilEnabledThenFollowsTheValveCommands) {
  Far f;
  daq::CommandEncoder enc;
  std::array<can::Frame, 2> cmd;
  enc.encode(command(1, 0.3), true, cmd);
  EXPECT_FALSE(f.daq.accept(cmd[0], f.t));
  EXPECT_TRUE(f.daq.accept(cmd[1], f.t));  // the pair completed
  f.cycle();
  EXPECT_EQ(f.daq.state(), pd::DaqState::kDisabled);
  for (double u : f.daq.valve_command()) EXPECT_EQ(u, 0.0);  // nulled until enabled
  EXPECT_FALSE(f.daq.accept(enc.control(pd::DaqCommand::kEnable), f.t));
  EXPECT_EQ(f.daq.state(), pd::DaqState::kEnabled);
  enc.encode(command(2, 0.3), true, cmd);
  f.daq.accept(cmd[0], f.t);
  f.daq.accept(cmd[1], f.t);
  f.cycle();
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(f.daq.valve_command()[i], 0.3 + 0.1 * i, 1e-4) << i;
  // Cleared enable flag: nulled.
  enc.encode(command(3, 0.3, 0), true, cmd);
  f.daq.accept(cmd[0], f.t);
  f.daq.accept(cmd[1], f.t);
  f.cycle();
  for (double u : f.daq.valve_command()) EXPECT_EQ(u, 0.0);
  // A resent old pair is stale and not a heartbeat.
  EXPECT_FALSE(f.daq.accept(cmd[0], f.t));
  EXPECT_FALSE(f.daq.accept(cmd[1], f.t));
  EXPECT_EQ(f.daq.counters().stale, 2u);
  EXPECT_EQ(f.daq.counters().command_pairs, 3u);
}

TEST(SimulatedDaq, FeedbackFramesPerCycleAsTheProtocolSays) {
  Far f;
  int positions = 0, pa = 0, pb = 0, statuses = 0;
  daq::FeedbackAssembler a(areas());
  const daq::CylinderAreas ar = areas();
  std::array<double, 6> last_pa{}, last_pb{};  // the plant's pressures when each was sent
  std::uint64_t samples = 0;
  for (int k = 0; k < 100; ++k) {
    f.cycle();
    for (std::size_t i = 0; i < f.n; ++i) {
      const std::uint16_t id = f.out[i].id;
      positions += id == pd::kPositionId0 || id == pd::kPositionId1;
      const bool is_a = id == pd::kPressureAId0 || id == pd::kPressureAId1;
      const bool is_b = id == pd::kPressureBId0 || id == pd::kPressureBId1;
      pa += is_a;
      pb += is_b;
      for (int j = 0; j < 6; ++j) {
        if (is_a) last_pa[static_cast<std::size_t>(j)] = f.daq.plant().out[j].pressure_a_pa;
        if (is_b) last_pb[static_cast<std::size_t>(j)] = f.daq.plant().out[j].pressure_b_pa;
      }
      statuses += id == pd::kStatusId;
      EXPECT_EQ(a.accept(f.out[i], k), pd::DaqError::kNone);
    }
    shm::ActuatorFeedback fb{};
    if (a.take(fb, k)) {
      ++samples;
      for (int i = 0; i < 6; ++i) {
        const auto j = static_cast<std::size_t>(i);
        EXPECT_NEAR(fb.length_m[i], f.daq.plant().out[i].length_m, 10e-6);
        // p_a·A_a − p_b·A_b of the pressures as sent (each chamber at 500 Hz), within the LSBs.
        EXPECT_NEAR(fb.force_n[i], last_pa[j] * ar.cap_m2 - last_pb[j] * ar.rod_m2,
                    250.0 * (ar.cap_m2 + ar.rod_m2) + 1e-9);
      }
    }
  }
  EXPECT_EQ(positions, 200);
  EXPECT_EQ(pa, 100);
  EXPECT_EQ(pb, 100);
  EXPECT_EQ(statuses, 10);
  EXPECT_EQ(samples, 99u);  // from the second cycle on: both chambers seen
  a.update_counter_totals();
  EXPECT_EQ(a.counters().gaps, 0u);
  EXPECT_EQ(a.counters().stale, 0u);
}

TEST(SimulatedDaq, CommandsStoppingCloseTheValvesAndTheRigHoldsSettlingSlowlyUntilCleared) {
  // Parked at neutral and holding it with a live command stream, then the commands stop.
  Far f(model().neutral_lengths_m);
  daq::CommandEncoder enc;
  daq::FeedbackAssembler a(areas());
  f.daq.accept(enc.control(pd::DaqCommand::kEnable), 0);
  std::array<can::Frame, 2> cmd;
  for (int k = 0; k < 20; ++k) {
    enc.encode(command(static_cast<std::uint64_t>(k + 1), 0.0, 0), true, cmd);
    f.daq.accept(cmd[0], f.t);
    f.daq.accept(cmd[1], f.t);
    f.cycle();
  }
  EXPECT_FALSE(f.daq.holding());
  bool fault_frame = false;
  int k = 0;
  for (; k < 200 && !f.daq.holding(); ++k) f.cycle();
  EXPECT_TRUE(f.daq.holding());
  EXPECT_EQ(f.daq.state(), pd::DaqState::kWatchdogHold);
  EXPECT_EQ(f.daq.faults(), pd::kFaultCommandTimeout);
  EXPECT_GE(k, 45);  // 50 ms after the last pair (no timing bound above)
  for (std::size_t i = 0; i < f.n; ++i) {
    a.accept(f.out[i], 0);
    fault_frame = fault_frame || f.out[i].id == pd::kFaultId;
  }
  EXPECT_TRUE(fault_frame);
  EXPECT_EQ(a.status_bits(0), shm::kDaqWatchdogEngaged | shm::kDaqFault);
  // Valves closed: the platform does not park, it stays where it was and settles by leakage
  // (slowly), whatever the host sends.
  motion::ActuatorArray held{};
  for (int i = 0; i < 6; ++i) held[i] = f.daq.plant().out[i].length_m;
  double drift = 0, speed = 0;
  for (int n = 0; n < 3000; ++n) {
    if (n >= 1000) {
      enc.encode(command(static_cast<std::uint64_t>(100 + n), 0.5), true, cmd);
      f.daq.accept(cmd[0], f.t);
      f.daq.accept(cmd[1], f.t);
    }
    f.cycle();
    for (double u : f.daq.valve_command()) ASSERT_EQ(u, 0.0);
    for (int i = 0; i < 6; ++i) {
      drift = std::max(drift, std::abs(f.daq.plant().out[i].length_m - held[i]));
      speed = std::max(speed, std::abs(f.daq.plant().out[i].velocity_mps));
    }
  }
  EXPECT_EQ(f.daq.state(), pd::DaqState::kWatchdogHold);
  EXPECT_LT(drift, 0.01);  // "slowly": under 1 cm in 3 s
  EXPECT_LT(speed, 0.01);
  std::printf("[ figures ] closed valves, 3 s: struts moved up to %.3f mm, fastest %.3f mm/s\n",
              drift * 1e3, speed * 1e3);
  // Told: clear faults → disabled, enable → enabled, following the host again.
  f.daq.accept(enc.control(pd::DaqCommand::kEnable), f.t);
  EXPECT_EQ(f.daq.state(), pd::DaqState::kWatchdogHold);  // enable alone is refused
  f.daq.accept(enc.control(pd::DaqCommand::kClearFaults), f.t);
  EXPECT_EQ(f.daq.state(), pd::DaqState::kDisabled);
  EXPECT_EQ(f.daq.faults(), 0);
  f.daq.accept(enc.control(pd::DaqCommand::kEnable), f.t);
  EXPECT_EQ(f.daq.state(), pd::DaqState::kEnabled);
  EXPECT_FALSE(f.daq.holding());
}

TEST(SimulatedDaq, TheWatchdogTimeoutIsConfigurable) {
  rig_sim::SimulatedDaq d(model(), model().neutral_lengths_m, 0.2);
  std::array<can::Frame, rig_sim::kMaxFramesPerCycle> out{};
  daq::CommandEncoder enc;
  d.accept(enc.control(pd::DaqCommand::kEnable), 0);
  int k = 0;
  for (; k < 1000 && !d.holding(); ++k) d.step(1e-3 * k, 1e-3, out);
  EXPECT_TRUE(d.holding());
  EXPECT_GE(k, 195);
  EXPECT_DOUBLE_EQ(d.command_timeout_s(), 0.2);
}

TEST(SimulatedDaq, StepDoesNotAllocate) {
  Far f;
  daq::CommandEncoder enc;
  std::array<can::Frame, 2> cmd;
  f.daq.accept(enc.control(pd::DaqCommand::kEnable), 0);
  test::alloc_counting(true);
  for (int k = 0; k < 200; ++k) {
    if (k < 100) {
      enc.encode(command(static_cast<std::uint64_t>(k + 1), 0.05), true, cmd);
      f.daq.accept(cmd[0], f.t);
      f.daq.accept(cmd[1], f.t);
    }
    f.cycle();
  }
  test::alloc_counting(false);
  EXPECT_EQ(test::alloc_count(), 0u);
}

// ---- both ends over a simulated bus pair: a position loop closed through the protocol ------

TEST(DaqOverSimBus, AHostPositionLoopThroughTheFramesMovesThePlatform) {
  auto [host, dev] = can::SimBus::pair();
  ASSERT_TRUE(host && dev);
  Far f;
  daq::CommandEncoder enc;
  daq::FeedbackAssembler a(areas());
  ASSERT_EQ(host->send(enc.control(pd::DaqCommand::kEnable)), can::IoStatus::kOk);
  shm::ActuatorFeedback fb{};
  bool have = false;
  const double target = model().neutral_lengths_m[0];
  for (int k = 0; k < 6000; ++k) {
    // Host: a plain proportional loop towards neutral on the fed-back lengths.
    shm::ActuatorCommand c{};
    c.seq = static_cast<std::uint64_t>(k + 1);
    c.enable = 1;
    for (int i = 0; i < 6; ++i)
      c.valve[i] = have ? std::clamp(20.0 * (target - fb.length_m[i]), -0.3, 0.3) : 0.0;
    std::array<can::Frame, 2> cmd;
    enc.encode(c, true, cmd);
    host->send(cmd[0]);
    host->send(cmd[1]);
    // DAQ: what arrived, one cycle, its frames back.
    can::Frame fr;
    while (dev->receive(fr, 0) == can::IoStatus::kOk) f.daq.accept(fr, f.t);
    f.cycle();
    for (std::size_t i = 0; i < f.n; ++i) ASSERT_EQ(dev->send(f.out[i]), can::IoStatus::kOk);
    while (host->receive(fr, 0) == can::IoStatus::kOk) a.accept(fr, k);
    if (a.take(fb, k)) have = true;
  }
  EXPECT_EQ(f.daq.state(), pd::DaqState::kEnabled);
  EXPECT_FALSE(f.daq.holding());
  EXPECT_LT(f.daq.neutral_error_m(), 2e-3);
  EXPECT_EQ(a.counters().samples, 5999u);
  EXPECT_EQ(f.daq.counters().stale, 0u);
  EXPECT_EQ(f.daq.counters().command_pairs, 6000u);
}

TEST(DaqOverSimBus, LostFramesAreCountedAsGapsAndTheLinkCarriesOn) {
  can::SimBusOptions lossy;
  lossy.drop_every_n = 7;  // every 7th frame the DAQ sends is lost
  auto [host, dev] = can::SimBus::pair({}, lossy);
  ASSERT_TRUE(host && dev);
  Far f;
  daq::CommandEncoder enc;
  daq::FeedbackAssembler a(areas());
  host->send(enc.control(pd::DaqCommand::kEnable));
  shm::ActuatorFeedback fb{};
  for (int k = 0; k < 2000; ++k) {
    std::array<can::Frame, 2> cmd;
    enc.encode(command(static_cast<std::uint64_t>(k + 1), 0.0, 0), true, cmd);
    host->send(cmd[0]);
    host->send(cmd[1]);
    can::Frame fr;
    while (dev->receive(fr, 0) == can::IoStatus::kOk) f.daq.accept(fr, f.t);
    f.cycle();
    for (std::size_t i = 0; i < f.n; ++i) dev->send(f.out[i]);
    while (host->receive(fr, 0) == can::IoStatus::kOk) a.accept(fr, k);
    a.take(fb, k);
  }
  a.update_counter_totals();
  const daq::FeedbackCounters& n = a.counters();
  EXPECT_GT(n.gaps, 100u);      // position frames lost show as counter gaps …
  EXPECT_EQ(n.gaps, n.lost);    // … one counter at a time (never two in a row here)
  EXPECT_GT(n.samples, 1000u);  // … and the cycles whose pair survived still publish
  EXPECT_LT(n.samples, 2000u);
  EXPECT_EQ(n.stale, 0u);
  EXPECT_EQ(n.refused, 0u);
  EXPECT_EQ(f.daq.state(), pd::DaqState::kEnabled);  // commands were never lost: no watchdog
  EXPECT_FALSE(f.daq.holding());
}

}  // namespace
