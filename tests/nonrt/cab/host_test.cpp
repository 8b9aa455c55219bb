// drivesim-cab's pure pieces (nonrt/cab): the cab file's [host] table, calibrated counts →
// shm::DriverInput, the reaction-torque limiter (clamp, slew, safe ramp to zero), the freshness
// watch on the core's state and the instrument panel.

#include "drivesim/cab/host.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "alloc_counter.hpp"
#include "drivesim/cab/cab_file.hpp"
#include "drivesim/config/reader.hpp"

namespace {

using namespace drivesim;

const std::filesystem::path kSeedCab =
    std::filesystem::path(DRIVESIM_SOURCE_DIR) / "config/cab/seed_cab.toml";

const cab::CabFile& seed() {
  static const cab::CabFile f = cab::load_cab_file(kSeedCab);
  return f;
}

constexpr double kSteerLsb = 7.853982 / 20480.0;  // one steering count [rad]
constexpr double kAccelLsb = 1.0 / (3686 - 450);  // one accelerator count [travel]

protocol::CabInputs inputs(std::int32_t steer, std::uint16_t acc, std::uint16_t brake,
                           std::uint16_t clutch = 0, std::uint8_t gear = protocol::kCabGearDrive,
                           std::uint8_t estop = 0) {
  protocol::CabInputs in{};
  in.steering_counts = steer;
  in.accelerator_counts = acc;
  in.brake_counts = brake;
  in.clutch_counts = clutch;
  in.gear = gear;
  in.estop = estop;
  return in;
}

// ---- cab file ----------------------------------------------------------------------------------

TEST(CabFile, SeedFileReadsEveryTable) {
  const cab::CabFile& f = seed();
  EXPECT_EQ(f.link.backend, serial::Backend::kLibserialport);
  EXPECT_EQ(f.link.port.baud, 921600);
  EXPECT_EQ(f.calibration.steering.size(), 3u);
  EXPECT_DOUBLE_EQ(f.host.torque_rate_hz, 1000.0);
  EXPECT_DOUBLE_EQ(f.host.instruments_rate_hz, 50.0);
  EXPECT_DOUBLE_EQ(f.host.torque.max_nm, 8.0);
  EXPECT_DOUBLE_EQ(f.host.torque.slew_nm_per_s, 200.0);
  EXPECT_DOUBLE_EQ(f.host.torque.ramp_down_nm_per_s, 20.0);
  EXPECT_DOUBLE_EQ(f.host.torque.stale_state_ms, 20.0);
}

std::string cab_error(const std::string& host_tables) {
  const std::string text = R"([link]
backend = "termios"
port = "/dev/ttyS9"
baud = 115200
[calibration.steering]
counts = [-100, 100]
angle_rad = [-1.0, 1.0]
[calibration.accelerator]
counts = [0, 100]
travel = [0.0, 1.0]
[calibration.brake]
counts = [0, 100]
travel = [0.0, 1.0]
[calibration.clutch]
counts = [0, 100]
travel = [0.0, 1.0]
)" + host_tables;
  try {
    cab::parse_cab_file(text, "cab.toml");
  } catch (const config::ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(CabFile, RefusesBadHostTablesNamingLineAndKey) {
  const std::string ok =
      "[host]\n[host.torque]\nmax_nm = 5\nslew_nm_per_s = 100\nramp_down_nm_per_s = 10\n";
  EXPECT_EQ(cab_error(ok), "");
  EXPECT_EQ(cab_error(ok + "[emulator]\nanything = 1\n"), "") << "[emulator] is the emulator's";
  const std::string missing = cab_error("");
  EXPECT_NE(missing.find("host"), std::string::npos) << missing;
  const std::string unknown = cab_error(ok + "max_torque = 3\n");
  EXPECT_NE(unknown.find("cab.toml:22:"), std::string::npos) << unknown;
  EXPECT_NE(unknown.find("host.torque.max_torque"), std::string::npos) << unknown;
  const std::string steep =
      cab_error("[host]\n[host.torque]\nmax_nm = 5\nslew_nm_per_s = 10\nramp_down_nm_per_s = 50\n");
  EXPECT_NE(steep.find("host.torque.ramp_down_nm_per_s"), std::string::npos) << steep;
  EXPECT_NE(steep.find("must not exceed slew_nm_per_s"), std::string::npos) << steep;
  const std::string big =
      cab_error("[host]\n[host.torque]\nmax_nm = 50\nslew_nm_per_s = 10\nramp_down_nm_per_s = 5\n");
  EXPECT_NE(big.find("host.torque.max_nm"), std::string::npos) << big;
  const std::string table = cab_error(ok + "[display]\nx = 1\n");
  EXPECT_NE(table.find("display"), std::string::npos) << table;
}

// ---- counts → DriverInput
// ------------------------------------------------------------------------

TEST(DriverInputMapping, SeedCalibrationGivesRadiansAndTravel) {
  const auto& cal = seed().calibration;
  const shm::DriverInput d = cab::to_driver_input(inputs(4096, 2068, 1200, 400), cal, 7, 123);
  EXPECT_EQ(d.seq, 7u);
  EXPECT_EQ(d.source_time_ns, 123);
  EXPECT_NEAR(d.steering_wheel_angle_rad, 4096 * kSteerLsb, 1e-9);  // 90° left
  EXPECT_NEAR(d.steering_wheel_angle_rad, M_PI / 2, 1e-6);
  EXPECT_NEAR(d.throttle, 0.5, 1e-9);  // half-way between 450 and 3686
  EXPECT_NEAR(d.brake, 0.30, 1e-9);
  EXPECT_DOUBLE_EQ(d.clutch, 0.0);
  EXPECT_EQ(d.gear, shm::GearSelector::kDrive);
  EXPECT_EQ(d.flags, 0u);
  // Negative steering is right; dead bands at rest; floor stop and beyond held at 1.
  const shm::DriverInput r = cab::to_driver_input(inputs(-20480, 300, 4095, 4095), cal, 1, 0);
  EXPECT_NEAR(r.steering_wheel_angle_rad, -7.853982, 1e-9);
  EXPECT_DOUBLE_EQ(r.throttle, 0.0);
  EXPECT_DOUBLE_EQ(r.brake, 1.0);
  EXPECT_DOUBLE_EQ(r.clutch, 1.0);
  // Beyond the lock: held at the end value.
  EXPECT_NEAR(cab::to_driver_input(inputs(30000, 0, 0), cal, 1, 0).steering_wheel_angle_rad,
              7.853982, 1e-9);
}

TEST(DriverInputMapping, SensorsOutsideTheirTablesAreFlagged) {
  const auto& cal = seed().calibration;
  std::uint8_t clamped = 0xFF;
  cab::to_driver_input(inputs(100, 2000, 1000, 1000), cal, 1, 0, &clamped);
  EXPECT_EQ(clamped, 0);
  cab::to_driver_input(inputs(-30000, 5000, 1000, 4096), cal, 1, 0, &clamped);
  EXPECT_EQ(clamped,
            protocol::kClampedSteering | protocol::kClampedAccelerator | protocol::kClampedClutch);
}

TEST(DriverInputMapping, SelectorAndEstop) {
  const auto& cal = seed().calibration;
  const shm::GearSelector want[] = {shm::GearSelector::kPark, shm::GearSelector::kReverse,
                                    shm::GearSelector::kNeutral, shm::GearSelector::kDrive};
  for (std::uint8_t g = 0; g <= protocol::kCabGearMax; ++g)
    EXPECT_EQ(cab::to_driver_input(inputs(0, 0, 0, 0, g), cal, 1, 0).gear, want[g]);
  EXPECT_EQ(cab::to_driver_input(inputs(0, 0, 0, 0, 3, 1), cal, 1, 0).flags, shm::kInputEstop);
  EXPECT_EQ(cab::to_driver_input(inputs(0, 0, 0, 0, 9), cal, 1, 0).gear,
            shm::GearSelector::kNeutral);
}

TEST(DriverInputMapping, RoundTripThroughTheInverseIsWithinOneCount) {
  const auto& cal = seed().calibration;
  for (double a = -7.5; a <= 7.5; a += 0.0123) {
    const auto raw = static_cast<std::int32_t>(cal.steering.raw_for(a));
    const shm::DriverInput d = cab::to_driver_input(inputs(raw, 0, 0), cal, 1, 0);
    ASSERT_LE(std::abs(d.steering_wheel_angle_rad - a), 0.5 * kSteerLsb + 1e-12) << a;
  }
  for (double t = 0; t <= 1.0; t += 0.0017) {
    const auto raw = static_cast<std::uint16_t>(cal.accelerator.raw_for(t));
    const shm::DriverInput d = cab::to_driver_input(inputs(0, raw, 0), cal, 1, 0);
    ASSERT_LE(std::abs(d.throttle - t), 0.5 * kAccelLsb + 1e-12) << t;
  }
}

// ---- torque limiter ----------------------------------------------------------------------------

cab::TorqueLimits limits() {
  cab::TorqueLimits l;
  l.max_nm = 8;
  l.slew_nm_per_s = 200;
  l.ramp_down_nm_per_s = 20;
  return l;
}

TEST(TorqueLimiter, FollowsTheCoreWithinTheSlew) {
  cab::TorqueLimiter lim(limits());
  EXPECT_FALSE(lim.enabled());
  double prev = 0;
  for (int i = 1; i <= 25; ++i) {
    const double out = lim.step(5.0, true, 1e-3);
    EXPECT_NEAR(out - prev, 0.2, 1e-12) << i;  // 200 N·m/s · 1 ms
    prev = out;
  }
  EXPECT_NEAR(lim.command_nm(), 5.0, 1e-12);
  EXPECT_TRUE(lim.enabled());
  EXPECT_NEAR(lim.step(5.1, true, 1e-3), 5.1, 1e-12);  // small changes pass as they are
  EXPECT_FALSE(lim.limited());
  // Down and through zero at the same rate.
  for (int i = 0; i < 200; ++i) lim.step(-5.0, true, 1e-3);
  EXPECT_NEAR(lim.command_nm(), -5.0, 1e-12);
}

TEST(TorqueLimiter, ClampsToTheMaximumBothWays) {
  cab::TorqueLimiter lim(limits());
  for (int i = 0; i < 100; ++i) lim.step(30.0, true, 1e-3);
  EXPECT_DOUBLE_EQ(lim.command_nm(), 8.0);
  EXPECT_TRUE(lim.limited());
  for (int i = 0; i < 200; ++i) lim.step(-1e6, true, 1e-3);
  EXPECT_DOUBLE_EQ(lim.command_nm(), -8.0);
  cab::TorqueLimits g = limits();
  g.gain = 0.5;
  cab::TorqueLimiter half(g);
  for (int i = 0; i < 100; ++i) half.step(6.0, true, 1e-3);
  EXPECT_NEAR(half.command_nm(), 3.0, 1e-12);
}

TEST(TorqueLimiter, RampsToZeroWhenTheCoreIsNotLiveThenDisables) {
  cab::TorqueLimiter lim(limits());
  for (int i = 0; i < 100; ++i) lim.step(8.0, true, 1e-3);
  ASSERT_DOUBLE_EQ(lim.command_nm(), 8.0);
  // Stale core: 20 N·m/s whatever the (frozen) torque says.
  for (int i = 0; i < 100; ++i) lim.step(8.0, false, 1e-3);
  EXPECT_NEAR(lim.command_nm(), 6.0, 1e-9);
  EXPECT_TRUE(lim.ramping_down());
  EXPECT_TRUE(lim.enabled());
  EXPECT_EQ(cab::torque_command(lim, 42).enable, 1);
  int steps = 100;
  while (lim.enabled() && steps < 1000) {
    lim.step(8.0, false, 1e-3);
    ++steps;
  }
  EXPECT_NEAR(steps, 400, 1) << "8 N·m at 20 N·m/s: 0.4 s";
  EXPECT_DOUBLE_EQ(lim.command_nm(), 0.0);
  EXPECT_FALSE(lim.ramping_down());
  const protocol::TorqueCommand off = cab::torque_command(lim, 42);
  EXPECT_EQ(off.enable, 0);
  EXPECT_EQ(off.torque_nm_x1000, 0);
  EXPECT_EQ(off.echo_seq, 42);
  // Live again: from zero, slewed.
  EXPECT_NEAR(lim.step(8.0, true, 1e-3), 0.2, 1e-12);
  EXPECT_TRUE(lim.enabled());
}

TEST(TorqueLimiter, NonFiniteTorqueAndLateStepsAreSafe) {
  cab::TorqueLimiter lim(limits());
  for (int i = 0; i < 100; ++i) lim.step(4.0, true, 1e-3);
  lim.step(std::nan(""), true, 1e-3);  // a NaN from the core is "not live": ramp
  EXPECT_NEAR(lim.command_nm(), 4.0 - 0.02, 1e-12);
  lim.step(std::numeric_limits<double>::infinity(), true, 1e-3);
  EXPECT_NEAR(lim.command_nm(), 4.0 - 0.04, 1e-12);
  // A loop that stalled for 5 s moves at most 0.1 s worth.
  lim.step(-8.0, true, 5.0);
  EXPECT_DOUBLE_EQ(lim.command_nm(), -8.0);  // 0.1 s · 200 N·m/s covers the 11.96 N·m
  cab::TorqueLimiter fresh(limits());
  fresh.step(8.0, true, 5.0);
  EXPECT_NEAR(fresh.command_nm(), 8.0, 1e-12);  // 0.1 s · 200 N·m/s = 20 ≥ 8: clamped
  fresh.step(8.0, true, std::nan(""));
  EXPECT_NEAR(fresh.command_nm(), 8.0, 1e-12);
  fresh.step(-8.0, true, -1.0);
  EXPECT_NEAR(fresh.command_nm(), 8.0, 1e-12);  // negative dt: no step
  // The wire value of the largest command fits.
  EXPECT_EQ(cab::torque_command(fresh, 0).torque_nm_x1000, 8000);
}

TEST(TorqueLimiter, StepsAllocateNothing) {
  cab::TorqueLimiter lim(limits());
  cab::StateWatch w(20'000'000);
  shm::VehicleState vs{};
  protocol::Instruments ins{};
  test::alloc_counting(true);
  for (int i = 0; i < 1000; ++i) {
    const bool fresh = w.update(true, static_cast<std::uint64_t>(i), i * 1'000'000LL);
    lim.step(std::sin(i * 0.01) * 10, fresh, 1e-3);
    (void)cab::torque_command(lim, static_cast<std::uint16_t>(i));
    (void)cab::instruments_from_state(vs, fresh, 3, 0, ins);
  }
  test::alloc_counting(false);
  EXPECT_EQ(test::alloc_count(), 0u);
}

// ---- state watch, instruments
// ----------------------------------------------------------------------

TEST(StateWatch, FreshWhileTheTickAdvances) {
  cab::StateWatch w(20'000'000);
  EXPECT_FALSE(w.update(false, 0, 0)) << "never written";
  EXPECT_TRUE(w.update(true, 1, 1'000'000));
  EXPECT_TRUE(w.update(true, 1, 21'000'000)) << "exactly stale_state_ms: still fresh";
  EXPECT_FALSE(w.update(true, 1, 21'000'001)) << "tick frozen";
  EXPECT_TRUE(w.update(true, 2, 22'000'000));
  EXPECT_TRUE(w.update(false, 2, 30'000'000)) << "a busy read is not staleness by itself";
  EXPECT_FALSE(w.update(false, 2, 50'000'000));
}

TEST(Instruments, FromTheVehicleState) {
  shm::VehicleState vs{};
  vs.vx_mps = 3;
  vs.vy_mps = -4;
  vs.engine_speed_radps = 104.72;
  vs.gear = 3;
  protocol::Instruments ins{};
  ASSERT_TRUE(cab::instruments_from_state(vs, true, protocol::kCabGearDrive, 0, ins));
  EXPECT_EQ(ins.speed_mps_x100, 500);
  EXPECT_EQ(ins.engine_speed_radps_x10, 1047);
  EXPECT_EQ(ins.selector, protocol::kCabGearDrive);
  EXPECT_EQ(ins.gear, 3);
  EXPECT_EQ(ins.lamps, 0);
  EXPECT_TRUE(protocol::cab_valid(ins));
  vs.status = shm::kStateEstop | shm::kStateInputTimeout | shm::kStateModelFault;
  vs.gear = 12;
  ASSERT_TRUE(cab::instruments_from_state(vs, true, 1, protocol::kCabButtonHazard, ins));
  EXPECT_EQ(ins.gear, 9);
  EXPECT_EQ(ins.lamps, protocol::kLampEstop | protocol::kLampParkingBrake |
                           protocol::kLampCheckEngine | protocol::kLampIndicatorLeft |
                           protocol::kLampIndicatorRight);
  vs.status = 0;
  ASSERT_TRUE(cab::instruments_from_state(vs, false, 3, protocol::kCabButtonHighBeam, ins));
  EXPECT_EQ(ins.speed_mps_x100, 0) << "a core that is not live shows standstill";
  EXPECT_EQ(ins.lamps, protocol::kLampCheckEngine | protocol::kLampHighBeam);
  vs.vx_mps = 1e9;  // pinned at full scale, not refused
  ASSERT_TRUE(cab::instruments_from_state(vs, true, 3, 0, ins));
  EXPECT_EQ(ins.speed_mps_x100, 65535);
  vs.vx_mps = std::nan("");
  EXPECT_FALSE(cab::instruments_from_state(vs, true, 3, 0, ins));
}

}  // namespace

namespace {

TEST(CabFile, PedalFeelIsOptionalAndScaled) {
  const auto& pf = seed().host.pedal_feel;
  ASSERT_TRUE(pf.has_value());
  EXPECT_EQ(pf->accelerator.preload_n_x10, 200);
  EXPECT_EQ(pf->brake.stiffness_n_per_m, 12000);
  EXPECT_EQ(pf->clutch.friction_n_x10, 100);
  EXPECT_TRUE(protocol::cab_valid(*pf));
  const std::string ok =
      "[host]\n[host.torque]\nmax_nm = 5\nslew_nm_per_s = 100\nramp_down_nm_per_s = 10\n";
  EXPECT_EQ(cab_error(ok), "");
  const std::string half =
      cab_error(ok +
                "[host.pedal_feel.accelerator]\npreload_n = 1\n"
                "stiffness_n_per_m = 1\ndamping_ns_per_m = 1\nfriction_n = 1\n");
  EXPECT_NE(half.find("host.pedal_feel.brake"), std::string::npos) << half;
}

}  // namespace
