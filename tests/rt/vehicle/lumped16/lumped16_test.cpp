// The lumped 16-DOF model (rt/vehicle/lumped16) against physics on the shipped 2007 Acura TSX
// file: static wheel loads, the linear-range yaw-rate gain against the single-track model built
// from the same parameters, straight braking to rest and holding, and zero heap allocation in
// step(). Each test states what it expects. No timing assertions.

#include "drivesim/vehicle/lumped16.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "alloc_counter.hpp"
#include "drivesim/config/reader.hpp"
#include "drivesim/vehicle/steering.hpp"
#include "step_variants.hpp"

namespace {

using namespace drivesim::vehicle;
namespace road = drivesim::road;

constexpr double kG = 9.80665;  // [m/s²]
constexpr double kDt = 0.001;   // [s]

const Lumped16Model& tsx() {
  static const Lumped16Model m =
      load_lumped16(DRIVESIM_SOURCE_DIR "/config/vehicles/acura_tsx_lumped16.toml");
  return m;
}

const road::Road& flat() {
  static const road::Road r;
  return r;
}

void run(Lumped16State& s, const Lumped16Inputs& in, double seconds) {
  const long n = std::lround(seconds / kDt);
  for (long i = 0; i < n; ++i) {
    ASSERT_EQ(step(tsx(), s, in, flat(), kDt), StepStatus::kOk) << "t = " << s.time_s;
  }
}

double load_sum(const Lumped16State& s) {
  double f = 0;
  for (double l : s.wheel_load_n) f += l;
  return f;
}

constexpr double kDegPerG = kG * 180.0 / M_PI;  // rad/(m/s²) → deg/g

// The shipped vehicle file with text replacements, written next to the temp dir (tyre and power
// train paths made absolute) and loaded. Returns the path for error checks.
std::filesystem::path modified_file(std::vector<std::pair<std::string, std::string>> edits) {
  std::ifstream f(DRIVESIM_SOURCE_DIR "/config/vehicles/acura_tsx_lumped16.toml");
  std::stringstream ss;
  ss << f.rdbuf();
  std::string text = ss.str();
  const std::string cfg = DRIVESIM_SOURCE_DIR "/config";
  edits.insert(edits.begin(), {{"\"../tires/", "\"" + cfg + "/tires/"},
                               {"\"../powertrain/", "\"" + cfg + "/powertrain/"}});
  for (const auto& [a, b] : edits) {
    const auto at = text.find(a);
    EXPECT_NE(at, std::string::npos) << a;
    if (at != std::string::npos) text.replace(at, a.size(), b);
  }
  const std::filesystem::path tmp =
      std::filesystem::temp_directory_path() / "drivesim_lumped16_modified.toml";
  std::ofstream o(tmp);
  o << text;
  return tmp;
}

// The ConfigError message of loading `file` ("" if it loads).
std::string load_error(const std::filesystem::path& file) {
  try {
    (void)load_lumped16(file);
  } catch (const drivesim::config::ConfigError& e) {
    return e.what();
  }
  return "";
}

// Least-squares line y = slope·x + intercept.
struct LineFit {
  double sx = 0, sy = 0, sxx = 0, sxy = 0, n = 0;
  void add(double x, double y) { sx += x, sy += y, sxx += x * x, sxy += x * y, n += 1; }
  double slope() const { return (n * sxy - sx * sy) / (n * sxx - sx * sx); }
  double intercept() const { return (sy - slope() * sx) / n; }
};

// Throttle PI holding a target speed in D (test-local driver).
struct SpeedHold {
  double integral = 0.0;
  double throttle(double target_mps, double speed_mps, double dt) {
    const double e = target_mps - speed_mps;
    integral = std::clamp(integral + 0.1 * e * dt, 0.0, 0.6);
    return std::clamp(integral + 0.3 * e, 0.0, 1.0);
  }
};

}  // namespace

TEST(Lumped16, LoadsTheShippedFileWithDerivedStaticFigures) {
  const Lumped16Model& m = tsx();
  EXPECT_DOUBLE_EQ(m.mass_kg, 1619.0);
  EXPECT_NEAR(m.d.sprung_mass_kg, 1619.0 - 2 * (45.0 + 40.0), 1e-9);
  EXPECT_GT(m.d.sprung_cg_height_m, m.cg_height_m);  // the wheels sit below the total CG
}

TEST(Lumped16, StaticEquilibriumLoadsSumToWeightAndSplitByCgPosition) {
  const Lumped16Model& m = tsx();
  Lumped16State s = initial_lumped16_state(m, flat(), 0, 0, 0, 0, Selector::P);
  // Disturb the start so the test sees a settling, not the designed initial state.
  s.x(kLZ) += 0.02;
  s.x(kLRoll) = 0.01;
  Lumped16Inputs in;
  in.selector = Selector::P;
  run(s, in, 4.0);
  const double w = m.mass_kg * kG;
  const double L = m.cg_to_front_m + m.cg_to_rear_m;
  const double front = s.wheel_load_n[kFl] + s.wheel_load_n[kFr];
  const double rear = s.wheel_load_n[kRl] + s.wheel_load_n[kRr];
  std::printf(
      "static loads FL %.1f FR %.1f RL %.1f RR %.1f N, sum %.1f N (m·g %.1f N), "
      "front share %.4f (b/L %.4f)\n",
      s.wheel_load_n[0], s.wheel_load_n[1], s.wheel_load_n[2], s.wheel_load_n[3], load_sum(s), w,
      front / (front + rear), m.cg_to_rear_m / L);
  EXPECT_NEAR(load_sum(s), w, 0.005 * w);
  EXPECT_NEAR(front / (front + rear), m.cg_to_rear_m / L, 0.02 * m.cg_to_rear_m / L);
  EXPECT_NEAR(rear / (front + rear), m.cg_to_front_m / L, 0.02 * m.cg_to_front_m / L);
  EXPECT_NEAR(s.wheel_load_n[kFl], s.wheel_load_n[kFr], 1.0);  // symmetric after settling
  EXPECT_LT(std::abs(s.x(kLVx)), 1e-3);
  EXPECT_LT(std::abs(s.x(kLVz)), 1e-3);
  // At rest the specific force at the driver's head is +g up.
  const Eigen::Vector3d f = specific_force_at(s, Eigen::Vector3d(0.2, 0.37, 0.6));
  EXPECT_NEAR(f.z(), kG, 0.01);
  EXPECT_NEAR(f.x(), 0.0, 0.01);
}

