// Washout physics: the translational channel re-centres (3rd order) or does not (2nd order),
// tilt coordination reaches asin(a/g) with the right sign without exceeding its rate, the
// platform's specific force follows the vehicle's in braking, the sign conventions of the
// specific force, and the step's robustness (long steps, NaN input, determinism, validation).

#include "drivesim/motion/washout.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

#include "drivesim/motion/cueing_metrics.hpp"

using namespace drivesim::motion;

namespace {

constexpr double kG = 9.80665;
constexpr double kDt = 1e-3;
constexpr double kDeg = M_PI / 180;

WashoutInput input(double fx, double fy = 0, double fz = kG) {
  WashoutInput in;
  in.specific_force_mps2 = {fx, fy, fz};
  return in;
}

// The surge channel alone, as the washout builds it from its parameters, for a 1 m/s² step at
// its input; returns the position trace.
std::vector<double> surge_step_response(const TranslationalChannelParams& c, double seconds) {
  const CompanionModel m =
      c.hp_order == 2 ? second_order(c.hp_natural_freq_radps, c.hp_damping_ratio, true)
                      : third_order(c.hp_natural_freq_radps, c.hp_damping_ratio,
                                    c.hp_break_freq_radps, true);
  CompanionState s;
  std::vector<double> x;
  for (int k = 0; k < static_cast<int>(seconds / kDt); ++k) {
    companion_step(m, s, 1.0, kDt);
    x.push_back(companion_output(m, s, m.order - 2));
  }
  return x;
}

// Washout parameters that pass a surge input 1:1 (no scaling, no soft limit, no tilt), so the
// whole step shows the channel's own response.
WashoutParams surge_only() {
  WashoutParams p;
  p.translational[0].gain = 1.0;
  p.translational[0].soft_knee_mps2 = 10.0;
  p.translational[0].soft_limit_mps2 = 20.0;
  p.tilt.enabled = false;
  return p;
}

}  // namespace

// ------------------------------------------------------------------------------------------
// Translational channel.

TEST(Washout, SurgeStepPeaksNear10cmAndRecentres) {
  // Reference: a 3rd-order high-pass (2.5 rad/s, ζ = 1, plus 0.5 rad/s) peaks near 0.10 m for a
  // 1 m/s² step and returns to 0. Closed form: x(t) = ¼e^{−t/2} − ¼e^{−5t/2} − ½t·e^{−5t/2},
  // peak 0.0957 m at 1.33 s.
  const TranslationalChannelParams defaults = WashoutParams{}.translational[0];
  ASSERT_EQ(defaults.hp_order, 3);
  const std::vector<double> x = surge_step_response(defaults, 20.0);
  const auto peak = std::max_element(x.begin(), x.end());
  EXPECT_NEAR(*peak, 0.0957, 0.002);
  EXPECT_NEAR(static_cast<double>(peak - x.begin() + 1) * kDt, 1.33, 0.03);
  EXPECT_LT(std::abs(x.back()), 0.001);  // re-centred within 1 mm by 20 s
  EXPECT_GT(*std::min_element(x.begin(), x.end()), -0.001);  // and without undershoot
}

TEST(Washout, SecondOrderHighPassDoesNotRecentre) {
  // The same test on a 2nd-order high-pass (2.5 rad/s, ζ = 1): x → 1/ω² = 0.16 m and stays.
  TranslationalChannelParams c = WashoutParams{}.translational[0];
  c.hp_order = 2;
  const std::vector<double> x = surge_step_response(c, 20.0);
  EXPECT_NEAR(*std::max_element(x.begin(), x.end()), 0.16, 0.002);
  EXPECT_GT(x.back(), 0.15);  // this is what the re-centring test above rules out
}

TEST(Washout, WholeWashoutReproducesTheSurgeChannel) {
  // Through step(): scaling 1, no soft limit, no tilt: the pose's x is the channel's response.
  const WashoutParams p = surge_only();
  validate(p);
  WashoutState s;
  reset(p, s);
  WashoutOutput out;
  double peak = 0, t_peak = 0;
  for (int k = 1; k <= 20000; ++k) {
    step(p, s, input(1.0), kDt, out);
    if (out.pose[kPoseX] > peak) {
      peak = out.pose[kPoseX];
      t_peak = k * kDt;
    }
    ASSERT_EQ(out.limited_mask, 0) << "inside the envelope, nothing is limited";
  }
  EXPECT_NEAR(peak, 0.0957, 0.002);
  EXPECT_NEAR(t_peak, 1.33, 0.03);
  EXPECT_LT(std::abs(out.pose[kPoseX]), 0.001);
  // Once re-centred, the platform no longer produces the surge specific force: the sustained
  // part is tilt coordination's job.
  EXPECT_NEAR(out.platform_specific_force_mps2.x(), 0.0, 1e-3);
}

