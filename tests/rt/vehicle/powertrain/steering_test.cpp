// Rack-and-pinion steering: kinematics (Ackermann from geometry) and the torque path back.
#include "drivesim/vehicle/steering.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "drivesim/vehicle/powertrain_config.hpp"

using namespace drivesim::vehicle;

namespace {

constexpr double kDeg = M_PI / 180.0;

const SteeringParams& steering() {
  static const PowertrainConfig c =
      load_powertrain(std::string(DRIVESIM_SOURCE_DIR) + "/config/powertrain/sedan_2_4l_5at.toml",
                      ChassisGeometry{2.670, 1.55});
  return c.steering;
}

// Manual, frictionless steering: only the kinematic path is left.
SteeringParams bare() {
  SteeringParams p = steering();
  p.assist_nm = Curve{};
  p.column_friction_nm = 0.0;
  p.rack_friction_n = 0.0;
  p.column_damping_nms = 0.0;
  return p;
}

// Intersection of the two wheel axes (lines through the kingpins, perpendicular to the wheel
// planes), front axle at x = 0, kingpins at y = ±d/2.
void axes_intersection(double d, double left, double right, double& x, double& y) {
  // (0, d/2) + t(−sin δl, cos δl) = (0, −d/2) + u(−sin δr, cos δr)
  const double ax = -std::sin(left), ay = std::cos(left);
  const double bx = -std::sin(right), by = std::cos(right);
  const double det = -ax * by + ay * bx;
  const double t = (-d * bx) / det;  // from the 2×2 solve with rhs (0, −d)
  x = t * ax;
  y = 0.5 * d + t * ay;
}

}  // namespace

TEST(Steering, CentreGivesZeroRoadWheelAngles) {
  const SteeringKinematics k = steering_kinematics(steering(), 0.0);
  EXPECT_EQ(k.rack_travel_m, 0.0);
  EXPECT_EQ(k.left_angle_rad, 0.0);
  EXPECT_EQ(k.right_angle_rad, 0.0);
  EXPECT_FALSE(k.at_stop);
}

TEST(Steering, InnerWheelSteersMoreThanTheOuterAndTurnsAreMirrorImages) {
  const SteeringParams& p = steering();
  for (double deg = 5; deg <= 450; deg += 5) {
    const SteeringKinematics l = steering_kinematics(p, deg * kDeg);
    const SteeringKinematics r = steering_kinematics(p, -deg * kDeg);
    EXPECT_GT(l.left_angle_rad, l.right_angle_rad) << deg;  // left turn: left wheel inner
    EXPECT_GT(l.right_angle_rad, 0.0);
    EXPECT_LT(r.right_angle_rad, r.left_angle_rad) << deg;  // right turn: right wheel inner
    EXPECT_NEAR(l.left_angle_rad, -r.right_angle_rad, 1e-12);
    EXPECT_NEAR(l.right_angle_rad, -r.left_angle_rad, 1e-12);
  }
}

TEST(Steering, FullAckermannPutsTheWheelAxesIntersectionOnTheRearAxleLine) {
  SteeringParams p = steering();
  p.ackermann = 1.0;
  const double L = p.wheelbase_m;
  for (double deg : {2.0, 10.0, 45.0, 90.0, 180.0, 270.0, 360.0, 440.0, -90.0, -360.0}) {
    const SteeringKinematics k = steering_kinematics(p, deg * kDeg);
    ASSERT_FALSE(k.at_stop) << deg;
    double x = 0, y = 0;
    axes_intersection(p.kingpin_track_m, k.left_angle_rad, k.right_angle_rad, x, y);
    EXPECT_NEAR(x, -L, 0.01 * L) << deg << " deg at the wheel";
    // The turn centre is on the inside, at the single-track radius L / tan δ0.
    EXPECT_NEAR(y, L / std::tan(k.centre_angle_rad), 0.01 * std::abs(y)) << deg;
  }
  // Parallel steer (0 %) does not meet there; the shipped partial Ackermann lies in between.
  p.ackermann = 0.0;
  const SteeringKinematics par = steering_kinematics(p, 270.0 * kDeg);
  EXPECT_NEAR(par.left_angle_rad, par.right_angle_rad, 1e-12);
  const SteeringKinematics part = steering_kinematics(steering(), 270.0 * kDeg);
  double x = 0, y = 0;
  axes_intersection(steering().kingpin_track_m, part.left_angle_rad, part.right_angle_rad, x, y);
  EXPECT_LT(x, -1.2 * L) << "60 % Ackermann: the axes meet behind the rear axle";
}