TEST(Lumped16, SteadyStateYawGainMatchesTheSingleTrackModelInTheLinearRange) {
  // Steady turns at ~0.15 g and three speeds, the steering wheel held: the yaw rate per road-wheel
  // angle at the steering wheel (θ_sw / ratio, the single-track model's input) against (1) the
  // single-track model built by equivalent_single_track() run through the same manoeuvre with
  // the single-track library and (2) its closed form u / (L + K·u²). At 30 m/s the K·u² term is
  // twice L, so a wrong understeer gradient cannot pass.
  const Lumped16Model& m = tsx();
  const SingleTrackParams st = equivalent_single_track(m);
  const double L = st.cg_to_front_m + st.cg_to_rear_m;
  const double K = understeer_gradient(st);
  for (const double speed : {15.0, 20.0, 30.0}) {
    const double delta = 0.15 * kG * (L + K * speed * speed) / (speed * speed);  // ~0.15 g
    Lumped16State s = initial_lumped16_state(m, flat(), 0, 0, 0, speed, Selector::D);
    Lumped16Inputs in;
    in.selector = Selector::D;
    in.steering_wheel_angle_rad = delta * st.steering_ratio;
    SpeedHold hold;
    SingleTrackState ss;
    ss.vx_mps = speed;
    SingleTrackControls su;
    su.road_wheel_angle_rad = road_wheel_angle(st, in.steering_wheel_angle_rad);
    SpeedHold hold_st;
    for (int i = 0; i < 8000; ++i) {
      in.throttle = hold.throttle(speed, s.x(kLVx), kDt);
      ASSERT_EQ(step(m, s, in, flat(), kDt), StepStatus::kOk) << s.time_s;
      su.throttle = hold_st.throttle(speed, ss.vx_mps, kDt);
      ASSERT_EQ(step(st, ss, su, kDt), StepStatus::kOk);
    }
    const double u = s.x(kLVx), r = s.x(kLR);
    const double gain = r / su.road_wheel_angle_rad;
    const double gain_st = ss.yaw_rate_radps / su.road_wheel_angle_rad;
    const double gain_formula = u / (L + K * u * u);
    const double ay = u * r;
    std::printf(
        "u %.2f m/s (single-track %.2f): delta %.5f rad, ay %.3f g; yaw gain %.3f 1/s, "
        "single-track run %.3f 1/s (%+.1f %%), u/(L+K·u²) %.3f 1/s (%+.1f %%); front "
        "compliance steer %.3f deg; roll %.3f deg\n",
        u, ss.vx_mps, su.road_wheel_angle_rad, ay / kG, gain, gain_st,
        100.0 * (gain / gain_st - 1.0), gain_formula, 100.0 * (gain / gain_formula - 1.0),
        s.compliance_steer_rad[kFl] * 180 / M_PI, s.x(kLRoll) * 180.0 / M_PI);
    ASSERT_LT(std::abs(ay), 0.3 * kG) << "not in the linear range";
    ASSERT_GT(std::abs(ay), 0.1 * kG) << "the test must turn";
    ASSERT_NEAR(u, speed, 0.05) << "the speed hold failed";
    ASSERT_NEAR(ss.vx_mps, speed, 0.05) << "the single-track speed hold failed";
    EXPECT_NEAR(gain, gain_st, 0.10 * gain_st) << "at " << speed << " m/s";
    EXPECT_NEAR(gain, gain_formula, 0.10 * gain_formula) << "at " << speed << " m/s";
    // The road-wheel angles include the compliance steer, which in a left turn steers the front
    // to the right (understeer).
    EXPECT_LT(s.compliance_steer_rad[kFl], 0.0);
    EXPECT_NEAR(
        s.road_wheel_angle_rad[kFl] - s.compliance_steer_rad[kFl],
        steering_kinematics(m.powertrain.steering, in.steering_wheel_angle_rad).left_angle_rad,
        1e-6);
    // Steady: the curvature has stopped changing.
    const double r0 = s.x(kLR);
    for (int i = 0; i < 500; ++i) {
      in.throttle = hold.throttle(speed, s.x(kLVx), kDt);
      ASSERT_EQ(step(m, s, in, flat(), kDt), StepStatus::kOk);
    }
    EXPECT_NEAR(s.x(kLR) / s.x(kLVx), r0 / u, 0.01 * std::abs(r0 / u));
    // The reported CG acceleration is the centripetal one; the head feels it as specific force.
    EXPECT_NEAR(s.accel_body_mps2.y(), s.x(kLVx) * s.x(kLR), 0.02 * std::abs(ay));
    EXPECT_NEAR(specific_force_at(s, Eigen::Vector3d(0.2, 0.37, 0.6)).y(), ay, 0.1 * std::abs(ay));
    // A left turn rolls the body to the right (positive roll, ISO) and loads the right wheels.
    EXPECT_GT(s.x(kLRoll), 0.0);
    EXPECT_GT(s.wheel_load_n[kFr], s.wheel_load_n[kFl]);
  }
}