// ------------------------------------------------------------------------------------------
// Sign conventions.

TEST(Washout, RotationIsRzRyRxWithIso8855Signs) {
  const Eigen::Matrix3d pitch_down = rotation(0, 10 * kDeg, 0);
  EXPECT_LT((pitch_down * Eigen::Vector3d::UnitX()).z(), 0.0);  // positive pitch: nose down
  const Eigen::Matrix3d roll_right = rotation(10 * kDeg, 0, 0);
  EXPECT_GT((roll_right * Eigen::Vector3d::UnitY()).z(), 0.0);  // positive roll: left side up
  const Eigen::Matrix3d yaw_left = rotation(0, 0, 10 * kDeg);
  EXPECT_GT((yaw_left * Eigen::Vector3d::UnitX()).y(), 0.0);  // positive yaw: towards the left
  // Composition order: Rz·Ry·Rx.
  const double r = 0.3, pt = -0.2, y = 0.5;
  const Eigen::Matrix3d R = rotation(r, pt, y);
  const Eigen::Matrix3d expect = rotation(0, 0, y) * rotation(0, pt, 0) * rotation(r, 0, 0);
  EXPECT_LT((R - expect).norm(), 1e-15);
}

TEST(Washout, VehicleSpecificForceAtTheHead) {
  VehicleMotion v;
  const Eigen::Vector3d head(-0.45, 0.37, 0.60);
  // Level and at rest: the seat pushes up with 1 g.
  Eigen::Vector3d f = specific_force_at_point(v, head, kG);
  EXPECT_NEAR((f - Eigen::Vector3d(0, 0, kG)).norm(), 0.0, 1e-12);
  // Accelerating forward: pressed into the seat back, f_x > 0.
  v.accel_cg_mps2 = {2.0, 0, 0};
  EXPECT_NEAR(specific_force_at_point(v, head, kG).x(), 2.0, 1e-12);
  // Standing nose-down on a slope (positive pitch): gravity pulls the driver forward, f_x < 0.
  v = {};
  v.pitch_rad = 5 * kDeg;
  f = specific_force_at_point(v, head, kG);
  EXPECT_NEAR(f.x(), -kG * std::sin(5 * kDeg), 1e-12);
  EXPECT_NEAR(f.z(), kG * std::cos(5 * kDeg), 1e-12);
  // Rolled left side up (positive roll): f_y = +g sin φ, like a left turn.
  v = {};
  v.roll_rad = 4 * kDeg;
  EXPECT_NEAR(specific_force_at_point(v, head, kG).y(), kG * std::sin(4 * kDeg), 1e-12);
  // Yawing at r: centripetal −r²·(x, y) of the head's offset; yaw acceleration: ṙ·(−y, x).
  v = {};
  v.angular_rate_radps = {0, 0, 0.5};
  v.angular_accel_radps2 = {0, 0, 2.0};
  f = specific_force_at_point(v, head, kG);
  EXPECT_NEAR(f.x(), -0.25 * -0.45 + 2.0 * -0.37, 1e-12);
  EXPECT_NEAR(f.y(), -0.25 * 0.37 + 2.0 * -0.45, 1e-12);
  EXPECT_NEAR(f.z(), kG, 1e-12);
  // The washout input uses the head offset from the parameters.
  WashoutParams p;
  const WashoutInput in = washout_input(p, v);
  EXPECT_NEAR((in.specific_force_mps2 - specific_force_at_point(v, p.head_from_cg_m, kG)).norm(),
              0.0, 1e-15);
}