TEST(Steering, OverallRatioAtCentreComesFromTheCFactorAndTheArm) {
  const SteeringParams& p = steering();
  EXPECT_NEAR(steering_ratio_at_centre(p), 14.8, 0.1) << "the measured TSX ratio";
  // Small angle: δ ≈ θ / ratio, both wheels.
  const double sw = 2.0 * kDeg;
  const SteeringKinematics k = steering_kinematics(p, sw);
  EXPECT_NEAR(k.centre_angle_rad, sw / steering_ratio_at_centre(p), 1e-6);
  EXPECT_NEAR(k.dleft_dsw, 1.0 / steering_ratio_at_centre(p), 2e-3 / steering_ratio_at_centre(p));
  // Rack travel is the c-factor per revolution.
  EXPECT_NEAR(steering_kinematics(p, 2.0 * M_PI).rack_travel_m * 1000.0, 57.3, 1e-9);
}

TEST(Steering, RackStopLimitsTravelAndAngles) {
  const SteeringParams& p = steering();
  const double lock = p.rack_travel_max_m / p.rack_per_rad_m;
  const SteeringKinematics at = steering_kinematics(p, lock * 1.5);
  EXPECT_TRUE(at.at_stop);
  EXPECT_NEAR(at.rack_travel_m, p.rack_travel_max_m, 1e-15);
  const SteeringKinematics just = steering_kinematics(p, lock * 0.999);
  EXPECT_FALSE(just.at_stop);
  EXPECT_NEAR(at.left_angle_rad, just.left_angle_rad, 0.01);
  EXPECT_EQ(at.dleft_dsw, 0.0) << "the stop takes the tyre load, not the driver";
  EXPECT_GT(at.left_angle_rad, 30.0 * kDeg);
  EXPECT_LT(at.left_angle_rad, 50.0 * kDeg);
  EXPECT_NEAR(2.0 * lock / (2.0 * M_PI), 2.6, 0.1) << "turns lock to lock";
}

TEST(Steering, AligningMomentsCentreTheWheel) {
  // A left turn: tyres push left (F_y > 0), aligning moments turn the wheels back (M_z < 0).
  const SteeringParams& p = steering();
  SteeringInputs in;
  in.steering_wheel_angle_rad = 60.0 * kDeg;
  in.left.aligning_moment_nm = -40.0;
  in.right.aligning_moment_nm = -30.0;
  in.left.lateral_force_n = 2500.0;
  in.right.lateral_force_n = 2000.0;
  const SteeringTorque t = steering_wheel_torque(p, in);
  EXPECT_LT(t.left_kingpin_moment_nm, 0.0);
  EXPECT_LT(t.right_kingpin_moment_nm, 0.0);
  EXPECT_LT(t.tyre_torque_nm, 0.0) << "towards the centre";
  EXPECT_GT(t.driver_torque_nm, 0.0) << "the driver holds the wheel into the turn";
  // Mirror image.
  SteeringInputs m = in;
  m.steering_wheel_angle_rad = -in.steering_wheel_angle_rad;
  m.left = {-in.right.aligning_moment_nm, -in.right.lateral_force_n, 0.0};
  m.right = {-in.left.aligning_moment_nm, -in.left.lateral_force_n, 0.0};
  EXPECT_NEAR(steering_wheel_torque(p, m).driver_torque_nm, -t.driver_torque_nm, 1e-9);
}