TEST(Lumped16, CorneringCompliancesAreTheMeasuredCars) {
  // Bundorf's cornering compliance of an axle is its slip angle per g of lateral acceleration,
  // taken against the steering wheel's command (kinematic steer: the compliance steer counts
  // into it), so that K = Df − Dr. The measured car: Df 6.7, Dr 3.1 deg/g (its tyres alone,
  // 2·Ky at the static loads, would give 3.57 and 3.01 deg/g). Measured here as a test track
  // does: a steady ~0.15 g turn at 20 m/s, the slip angles from the body's velocities at the axles.
  const Lumped16Model& m = tsx();
  Lumped16State s = initial_lumped16_state(m, flat(), 0, 0, 0, 20.0, Selector::D);
  Lumped16Inputs in;
  in.selector = Selector::D;
  in.steering_wheel_angle_rad = 0.3;  // ~0.15 g
  SpeedHold hold;
  for (int i = 0; i < 8000; ++i) {
    in.throttle = hold.throttle(20.0, s.x(kLVx), kDt);
    ASSERT_EQ(step(m, s, in, flat(), kDt), StepStatus::kOk);
  }
  const double u = s.x(kLVx), v = s.x(kLVy), r = s.x(kLR);
  const SteeringKinematics kin =
      steering_kinematics(m.powertrain.steering, in.steering_wheel_angle_rad);
  const double x_f = m.d.attach_body[kFl].x(), x_r = m.d.attach_body[kRl].x();  // from sprung CG
  const double alpha_f = 0.5 * (kin.left_angle_rad + kin.right_angle_rad) - (v + x_f * r) / u;
  const double alpha_r = -(v + x_r * r) / u;
  const double ay_g = u * r / kG;
  const double d_f = alpha_f / ay_g * 180 / M_PI, d_r = alpha_r / ay_g * 180 / M_PI;  // deg/g
  const Lumped16Cornering c = lumped16_cornering(m);
  const double L = m.cg_to_front_m + m.cg_to_rear_m;
  const double w_f = m.mass_kg * kG * m.cg_to_rear_m / L,
               w_r = m.mass_kg * kG * m.cg_to_front_m / L;
  std::printf(
      "ay %.3f g: Df %.2f deg/g (measured car 6.7, tyres %.2f), Dr %.2f deg/g (measured "
      "car 3.1, tyres %.2f), Df − Dr %.2f deg/g; compliance steer front %.3f deg, rear "
      "%.3f deg\n",
      ay_g, d_f, w_f / c.front.tyre_npr * 180 / M_PI, d_r, w_r / c.rear.tyre_npr * 180 / M_PI,
      d_f - d_r, s.compliance_steer_rad[kFl] * 180 / M_PI,
      s.compliance_steer_rad[kRl] * 180 / M_PI);
  ASSERT_GT(ay_g, 0.1);
  ASSERT_LT(ay_g, 0.2);
  EXPECT_NEAR(d_f, 6.7, 0.05 * 6.7);
  EXPECT_NEAR(d_r, 3.1, 0.05 * 3.1);
  // The single-track model vehicle-info reports has the measured car's axle stiffnesses W/D.
  const SingleTrackParams st = equivalent_single_track(m);
  const double cf_measured = w_f / (6.7 * M_PI / 180.0), cr_measured = w_r / (3.1 * M_PI / 180.0);
  EXPECT_NEAR(st.front_cornering_stiffness_npr, cf_measured, 0.01 * cf_measured);
  EXPECT_NEAR(st.rear_cornering_stiffness_npr, cr_measured, 0.01 * cr_measured);
  EXPECT_NEAR(understeer_gradient(st) * kDegPerG, 3.6, 0.05);
}