TEST(Washout, TiltSignGivesThePlatformTheVehiclesSpecificForceSign) {
  // The platform's own specific force under the tilt must have the SAME sign as the vehicle's.
  for (double fx : {-3.0, -1.0, 0.5, 2.0}) {
    for (double fy : {-2.0, 0.0, 1.5}) {
      const Tilt t = tilt_for_specific_force(fx, fy, kG, 30 * kDeg);
      const Pose6 pose{0, 0, 0, t.roll_rad, t.pitch_rad, 0};
      const Eigen::Vector3d fp = platform_specific_force(pose, Eigen::Vector3d::Zero(), kG);
      EXPECT_NEAR(fp.x(), fx, 1e-12) << fx << ", " << fy;
      EXPECT_NEAR(fp.y(), fy, 1e-12) << fx << ", " << fy;
      if (fx > 0) {
        EXPECT_LT(t.pitch_rad, 0.0) << "forward acceleration: nose up";
      } else {
        EXPECT_GT(t.pitch_rad, 0.0) << "braking: nose down";
      }
      if (fy > 0) {
        EXPECT_GT(t.roll_rad, 0.0) << "left turn: left side up";
      }
    }
  }
}

// ------------------------------------------------------------------------------------------
// Tilt coordination.

TEST(Washout, SustainedLongitudinalForceTiltsToAsinAOverGAtTheRateLimit) {
  WashoutParams p;  // the defaults, with the sustained cue at unit scale
  p.tilt.gain = 1.0;
  WashoutState s;
  reset(p, s);
  WashoutOutput out;
  const double target = -std::asin(2.0 / kG);  // nose up: −11.77°
  const double rate_limit = p.tilt.rate_limit_radps;
  ASSERT_NEAR(rate_limit, 3 * kDeg, 1e-15);
  double max_tilt_rate = 0, max_pitch_rate = 0, prev_pitch = 0;
  double pitch_at_3s = 0;
  for (int k = 1; k <= 20000; ++k) {
    step(p, s, input(2.0), kDt, out);
    max_tilt_rate = std::max(max_tilt_rate, std::abs(out.tilt_pitch_rate_radps));
    max_pitch_rate = std::max(max_pitch_rate, std::abs(out.pose[kPosePitch] - prev_pitch) / kDt);
    prev_pitch = out.pose[kPosePitch];
    if (k == 3000) pitch_at_3s = out.pose[kPosePitch];
  }
  EXPECT_NEAR(out.pose[kPosePitch], target, 0.01 * kDeg);
  EXPECT_NEAR(out.tilt_pitch_rad, target, 0.01 * kDeg);
  EXPECT_LE(max_tilt_rate, rate_limit * (1 + 1e-12));
  EXPECT_LE(max_pitch_rate, rate_limit * (1 + 1e-9));
  // Rate-limited, not a jump: after 3 s it cannot be beyond 3 s × 3°/s = 9°.
  EXPECT_GT(pitch_at_3s, -9.0 * kDeg - 1e-9);
  EXPECT_LT(pitch_at_3s, -7.0 * kDeg);  // and it did move at nearly the limit
  // The sustained cue is felt: the platform's specific force along its x is the vehicle's 2 m/s²,
  // and the surge stroke has returned.
  EXPECT_NEAR(out.platform_specific_force_mps2.x(), 2.0, 0.01);
  EXPECT_LT(std::abs(out.pose[kPoseX]), 0.001);
  EXPECT_NEAR(out.pose[kPoseRoll], 0.0, 1e-12);
}

TEST(Washout, SustainedBrakingAndCorneringTiltTheRightWayAtTheDefaultScale) {
  const WashoutParams p;  // shipped defaults: the sustained cue at the tilt gain (0.6)
  WashoutState s;
  reset(p, s);
  WashoutOutput out;
  // Braking at 3 m/s² in a left turn at 2.5 m/s²: nose down, left side up, both scaled by the
  // tilt gain (1.8 and 1.5 m/s², below the soft knee).
  ASSERT_NEAR(p.tilt.gain, 0.6, 1e-15);
  double max_roll_rate = 0;
  for (int k = 0; k < 20000; ++k) {
    step(p, s, input(-3.0, 2.5), kDt, out);
    max_roll_rate = std::max(max_roll_rate, std::abs(out.tilt_roll_rate_radps));
  }
  const double pitch = std::asin(1.8 / kG);
  EXPECT_NEAR(out.pose[kPosePitch], pitch, 0.01 * kDeg);
  EXPECT_NEAR(out.pose[kPoseRoll], std::asin(1.5 / (kG * std::cos(pitch))), 0.01 * kDeg);
  EXPECT_NEAR(out.platform_specific_force_mps2.x(), -1.8, 0.01);
  EXPECT_NEAR(out.platform_specific_force_mps2.y(), 1.5, 0.01);
  EXPECT_LE(max_roll_rate, p.tilt.rate_limit_radps * (1 + 1e-12));
}

