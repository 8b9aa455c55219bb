// The servo DAQ's CAN protocol: round trips, range checks and every rejection
// (drivers/protocol/src/daq.cpp).
#include "drivesim/protocol/daq.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <iterator>
#include <limits>
#include <random>

#include "alloc_counter.hpp"

namespace drivesim::protocol::daq {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

TEST(DaqProtocol, ValveCommandsRoundTripWithinHalfAnLsb) {
  const std::array<double, kActuators> u{-1.0, -0.5, 0.0, 0.123456, 0.999, 1.0};
  std::array<can::Frame, 2> frames;
  ASSERT_EQ(encode_valve_commands(u, 77, true, frames), DaqError::kNone);
  EXPECT_EQ(frames[0].id, kValveCommandId0);
  EXPECT_EQ(frames[1].id, kValveCommandId1);
  for (std::uint8_t g = 0; g < 2; ++g) {
    EXPECT_EQ(frames[g].dlc, 8);
    ValveCommandFrame m;
    ASSERT_EQ(decode(frames[g], m), DaqError::kNone);
    EXPECT_EQ(m.group, g);
    EXPECT_EQ(m.counter, 77);
    EXPECT_TRUE(m.enable);
    for (int i = 0; i < kPerFrame; ++i)
      EXPECT_NEAR(m.command[i], u[g * kPerFrame + i], 0.5 / kCommandScale);
  }
  // Little-endian on the wire: actuator 0 at −1 is 0x8001.
  EXPECT_EQ(frames[0].data[0], 0x01);
  EXPECT_EQ(frames[0].data[1], 0x80);
  EXPECT_EQ(frames[0].data[6], 77);
  EXPECT_EQ(frames[0].data[7], wire::kFlagEnable);
}

TEST(DaqProtocol, PositionsRoundTripAndCarryTransducerFaults) {
  PositionFrame p;
  p.group = 1;
  p.length_m = {kMinLengthM, 1.781234, kNaN};
  p.counter = 200;
  p.enabled = 0b011;
  can::Frame f;
  ASSERT_EQ(encode(p, f), DaqError::kNone);
  EXPECT_EQ(f.id, kPositionId1);
  PositionFrame q;
  ASSERT_EQ(decode(f, q), DaqError::kNone);
  EXPECT_EQ(q.group, 1);
  EXPECT_NEAR(q.length_m[0], kMinLengthM, 1e-12);
  EXPECT_NEAR(q.length_m[1], 1.781234, kLengthLsbM / 2);
  EXPECT_TRUE(std::isnan(q.length_m[2]));
  EXPECT_EQ(q.enabled, 0b011);
  p.length_m[2] = kMaxLengthM;
  ASSERT_EQ(encode(p, f), DaqError::kNone);
  ASSERT_EQ(decode(f, q), DaqError::kNone);
  EXPECT_NEAR(q.length_m[2], kMaxLengthM, 1e-9);
}

TEST(DaqProtocol, PressuresRoundTripPerChamber) {
  for (const Chamber ch : {Chamber::kA, Chamber::kB}) {
    for (std::uint8_t g = 0; g < 2; ++g) {
      PressureFrame p;
      p.group = g;
      p.chamber = ch;
      p.pressure_pa = {0.0, 14.0e6, kMaxPressurePa};
      p.counter = 9;
      can::Frame f;
      ASSERT_EQ(encode(p, f), DaqError::kNone);
      PressureFrame q;
      ASSERT_EQ(decode(f, q), DaqError::kNone);
      EXPECT_EQ(q.group, g);
      EXPECT_EQ(q.chamber, ch);
      for (int i = 0; i < kPerFrame; ++i)
        EXPECT_NEAR(q.pressure_pa[i], p.pressure_pa[i], kPressureLsbPa / 2);
    }
  }
}

TEST(DaqProtocol, StatusFaultAndControlRoundTrip) {
  StatusFrame s;
  s.state = DaqState::kWatchdogHold;
  s.enabled_mask = 0x3F;
  s.faults = kFaultCommandTimeout | kFaultStrokeLimit;
  s.counter = 3;
  s.command_age_ms = 51;
  s.supply_pressure_pa = 13.9e6;
  can::Frame f;
  ASSERT_EQ(encode(s, f), DaqError::kNone);
  EXPECT_EQ(f.id, kStatusId);
  StatusFrame s2;
  ASSERT_EQ(decode(f, s2), DaqError::kNone);
  EXPECT_EQ(s2.state, DaqState::kWatchdogHold);
  EXPECT_EQ(s2.faults, s.faults);
  EXPECT_EQ(s2.command_age_ms, 51);
  EXPECT_NEAR(s2.supply_pressure_pa, 13.9e6, kPressureLsbPa / 2);

  FaultFrame flt{kFaultAmplifier, 5, 4};
  ASSERT_EQ(encode(flt, f), DaqError::kNone);
  EXPECT_EQ(f.id, kFaultId);
  EXPECT_EQ(f.dlc, 4);
  FaultFrame flt2;
  ASSERT_EQ(decode(f, flt2), DaqError::kNone);
  EXPECT_EQ(flt2.code, 5);
  EXPECT_EQ(flt2.actuator, 4);

  ControlFrame c{DaqCommand::kEnable, 0x3F, 12};
  ASSERT_EQ(encode(c, f), DaqError::kNone);
  EXPECT_EQ(f.id, kControlId);
  ControlFrame c2;
  ASSERT_EQ(decode(f, c2), DaqError::kNone);
  EXPECT_EQ(c2.command, DaqCommand::kEnable);
  EXPECT_EQ(c2.actuator_mask, 0x3F);
}

TEST(DaqProtocol, EncodeRefusesOutOfRangeValues) {
  can::Frame f;
  f.id = 0x123;  // untouched by a refusal
  ValveCommandFrame v;
  v.command = {1.0001, 0, 0};
  EXPECT_EQ(encode(v, f), DaqError::kRange);
  v.command = {kNaN, 0, 0};
  EXPECT_EQ(encode(v, f), DaqError::kRange);
  v.command = {0, 0, 0};
  v.group = 2;
  EXPECT_EQ(encode(v, f), DaqError::kRange);
  std::array<can::Frame, 2> two;
  EXPECT_EQ(encode_valve_commands({0, 0, 0, 0, 0, -1.5}, 0, true, two), DaqError::kRange);

  PositionFrame p;
  p.length_m = {0.99, 1.5, 1.5};
  EXPECT_EQ(encode(p, f), DaqError::kRange);
  p.length_m = {1.5, 2.4, 1.5};
  EXPECT_EQ(encode(p, f), DaqError::kRange);
  p.length_m = {1.5, std::numeric_limits<double>::infinity(), 1.5};
  EXPECT_EQ(encode(p, f), DaqError::kRange);
  p.length_m = {1.5, 1.5, 1.5};
  p.enabled = 0x08;
  EXPECT_EQ(encode(p, f), DaqError::kRange);

  PressureFrame pr;
  pr.pressure_pa = {-1000.0, 0, 0};
  EXPECT_EQ(encode(pr, f), DaqError::kRange);
  pr.pressure_pa = {40e6, 0, 0};
  EXPECT_EQ(encode(pr, f), DaqError::kRange);

  StatusFrame s;
  s.enabled_mask = 0x40;
  EXPECT_EQ(encode(s, f), DaqError::kRange);
  EXPECT_EQ(encode(FaultFrame{0, 16, 0}, f), DaqError::kRange);
  EXPECT_EQ(encode(FaultFrame{0, 1, 6}, f), DaqError::kRange);
  EXPECT_EQ(encode(ControlFrame{static_cast<DaqCommand>(7), 0, 0}, f), DaqError::kRange);
  EXPECT_EQ(f.id, 0x123);
}

TEST(DaqProtocol, DecodeRefusesWrongIdAndWrongDlc) {
  can::Frame f;
  ValveCommandFrame v;
  ASSERT_EQ(encode(v, f), DaqError::kNone);
  PositionFrame p;
  PressureFrame pr;
  StatusFrame s;
  FaultFrame flt;
  ControlFrame c;
  // A valve command is none of the others.
  EXPECT_EQ(decode(f, p), DaqError::kWrongId);
  EXPECT_EQ(decode(f, pr), DaqError::kWrongId);
  EXPECT_EQ(decode(f, s), DaqError::kWrongId);
  EXPECT_EQ(decode(f, flt), DaqError::kWrongId);
  EXPECT_EQ(decode(f, c), DaqError::kWrongId);
  can::Frame other = f;
  other.id = 0x112;
  EXPECT_EQ(decode(other, v), DaqError::kWrongId);
  // Every message with one byte short and one too many.
  const auto check_dlc = [](auto msg) {
    can::Frame g;
    ASSERT_EQ(encode(msg, g), DaqError::kNone);
    decltype(msg) out;
    for (int d : {-1, 1}) {
      can::Frame h = g;
      h.dlc = static_cast<std::uint8_t>(g.dlc + d);
      if (h.dlc > 8) continue;
      EXPECT_EQ(decode(h, out), DaqError::kWrongDlc) << "id " << g.id << " dlc " << int(h.dlc);
    }
  };
  check_dlc(ValveCommandFrame{});
  PositionFrame pos;
  pos.length_m = {1.5, 1.5, 1.5};
  check_dlc(pos);
  check_dlc(PressureFrame{});
  check_dlc(StatusFrame{});
  check_dlc(FaultFrame{});
  check_dlc(ControlFrame{});
  can::Frame empty;
  empty.id = kFaultId;
  EXPECT_EQ(decode(empty, flt), DaqError::kWrongDlc);
}

TEST(DaqProtocol, DecodeRefusesRawValuesOutsideTheirDeclaration) {
  can::Frame f;
  ValveCommandFrame v;
  ASSERT_EQ(encode(v, f), DaqError::kNone);
  can::Frame g = f;
  g.data[0] = 0x00;
  g.data[1] = 0x80;  // −32768
  EXPECT_EQ(decode(g, v), DaqError::kRange);
  g = f;
  g.data[7] = 0x02;  // undeclared flag
  EXPECT_EQ(decode(g, v), DaqError::kRange);

  StatusFrame s;
  ASSERT_EQ(encode(s, f), DaqError::kNone);
  g = f;
  g.data[0] = 9;  // no such state
  EXPECT_EQ(decode(g, s), DaqError::kRange);
  ControlFrame c;
  ASSERT_EQ(encode(c, f), DaqError::kNone);
  g = f;
  g.data[3] = 1;  // reserved byte
  EXPECT_EQ(decode(g, c), DaqError::kRange);
  FaultFrame flt;
  ASSERT_EQ(encode(FaultFrame{0, 1, kFaultActuatorNone}, f), DaqError::kNone);
  g = f;
  g.data[3] = 7;  // no actuator 7
  EXPECT_EQ(decode(g, flt), DaqError::kRange);
}

TEST(DaqProtocol, StaleCountersAreRefusedAndGapsCounted) {
  CounterTracker t;
  ValveCommandFrame v;
  ValveCommandFrame got;
  can::Frame f;
  auto send = [&](std::uint8_t counter) {
    v.counter = counter;
    EXPECT_EQ(encode(v, f), DaqError::kNone);
    return decode(f, got, t);
  };
  EXPECT_EQ(send(250), DaqError::kNone);  // first: fresh
  EXPECT_EQ(send(251), DaqError::kNone);
  EXPECT_EQ(send(251), DaqError::kStale);  // the host's cycle did not advance
  EXPECT_EQ(send(240), DaqError::kStale);  // went back
  EXPECT_EQ(got.counter, 251);             // the refused frames did not overwrite
  EXPECT_EQ(send(2), DaqError::kNone);     // wraps: 252 … 255, 0, 1 lost
  EXPECT_EQ(t.gaps(), 1u);
  EXPECT_EQ(t.lost(), 6u);
  EXPECT_EQ(t.stale(), 2u);
  // A frame that does not decode leaves the tracker alone.
  can::Frame bad = f;
  bad.dlc = 7;
  EXPECT_EQ(decode(bad, got, t), DaqError::kWrongDlc);
  EXPECT_EQ(send(3), DaqError::kNone);
  t.reset();
  EXPECT_EQ(send(3), DaqError::kNone);  // after a reset anything is fresh
  EXPECT_STRNE(to_string(DaqError::kStale), "?");
}

// Random frames into every decoder: each answers one of its declared results, and whatever it
// accepts encodes back to the same payload (decode is exact on what it accepts).
TEST(DaqProtocol, RandomFramesDecodeOrAreRefusedAndAcceptedOnesReencode) {
  std::mt19937 rng(99);
  const std::uint16_t ids[] = {kFaultId,      kControlId,    kValveCommandId0, kValveCommandId1,
                               kPositionId0,  kPositionId1,  kPressureAId0,    kPressureAId1,
                               kPressureBId0, kPressureBId1, kStatusId,        0x123};
  int accepted = 0;
  auto check = [&](const can::Frame& f, auto msg) {
    const DaqError e = decode(f, msg);
    ASSERT_LE(static_cast<int>(e), static_cast<int>(DaqError::kStale));
    if (e != DaqError::kNone) return;
    ++accepted;
    can::Frame g;
    ASSERT_EQ(encode(msg, g), DaqError::kNone) << "id " << f.id;
    EXPECT_TRUE(can::same_payload(f, g)) << "id " << f.id;
  };
  for (int i = 0; i < 20000; ++i) {
    can::Frame f;
    f.id = ids[rng() % std::size(ids)];
    f.dlc = rng() % 3 == 0 ? static_cast<std::uint8_t>(rng() % 9)
                           : (f.id == kFaultId || f.id == kControlId ? 4 : 8);
    for (std::uint8_t k = 0; k < f.dlc; ++k) f.data[k] = static_cast<std::uint8_t>(rng());
    if (rng() % 2) f.data[7] = 0;  // more often inside the declared ranges
    check(f, ValveCommandFrame{});
    check(f, PositionFrame{});
    check(f, PressureFrame{});
    check(f, StatusFrame{});
    check(f, FaultFrame{});
    check(f, ControlFrame{});
  }
  EXPECT_GT(accepted, 1000);
}

TEST(DaqProtocol, EncodeAndDecodeDoNotAllocate) {
  std::array<can::Frame, 2> frames;
  CounterTracker t;
  ValveCommandFrame v;
  int ok = 0;
  test::alloc_counting(true);
  for (int i = 0; i < 1000; ++i) {
    const double u = std::sin(0.01 * i);
    if (encode_valve_commands({u, u, u, -u, -u, -u}, static_cast<std::uint8_t>(i), true, frames) ==
            DaqError::kNone &&
        decode(frames[0], v, t) == DaqError::kNone)
      ++ok;
  }
  test::alloc_counting(false);
  EXPECT_EQ(test::alloc_count(), 0u);
  EXPECT_EQ(ok, 1000);
}

}  // namespace
}  // namespace drivesim::protocol::daq