TEST(Lumped16, ConstantRadiusUndersteerGradientIsTheMeasuredCars) {
  // ISO 4138 constant radius: R = 100 m, the speed ramped slowly (0.08 m/s²) from 9 to 21 m/s
  // (0.08 … 0.45 g) by a throttle PI in D, the radius held by a test-local steering controller
  // (pure pursuit on the circle + an integral on the radial error). On a constant radius the
  // road-wheel angle at the steering wheel is L/R + K·a_y, so the slope of θ_sw/ratio over a_y
  // in 0.1–0.4 g is the understeer gradient K; the measured car has 3.6 deg/g.
  const Lumped16Model& m = tsx();
  const double R = 100.0, L = m.cg_to_front_m + m.cg_to_rear_m;
  const double ratio = steering_ratio_at_centre(m.powertrain.steering);
  const double v0 = 9.0, v1 = 21.0, ramp = 0.08;  // [m/s], [m/s], [m/s²]
  const Eigen::Vector2d centre(0.0, R);           // left turn from the origin heading +x
  Lumped16State s = initial_lumped16_state(m, flat(), 0, 0, 0, v0, Selector::D);
  Lumped16Inputs in;
  in.selector = Selector::D;
  SpeedHold hold;
  double delta_i = 0.0;  // integral part of the road-wheel angle [rad]
  LineFit fit, band[3];  // 0.1–0.4 g, and 0.1–0.2, 0.2–0.3, 0.3–0.4 g (reported only)
  double max_radial_error = 0.0;
  const double settle_s = 10.0, t_end = settle_s + (v1 - v0) / ramp;
  for (long k = 0; k < std::lround(t_end / kDt); ++k) {
    const double t = s.time_s;
    const double target = v0 + ramp * std::max(0.0, t - settle_s);
    in.throttle = hold.throttle(target, s.x(kLVx), kDt);
    // Steering: pure pursuit of a point ld ahead on the circle, from the rear axle.
    const double yaw = s.x(kLYaw);
    const Eigen::Vector2d fwd(std::cos(yaw), std::sin(yaw)), left(-std::sin(yaw), std::cos(yaw));
    const Eigen::Vector2d rear =
        Eigen::Vector2d(s.x(kLX), s.x(kLY)) + m.d.attach_body[kRl].x() * fwd;
    const Eigen::Vector2d rel = Eigen::Vector2d(s.x(kLX), s.x(kLY)) - centre;
    const double radial_error = rel.norm() - R;  // > 0 outside the circle
    const double ld = std::max(8.0, 1.2 * s.x(kLVx));
    const double theta = std::atan2(rel.y(), rel.x()) + ld / R;
    const Eigen::Vector2d target_pt =
        centre + R * Eigen::Vector2d(std::cos(theta), std::sin(theta));
    const Eigen::Vector2d d = target_pt - rear;
    const double eta = std::atan2(d.dot(left), d.dot(fwd));
    const double delta_pp = std::atan(2.0 * L * std::sin(eta) / d.norm());
    delta_i += 0.002 * radial_error * kDt;
    in.steering_wheel_angle_rad = (delta_pp + delta_i) * ratio;
    ASSERT_EQ(step(m, s, in, flat(), kDt), StepStatus::kOk) << t;
    const double ay = s.x(kLVx) * s.x(kLR);  // = V²/R on the circle
    if (t > settle_s && ay >= 0.1 * kG && ay <= 0.4 * kG) {
      const double x = ay / kG, y = in.steering_wheel_angle_rad / ratio * 180.0 / M_PI;
      fit.add(x, y);
      band[std::clamp(static_cast<int>((x - 0.1) * 10.0), 0, 2)].add(x, y);
      max_radial_error = std::max(max_radial_error, std::abs(radial_error));
    }
  }
  ASSERT_GT(fit.n, 1000) << "the run never covered 0.1–0.4 g";
  const double slope = fit.slope();          // deg/g
  const double intercept = fit.intercept();  // deg
  std::printf("local gradients: %.2f (0.1–0.2 g), %.2f (0.2–0.3 g), %.2f (0.3–0.4 g) deg/g\n",
              band[0].slope(), band[1].slope(), band[2].slope());
  std::printf(
      "constant radius %.0f m: understeer gradient %.2f deg/g (measured car 3.6, "
      "single-track prediction %.2f), intercept %.3f deg (L/R %.3f deg), radius held "
      "within %.3f m over 0.1–0.4 g\n",
      R, slope, understeer_gradient(equivalent_single_track(m)) * kDegPerG, intercept,
      L / R * 180 / M_PI, max_radial_error);
  EXPECT_LT(max_radial_error, 0.5) << "the controller did not hold the radius";
  EXPECT_NEAR(slope, 3.6, 0.15 * 3.6);
  EXPECT_NEAR(intercept, L / R * 180 / M_PI, 0.2 * L / R * 180 / M_PI);
}

TEST(Lumped16, StraightBrakingStopsWithoutReversingAndHoldsStill) {
  // A moderate pedal from 20 m/s in neutral. "Without reversing" as the wheel corner defines it
  // (docs/vehicle/tire.md): no wheel ever turns backwards, and the only backward motion of the
  // car is the release of the tyres' braking deflection u once stopped (the rock-back), so it is
  // bounded by the largest deflection seen while braking; then the car holds still.
  const Lumped16Model& m = tsx();
  Lumped16State s = initial_lumped16_state(m, flat(), 0, 0, 0, 20.0, Selector::N);
  Lumped16Inputs in;
  in.selector = Selector::N;
  in.brake = 0.25;
  double max_decel = 0.0, max_u = 0.0, x_max = 0.0;
  // Earth x of the body point on the ground under the sprung CG: what the road sees of the car
  // (the CG itself also moves when the body pitches back after the stop).
  auto ground_x = [&] {
    return s.x(kLX) +
           body_to_earth(s.x).row(0).dot(Eigen::Vector3d(0.0, 0.0, -m.d.sprung_cg_height_m));
  };
  double t_stop = -1.0;
  for (int i = 0; i < 6000; ++i) {
    ASSERT_EQ(step(m, s, in, flat(), kDt), StepStatus::kOk);
    max_decel = std::max(max_decel, -s.accel_body_mps2.x());
    for (const WheelState& w : s.wheel) {
      ASSERT_GE(w.omega_radps, 0.0) << s.time_s;
      max_u = std::max(max_u, std::abs(w.deflection_x_m));
    }
    x_max = std::max(x_max, ground_x());
    if (t_stop < 0 && s.x(kLVx) < 0.01) t_stop = s.time_s;
  }
  const double rock_back = x_max - ground_x();
  std::printf(
      "stopped (< 1 cm/s) after %.2f s at %.2f m; max deceleration %.2f m/s²; rock-back "
      "%.2f mm (largest tyre deflection %.2f mm)\n",
      t_stop, x_max, max_decel, 1e3 * rock_back, 1e3 * max_u);
  ASSERT_GT(t_stop, 0.0) << "did not stop";
  // v² / (2·s) from 20 m/s: a moderate, realistic deceleration.
  EXPECT_GT(max_decel, 2.0);
  EXPECT_LT(max_decel, 9.0);
  EXPECT_GT(x_max, 400.0 / (2.0 * max_decel));  // the peak deceleration bounds the distance
  EXPECT_LE(rock_back, 1.2 * max_u) << "rolled back further than the tyre deflection";
  // Hold: 5 s more with the brake on, the car stays where it is.
  const double x_stop = ground_x();
  run(s, in, 5.0);
  EXPECT_NEAR(ground_x(), x_stop, 1e-3);
  EXPECT_LT(std::abs(s.x(kLVx)), 1e-3);
  for (const WheelState& w : s.wheel) EXPECT_EQ(w.omega_radps, 0.0);
}