TEST(Washout, TiltNeverExceedsItsMaximumAngle) {
  const WashoutParams p;
  WashoutState s;
  reset(p, s);
  WashoutOutput out;
  for (int k = 0; k < 30000; ++k) step(p, s, input(0.9 * kG), kDt, out);  // 0.9 g for 30 s
  EXPECT_GE(out.tilt_pitch_rad, -p.tilt.max_angle_rad - 1e-12);
  // The soft limit bounds the sustained cue at 2.5 m/s²: asin(2.5/g) = 14.8° < 16°.
  EXPECT_NEAR(out.tilt_pitch_rad, -std::asin(2.5 / kG), 0.1 * kDeg);
}

// ------------------------------------------------------------------------------------------
// Braking manoeuvre: the platform's specific force (incl. gravity from tilt) follows the vehicle's.

namespace {

struct BrakingRun {
  CueingReport report;
  double fp_sustained = 0, fv_sustained = 0;  // mean over 7–10 s
};

// 25 m/s, brake at 3 m/s² (0.3 s ramp-in) from t = 2 s to the stop at ~10.5 s, then 8 s at rest.
// The body pitches nose down 0.003 rad per m/s² with a 0.15 s lag, which also enters f_x.
BrakingRun braking(const WashoutParams& p) {
  WashoutState s;
  reset(p, s);
  WashoutOutput out;
  CueingAccumulator acc;
  double v = 25.0, pitch = 0.0;
  BrakingRun r;
  int n_sustained = 0;
  for (int k = 0; k < 18500; ++k) {
    const double t = k * kDt;
    double ax = 0;
    if (t > 2.0 && v > 0) ax = -3.0 * std::min(1.0, (t - 2.0) / 0.3);
    v = std::max(0.0, v + ax * kDt);
    VehicleMotion m;
    m.accel_cg_mps2 = {ax, 0, 0};
    const double pitch_next = pitch + (-0.003 * ax - pitch) * kDt / 0.15;
    m.angular_rate_radps = {0, (pitch_next - pitch) / kDt, 0};
    m.pitch_rad = pitch = pitch_next;
    const WashoutInput in = washout_input(p, m);
    step(p, s, in, kDt, out);
    acc.add({t, in.specific_force_mps2, out.platform_specific_force_mps2, out.pose});
    if (t >= 7.0 && t < 10.0) {
      r.fp_sustained += out.platform_specific_force_mps2.x();
      r.fv_sustained += in.specific_force_mps2.x();
      ++n_sustained;
    }
  }
  r.fp_sustained /= n_sustained;
  r.fv_sustained /= n_sustained;
  r.report = acc.report();
  return r;
}

}  // namespace

TEST(Washout, PlatformSpecificForceCorrelatesWithTheVehicleInBraking) {
  const WashoutParams p;
  const BrakingRun run = braking(p);
  const CueingAxis& x = run.report.force[0];
  EXPECT_GT(x.correlation, 0.5);
  // During the sustained braking the platform pushes the driver forward too (tilt, nose down),
  // at the tilt's scale (0.6) of the vehicle's strength.
  EXPECT_LT(run.fp_sustained, 0.0);
  EXPECT_NEAR(run.fp_sustained / run.fv_sustained, p.tilt.gain, 0.1);
  EXPECT_EQ(x.false_cue_episodes, 0u);
  // Tilt coordination is what carries the sustained cue: without it the correlation collapses.
  WashoutParams no_tilt = p;
  no_tilt.tilt.enabled = false;
  const BrakingRun flat = braking(no_tilt);
  EXPECT_LT(flat.report.force[0].correlation, x.correlation - 0.2);
  EXPECT_LT(std::abs(flat.fp_sustained), 0.2);
  // The platform's pitch rate: the tilt (≤ 3°/s) plus the rotational channel's share of the
  // body's own nose-dive (0.5 × ≈ 6°/s at the onset).
  EXPECT_LE(run.report.peak_pitch_rate_radps, p.tilt.rate_limit_radps + 4 * kDeg);
}

// ------------------------------------------------------------------------------------------
// Rotational channel.

