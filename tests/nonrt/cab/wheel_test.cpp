// drivesim-cab-emu's steering mechanics (nonrt/cab_emu/wheel.hpp): inertia, viscous and Coulomb
// friction, static break-away, the motor's lag and clip, the driver's hands, the end stops.

#include "drivesim/cab_emu/wheel.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "alloc_counter.hpp"

namespace {

using namespace drivesim::cab_emu;

WheelModel frictionless() {
  WheelModel m;
  m.wheel.inertia_kgm2 = 0.05;
  m.wheel.viscous_nms_per_rad = 0;
  m.wheel.coulomb_nm = 0;
  m.wheel.breakaway_nm = 0;
  m.wheel.lock_rad = 1e3;
  m.wheel.motor_time_constant_s = 0;
  return m;
}

WheelInput motor(double nm) {
  WheelInput in;
  in.motor_command_nm = nm;
  in.hands_on = false;
  return in;
}

WheelState run(const WheelModel& m, WheelState s, const WheelInput& in, double t_s,
               double dt = 1e-3) {
  const int n = static_cast<int>(std::lround(t_s / dt));
  for (int i = 0; i < n; ++i) s = step_wheel(m, s, in, dt);
  return s;
}

TEST(WheelModel, ConstantTorqueAcceleratesTheInertia) {
  const WheelModel m = frictionless();
  const WheelState s = run(m, {}, motor(1.0), 0.5);
  // α = τ/J = 20 rad/s²: ω = 10 rad/s, θ = α t²/2 = 2.5 rad after 0.5 s.
  EXPECT_NEAR(s.rate_radps, 10.0, 1e-9);
  EXPECT_NEAR(s.angle_rad, 2.5, 2.5 * 1e-3);
  EXPECT_NEAR(run(m, {}, motor(-0.5), 0.5).angle_rad, -1.25, 1.25 * 1e-3);
}

TEST(WheelModel, SlidingFrictionAndViscousDamping) {
  WheelModel m = frictionless();
  m.wheel.coulomb_nm = 0.25;
  m.wheel.breakaway_nm = 0.4;
  // Moving: α = (1 − 0.25)/0.05 = 15 rad/s².
  WheelState s = run(m, {}, motor(1.0), 0.5);
  EXPECT_NEAR(s.rate_radps, 7.5, 1e-6);
  EXPECT_NEAR(s.angle_rad, 1.875, 1.875 * 2e-3);
  // Viscous: terminal rate (τ − coulomb)/c; time constant J/c = 0.5 s, so 10 s is settled.
  m.wheel.viscous_nms_per_rad = 0.1;
  s = run(m, {}, motor(1.0), 10.0);
  EXPECT_NEAR(s.rate_radps, 7.5, 1e-3);
}

TEST(WheelModel, StaticFrictionHoldsBelowBreakAway) {
  WheelModel m = frictionless();
  m.wheel.coulomb_nm = 0.25;
  m.wheel.breakaway_nm = 0.4;
  WheelState s = run(m, {}, motor(0.39), 2.0);
  EXPECT_EQ(s.angle_rad, 0.0);
  EXPECT_EQ(s.rate_radps, 0.0);
  s = run(m, s, motor(-0.39), 2.0);
  EXPECT_EQ(s.angle_rad, 0.0);
  // Above break-away it moves, at (τ − coulomb)/J = 4 rad/s².
  s = run(m, s, motor(0.45), 1.0);
  EXPECT_NEAR(s.rate_radps, 4.0, 1e-6);
  // Let go: sliding friction stops it (5 rad/s²) and never turns it back.
  s = run(m, s, motor(0.0), 0.79);
  EXPECT_GT(s.rate_radps, 0.0);
  s = run(m, s, motor(0.0), 0.2);
  EXPECT_EQ(s.rate_radps, 0.0);
  const double stopped_at = s.angle_rad;
  EXPECT_NEAR(stopped_at, 2.0 + 4.0 * 4.0 / (2 * 5.0), 0.01);  // 2 m … + v²/(2a)
  s = run(m, s, motor(0.0), 1.0);
  EXPECT_EQ(s.angle_rad, stopped_at);
}

TEST(WheelModel, TheDriversHandsHoldTheWheelAgainstTheMotor) {
  WheelModel m;  // the shipped defaults: friction, motor lag, hands 200 N·m/rad
  WheelInput in;
  in.hands_on = true;
  in.hand_target_rad = 0.5;
  in.motor_command_nm = 2.0;
  const WheelState s = run(m, {}, in, 3.0);
  // At rest the wheel sits where the hands balance the motor, within the break-away band.
  EXPECT_NEAR(s.angle_rad, 0.5 + 2.0 / 200.0, m.wheel.breakaway_nm / 200.0 + 1e-6);
  EXPECT_NEAR(s.rate_radps, 0.0, 1e-6);
  EXPECT_NEAR(hand_torque(m.hands, in, s), -2.0, m.wheel.breakaway_nm + 1e-6);
  // Hands off: the motor turns it until the end stop holds it.
  in.hands_on = false;
  const WheelState e = run(m, s, in, 5.0);
  EXPECT_NEAR(e.angle_rad, m.wheel.lock_rad + 2.0 / m.wheel.end_stop_nm_per_rad,
              m.wheel.breakaway_nm / m.wheel.end_stop_nm_per_rad + 1e-3);
}

TEST(WheelModel, MotorLagAndClip) {
  WheelModel m = frictionless();
  m.wheel.motor_time_constant_s = 0.002;
  m.wheel.motor_max_nm = 12;
  WheelState s = step_wheel(m, {}, motor(5.0), 0.002);
  EXPECT_NEAR(s.motor_nm, 5.0 * (1 - std::exp(-1.0)), 1e-9);  // one time constant: 63 %
  EXPECT_FALSE(s.motor_clipped);
  s = run(m, {}, motor(40.0), 0.05);
  EXPECT_NEAR(s.motor_nm, 12.0, 1e-6);
  EXPECT_TRUE(s.motor_clipped);
  s = step_wheel(m, s, motor(std::nan("")), 0.001);  // a NaN command is no torque
  EXPECT_LT(s.motor_nm, 12.0);
  EXPECT_TRUE(std::isfinite(s.angle_rad));
  const WheelState same = step_wheel(m, s, motor(1.0), 0.0);
  EXPECT_EQ(same.angle_rad, s.angle_rad);
  EXPECT_EQ(same.motor_nm, s.motor_nm);
}

TEST(WheelModel, StepIsPureAndAllocatesNothing) {
  const WheelModel m;
  WheelInput in;
  in.hand_target_rad = 1.0;
  in.motor_command_nm = -3.0;
  WheelState a{}, b{};
  drivesim::test::alloc_counting(true);
  for (int i = 0; i < 2000; ++i) {
    a = step_wheel(m, a, in, 1e-3);
    b = step_wheel(m, b, in, 1e-3);
  }
  drivesim::test::alloc_counting(false);
  EXPECT_EQ(drivesim::test::alloc_count(), 0u);
  EXPECT_EQ(a.angle_rad, b.angle_rad);
  EXPECT_EQ(a.rate_radps, b.rate_radps);
}

}  // namespace