TEST(Lumped16, RollGradientInASteadyTurnMatchesTheRollStiffnesses) {
  // Roll moment of the sprung mass about the roll axis over the net roll stiffness: springs and
  // bars per axle in series with the tyres' vertical stiffness, less the sprung weight's
  // destabilising moment: phi/ay = ms·h' / (Kf + Kr − ms·g·h'), h' = CG height over the roll axis.
  const Lumped16Model& m = tsx();
  const double ms = m.d.sprung_mass_kg, L = m.d.wheelbase_m;
  const double a_s = m.d.attach_body[kFl].x();  // sprung CG behind the front axle [m]
  const double h_axis = m.front.roll_centre_height_m +
                        (m.rear.roll_centre_height_m - m.front.roll_centre_height_m) * a_s / L;
  const double arm = m.d.sprung_cg_height_m - h_axis;
  auto axle_k = [&](const Lumped16Axle& a) {
    const double t2 = a.track_m * a.track_m;
    const double susp = a.wheel_rate_n_per_m * t2 / 2.0 + a.anti_roll_n_per_m * t2;
    const double tyre = m.tire.dim.vertical_stiffness_n_per_m * t2 / 2.0;
    return susp * tyre / (susp + tyre);
  };
  const double k_net = axle_k(m.front) + axle_k(m.rear) - ms * kG * arm;
  const double expected_rad_per_mps2 = ms * arm / k_net;

  Lumped16State s = initial_lumped16_state(m, flat(), 0, 0, 0, 20.0, Selector::N);
  Lumped16Inputs in;
  in.selector = Selector::N;
  in.steering_wheel_angle_rad = 0.4;  // ~0.2 g at 20 m/s
  run(s, in, 5.0);
  const double ay = s.x(kLVx) * s.x(kLR);
  const double gradient = s.x(kLRoll) / ay;
  std::printf("roll %.3f deg at ay %.3f m/s²: %.2f deg/g (expected %.2f deg/g)\n",
              s.x(kLRoll) * 180 / M_PI, ay, gradient * kG * 180 / M_PI,
              expected_rad_per_mps2 * kG * 180 / M_PI);
  ASSERT_GT(ay, 0.1 * kG);
  EXPECT_NEAR(gradient, expected_rad_per_mps2, 0.10 * expected_rad_per_mps2);
}

TEST(Lumped16, BrakeHoldsTheCarOnATenPercentGradeAndItRollsBackWithout) {
  drivesim::road::RoadSpec spec;
  spec.start.x_m = -100.0;
  spec.segments.push_back({});
  spec.segments.back().length_m = 400.0;
  spec.initial_grade = 0.10;  // rises towards +x
  const road::Road hill = road::Road::build(spec);
  const Lumped16Model& m = tsx();
  for (const double pedal : {0.3, 0.0}) {
    Lumped16State s = initial_lumped16_state(m, hill, 0, 0, 0, 0, Selector::N);
    Lumped16Inputs in;
    in.selector = Selector::N;
    in.brake = pedal;
    auto go = [&](double seconds) {
      for (long i = 0; i < std::lround(seconds / kDt); ++i) {
        ASSERT_EQ(step(m, s, in, hill, kDt), StepStatus::kOk) << s.time_s;
      }
    };
    go(2.0);  // settle on the springs and tyres
    const double x0 = s.x(kLX);
    go(10.0);
    const double drift = s.x(kLX) - x0;
    std::printf("10 %% grade, brake pedal %.2f: drift over 10 s %.3f mm, pitch %.2f deg\n", pedal,
                1e3 * drift, s.x(kLPitch) * 180 / M_PI);
    if (pedal > 0) {
      EXPECT_LT(std::abs(drift), 1e-3);
      EXPECT_NEAR(s.x(kLPitch), -std::atan(0.10), 0.01);  // nose up along the grade
    } else {
      EXPECT_LT(drift, -1.0) << "without the brake the car rolls back down";
    }
  }
}

TEST(Lumped16, PullsAwayInDriveWithTheFrontWheelsDriven) {
  const Lumped16Model& m = tsx();
  Lumped16State s = initial_lumped16_state(m, flat(), 0, 0, 0, 0, Selector::D);
  Lumped16Inputs in;
  in.selector = Selector::D;
  in.brake = 0.3;
  run(s, in, 1.0);  // garage shift with the brake on
  in.brake = 0.0;
  in.throttle = 0.5;
  run(s, in, 5.0);
  std::printf("after 5 s at half throttle: %.2f m/s, gear %d, engine %.0f rpm\n", s.x(kLVx), s.gear,
              s.engine_speed_radps * 30.0 / M_PI);
  EXPECT_GT(s.x(kLVx), 5.0);
  EXPECT_LT(s.x(kLVx), 30.0);
  EXPECT_GE(s.gear, 1);
  EXPECT_GT(s.tyre[kFl].kappa, s.tyre[kRl].kappa);  // front driven: more slip than the rear
  EXPECT_GT(s.tyre[kFl].fx_n, 0.0);
}