TEST(Washout, SustainedYawRateGivesAYawThatReturns) {
  // angle/rate = s/(s+1)²: for a rate step r, angle(t) = k·r·t·e^{−t}, peak k·r/e at t = 1 s.
  const WashoutParams p;
  WashoutState s;
  reset(p, s);
  WashoutOutput out;
  WashoutInput in = input(0);
  in.angular_rate_radps = {0, 0, 10 * kDeg};  // below the soft knee (15°/s)
  double peak = 0, t_peak = 0, peak_pose = 0;
  for (int k = 1; k <= 15000; ++k) {
    step(p, s, in, kDt, out);
    // The channel's own output (the command): a rate step needs an infinite angular
    // acceleration, which the envelope (60°/s²) smooths; the pose follows below.
    if (out.command[kPoseYaw] > peak) {
      peak = out.command[kPoseYaw];
      t_peak = k * kDt;
    }
    peak_pose = std::max(peak_pose, out.pose[kPoseYaw]);
  }
  EXPECT_NEAR(peak, 0.5 * 10 * kDeg / std::exp(1.0), 0.01 * peak);
  EXPECT_NEAR(t_peak, 1.0, 0.02);
  EXPECT_NEAR(peak_pose, peak, 0.1 * peak);
  EXPECT_LT(std::abs(out.command[kPoseYaw]), 0.01 * kDeg);
  EXPECT_LT(std::abs(out.pose[kPoseYaw]), 0.01 * kDeg);
}

// ------------------------------------------------------------------------------------------
// Robustness.

TEST(Washout, LongStepsAreSplitIntoSubsteps) {
  // After an overrun the loop steps 10 ms at once: the result stays with the 1 ms run.
  const WashoutParams p;
  WashoutState a, b;
  reset(p, a);
  reset(p, b);
  WashoutOutput oa, ob;
  double worst = 0;
  for (int k = 0; k < 8000; ++k) {
    const double t = (k + 1) * kDt;
    const WashoutInput in = input(2.0 * std::sin(1.3 * t), 1.5 * std::sin(0.7 * t));
    step(p, a, in, kDt, oa);
    if (k % 10 == 9) {
      step(p, b, in, 10 * kDt, ob);  // one long step covering the last ten
      for (std::size_t i = 0; i < kPoseAxes; ++i) {
        worst = std::max(worst, std::abs(oa.pose[i] - ob.pose[i]));
      }
    }
  }
  EXPECT_LT(worst, 2e-4);  // [m or rad]; linear input interpolation vs the sampled input
}

TEST(Washout, NonFiniteInputIsRejectedAndCounted) {
  const WashoutParams p;
  WashoutState s;
  reset(p, s);
  WashoutOutput out;
  for (int k = 0; k < 500; ++k) step(p, s, input(1.0), kDt, out);
  const Pose6 before = out.pose;
  WashoutInput bad = input(std::numeric_limits<double>::quiet_NaN());
  step(p, s, bad, kDt, out);
  EXPECT_TRUE(out.input_rejected);
  EXPECT_EQ(s.rejected_inputs, 1u);
  for (std::size_t i = 0; i < kPoseAxes; ++i) {
    EXPECT_TRUE(std::isfinite(out.pose[i]));
    EXPECT_NEAR(out.pose[i], before[i], 0.01);  // carried on with the last valid input
  }
  step(p, s, input(1.0), kDt, out);
  EXPECT_FALSE(out.input_rejected);
}

TEST(Washout, StepIsDeterministic) {
  const WashoutParams p;
  WashoutState a, b;
  reset(p, a);
  reset(p, b);
  WashoutOutput oa, ob;
  for (int k = 0; k < 5000; ++k) {
    WashoutInput in = input(3 * std::sin(k * 0.003), 2 * std::cos(k * 0.002), kG + std::sin(k * 0.01));
    in.angular_rate_radps = {0.1 * std::sin(k * 0.004), 0.05, -0.2 * std::cos(k * 0.001)};
    step(p, a, in, kDt, oa);
    step(p, b, in, kDt, ob);
    ASSERT_EQ(oa.pose, ob.pose);
  }
}