TEST(Steering, ManualTorqueIsTheKingpinMomentsThroughTheKinematicRatio) {
  const SteeringParams p = bare();
  SteeringInputs in;
  in.left.aligning_moment_nm = -25.0;
  in.right.aligning_moment_nm = -35.0;
  in.left.lateral_force_n = 1500.0;
  in.right.lateral_force_n = 1800.0;
  const double ml = -25.0 - p.mechanical_trail_m * 1500.0;
  const double mr = -35.0 - p.mechanical_trail_m * 1800.0;
  // At centre: T = −(M_l + M_r) / ratio.
  const SteeringTorque c = steering_wheel_torque(p, in);
  EXPECT_NEAR(c.left_kingpin_moment_nm, ml, 1e-12);
  EXPECT_NEAR(c.driver_torque_nm, -(ml + mr) / steering_ratio_at_centre(p), 1e-9);
  EXPECT_NEAR(c.rack_force_n * p.rack_per_rad_m, c.tyre_torque_nm, 1e-9);
  // Off centre: virtual work with the road-wheel angles differenced numerically.
  for (double deg : {30.0, 120.0, 300.0, -200.0}) {
    in.steering_wheel_angle_rad = deg * kDeg;
    const double h = 1e-6;
    const SteeringKinematics a = steering_kinematics(p, deg * kDeg - h);
    const SteeringKinematics b = steering_kinematics(p, deg * kDeg + h);
    const double work = (ml * (b.left_angle_rad - a.left_angle_rad) +
                         mr * (b.right_angle_rad - a.right_angle_rad)) /
                        (2.0 * h);
    const SteeringTorque t = steering_wheel_torque(p, in);
    EXPECT_NEAR(t.tyre_torque_nm, work, 1e-6 * std::abs(work)) << deg;
    EXPECT_NEAR(t.driver_torque_nm, -work, 1e-6 * std::abs(work)) << deg;
  }
}

TEST(Steering, PowerAssistCarriesMostOfAParkingLoad) {
  const SteeringParams& p = steering();
  SteeringParams manual = p;
  manual.assist_nm = Curve{};
  SteeringInputs in;
  in.steering_wheel_angle_rad = 200.0 * kDeg;
  in.left.aligning_moment_nm = in.right.aligning_moment_nm = -250.0;  // scrubbing at standstill
  const SteeringTorque a = steering_wheel_torque(p, in);
  const SteeringTorque m = steering_wheel_torque(manual, in);
  EXPECT_GT(m.driver_torque_nm, 20.0) << "unassisted parking is heavy";
  EXPECT_LT(a.driver_torque_nm, 0.3 * m.driver_torque_nm);
  EXPECT_GT(a.driver_torque_nm, 0.0);
  // Balance at the pinion: torsion bar + assist(torsion bar) = tyre load.
  EXPECT_NEAR(a.torsion_bar_torque_nm + p.assist_nm(a.torsion_bar_torque_nm), -a.tyre_torque_nm,
              1e-9);
  EXPECT_NEAR(a.assist_torque_nm, p.assist_nm(a.torsion_bar_torque_nm), 1e-9);
  // Assist lost (engine off with a hydraulic pump): manual effort.
  in.assist_scale = 0.0;
  EXPECT_NEAR(steering_wheel_torque(p, in).driver_torque_nm, m.driver_torque_nm, 1e-9);
  // Far beyond the curve the assist saturates and the driver adds one for one.
  in.assist_scale = 1.0;
  in.left.aligning_moment_nm = in.right.aligning_moment_nm = -3000.0;
  const SteeringTorque big = steering_wheel_torque(p, in);
  in.left.aligning_moment_nm = in.right.aligning_moment_nm = -3100.0;
  const SteeringTorque bigger = steering_wheel_torque(p, in);
  EXPECT_NEAR(bigger.driver_torque_nm - big.driver_torque_nm,
              bigger.tyre_torque_nm * -1.0 - big.tyre_torque_nm * -1.0, 1e-9);
}

TEST(Steering, FrictionOpposesTheSteeringMotion) {
  const SteeringParams& p = steering();
  SteeringInputs in;
  in.steering_wheel_angle_rad = 90.0 * kDeg;
  in.left.aligning_moment_nm = in.right.aligning_moment_nm = -20.0;
  in.steering_wheel_rate_radps = 1.0;  // winding on
  const double on = steering_wheel_torque(p, in).driver_torque_nm;
  in.steering_wheel_rate_radps = -1.0;  // returning
  const double off = steering_wheel_torque(p, in).driver_torque_nm;
  in.steering_wheel_rate_radps = 0.0;
  const double hold = steering_wheel_torque(p, in).driver_torque_nm;
  EXPECT_GT(on, hold);
  EXPECT_LT(off, hold);
  EXPECT_GT(on - off, 2.0 * p.column_friction_nm) << "column friction both ways, plus the rack";
}