TEST(Lumped16, StepDoesNotAllocate) {
  const Lumped16Model& m = tsx();
  Lumped16State s = initial_lumped16_state(m, flat(), 0, 0, 0, 15.0, Selector::D);
  Lumped16Inputs in;
  in.selector = Selector::D;
  in.throttle = 0.3;
  in.steering_wheel_angle_rad = 0.5;
  ASSERT_EQ(step(m, s, in, flat(), kDt), StepStatus::kOk);  // warm-up outside the count
  drivesim::test::alloc_counting(true);
  int bad = 0;
  for (int i = 0; i < 5000; ++i) {
    if (i == 2500) in.brake = 0.4;
    if (step(m, s, in, flat(), kDt) != StepStatus::kOk) ++bad;
  }
  drivesim::test::alloc_counting(false);
  EXPECT_EQ(drivesim::test::alloc_count(), 0u);
  EXPECT_EQ(bad, 0);
}

TEST(Lumped16, NonFiniteInputOrBadStepIsRefusedAndLeavesTheStateUnchanged) {
  const Lumped16Model& m = tsx();
  Lumped16State s = initial_lumped16_state(m, flat(), 0, 0, 0, 10.0, Selector::N);
  Lumped16Inputs in;
  run(s, in, 0.1);
  const Lumped16Vector before = s.x;
  const double t = s.time_s;
  in.steering_wheel_angle_rad = std::nan("");
  EXPECT_EQ(step(m, s, in, flat(), kDt), StepStatus::kNonFinite);
  in.steering_wheel_angle_rad = 0.0;
  EXPECT_EQ(step(m, s, in, flat(), 0.0), StepStatus::kNonFinite);
  EXPECT_EQ(step(m, s, in, flat(), 0.5), StepStatus::kNonFinite);  // beyond the wheel's 0.1 s
  EXPECT_EQ(s.x, before);
  EXPECT_EQ(s.time_s, t);
  EXPECT_GE(s.non_finite_steps, 2u);
  EXPECT_EQ(step(m, s, in, flat(), kDt), StepStatus::kOk);  // and it carries on
}

TEST(Lumped16, LoaderRefusesAnOutOfRangeValueNamingFileLineAndKey) {
  struct Case {
    std::string from, to, key;
  };
  const Case cases[] = {
      {"wheel_rate_n_per_m = 28000.0", "wheel_rate_n_per_m = -1.0", "rear_axle.wheel_rate_n_per_m"},
      {"steering_compliance_rad_per_nm = 7.24e-5", "steering_compliance_rad_per_nm = -1e-5",
       "chassis.steering_compliance_rad_per_nm"},
      {"roll_steer_rad_per_rad = -0.08", "roll_steer_rad_per_rad = -0.8",
       "front_axle.roll_steer_rad_per_rad"},
      {"lateral_force_steer_rad_per_n = -5.3e-7", "lateral_force_steer_rad_per_n = 3e-5",
       "rear_axle.lateral_force_steer_rad_per_n"},
      // In range, but softer than the tyres themselves: the explicit compliance loop's limit.
      {"steering_compliance_rad_per_nm = 7.24e-5", "steering_compliance_rad_per_nm = 3e-4",
       "chassis.steering_compliance_rad_per_nm"},
      // Rear steer with the force stiffer than the tyres' compliance: a negative axle.
      {"lateral_force_steer_rad_per_n = -5.3e-7", "lateral_force_steer_rad_per_n = 1e-5",
       "rear_axle.lateral_force_steer_rad_per_n"},
      {"integrator = \"rk4\"", "integrator = \"rk5\"", "vehicle.integrator"},
  };
  for (const Case& c : cases) {
    const std::string what = load_error(modified_file({{c.from, c.to}}));
    EXPECT_NE(what.find("drivesim_lumped16_modified.toml:"), std::string::npos)
        << c.to << ": " << what;
    EXPECT_NE(what.find(c.key), std::string::npos) << c.to << ": " << what;
  }
  std::filesystem::remove(std::filesystem::temp_directory_path() /
                          "drivesim_lumped16_modified.toml");
}

TEST(Lumped16, ShippedFileStatesItsIntegratorAndAFileWithoutTheKeyGetsRk4) {
  EXPECT_EQ(tsx().integrator, Integrator::kRk4);
  const Lumped16Model m = load_lumped16(modified_file({{"integrator = \"rk4\"", ""}}));
  EXPECT_EQ(m.integrator, Integrator::kRk4);
  EXPECT_EQ(
      load_lumped16(modified_file({{"integrator = \"rk4\"", "integrator = \"ab3\""}})).integrator,
      Integrator::kAb3);
}