TEST(Washout, ResetWithAnInitialInputHasNoStartUpTransient) {
  // Starting on a 5 % uphill road: f_x = −g·sin(2.9°); no surge jump, only the slow tilt.
  const WashoutParams p;
  VehicleMotion m;
  m.pitch_rad = -std::atan(0.05);  // nose up
  const WashoutInput in = washout_input(p, m);
  WashoutState s;
  reset(p, s, in);
  WashoutOutput out;
  double max_x = 0;
  for (int k = 0; k < 5000; ++k) {
    step(p, s, in, kDt, out);
    max_x = std::max(max_x, std::abs(out.pose[kPoseX]));
  }
  // Only the tilt's small rotation of the settled demand remains (the plain reset would jump).
  EXPECT_LT(max_x, 1e-4);
  EXPECT_LT(out.pose[kPosePitch], 0.0);  // tilting nose up like the car
  reset(p, s);
  double max_x_plain = 0;
  for (int k = 0; k < 5000; ++k) {
    step(p, s, in, kDt, out);
    max_x_plain = std::max(max_x_plain, std::abs(out.pose[kPoseX]));
  }
  EXPECT_GT(max_x_plain, 0.01);
}

TEST(Washout, ValidateRejectsBadParameters) {
  EXPECT_NO_THROW(validate(WashoutParams{}));
  auto rejects = [](auto edit) {
    WashoutParams p;
    edit(p);
    EXPECT_THROW(validate(p), std::invalid_argument);
  };
  rejects([](WashoutParams& p) { p.translational[0].hp_order = 4; });
  rejects([](WashoutParams& p) { p.translational[1].soft_knee_mps2 = 3.0; });  // ≥ limit
  rejects([](WashoutParams& p) { p.translational[2].hp_natural_freq_radps = -1; });
  rejects([](WashoutParams& p) { p.rotational[2].hp_damping_ratio = 0.0; });
  rejects([](WashoutParams& p) { p.tilt.max_angle_rad = 22 * kDeg; });  // beyond the roll limit
  rejects([](WashoutParams& p) { p.tilt.rate_limit_radps = 0; });
  rejects([](WashoutParams& p) { p.tilt.soft_limit_mps2 = 10.0; });  // ≥ g
  rejects([](WashoutParams& p) { p.max_substep_s = 0.1; });
  rejects([](WashoutParams& p) { p.envelope.axis[kPoseX].position = 0; });
  rejects([](WashoutParams& p) { p.head_from_cg_m.x() = std::numeric_limits<double>::quiet_NaN(); });
}

TEST(Washout, CachedDerivedValuesEqualFreshOnesBitForBit) {
  // The state keeps the models, the tilt tracker's constants, the envelope's per-axis constants
  // and the last rotation's sines and cosines for the substep size. A state that is made to
  // derive everything afresh before every step (as the step did before) must give the same bits,
  // with the step size changing (overrun-long steps, split into substeps, and back).
  const WashoutParams p;
  WashoutState cached, fresh;
  reset(p, cached);
  reset(p, fresh);
  WashoutOutput oc, of;
  for (int k = 0; k < 6000; ++k) {
    WashoutInput in = input(4 * std::sin(k * 0.003), 3 * std::cos(k * 0.0021), kG + std::sin(k * 0.01));
    in.angular_rate_radps = {0.3 * std::sin(k * 0.004), 0.2 * std::cos(k * 0.0017), -0.4 * std::cos(k * 0.001)};
    const double dt = k % 97 == 0 ? 2.5e-3 : (k % 89 == 0 ? 0.7e-3 : kDt);
    fresh.derived.h_s = 0.0;
    fresh.trig_roll_rad = std::numeric_limits<double>::quiet_NaN();
    fresh.envelope.axis_constants[0].h_s = 0.0;
    step(p, cached, in, dt, oc);
    step(p, fresh, in, dt, of);
    ASSERT_EQ(std::memcmp(oc.pose.data(), of.pose.data(), sizeof oc.pose), 0) << "step " << k;
    ASSERT_EQ(std::memcmp(oc.velocity.data(), of.velocity.data(), sizeof oc.velocity), 0);
    ASSERT_EQ(std::memcmp(oc.accel.data(), of.accel.data(), sizeof oc.accel), 0);
    ASSERT_EQ(oc.limited_mask, of.limited_mask) << "step " << k;
    for (int i = 0; i < 3; ++i) {
      ASSERT_EQ(oc.platform_specific_force_mps2[i], of.platform_specific_force_mps2[i]);
    }
  }
}