TEST(Steering, ScrubRadiusPullsTowardsTheBrakedSide) {
  const SteeringParams& p = bare();
  ASSERT_GT(p.scrub_radius_m, 0.0);
  SteeringInputs in;
  in.left.longitudinal_force_n = -4000.0;  // only the left front brakes (split-μ)
  const SteeringTorque t = steering_wheel_torque(p, in);
  EXPECT_GT(t.left_kingpin_moment_nm, 0.0) << "the braked wheel toes out: steers left";
  EXPECT_GT(t.tyre_torque_nm, 0.0) << "the wheel is pulled left";
  in.right.longitudinal_force_n = -4000.0;
  EXPECT_NEAR(steering_wheel_torque(p, in).tyre_torque_nm, 0.0, 1e-12) << "even braking: none";
}

// steering_kinematics takes tan|δ0| from the identity tan(asin q) = q/√(1 − q²) and the two
// Ackermann angles as atan(L·t/den) from one libmvec pair call (at most 4 ulp) instead of
// std::tan and two std::atan2. Against those exact formulas, over the whole rack travel (both
// directions, on the stop too) and the Ackermann range: road-wheel angles within 1e-15 rad
// (measured 3.3e-16: ≈ 3 ulp of the 0.1 … 0.7 rad angles), their derivatives within 4e-15
// relative (measured 1.0e-15).
TEST(Steering, KinematicsMatchTheExactTrigFormulasToAFewUlp) {
  struct Exact {
    double left, right, dleft_ds, dright_ds;
  };
  const auto exact = [](const SteeringParams& p, double sw) {
    double s = std::clamp(p.rack_per_rad_m * sw, -p.rack_travel_max_m, p.rack_travel_max_m);
    const double q = s / p.arm_length_m;
    const double d0 = std::asin(q);
    const double dd0 = 1.0 / (p.arm_length_m * std::sqrt(1.0 - q * q));
    const double a = std::abs(d0), L = p.wheelbase_m, h = 0.5 * p.kingpin_track_m;
    const double t = std::tan(a), lt = L * t;
    const double in_den = L - h * t, out_den = L + h * t;
    const double k = (1.0 + t * t) * L * L;
    const double A = p.ackermann;
    const double in = a + A * (std::atan2(lt, in_den) - a);
    const double out = a + A * (std::atan2(lt, out_den) - a);
    const double din = 1.0 + A * (k / (in_den * in_den + lt * lt) - 1.0);
    const double dout = 1.0 + A * (k / (out_den * out_den + lt * lt) - 1.0);
    if (d0 >= 0.0) return Exact{in, out, din * dd0, dout * dd0};
    return Exact{-out, -in, dout * dd0, din * dd0};
  };
  double max_angle = 0.0, max_rel = 0.0;
  int checked = 0;
  for (double ackermann : {0.0, 0.3, 0.6, 1.0}) {
    SteeringParams p = steering();
    p.ackermann = ackermann;
    const double lock = p.rack_travel_max_m / p.rack_per_rad_m;
    for (int i = -20000; i <= 20000; ++i) {
      const double sw = 1.1 * lock * i / 20000.0;
      const SteeringKinematics k = steering_kinematics(p, sw);
      const Exact e = exact(p, sw);
      max_angle = std::max(
          {max_angle, std::abs(k.left_angle_rad - e.left), std::abs(k.right_angle_rad - e.right)});
      max_rel = std::max({max_rel, std::abs(k.dleft_ds_m - e.dleft_ds) / std::abs(e.dleft_ds),
                          std::abs(k.dright_ds_m - e.dright_ds) / std::abs(e.dright_ds)});
      ++checked;
    }
  }
  std::printf(
      "steering kinematics vs exact tan/atan2 over %d angles: angles ≤ %.2e rad, "
      "derivatives ≤ %.2e relative\n",
      checked, max_angle, max_rel);
  EXPECT_LE(max_angle, 1e-15);
  EXPECT_LE(max_rel, 4e-15);
}