TEST(Lumped16, EveryIntegratorGivesTheSameSteadyTurnAndTheMultistepOnesRestartOnADtChange) {
  // The same 4 s turn with each method chosen in the file: the yaw rate and roll agree with
  // RK4's within what the methods' orders allow at 1 ms. AB-k fills its history with k−1 RK4
  // steps at the start and after every dt change (the core's longer step after an overrun).
  double r_rk4 = 0.0, roll_rk4 = 0.0;
  for (const Integrator method : {Integrator::kRk4, Integrator::kEuler, Integrator::kHeun,
                                  Integrator::kAb2, Integrator::kAb3, Integrator::kAb4}) {
    const std::string name(integrator_name(method));
    const Lumped16Model m =
        load_lumped16(modified_file({{"integrator = \"rk4\"", "integrator = \"" + name + "\""}}));
    ASSERT_EQ(m.integrator, method);
    Lumped16State s = initial_lumped16_state(m, flat(), 0, 0, 0, 20.0, Selector::N);
    Lumped16Inputs in;
    in.steering_wheel_angle_rad = 0.3;
    for (int i = 0; i < 4000; ++i) ASSERT_EQ(step(m, s, in, flat(), kDt), StepStatus::kOk) << name;
    const int k = history_length(method);
    const std::uint64_t startup =
        method == Integrator::kAb2 || method == Integrator::kAb3 || method == Integrator::kAb4
            ? static_cast<std::uint64_t>(k - 1)
            : 0u;
    EXPECT_EQ(s.integrator.steps, 4000u) << name;
    EXPECT_EQ(s.integrator.startup_steps, startup) << name;
    // One 5 ms step (an overrun) and back to 1 ms: two restarts; the lone long step is an RK4
    // start-up step, then k−1 more fill the history at 1 ms again.
    ASSERT_EQ(step(m, s, in, flat(), 5 * kDt), StepStatus::kOk) << name;
    for (int i = 0; i < 100; ++i) ASSERT_EQ(step(m, s, in, flat(), kDt), StepStatus::kOk) << name;
    EXPECT_EQ(s.integrator.dt_restarts, 2u) << name;
    EXPECT_EQ(s.integrator.startup_steps, startup == 0 ? 0u : 2 * startup + 1) << name;
    if (method == Integrator::kRk4) {
      r_rk4 = s.x(kLR);
      roll_rk4 = s.x(kLRoll);
    }
    std::printf("%-5s yaw rate %.6f rad/s, roll %.5f deg (rk4 %.6f, %.5f)\n", name.c_str(),
                s.x(kLR), s.x(kLRoll) * 180 / M_PI, r_rk4, roll_rk4 * 180 / M_PI);
    EXPECT_NEAR(s.x(kLR), r_rk4, 0.005 * std::abs(r_rk4)) << name;
    EXPECT_NEAR(s.x(kLRoll), roll_rk4, 0.01 * std::abs(roll_rk4)) << name;
  }
  std::filesystem::remove(std::filesystem::temp_directory_path() /
                          "drivesim_lumped16_modified.toml");
}

TEST(Lumped16, LongerStepsAfterOverrunsGiveTheSameSteadyTurn) {
  // The core takes one step of up to 10 periods after overruns: the model must stay stable and
  // close to the 1 ms answer at 5 and 10 ms steps.
  const Lumped16Model& m = tsx();
  double yaw_rate[3] = {0, 0, 0};
  const double dts[3] = {0.001, 0.005, 0.010};
  for (int k = 0; k < 3; ++k) {
    Lumped16State s = initial_lumped16_state(m, flat(), 0, 0, 0, 20.0, Selector::N);
    Lumped16Inputs in;
    in.steering_wheel_angle_rad = 0.3;
    for (long i = 0; i < std::lround(4.0 / dts[k]); ++i) {
      ASSERT_EQ(step(m, s, in, flat(), dts[k]), StepStatus::kOk) << dts[k] << " " << s.time_s;
    }
    yaw_rate[k] = s.x(kLR);
  }
  std::printf("yaw rate after 4 s: %.5f (1 ms), %.5f (5 ms), %.5f (10 ms) rad/s\n", yaw_rate[0],
              yaw_rate[1], yaw_rate[2]);
  EXPECT_NEAR(yaw_rate[1], yaw_rate[0], 0.02 * std::abs(yaw_rate[0]));
  EXPECT_NEAR(yaw_rate[2], yaw_rate[0], 0.05 * std::abs(yaw_rate[0]));
}

TEST(Lumped16, ComplianceSteerStaysBoundedAtTheLimitAndAtLongSteps) {
  // The compliance steer is explicit (last tick's tyre forces). A 120 deg steering-wheel step at
  // 25 m/s drives the front tyres past their peak: at 1 ms and at the core's longest step (10 ms)
  // every step must be accepted and the compliance steer stay what the saturated forces give
  // (the peak axle force ~1 g times the front compliance: a few degrees), without oscillating.
  const Lumped16Model& m = tsx();
  for (const double dt : {0.001, 0.010}) {
    Lumped16State s = initial_lumped16_state(m, flat(), 0, 0, 0, 25.0, Selector::N);
    Lumped16Inputs in;
    in.steering_wheel_angle_rad = 120.0 * M_PI / 180.0;
    double max_c = 0.0, max_ay = 0.0, reversals = 0.0, last_d = 0.0, last_c = 0.0;
    for (long i = 0; i < std::lround(3.0 / dt); ++i) {
      ASSERT_EQ(step(m, s, in, flat(), dt), StepStatus::kOk) << dt << " " << s.time_s;
      const double c = s.compliance_steer_rad[kFl];
      max_c = std::max(max_c, std::abs(c));
      max_ay = std::max(max_ay, std::abs(s.accel_body_mps2.y()));
      const double d = c - last_c;
      if (s.time_s > 0.5 && d * last_d < 0.0 && std::abs(d) > 1e-4) reversals += 1.0;
      last_d = d;
      last_c = c;
    }
    std::printf(
        "dt %.0f ms: peak a_y %.2f g, peak front compliance steer %.2f deg, "
        "%g reversals after 0.5 s\n",
        1e3 * dt, max_ay / kG, max_c * 180 / M_PI, reversals);
    EXPECT_GT(max_ay, 0.7 * kG) << "the step must reach the limit";
    EXPECT_LT(max_c, 5.0 * M_PI / 180.0);
    EXPECT_LT(reversals, 3.0) << "the compliance loop oscillates";
  }
}

