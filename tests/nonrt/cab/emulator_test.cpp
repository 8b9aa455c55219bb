// drivesim-cab-emu's firmware pieces (nonrt/cab_emu/emulator.hpp): the [emulator] settings, the
// encoders (the calibration inverted, seeded noise), the host watchdog, the status frame.

#include "drivesim/cab_emu/emulator.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "alloc_counter.hpp"
#include "drivesim/cab/cab_file.hpp"
#include "drivesim/cab/host.hpp"
#include "drivesim/config/reader.hpp"

namespace {

using namespace drivesim;

const std::filesystem::path kSeedCab =
    std::filesystem::path(DRIVESIM_SOURCE_DIR) / "config/cab/seed_cab.toml";

const protocol::CabCalibration& cal() {
  static const protocol::CabCalibration c = cab::load_cab_file(kSeedCab).calibration;
  return c;
}

TEST(EmulatorSettings, SeedFileAndRefusals) {
  const cab_emu::EmulatorSettings s = cab_emu::load_emulator_settings(kSeedCab);
  EXPECT_DOUBLE_EQ(s.cycle_hz, 1000);
  EXPECT_DOUBLE_EQ(s.status_hz, 10);
  EXPECT_DOUBLE_EQ(s.host_timeout_ms, 50);
  EXPECT_DOUBLE_EQ(s.model.wheel.inertia_kgm2, 0.05);
  EXPECT_DOUBLE_EQ(s.model.wheel.breakaway_nm, 0.4);
  EXPECT_DOUBLE_EQ(s.model.hands.stiffness_nm_per_rad, 200);
  EXPECT_DOUBLE_EQ(s.noise.pedal_counts, 1.5);
  EXPECT_EQ(s.noise.seed, 1u);
  const auto error = [](const std::string& text) -> std::string {
    try {
      cab_emu::read_emulator_settings(config::Document::parse(text, "cab.toml"));
    } catch (const config::ConfigError& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_EQ(error(""), "") << "no [emulator]: the defaults";
  const std::string unknown = error("[emulator]\n[emulator.wheel]\nmass = 3\n");
  EXPECT_NE(unknown.find("cab.toml:3:"), std::string::npos) << unknown;
  EXPECT_NE(unknown.find("emulator.wheel.mass"), std::string::npos) << unknown;
  const std::string friction = error("[emulator.wheel]\ncoulomb_nm = 1\nbreakaway_nm = 0.5\n");
  EXPECT_NE(friction.find("at least coulomb_nm"), std::string::npos) << friction;
  EXPECT_NE(error("[emulator]\ncycle_hz = 0\n").find("emulator.cycle_hz"), std::string::npos);
}

TEST(Encoders, NoiselessCountsCalibrateBackWithinOneCount) {
  cab_emu::EncoderNoise none;
  cab_emu::Encoders enc(cal(), none);
  for (double a = -7.0; a <= 7.0; a += 0.37) {
    const protocol::CabInputs in = enc.sample(a, a / 14 + 0.5, 0.7, 0.0);
    const shm::DriverInput d = cab::to_driver_input(in, cal(), 1, 0);
    EXPECT_NEAR(d.steering_wheel_angle_rad, a, 0.5 * 7.853982 / 20480 + 1e-12);
    EXPECT_NEAR(d.throttle, a / 14 + 0.5, 0.5 / 3236 + 1e-12);
    EXPECT_NEAR(d.brake, 0.7, 0.5 * 0.25 / 900 + 1e-12);  // 0.60 … 0.85 over 900 counts
    EXPECT_DOUBLE_EQ(d.clutch, 0.0);
  }
}

TEST(Encoders, NoiseIsSeededAndOfTheGivenSize) {
  cab_emu::EncoderNoise n;
  n.steering_counts = 2.0;
  n.pedal_counts = 3.0;
  n.seed = 7;
  cab_emu::Encoders a(cal(), n), b(cal(), n);
  n.seed = 8;
  cab_emu::Encoders c(cal(), n);
  const std::int64_t centre = cal().steering.raw_for(1.0);
  double sum = 0, sum2 = 0;
  bool differs = false;
  constexpr int kN = 20000;
  for (int i = 0; i < kN; ++i) {
    const protocol::CabInputs x = a.sample(1.0, 0.5, 0, 0), y = b.sample(1.0, 0.5, 0, 0),
                              z = c.sample(1.0, 0.5, 0, 0);
    ASSERT_EQ(x.steering_counts, y.steering_counts);
    ASSERT_EQ(x.accelerator_counts, y.accelerator_counts);
    differs |= x.steering_counts != z.steering_counts;
    const double e = static_cast<double>(x.steering_counts - centre);
    sum += e;
    sum2 += e * e;
  }
  EXPECT_TRUE(differs);
  const double mean = sum / kN, sd = std::sqrt(sum2 / kN - mean * mean);
  EXPECT_NEAR(mean, 0.0, 0.1);
  EXPECT_NEAR(sd, std::sqrt(4.0 + 1.0 / 12), 0.1);  // σ plus the rounding's
}

protocol::CabFrame torque_frame(double nm, bool enable) {
  protocol::TorqueCommand t{};
  protocol::torque_to_wire(nm, t.torque_nm_x1000);
  t.enable = enable ? 1 : 0;
  return {0, t};
}

TEST(CabFirmware, HostWatchdogRampsTheMotorToZero) {
  cab_emu::EmulatorSettings s = cab_emu::load_emulator_settings(kSeedCab);
  cab_emu::CabFirmware fw(s, cal());
  shm::DriverInput drv{};
  drv.gear = shm::GearSelector::kDrive;
  std::int64_t t = 0;
  fw.cycle(drv, true, t, 1e-3);
  EXPECT_TRUE(fw.host_timeout()) << "no torque command yet";
  EXPECT_EQ(fw.motor_command_nm(), 0.0);
  EXPECT_TRUE(fw.status(t, 0).status & protocol::kCabStatusHostTimeout);
  fw.on_frame(torque_frame(3.0, true), t);
  t += 1'000'000;
  fw.cycle(drv, true, t, 1e-3);
  EXPECT_FALSE(fw.host_timeout());
  EXPECT_DOUBLE_EQ(fw.motor_command_nm(), 3.0);
  const protocol::CabStatus on = fw.status(t, 0);
  EXPECT_TRUE(on.status & protocol::kCabStatusMotorEnabled);
  EXPECT_FALSE(on.status & protocol::kCabStatusHostTimeout);
  EXPECT_TRUE(protocol::cab_valid(on));
  // Silence: 50 ms later the watchdog trips and the motor ramps at 100 N·m/s: 30 ms to zero.
  for (int i = 0; i < 49; ++i) fw.cycle(drv, true, t += 1'000'000, 1e-3);  // to 50 ms
  EXPECT_FALSE(fw.host_timeout());
  fw.cycle(drv, true, t += 1'000'000, 1e-3);
  EXPECT_TRUE(fw.host_timeout());
  EXPECT_NEAR(fw.motor_command_nm(), 2.9, 1e-9);
  for (int i = 0; i < 29; ++i) fw.cycle(drv, true, t += 1'000'000, 1e-3);
  EXPECT_NEAR(fw.motor_command_nm(), 0.0, 1e-9);
  EXPECT_TRUE(fw.status(t, 0).status & protocol::kCabStatusHostTimeout);
  // Disabled by the host: no torque at once.
  fw.on_frame(torque_frame(3.0, false), t);
  fw.cycle(drv, true, t += 1'000'000, 1e-3);
  EXPECT_EQ(fw.motor_command_nm(), 0.0);
}

TEST(CabFirmware, SamplesTheDriverThroughTheWheelAndCountsHostFrames) {
  cab_emu::EmulatorSettings s = cab_emu::load_emulator_settings(kSeedCab);
  s.noise = {};
  cab_emu::CabFirmware fw(s, cal());
  shm::DriverInput drv{};
  drv.steering_wheel_angle_rad = 0.8;
  drv.throttle = 0.35;
  drv.brake = 0;
  drv.gear = shm::GearSelector::kReverse;
  drv.flags = shm::kInputEstop;
  protocol::CabInputs in{};
  std::int64_t t = 5'000'000'000;
  test::alloc_counting(true);
  for (int i = 0; i < 2000; ++i) in = fw.cycle(drv, true, t += 1'000'000, 1e-3);
  test::alloc_counting(false);
  EXPECT_EQ(test::alloc_count(), 0u);
  EXPECT_TRUE(protocol::cab_valid(in));
  const shm::DriverInput d = cab::to_driver_input(in, cal(), 1, 0);
  // The hands hold the wheel at the wanted angle, within the break-away band (no motor torque).
  EXPECT_NEAR(d.steering_wheel_angle_rad, 0.8, 0.4 / 200 + 7.853982 / 20480);
  EXPECT_NEAR(d.throttle, 0.35, 0.5 / 3236 + 1e-12);
  EXPECT_EQ(d.gear, shm::GearSelector::kReverse);
  EXPECT_EQ(d.flags, shm::kInputEstop);
  EXPECT_EQ(in.cab_time_us, 1'999'000u) << "µs since the first cycle";
  protocol::Instruments ins{};
  ins.speed_mps_x100 = 1234;
  fw.on_frame({1, ins}, t);
  fw.on_frame({2, protocol::HostControl{protocol::kCabCommandClearFaults, 0, 0}}, t);
  EXPECT_EQ(fw.host().instruments.speed_mps_x100, 1234);
  EXPECT_EQ(fw.host().instrument_frames, 1u);
  EXPECT_EQ(fw.host().control_frames, 1u);
  const protocol::CabStatus st = fw.status(t, 3);
  EXPECT_EQ(st.rx_errors, 3);
  EXPECT_EQ(st.uptime_ms, 1999u);
  EXPECT_EQ(st.firmware_version, 1);
}

}  // namespace

#include "drivesim/cab_emu/round_trip.hpp"
#include "drivesim/serial/cab_link.hpp"
#include "drivesim/serial/pty_master.hpp"

namespace {

TEST(RoundTrip, FirstEchoOfASentSeqCounts) {
  drivesim::cab_emu::RoundTrip rt;
  EXPECT_EQ(rt.percentile_us(0.5), 0.0);
  for (int i = 0; i < 100; ++i) rt.sent(static_cast<std::uint16_t>(i), i * 1'000'000LL);
  for (int i = 0; i < 100; ++i) {
    rt.echoed(static_cast<std::uint16_t>(i),
              i * 1'000'000LL + 1'000'000 + (i == 99 ? 5'000'000 : 0));
    rt.echoed(static_cast<std::uint16_t>(i), i * 1'000'000LL + 9'000'000);  // repeated echo
  }
  rt.echoed(500, 0);  // never sent
  EXPECT_EQ(rt.count(), 100u);
  EXPECT_DOUBLE_EQ(rt.percentile_us(0.5), 1010.0);  // 1 ms in the 1000 … 1010 µs bin
  EXPECT_DOUBLE_EQ(rt.percentile_us(0.99), 1010.0);
  EXPECT_DOUBLE_EQ(rt.percentile_us(1.0), 6010.0);
  EXPECT_DOUBLE_EQ(rt.max_us(), 6000.0);
}

TEST(CabLinkSeq, LastTxSeqNamesTheFrameJustSent) {
  auto pty = std::make_unique<drivesim::serial::PtyMaster>();
  std::string err;
  ASSERT_TRUE(pty->create(&err)) << err;
  drivesim::serial::PortSettings s;
  s.path = pty->slave_path();
  drivesim::serial::CabLink link(std::move(pty), s);
  ASSERT_TRUE(link.open(0, &err)) << err;
  EXPECT_EQ(link.last_tx_seq(), 0u);
  drivesim::protocol::CabInputs in{};
  for (std::uint16_t i = 0; i < 3; ++i) {
    link.send(in, 1'000'000);
    EXPECT_EQ(link.last_tx_seq(), i);
  }
}

}  // namespace