TEST(Lumped16, CarriedAttitudeAndSteerSinesStayWithinTheirBoundOfLibm) {
  // The step starts from the last step's end-of-step attitude sines and cosines and takes the
  // steer's off the last step's (sincos_step links, re-taken from libm every
  // kLumped16SincosCarryMax steps). Along a limit step steer (fast yaw, roll and pitch) on a
  // sloped road they stay within that many links' bound (4.5e-16 each) of std::sin / std::cos of
  // the state's angles, and belong to those angles; specific_force_at() gives libm's gravity
  // components to the same bound.
  drivesim::road::RoadSpec spec;
  spec.start.x_m = -50.0;
  spec.segments.push_back({});
  spec.segments.back().length_m = 2000.0;
  spec.lanes = 16;
  spec.off_road_mu = 1.0;
  spec.grades.push_back({60.0, 0.06, 40.0});
  spec.cross_slope = 0.03;
  const drivesim::road::Road rd = drivesim::road::Road::build(spec);
  const Lumped16Model& m = tsx();
  Lumped16State s = initial_lumped16_state(m, rd, 0, 0, 3.0, 25.0, Selector::N);
  Lumped16Inputs in;
  in.selector = Selector::N;
  const double bound = kLumped16SincosCarryMax * 4.5e-16;
  double worst = 0.0, worst_force = 0.0;
  std::uint32_t max_carried = 0;
  for (int i = 0; i < 4000; ++i) {
    in.steering_wheel_angle_rad = s.time_s > 0.2 ? 2.5 : 0.0;
    ASSERT_EQ(step(m, s, in, rd, kDt), StepStatus::kOk) << "t = " << s.time_s;
    const double angle[3] = {s.x(kLRoll), s.x(kLPitch), s.x(kLYaw)};
    for (int j = 0; j < 3; ++j) {
      ASSERT_EQ(s.attitude_angle_rad[static_cast<std::size_t>(j)], angle[j]);
      worst = std::max(
          {worst, std::abs(s.attitude_sin[static_cast<std::size_t>(j)] - std::sin(angle[j])),
           std::abs(s.attitude_cos[static_cast<std::size_t>(j)] - std::cos(angle[j]))});
    }
    // The steer's, of the road-wheel angles.
    for (std::size_t k = 0; k < kCorners; ++k) {
      const double a = s.road_wheel_angle_rad[k];
      worst = std::max(
          {worst, std::abs(s.steer_sin[k] - std::sin(a)), std::abs(s.steer_cos[k] - std::cos(a))});
    }
    // Gravity's part of the specific force against libm's sines and cosines of roll and pitch.
    const Eigen::Vector3d f = specific_force_at(s, Eigen::Vector3d::Zero()) - s.accel_body_mps2;
    const double sr = std::sin(angle[0]), cr = std::cos(angle[0]);
    const double sp = std::sin(angle[1]), cp = std::cos(angle[1]);
    const Eigen::Vector3d g = 9.80665 * Eigen::Vector3d(-sp, cp * sr, cp * cr);
    worst_force = std::max(worst_force, (f - g).cwiseAbs().maxCoeff());
    max_carried = std::max({max_carried, s.attitude_carried, s.steer_carried});
  }
  std::printf(
      "carried attitude: worst |error| %.2e (bound %.2e), gravity %.2e m/s², longest "
      "chain %u\n",
      worst, bound, worst_force, max_carried);
  EXPECT_LE(worst, bound);
  // Two sines/cosines within the bound, their product, times g, plus the rounding of the
  // subtraction of the acceleration (|a| < 20 m/s², a few ulp).
  EXPECT_LE(worst_force, 9.80665 * 2.0 * bound + 1e-14);
  EXPECT_EQ(max_carried, kLumped16SincosCarryMax);  // the carry was exercised
  EXPECT_GT(std::abs(s.x(kLYaw) - 3.0), 0.5);       // the car turned
}

TEST(Lumped16, AvxAndBaselineVariantsOfTheStepGiveTheSameBits) {
  // step() runs its AVX2 variant where the CPU has it and the baseline x86-64 one elsewhere: the
  // same expressions without FMA, so the same bits (the tyre's own paths are the same for both:
  // they are chosen per process). A limit manoeuvre over the sloped road, step by step.
  const road::Road rd = drivesim::test::sloped_test_road();
  const Lumped16Model& m = tsx();
  Lumped16Inputs in;
  in.selector = Selector::D;
  drivesim::test::expect_variants_give_the_same_bits(
      initial_lumped16_state(m, rd, 0, 0, 0, 25.0, Selector::D), in,
      [&](Lumped16State& s, const Lumped16Inputs& u, double dt, bool avx2) {
        return detail::step_variant(m, s, u, rd, dt, avx2) == StepStatus::kOk;
      },
      [](const Lumped16State& s) { return s.x(kLYaw); });
}
