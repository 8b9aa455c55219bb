// The multibody 14-DOF model (rt/vehicle/multibody14) against physics on the shipped 2007 Acura
// TSX file: static wheel loads, the suspension kinematics (designed signs, roll centres), the
// linear-range yaw-rate gain against its equivalent single-track model, an ISO 4138
// constant-radius test against the measured understeer gradient, braking and holding on a
// grade, pulling away from rest, zero heap allocation in step() and refusal of non-finite input.
// Each test states what it expects. No timing assertions.

#include "drivesim/vehicle/multibody14.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>

#include "alloc_counter.hpp"
#include "drivesim/config/reader.hpp"
#include "step_variants.hpp"

namespace {

using namespace drivesim::vehicle;
namespace road = drivesim::road;

constexpr double kG = 9.80665;  // [m/s²]
constexpr double kDt = 0.001;   // [s]
constexpr double kDeg = 180.0 / M_PI;

const Multibody14Model& tsx() {
  static const Multibody14Model m =
      load_multibody14(DRIVESIM_SOURCE_DIR "/config/vehicles/acura_tsx_multibody14.toml");
  return m;
}

const road::Road& flat() {
  static const road::Road r;
  return r;
}

void run(const Multibody14Model& m, Multibody14State& s, const Multibody14Inputs& in,
         double seconds, const road::Road& rd = flat()) {
  const long n = std::lround(seconds / kDt);
  for (long i = 0; i < n; ++i) {
    ASSERT_EQ(step(m, s, in, rd, kDt), StepStatus::kOk) << "t = " << s.time_s;
  }
}

double load_sum(const Multibody14State& s) {
  double f = 0;
  for (double l : s.wheel_load_n) f += l;
  return f;
}

}  // namespace

TEST(Multibody14, SuspensionKinematicsHaveTheDesignedSignsAndPlausibleRollCentres) {
  const Multibody14Model& m = tsx();
  const char* names[2] = {"front MacPherson", "rear semi-trailing arm"};
  for (int ax = 0; ax < 2; ++ax) {
    const KinematicTable& t = m.d.kin[static_cast<std::size_t>(ax)];
    const double s = 0.05;  // 50 mm of bump / rebound
    const double camber_bump = t.at(kKinCamber, s) - t.at(kKinCamber, 0.0);
    const double camber_reb = t.at(kKinCamber, -s) - t.at(kKinCamber, 0.0);
    const double toe_bump = t.at(kKinToeIn, s) - t.at(kKinToeIn, 0.0);
    const double track_bump = 2.0 * t.at(kKinCDy, s);
    const double rc0 = t.at(kKinRollCentre, 0.0);
    std::printf(
        "%s: per 50 mm bump camber %+.3f deg (rebound %+.3f), toe-in %+.3f deg, track "
        "%+.1f mm, wheel centre x %+.1f mm; roll centre %.1f mm at design, %.1f mm at "
        "+50, %.1f mm at -50; motion ratios spring %.3f damper %.3f bar %.3f\n",
        names[ax], camber_bump * kDeg, camber_reb * kDeg, toe_bump * kDeg, 1e3 * track_bump,
        1e3 * t.at(kKinWcDx, s), 1e3 * rc0, 1e3 * t.at(kKinRollCentre, s),
        1e3 * t.at(kKinRollCentre, -s), t.at(kKinSpringMr, 0.0), t.at(kKinDamperMr, 0.0),
        t.at(kKinBarMr, 0.0));
    // Static camber and toe as designed.
    EXPECT_NEAR(t.at(kKinCamber, 0.0), (ax == 0 ? m.front : m.rear).static_camber_rad, 1e-6);
    EXPECT_NEAR(t.at(kKinToeIn, 0.0), (ax == 0 ? m.front : m.rear).static_toe_in_rad, 1e-6);
    // Negative camber gain in bump, positive in rebound (both mechanisms).
    EXPECT_LT(camber_bump, -0.1 / kDeg);
    EXPECT_GT(camber_reb, 0.1 / kDeg);
    // Toe: front toe-out in bump (roll understeer), rear toe-in in bump (roll understeer).
    if (ax == 0) {
      EXPECT_LT(toe_bump, 0.0);
    } else {
      EXPECT_GT(toe_bump, 0.0);
    }
    EXPECT_LT(std::abs(toe_bump), 0.5 / kDeg);  // small: a bump-steer, not a steer
    // Roll centres: above ground, below the wheel centre; the MacPherson's drops in bump.
    EXPECT_GT(rc0, 0.01);
    EXPECT_LT(rc0, 0.20);
    if (ax == 0) {
      EXPECT_LT(t.at(kKinRollCentre, s), rc0);
    }
    // Motion ratios of a plausible installation.
    EXPECT_GT(t.at(kKinSpringMr, 0.0), 0.4);
    EXPECT_LT(t.at(kKinSpringMr, 0.0), 1.05);
  }
  const Multibody14Linear lin = linear_figures(m);
  std::printf(
      "effective axle cornering stiffness front %.1f kN/rad (tyres %.1f), rear %.1f "
      "kN/rad (tyres %.1f); roll gradient %.2f deg/g; roll steer front %+.3f rear %+.3f; "
      "pneumatic trail front %.1f rear %.1f mm; equivalent single-track understeer gradient %.2f "
      "deg/g\n",
      1e-3 * lin.front_npr, 1e-3 * lin.tyre_front_npr, 1e-3 * lin.rear_npr,
      1e-3 * lin.tyre_rear_npr, lin.roll_gradient_rad_per_mps2 * kG * kDeg, lin.front_roll_steer,
      lin.rear_roll_steer, 1e3 * lin.front_pneumatic_trail_m, 1e3 * lin.rear_pneumatic_trail_m,
      understeer_gradient(equivalent_single_track(m)) * kG * kDeg);
}

TEST(Multibody14, TrailingArmRatesMatchTheClosedFormOfItsPivotAxis) {
  // An independent check of the solver: a rigid arm on a revolute axis u through P turns by
  // dθ = ds / (u × (W − P))_z for a wheel-centre rise ds, and its spin axis a turns by u × a·dθ,
  // so at design d(camber)/ds = −(u × a)_z / (u × (W − P))_z / cos(camber) and, with
  // toe-in = atan2(a_x, a_y), d(toe-in)/ds = (a_y·da_x − a_x·da_y) / (a_x² + a_y²). The loader
  // moved the points rigidly: the differences used here are unchanged.
  const Multibody14Model& m = tsx();
  const TrailingArmPoints& p = m.rear_points;
  const Eigen::Vector3d u = (p.pivot_outer - p.pivot_inner).normalized();
  const double lever = u.cross(p.wheel_centre - p.pivot_inner).z();
  const double g0 = m.rear.static_camber_rad, t0 = m.rear.static_toe_in_rad;
  const Eigen::Vector3d a = std::cos(g0) * Eigen::Vector3d(std::sin(t0), std::cos(t0), 0.0) -
                            std::sin(g0) * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d da = u.cross(a) / lever;  // d(axis)/ds
  const double camber_rate = -da.z() / std::sqrt(1.0 - a.z() * a.z());
  // toe-in = atan2(a_x, a_y) for the outward axis a of the left wheel (heading a × z).
  const double toe_rate = (a.y() * da.x() - a.x() * da.y()) / (a.x() * a.x() + a.y() * a.y());
  const KinematicTable& t = m.d.kin[1];
  const double h = 0.005;
  const double camber_rate_table = (t.at(kKinCamber, h) - t.at(kKinCamber, -h)) / (2 * h);
  const double toe_rate_table = (t.at(kKinToeIn, h) - t.at(kKinToeIn, -h)) / (2 * h);
  std::printf(
      "semi-trailing arm at design: camber %.4f rad/m (closed form %.4f), toe-in %.4f "
      "rad/m (closed form %.4f)\n",
      camber_rate_table, camber_rate, toe_rate_table, toe_rate);
  EXPECT_NEAR(camber_rate_table, camber_rate, 0.03 * std::abs(camber_rate));
  EXPECT_NEAR(toe_rate_table, toe_rate, 0.03 * std::abs(toe_rate));
}

TEST(Multibody14, MacPhersonRollCentreMatchesTheInstantCentreConstruction) {
  // The textbook front-view construction (Reimpell): the instant centre of a MacPherson corner is
  // where the perpendicular to the strut axis through the top mount meets the lower-arm line
  // (from its pivot axis to the ball joint); the roll centre is where the line from the contact
  // point to that instant centre crosses the centre plane. Independent of the 3-D Newton solver
  // and of the table's force-based roll centre; they agree up to the 3-D effects of the small
  // caster and the arm axis's slight sweep (within 10 %).
  const Multibody14Model& m = tsx();
  const MacPhersonPoints& p = m.front_points;
  auto yz = [](const Eigen::Vector3d& v) { return Eigen::Vector2d(v.y(), v.z()); };
  const Eigen::Vector3d strut = p.strut_top_mount - p.strut_lower_mount;
  const Eigen::Vector2d t = yz(p.strut_top_mount);
  const Eigen::Vector2d d1(strut.z(), -strut.y());  // perpendicular to the strut, front view
  const double f = (p.lower_ball_joint.x() - p.lower_arm_front_pivot.x()) /
                   (p.lower_arm_rear_pivot.x() - p.lower_arm_front_pivot.x());
  const Eigen::Vector2d a =
      yz(p.lower_arm_front_pivot + f * (p.lower_arm_rear_pivot - p.lower_arm_front_pivot));
  const Eigen::Vector2d b = yz(p.lower_ball_joint);
  const Eigen::Vector2d d2 = b - a;
  // t + λ·d1 = a + μ·d2
  Eigen::Matrix2d A;
  A << d1, -d2;
  const Eigen::Vector2d lm = A.colPivHouseholderQr().solve(a - t);
  const Eigen::Vector2d ic = t + lm(0) * d1;
  const Eigen::Vector2d c(m.d.track_m[0] / 2.0, 0.0);  // contact point at design
  const double rc_construction = c.y() + (ic.y() - c.y()) * (0.0 - c.x()) / (ic.x() - c.x());
  const double rc_table = m.d.kin[0].at(kKinRollCentre, 0.0);
  std::printf(
      "MacPherson instant centre y %.3f z %.3f m; roll centre %.1f mm (construction) vs "
      "%.1f mm (solved table)\n",
      ic.x(), ic.y(), 1e3 * rc_construction, 1e3 * rc_table);
  EXPECT_NEAR(rc_table, rc_construction, 0.10 * std::abs(rc_construction));
}

TEST(Multibody14, StaticEquilibriumLoadsSumToWeightAndSplitByCgPosition) {
  const Multibody14Model& m = tsx();
  Multibody14State s = initial_multibody14_state(m, flat(), 0, 0, 0, 0, Selector::P);
  s.x(kMZ) += 0.02;  // disturb the start: the test sees a settling, not the designed state
  s.x(kMRoll) = 0.01;
  Multibody14Inputs in;
  in.selector = Selector::P;
  run(m, s, in, 4.0);
  const double w = m.mass_kg * kG;
  const double L = m.cg_to_front_m + m.cg_to_rear_m;
  const double front = s.wheel_load_n[kFl] + s.wheel_load_n[kFr];
  const double rear = s.wheel_load_n[kRl] + s.wheel_load_n[kRr];
  std::printf(
      "static loads FL %.1f FR %.1f RL %.1f RR %.1f N, sum %.1f N (m·g %.1f N), front "
      "share %.4f (b/L %.4f); travel FL %.2f mm\n",
      s.wheel_load_n[0], s.wheel_load_n[1], s.wheel_load_n[2], s.wheel_load_n[3], load_sum(s), w,
      front / (front + rear), m.cg_to_rear_m / L, 1e3 * s.suspension_travel_m[0]);
  EXPECT_NEAR(load_sum(s), w, 0.005 * w);
  EXPECT_NEAR(front / (front + rear), m.cg_to_rear_m / L, 0.02 * m.cg_to_rear_m / L);
  // Symmetric after settling, within what the tyres' lateral deflection keeps at rest: the
  // disturbed start scrubbed the contact patches sideways (track change) and a stopped tyre does
  // not relax, so a small left-right jacking difference remains (physical, < 0.1 %).
  EXPECT_NEAR(s.wheel_load_n[kFl], s.wheel_load_n[kFr], 0.001 * s.wheel_load_n[kFl]);
  EXPECT_LT(std::abs(s.x(kMVx)), 1e-3);
  EXPECT_LT(std::abs(s.x(kMVz)), 1e-3);
  EXPECT_LT(std::abs(s.suspension_travel_m[kFl]), 2e-3);  // back at the design ride height
  const Eigen::Vector3d f = specific_force_at(s, Eigen::Vector3d(0.2, 0.37, 0.6));
  EXPECT_NEAR(f.z(), kG, 0.01);
  EXPECT_NEAR(f.x(), 0.0, 0.01);
}

TEST(Multibody14, RideFrequenciesFollowTheSpringsThroughTheirMotionRatios) {
  // Undamped variant (dampers and tyre damping off), in N with no brake: the wheels roll freely,
  // so the body's pitch does not couple to the tyres' longitudinal springs (with the front wheels
  // held by the park pawl the body pitches about another centre: 1.34 Hz front). With the pitch
  // dynamic index
  // I_y/(m_s·a_s·b_s) ≈ 1 each end of the body rides on its own axle like a quarter car: the
  // sprung corner mass on the geometric wheel rate (k·MR² plus the preload's share of the motion
  // ratio's progression, F_pre·dMR/ds), the unsprung mass on the tyre. One end at a time is
  // dropped 2 cm (the body turns about the other axle); the frequency of the body point over that
  // axle (zero crossings over 4 s) against the quarter car's body-mode eigenfrequency, within 3 %.
  Multibody14Model m = tsx();
  m.front.damping_n_s_per_m = m.rear.damping_n_s_per_m = 0.0;
  m.tyre_vertical_damping_n_s_per_m = 0.0;
  const double L = m.d.wheelbase_m, as = m.d.sprung_cg_behind_front_m;
  for (int ax = 0; ax < 2; ++ax) {
    const int corner = ax == 0 ? kFl : kRl;
    Multibody14State s = initial_multibody14_state(m, flat(), 0, 0, 0, 0, Selector::N);
    const Eigen::Vector3d p0 = s.x.segment<3>(kMX) + body_to_earth(s.x) * m.d.attach_body[corner];
    // Drop this end by 2 cm, the other end where it is.
    s.x(kMZ) -= 0.02 * (ax == 0 ? (L - as) / L : as / L);
    s.x(kMPitch) += (ax == 0 ? 0.02 : -0.02) / L;
    s.integrator.reset();
    Multibody14Inputs in;
    in.selector = Selector::N;
    double last = 0, first_cross = -1, last_cross = -1;
    int crossings = 0;
    for (int i = 0; i < 4000; ++i) {
      ASSERT_EQ(step(m, s, in, flat(), kDt), StepStatus::kOk);
      const Eigen::Vector3d p = s.x.segment<3>(kMX) + body_to_earth(s.x) * m.d.attach_body[corner];
      const double e = p.z() - p0.z();
      if (i > 0 && ((last < 0) != (e < 0))) {
        if (first_cross < 0) first_cross = s.time_s;
        last_cross = s.time_s;
        ++crossings;
      }
      last = e;
    }
    const Multibody14Axle& a = ax == 0 ? m.front : m.rear;
    const KinematicTable& t = m.d.kin[static_cast<std::size_t>(ax)];
    const double mr = t.at(kKinSpringMr, 0.0);
    const double dmr = (t.at(kKinSpringMr, 0.005) - t.at(kKinSpringMr, -0.005)) / 0.01;
    const double kw = a.spring_rate_n_per_m * mr * mr + m.d.spring_preload_n[corner] * dmr;
    const double kt = m.tire.dim.vertical_stiffness_n_per_m;
    const double ms = m.d.static_load_n[corner] / kG - a.unsprung_mass_kg;
    const double mu = a.unsprung_mass_kg;
    // Quarter car: det([kw − ω²ms, −kw; −kw, kw + kt − ω²mu]) = 0, the lower root.
    const double A = ms * mu, B = -(kw * mu + (kw + kt) * ms), C = kw * kt;
    const double w2 = (-B - std::sqrt(B * B - 4 * A * C)) / (2 * A);
    const double f_expected = std::sqrt(w2) / (2 * M_PI);
    const double f = 0.5 * (crossings - 1) / (last_cross - first_cross);
    std::printf(
        "%s ride: %.3f Hz; quarter car %.3f Hz on the wheel rate %.1f kN/m (spring %.0f "
        "kN/m, MR %.3f, dMR/ds %.2f 1/m)\n",
        ax == 0 ? "front" : "rear", f, f_expected, 1e-3 * kw, 1e-3 * a.spring_rate_n_per_m, mr,
        dmr);
    ASSERT_GE(crossings, 8);
    EXPECT_NEAR(f, f_expected, 0.03 * f_expected);
  }
}

TEST(Multibody14, BumpAndReboundStopsLimitTheTravel) {
  // The body at rest is given a vertical velocity: down (bump) and up (rebound). Without the
  // stops the springs alone let the wheels travel well past the stop clearances; with them
  // (200 kN/m at the wheel) the travel is cut to near the clearance.
  Multibody14Model with = tsx();
  Multibody14Model without = with;
  without.front.bump_stiffness_n_per_m = without.rear.bump_stiffness_n_per_m = 0.0;
  without.front.rebound_stiffness_n_per_m = without.rear.rebound_stiffness_n_per_m = 0.0;
  auto extreme = [&](const Multibody14Model& m, double vz, bool bump) {
    Multibody14State s = initial_multibody14_state(m, flat(), 0, 0, 0, 0, Selector::N);
    s.x(kMVz) = vz;
    Multibody14Inputs in;
    double e = 0.0;
    for (int i = 0; i < 600; ++i) {  // the first swing only
      EXPECT_EQ(step(m, s, in, flat(), kDt), StepStatus::kOk);
      const double t = s.suspension_travel_m[kFl];
      e = bump ? std::max(e, t) : std::min(e, t);
    }
    return e;
  };
  const double bump_with = extreme(with, -1.5, true), bump_without = extreme(without, -1.5, true);
  const double reb_with = extreme(with, 1.6, false), reb_without = extreme(without, 1.6, false);
  std::printf(
      "front-left travel: body down at 1.5 m/s %+.1f mm with stops, %+.1f mm without "
      "(bump clearance %.0f mm); up at 1.6 m/s %+.1f mm with, %+.1f mm without (rebound "
      "clearance %.0f mm)\n",
      1e3 * bump_with, 1e3 * bump_without, 1e3 * with.front.bump_clearance_m, 1e3 * reb_with,
      1e3 * reb_without, 1e3 * with.front.rebound_clearance_m);
  ASSERT_GT(bump_without, with.front.bump_clearance_m + 0.01) << "must reach the bump stop";
  ASSERT_LT(reb_without, -with.front.rebound_clearance_m - 0.01) << "must reach the rebound stop";
  EXPECT_LT(bump_with, with.front.bump_clearance_m + 0.02);
  EXPECT_GT(reb_with, -with.front.rebound_clearance_m - 0.02);
  EXPECT_LT(bump_with, bump_without - 0.005);
  EXPECT_GT(reb_with, reb_without + 0.005);
}

TEST(Multibody14, SteadyStateYawGainMatchesTheEquivalentSingleTrackModelInTheLinearRange) {
  // r/δ at ~20 m/s and ~0.15 g against u/(L + K·u²) of the single-track model whose axle
  // stiffnesses include the compliance steer, roll steer and roll camber (linear_figures()).
  const Multibody14Model& m = tsx();
  const SingleTrackParams st = equivalent_single_track(m);
  Multibody14State s = initial_multibody14_state(m, flat(), 0, 0, 0, 20.0, Selector::N);
  Multibody14Inputs in;
  in.selector = Selector::N;
  run(m, s, in, 0.5);
  in.steering_wheel_angle_rad = 1.2 / kDeg * st.steering_ratio;  // 1.2° at the road wheels
  run(m, s, in, 4.0);
  const double u = s.x(kMVx);
  const double r = s.x(kMR);
  const double delta = in.steering_wheel_angle_rad / st.steering_ratio;  // the driver's command
  const double gain = r / delta;
  const double L = st.cg_to_front_m + st.cg_to_rear_m;
  const double gain_st = u / (L + understeer_gradient(st) * u * u);
  const double ay = u * r;
  std::printf(
      "at u = %.2f m/s: delta %.5f rad, r %.5f rad/s, ay %.3f m/s² (%.3f g); yaw gain "
      "%.3f 1/s, single-track %.3f 1/s (Cf %.0f, Cr %.0f N/rad): %+.1f %%; roll %.3f deg, "
      "compliance steer FL %.3f deg\n",
      u, delta, r, ay, ay / kG, gain, gain_st, st.front_cornering_stiffness_npr,
      st.rear_cornering_stiffness_npr, 100.0 * (gain / gain_st - 1.0), s.x(kMRoll) * kDeg,
      s.x(kMCompliance + int{kFl}) * kDeg);
  ASSERT_LT(std::abs(ay), 0.3 * kG) << "not in the linear range";
  ASSERT_GT(std::abs(ay), 0.05 * kG) << "the test must turn";
  EXPECT_NEAR(gain, gain_st, 0.10 * gain_st);
  // Steady: the yaw rate has stopped changing.
  const double r0 = s.x(kMR);
  run(m, s, in, 0.5);
  EXPECT_NEAR(s.x(kMR), r0, 0.01 * std::abs(r0));
  EXPECT_NEAR(s.accel_body_mps2.y(), s.x(kMVx) * s.x(kMR), 0.02 * std::abs(ay));
  EXPECT_NEAR(specific_force_at(s, Eigen::Vector3d(0.2, 0.37, 0.6)).y(), ay, 0.1 * std::abs(ay));
  // A left turn rolls the body to the right (positive roll, ISO), compresses and loads the right
  // wheels, and the compliance steers the front wheels to the right (understeer).
  EXPECT_GT(s.x(kMRoll), 0.0);
  EXPECT_GT(s.wheel_load_n[kFr], s.wheel_load_n[kFl]);
  EXPECT_GT(s.suspension_travel_m[kFr], s.suspension_travel_m[kFl]);
  EXPECT_LT(s.x(kMCompliance + int{kFl}), 0.0);
  // Roll gradient against the roll stiffnesses of the geometry (linear_figures), within 15 %.
  const double roll_gradient = s.x(kMRoll) / ay;
  const double roll_expected = linear_figures(m).roll_gradient_rad_per_mps2;
  std::printf("roll gradient %.2f deg/g (from the roll stiffnesses and roll centres %.2f deg/g)\n",
              roll_gradient * kG * kDeg, roll_expected * kG * kDeg);
  EXPECT_NEAR(roll_gradient, roll_expected, 0.15 * roll_expected);
}

TEST(Multibody14, AxleCorneringStiffnessesInASteadyTurnMatchTheLinearFigures) {
  // In a steady turn at ~0.1 g: each axle's lateral force (body frame) over its geometric slip
  // angle (front: steering-wheel angle / ratio − (v + a_s·r)/u, rear: −(v − b_s·r)/u at the
  // sprung-CG reference) against linear_figures(), which solves the same compliance, roll steer
  // and camber thrust analytically. For the shipped file and for a variant with lateral-force
  // compliance steer on both axles, no steering compliance and no camber thrust. Within 4 % (the
  // analysis neglects load transfer and the trail's growth with load).
  Multibody14Model variant = tsx();
  variant.steering_compliance_rad_per_nm = 0.0;
  variant.front.lateral_compliance_steer_rad_per_n = -6e-7;  // steers out of the turn: understeer
  variant.rear.lateral_compliance_steer_rad_per_n = 4e-7;    // steers into the turn: understeer
  variant.front.camber_thrust_per_rad = variant.rear.camber_thrust_per_rad = 0.0;
  for (const Multibody14Model* mp : {&tsx(), static_cast<const Multibody14Model*>(&variant)}) {
    const Multibody14Model& m = *mp;
    const double ratio = equivalent_single_track(m).steering_ratio;
    Multibody14State s = initial_multibody14_state(m, flat(), 0, 0, 0, 20.0, Selector::N);
    Multibody14Inputs in;
    in.steering_wheel_angle_rad = 0.75 / kDeg * ratio;
    run(m, s, in, 4.0);
    const double u = s.x(kMVx), v = s.x(kMVy), r = s.x(kMR);
    const double as = m.d.sprung_cg_behind_front_m, bs = m.d.wheelbase_m - as;
    const double alpha_f = in.steering_wheel_angle_rad / ratio - (v + as * r) / u;
    const double alpha_r = -(v - bs * r) / u;
    double f_front = 0, f_rear = 0;
    for (int i = 0; i < kCorners; ++i) {
      const double d = s.road_wheel_angle_rad[i];
      const double fy = s.tyre[i].fy_n * std::cos(d) + s.tyre[i].fx_n * std::sin(d);
      (i < 2 ? f_front : f_rear) += fy;
    }
    const Multibody14Linear lin = linear_figures(m);
    std::printf(
        "%s: ay %.2f m/s²; front %.1f kN/rad (linear %.1f), rear %.1f kN/rad (linear "
        "%.1f)\n",
        mp == &variant ? "lateral-force compliance variant" : "shipped", u * r,
        1e-3 * f_front / alpha_f, 1e-3 * lin.front_axle_force_npr, 1e-3 * f_rear / alpha_r,
        1e-3 * lin.rear_axle_force_npr);
    EXPECT_NEAR(f_front / alpha_f, lin.front_axle_force_npr, 0.04 * lin.front_axle_force_npr);
    EXPECT_NEAR(f_rear / alpha_r, lin.rear_axle_force_npr, 0.04 * lin.rear_axle_force_npr);
  }
}

namespace {

// A test-local ISO 4138 constant-radius run: the car drives a circle of radius R (centre to the
// left of the start) in D while a speed controller ramps the speed slowly up and a steering
// controller holds the radius. Samples (ay, steering-wheel angle / ratio − L·r/u) are collected
// once per 10 ms; the understeer gradient is the slope of the least-squares line over the band.
struct Iso4138Result {
  double gradient_rad_per_mps2 = 0;  // dδ/day with δ the steering-wheel angle / ratio
  double max_ay_mps2 = 0;
  double max_radius_error_m = 0;
  int samples = 0;
};

Iso4138Result iso4138(const Multibody14Model& m, double radius_m, double ay_lo, double ay_hi) {
  Iso4138Result res;
  const SingleTrackParams st = equivalent_single_track(m);
  const double L = st.cg_to_front_m + st.cg_to_rear_m;
  const double v0 = std::sqrt(0.05 * kG * radius_m);
  const double v1 = std::sqrt(0.45 * kG * radius_m);
  Multibody14State s = initial_multibody14_state(m, flat(), 0, -radius_m, 0, v0, Selector::D);
  Multibody14Inputs in;
  in.selector = Selector::D;
  double ff = L / radius_m;  // feed-forward road-wheel angle, starts at the kinematic one
  double sw = st.steering_ratio * ff;
  double throttle_i = 0.1;
  const double ramp_mps2 = 0.04;  // slow: quasi-steady (ISO 4138 allows slowly increasing speed)
  const double t_end = 10.0 + (v1 - v0) / ramp_mps2;
  double sxx = 0, sx = 0, sy = 0, sxy = 0;
  int n = 0;
  for (long k = 0; k < std::lround(t_end / kDt); ++k) {
    const double t = s.time_s;
    const double v_target = t < 10.0 ? v0 : std::min(v1, v0 + ramp_mps2 * (t - 10.0));
    const double u = s.x(kMVx);
    // Speed: PI on throttle.
    const double ev = v_target - u;
    throttle_i = std::clamp(throttle_i + 0.05 * ev * kDt, 0.0, 1.0);
    in.throttle = std::clamp(throttle_i + 0.3 * ev, 0.0, 1.0);
    // Steering: path following on the circle (radial and course errors at the CG) around a
    // slowly integrated feed-forward angle.
    const double px = s.x(kMX), py = s.x(kMY);
    const double dist = std::hypot(px, py);
    const double e_r = dist - radius_m;  // > 0: outside the circle, steer more to the left
    const double tangent = std::atan2(py, px) + M_PI / 2;
    const double course = s.x(kMYaw) + std::atan2(s.x(kMVy), std::max(u, 0.1));
    const double e_course = std::remainder(tangent - course, 2 * M_PI);  // > 0: steer left
    ff += 0.002 * e_r * kDt;
    sw = st.steering_ratio * (ff + 0.013 * e_r + 0.35 * e_course);
    in.steering_wheel_angle_rad = sw;
    if (step(m, s, in, flat(), kDt) != StepStatus::kOk) {
      ADD_FAILURE() << "step refused at t = " << s.time_s;
      return res;
    }
    if (t > 10.0) {
      res.max_radius_error_m = std::max(res.max_radius_error_m, std::abs(e_r));
    }
    const double ay = s.x(kMVx) * s.x(kMR);
    res.max_ay_mps2 = std::max(res.max_ay_mps2, ay);
    if (t > 10.0 && k % 10 == 0 && ay >= ay_lo && ay <= ay_hi) {
      const double y = sw / st.steering_ratio - L * s.x(kMR) / s.x(kMVx);
      sx += ay;
      sy += y;
      sxx += ay * ay;
      sxy += ay * y;
      ++n;
    }
  }
  res.samples = n;
  if (n > 2) res.gradient_rad_per_mps2 = (n * sxy - sx * sy) / (n * sxx - sx * sx);
  return res;
}

}  // namespace

TEST(Multibody14, Iso4138ConstantRadiusUndersteerGradientMatchesTheMeasuredCar) {
  // Measured 2007 Acura TSX: 3.6 deg/g (reference.md). Fitted over 0.1 … 0.4 g on R = 100 m.
  const Multibody14Model& m = tsx();
  const Iso4138Result r = iso4138(m, 100.0, 0.1 * kG, 0.4 * kG);
  const double k_deg_per_g = r.gradient_rad_per_mps2 * kDeg * kG;
  const double k_linear = understeer_gradient(equivalent_single_track(m)) * kDeg * kG;
  std::printf(
      "ISO 4138, R = 100 m: understeer gradient %.2f deg/g over 0.1-0.4 g (%d samples; "
      "measured 3.60 deg/g; equivalent single-track %.2f deg/g); max ay %.2f g; max "
      "radius error %.2f m\n",
      k_deg_per_g, r.samples, k_linear, r.max_ay_mps2 / kG, r.max_radius_error_m);
  ASSERT_GT(r.samples, 100);
  ASSERT_GT(r.max_ay_mps2, 0.4 * kG);
  EXPECT_LT(r.max_radius_error_m, 1.0);
  EXPECT_NEAR(k_deg_per_g, 3.6, 0.15 * 3.6);
}

TEST(Multibody14, StraightBrakingStopsWithoutReversingAndHoldsStill) {
  const Multibody14Model& m = tsx();
  Multibody14State s = initial_multibody14_state(m, flat(), 0, 0, 0, 20.0, Selector::N);
  Multibody14Inputs in;
  in.selector = Selector::N;
  in.brake = 0.25;
  double max_decel = 0.0, max_u = 0.0, x_max = 0.0, min_pitch = 0.0, max_pitch = 0.0;
  auto ground_x = [&] {
    return s.x(kMX) +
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
    max_pitch = std::max(max_pitch, s.x(kMPitch));
    min_pitch = std::min(min_pitch, s.x(kMPitch));
    if (t_stop < 0 && s.x(kMVx) < 0.01) t_stop = s.time_s;
  }
  const double rock_back = x_max - ground_x();
  std::printf(
      "stopped (< 1 cm/s) after %.2f s at %.2f m; max deceleration %.2f m/s²; dive %.2f "
      "deg; rock-back %.2f mm (largest tyre deflection %.2f mm)\n",
      t_stop, x_max, max_decel, max_pitch * kDeg, 1e3 * rock_back, 1e3 * max_u);
  ASSERT_GT(t_stop, 0.0) << "did not stop";
  EXPECT_GT(max_decel, 2.0);
  EXPECT_LT(max_decel, 9.0);
  EXPECT_GT(max_pitch, 0.0);  // nose dives (positive pitch) under braking
  EXPECT_GT(x_max, 400.0 / (2.0 * max_decel));
  EXPECT_LE(rock_back, 1.2 * max_u) << "rolled back further than the tyre deflection";
  const double x_stop = ground_x();
  run(m, s, in, 5.0);
  EXPECT_NEAR(ground_x(), x_stop, 1e-3);
  EXPECT_LT(std::abs(s.x(kMVx)), 1e-3);
  for (const WheelState& w : s.wheel) EXPECT_EQ(w.omega_radps, 0.0);
}

TEST(Multibody14, BrakingLoadTransferMatchesTheCgHeightAndTheBodyDives) {
  // Steady braking, pitch moment balance of the whole car about its CG: the tyres' braking
  // force F_x = m·|a_x| − drag acts at the ground, h below the CG (drag acts at the CG), and the
  // dived body carries its CG forward of the wheel centres (and so of the contact patches under
  // them) by (h_s − h_w)·θ. So ΔF_z,front = ((m·|a_x| − drag)·h + m_s·g·(h_s − h_w)·θ)/L,
  // whatever the anti-dive geometry (it changes the dive, not the load transfer). Within 2 %.
  // The nose dives (positive pitch), the front suspension compresses, the rear extends.
  const Multibody14Model& m = tsx();
  Multibody14State s = initial_multibody14_state(m, flat(), 0, 0, 0, 20.0, Selector::N);
  Multibody14Inputs in;
  in.selector = Selector::N;
  run(m, s, in, 0.5);
  in.brake = 0.25;
  run(m, s, in, 2.0);  // past the pitch transient, still well above rest
  const double ax = s.accel_body_mps2.x(), u = s.x(kMVx);
  const double L = m.d.wheelbase_m;
  const double drag = 0.5 * m.air_density_kg_per_m3 * m.drag_area_m2 * u * u;
  const double h_w = m.d.sprung_cg_height_m + m.d.attach_body[kFl].z();  // wheel centres [m]
  const double shift = (m.d.sprung_cg_height_m - h_w) * s.x(kMPitch);
  const double expected =
      ((-m.mass_kg * ax - drag) * m.cg_height_m + m.d.sprung_mass_kg * kG * shift) / L;
  const double front = s.wheel_load_n[kFl] + s.wheel_load_n[kFr];
  const double gain = front - 2.0 * m.d.static_load_n[kFl];
  std::printf(
      "braking at %.2f m/s² (%.1f m/s): front load gain %.0f N (moment balance %.0f N); "
      "pitch %.2f deg, front travel %+.1f mm, rear %+.1f mm\n",
      ax, u, gain, expected, s.x(kMPitch) * kDeg, 1e3 * s.suspension_travel_m[kFl],
      1e3 * s.suspension_travel_m[kRl]);
  ASSERT_GT(u, 5.0);
  EXPECT_NEAR(gain, expected, 0.02 * expected);
  EXPECT_GT(s.x(kMPitch), 0.0);
  EXPECT_GT(s.suspension_travel_m[kFl], 0.0);
  EXPECT_LT(s.suspension_travel_m[kRl], 0.0);
}

TEST(Multibody14, CorneringLoadTransferMatchesTheRollMomentBalance) {
  // Steady turn at ~0.45 g, roll moment balance of the whole car about the longitudinal axis at
  // the ground: Σ_axles (F_z,out − F_z,in)·t/2 = m·a_y·h + m_s·g·(h_s − h_w)·φ (the rolled body
  // carries its CG sideways over the wheel centres). The split between the axles follows the
  // roll stiffnesses and roll centres; the sum does not. Within 2 %.
  const Multibody14Model& m = tsx();
  Multibody14State s = initial_multibody14_state(m, flat(), 0, 0, 0, 20.0, Selector::N);
  Multibody14Inputs in;
  in.steering_wheel_angle_rad = 1.0;
  run(m, s, in, 4.0);
  const double ay = s.accel_body_mps2.y();
  const double phi = s.x(kMRoll);
  const double h_w = m.d.sprung_cg_height_m + m.d.attach_body[kFl].z();
  const double expected = m.mass_kg * ay * m.cg_height_m +
                          m.d.sprung_mass_kg * kG * (m.d.sprung_cg_height_m - h_w) * phi;
  const double front = (s.wheel_load_n[kFr] - s.wheel_load_n[kFl]) * 0.5 * m.d.track_m[0];
  const double rear = (s.wheel_load_n[kRr] - s.wheel_load_n[kRl]) * 0.5 * m.d.track_m[1];
  std::printf(
      "turn at %.2f g, roll %.2f deg: load transfer moment %.0f N·m (front %.0f, rear "
      "%.0f; front share %.2f), moment balance %.0f N·m\n",
      ay / kG, phi * kDeg, front + rear, front, rear, front / (front + rear), expected);
  ASSERT_GT(ay, 0.25 * kG);
  EXPECT_NEAR(front + rear, expected, 0.02 * expected);
}

TEST(Multibody14, BrakeHoldsTheCarOnATenPercentGradeAndItRollsBackWithout) {
  drivesim::road::RoadSpec spec;
  spec.start.x_m = -100.0;
  spec.segments.push_back({});
  spec.segments.back().length_m = 400.0;
  spec.initial_grade = 0.10;  // rises towards +x
  const road::Road hill = road::Road::build(spec);
  const Multibody14Model& m = tsx();
  for (const double pedal : {0.3, 0.0}) {
    Multibody14State s = initial_multibody14_state(m, hill, 0, 0, 0, 0, Selector::N);
    Multibody14Inputs in;
    in.selector = Selector::N;
    in.brake = pedal;
    run(m, s, in, 2.0, hill);  // settle on the springs and tyres
    const double x0 = s.x(kMX);
    run(m, s, in, 10.0, hill);
    const double drift = s.x(kMX) - x0;
    std::printf("10 %% grade, brake pedal %.2f: drift over 10 s %.4f mm, pitch %.2f deg\n", pedal,
                1e3 * drift, s.x(kMPitch) * kDeg);
    if (pedal > 0) {
      EXPECT_LT(std::abs(drift), 1e-3);
      EXPECT_NEAR(s.x(kMPitch), -std::atan(0.10), 0.01);  // nose up along the grade
    } else {
      EXPECT_LT(drift, -1.0) << "without the brake the car rolls back down";
    }
  }
}

TEST(Multibody14, StopsDownATenPercentGradeAndHoldsWithTheBrake) {
  // Rolling DOWN the grade at 10 m/s (heading −x), brake pedal 0.4: the car stops, then (pedal
  // held) settles for 2 s and must not creep: < 1 mm over the next 10 s, and at rest.
  drivesim::road::RoadSpec spec;
  spec.start.x_m = -300.0;
  spec.segments.push_back({});
  spec.segments.back().length_m = 600.0;
  spec.initial_grade = 0.10;  // rises towards +x
  const road::Road hill = road::Road::build(spec);
  const Multibody14Model& m = tsx();
  Multibody14State s = initial_multibody14_state(m, hill, 0, 0, M_PI, 10.0, Selector::N);
  Multibody14Inputs in;
  in.selector = Selector::N;
  in.brake = 0.4;
  double t_stop = -1.0;
  for (int i = 0; i < 8000 && t_stop < 0; ++i) {
    ASSERT_EQ(step(m, s, in, hill, kDt), StepStatus::kOk) << s.time_s;
    if (std::hypot(s.x(kMVx), s.x(kMVy)) < 0.01) t_stop = s.time_s;
  }
  ASSERT_GT(t_stop, 0.0) << "did not stop on the grade";
  run(m, s, in, 2.0, hill);
  const double x0 = s.x(kMX), y0 = s.x(kMY);
  run(m, s, in, 10.0, hill);
  const double drift = std::hypot(s.x(kMX) - x0, s.x(kMY) - y0);
  std::printf(
      "down a 10 %% grade from 10 m/s, pedal 0.40: stopped after %.2f s; drift over the "
      "next 10 s %.4f mm; pitch %.2f deg\n",
      t_stop, 1e3 * drift, s.x(kMPitch) * kDeg);
  EXPECT_LT(drift, 1e-3);
  EXPECT_LT(std::hypot(s.x(kMVx), s.x(kMVy)), 1e-4);
  EXPECT_NEAR(s.x(kMPitch), std::atan(0.10), 0.01);  // nose down the grade
}

TEST(Multibody14, PullsAwayFromRestInDriveWithTheFrontWheelsDriven) {
  const Multibody14Model& m = tsx();
  Multibody14State s = initial_multibody14_state(m, flat(), 0, 0, 0, 0, Selector::D);
  Multibody14Inputs in;
  in.selector = Selector::D;
  in.brake = 0.3;
  run(m, s, in, 1.0);  // garage shift with the brake on
  EXPECT_LT(std::abs(s.x(kMVx)), 1e-3);
  in.brake = 0.0;
  in.throttle = 0.5;
  double min_pitch = 0.0;
  for (int i = 0; i < 5000; ++i) {
    ASSERT_EQ(step(m, s, in, flat(), kDt), StepStatus::kOk);
    min_pitch = std::min(min_pitch, s.x(kMPitch));
  }
  std::printf(
      "after 5 s at half throttle from rest: %.2f m/s, gear %d, engine %.0f rpm, squat "
      "%.2f deg\n",
      s.x(kMVx), s.gear, s.engine_speed_radps * 30.0 / M_PI, min_pitch * kDeg);
  EXPECT_GT(s.x(kMVx), 5.0);
  EXPECT_LT(s.x(kMVx), 30.0);
  EXPECT_GE(s.gear, 1);
  EXPECT_GT(s.tyre[kFl].kappa, s.tyre[kRl].kappa);
  EXPECT_GT(s.tyre[kFl].fx_n, 0.0);
  EXPECT_LT(min_pitch, 0.0);  // nose lifts (negative pitch) when accelerating
}

TEST(Multibody14, EveryIntegratorFollowsTheReferenceTransientAtOneMillisecond) {
  // The integrator key: a step steer at 20 m/s and a 0.5 m/s upward kick of the left front
  // wheel (wheel hop, roll and yaw transients). Each method at 1 ms is compared with RK4 at 0.1 ms
  // (the reference solution of the same model): yaw rate and roll at 0.3 s and the left front
  // wheel's peak travel after the kick, within 2 %.
  Multibody14Model m = tsx();
  struct Trace {
    double r = 0, roll = 0, travel_peak = 0;
  };
  auto trace = [&](Integrator method, double dt) {
    m.integrator = method;
    Multibody14State s = initial_multibody14_state(m, flat(), 0, 0, 0, 20.0, Selector::N);
    Multibody14Inputs in;
    Trace t;
    for (long i = 0; i < std::lround(0.6 / dt); ++i) {
      in.steering_wheel_angle_rad = s.time_s > 0.05 ? 0.6 : 0.0;
      // The bump: a short heave kick of the left front wheel (as if from a road step).
      if (std::abs(s.time_s - 0.1) < 0.5 * dt) s.x(kMWheelVz + int{kFl}) += 0.5;
      if (std::abs(s.time_s - 0.1) < 0.5 * dt) s.integrator.reset();
      EXPECT_EQ(step(m, s, in, flat(), dt), StepStatus::kOk);
      t.travel_peak = std::max(t.travel_peak, s.suspension_travel_m[kFl]);
      if (std::abs(s.time_s - 0.3) < 0.5 * dt) {
        t.r = s.x(kMR);
        t.roll = s.x(kMRoll);
      }
    }
    return t;
  };
  const Trace ref = trace(Integrator::kRk4, 0.0001);
  for (const Integrator method : kAllIntegrators) {
    const Trace t = trace(method, kDt);
    std::printf(
        "%-5s at 1 ms: yaw rate at 0.3 s %.5f rad/s (ref %.5f), roll %.4f deg (ref %.4f), "
        "peak FL travel %.2f mm (ref %.2f)\n",
        std::string(integrator_name(method)).c_str(), t.r, ref.r, t.roll * kDeg, ref.roll * kDeg,
        1e3 * t.travel_peak, 1e3 * ref.travel_peak);
    // First-order Euler is allowed 10 % on the fast wheel-hop peak (ω·dt ≈ 0.075).
    const double tol = method == Integrator::kEuler ? 0.10 : 0.02;
    EXPECT_NEAR(t.r, ref.r, 0.02 * std::abs(ref.r)) << integrator_name(method);
    EXPECT_NEAR(t.roll, ref.roll, 0.02 * std::abs(ref.roll)) << integrator_name(method);
    EXPECT_NEAR(t.travel_peak, ref.travel_peak, tol * ref.travel_peak) << integrator_name(method);
  }
}

TEST(Multibody14, LongerStepsAfterOverrunsGiveTheSameSteadyTurn) {
  const Multibody14Model& m = tsx();
  double yaw_rate[3] = {0, 0, 0};
  const double dts[3] = {0.001, 0.005, 0.010};
  for (int k = 0; k < 3; ++k) {
    Multibody14State s = initial_multibody14_state(m, flat(), 0, 0, 0, 20.0, Selector::N);
    Multibody14Inputs in;
    in.steering_wheel_angle_rad = 0.3;
    for (long i = 0; i < std::lround(4.0 / dts[k]); ++i) {
      ASSERT_EQ(step(m, s, in, flat(), dts[k]), StepStatus::kOk) << dts[k] << " " << s.time_s;
    }
    yaw_rate[k] = s.x(kMR);
  }
  std::printf("yaw rate after 4 s: %.5f (1 ms), %.5f (5 ms), %.5f (10 ms) rad/s\n", yaw_rate[0],
              yaw_rate[1], yaw_rate[2]);
  EXPECT_NEAR(yaw_rate[1], yaw_rate[0], 0.02 * std::abs(yaw_rate[0]));
  EXPECT_NEAR(yaw_rate[2], yaw_rate[0], 0.05 * std::abs(yaw_rate[0]));
}

TEST(Multibody14, HardManoeuvresOnASlopedRoadStayFiniteAndWithinTheTravel) {
  // Robustness of the rt path: a limit step steer at 25 m/s (tyres saturate, the inner wheels
  // unload), full lock at walking pace in D, reversing with lock, over a road with a grade
  // change (vertical curve) and cross-slope. Every step must succeed, the travel stay inside the
  // table (±0.12 m), the loads non-negative, and the car come to rest when braked.
  const road::Road rd = drivesim::test::sloped_test_road();
  const Multibody14Model& m = tsx();
  struct Case {
    const char* name;
    double speed_mps, sw_rad, throttle, seconds;
    Selector sel;
  };
  const Case cases[] = {
      {"limit step steer 25 m/s", 25.0, 2.5, 0.0, 4.0, Selector::N},
      {"full lock 2 m/s in D", 2.0, 8.0, 0.05, 8.0, Selector::D},
      {"reverse with lock", 0.0, -8.0, 0.15, 6.0, Selector::R},
  };
  for (const Case& c : cases) {
    Multibody14State s = initial_multibody14_state(m, rd, 0, 0, 0, c.speed_mps, c.sel);
    Multibody14Inputs in;
    in.selector = c.sel;
    in.throttle = c.throttle;
    double max_travel = 0, min_load = 1e9, max_ay = 0;
    for (long i = 0; i < std::lround(c.seconds / kDt); ++i) {
      in.steering_wheel_angle_rad = s.time_s > 0.2 ? c.sw_rad : 0.0;
      ASSERT_EQ(step(m, s, in, rd, kDt), StepStatus::kOk) << c.name << " t = " << s.time_s;
      for (int k = 0; k < kCorners; ++k) {
        max_travel = std::max(max_travel, std::abs(s.suspension_travel_m[k]));
        min_load = std::min(min_load, s.wheel_load_n[k]);
      }
      max_ay = std::max(max_ay, std::abs(s.accel_body_mps2.y()));
    }
    // Then brake to rest.
    in.throttle = 0.0;
    in.brake = 0.6;
    run(m, s, in, 6.0, rd);
    std::printf(
        "%s: max |travel| %.1f mm, min load %.0f N, max |ay| %.2f g; after braking "
        "%.4f m/s\n",
        c.name, 1e3 * max_travel, min_load, max_ay / kG, std::hypot(s.x(kMVx), s.x(kMVy)));
    EXPECT_TRUE(s.x.allFinite());
    EXPECT_LT(max_travel, 0.12);
    EXPECT_GE(min_load, 0.0);
    EXPECT_LT(std::hypot(s.x(kMVx), s.x(kMVy)), 0.01);
    EXPECT_EQ(s.non_finite_steps, 0u);
  }
}

TEST(Multibody14, SingleLongStepsAfterOverrunsAreSafeForEveryIntegrator) {
  // The core takes one step of up to 10 periods after overruns, then returns to 1 ms. The
  // multistep methods restart their history on the dt change (RK4 for the long step and the
  // start-up), so even AB3/AB4 — unstable at a constant 10 ms on the ~12 Hz wheel hop — stay on
  // the 1 ms answer. A 10 ms step every 0.25 s during a steady turn.
  Multibody14Model m = tsx();
  double r_ref = 0.0;
  for (const Integrator method : {Integrator::kRk4, Integrator::kEuler, Integrator::kHeun,
                                  Integrator::kAb2, Integrator::kAb3, Integrator::kAb4}) {
    m.integrator = method;
    Multibody14State s = initial_multibody14_state(m, flat(), 0, 0, 0, 20.0, Selector::N);
    Multibody14Inputs in;
    in.steering_wheel_angle_rad = 0.3;
    for (int i = 0; i < 4000; ++i) {
      const double dt = (i % 250 == 249) ? 0.010 : kDt;
      ASSERT_EQ(step(m, s, in, flat(), dt), StepStatus::kOk) << integrator_name(method);
    }
    if (method == Integrator::kRk4) r_ref = s.x(kMR);
    std::printf(
        "%-5s with a 10 ms step every 0.25 s: yaw rate %.5f rad/s (rk4 %.5f), restarts "
        "%llu\n",
        std::string(integrator_name(method)).c_str(), s.x(kMR), r_ref,
        static_cast<unsigned long long>(s.integrator.dt_restarts));
    EXPECT_NEAR(s.x(kMR), r_ref, 0.005 * std::abs(r_ref)) << integrator_name(method);
  }
}

TEST(Multibody14, StepDoesNotAllocate) {
  Multibody14Model m = tsx();
  for (const Integrator method : kAllIntegrators) {
    m.integrator = method;
    Multibody14State s = initial_multibody14_state(m, flat(), 0, 0, 0, 15.0, Selector::D);
    Multibody14Inputs in;
    in.selector = Selector::D;
    in.throttle = 0.3;
    in.steering_wheel_angle_rad = 0.5;
    ASSERT_EQ(step(m, s, in, flat(), kDt), StepStatus::kOk);  // warm-up outside the count
    drivesim::test::alloc_counting(true);
    int bad = 0;
    for (int i = 0; i < 3000; ++i) {
      if (i == 1500) in.brake = 0.4;
      if (step(m, s, in, flat(), kDt) != StepStatus::kOk) ++bad;
    }
    drivesim::test::alloc_counting(false);
    EXPECT_EQ(drivesim::test::alloc_count(), 0u) << integrator_name(method);
    EXPECT_EQ(bad, 0);
  }
}

TEST(Multibody14, NonFiniteInputOrStateIsRefusedCountedAndLeavesTheStateUnchanged) {
  const Multibody14Model& m = tsx();
  Multibody14State s = initial_multibody14_state(m, flat(), 0, 0, 0, 10.0, Selector::N);
  Multibody14Inputs in;
  run(m, s, in, 0.1);
  const Multibody14Vector before = s.x;
  const double t = s.time_s;
  const std::uint64_t count = s.non_finite_steps;
  in.steering_wheel_angle_rad = std::nan("");
  EXPECT_EQ(step(m, s, in, flat(), kDt), StepStatus::kNonFinite);
  in.steering_wheel_angle_rad = 0.0;
  in.throttle = std::numeric_limits<double>::infinity();
  EXPECT_EQ(step(m, s, in, flat(), kDt), StepStatus::kNonFinite);
  in.throttle = 0.0;
  EXPECT_EQ(step(m, s, in, flat(), 0.0), StepStatus::kNonFinite);
  EXPECT_EQ(step(m, s, in, flat(), 0.5), StepStatus::kNonFinite);
  EXPECT_EQ(s.x, before);
  EXPECT_EQ(s.time_s, t);
  EXPECT_EQ(s.non_finite_steps, count + 4);
  // A corrupted state is refused as well (and stays as it is: the caller resets it).
  Multibody14State bad = s;
  bad.x(kMWheelZ + int{kRr}) = std::nan("");
  EXPECT_EQ(step(m, bad, in, flat(), kDt), StepStatus::kNonFinite);
  EXPECT_EQ(bad.non_finite_steps, count + 5);
  EXPECT_EQ(bad.time_s, t);
  // Infinite elements too, either sign, anywhere in the vector (the check sums x·0).
  for (const int idx : {int{kMX}, int{kMYaw}, kMCompliance + 3}) {
    for (const double v :
         {std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity()}) {
      Multibody14State inf_state = s;
      inf_state.x(idx) = v;
      EXPECT_EQ(step(m, inf_state, in, flat(), kDt), StepStatus::kNonFinite) << idx << " " << v;
      EXPECT_EQ(inf_state.time_s, t);
    }
  }
  EXPECT_EQ(step(m, s, in, flat(), kDt), StepStatus::kOk);  // and the good one carries on
}

TEST(Multibody14, LoaderRefusesBadValuesNamingFileLineAndKey) {
  std::ifstream f(DRIVESIM_SOURCE_DIR "/config/vehicles/acura_tsx_multibody14.toml");
  std::stringstream ss;
  ss << f.rdbuf();
  const std::string original = ss.str();
  const std::string cfg = DRIVESIM_SOURCE_DIR "/config";
  auto attempt = [&](const std::string& from, const std::string& to, const std::string& key) {
    std::string text = original;
    auto replace = [&](const std::string& a, const std::string& b) {
      const auto at = text.find(a);
      ASSERT_NE(at, std::string::npos) << a;
      text.replace(at, a.size(), b);
    };
    replace("\"../tires/", "\"" + cfg + "/tires/");
    replace("\"../powertrain/", "\"" + cfg + "/powertrain/");
    replace(from, to);
    const std::filesystem::path tmp =
        std::filesystem::temp_directory_path() / "drivesim_multibody14_bad.toml";
    {
      std::ofstream o(tmp);
      o << text;
    }
    try {
      (void)load_multibody14(tmp);
      ADD_FAILURE() << "accepted " << to;
    } catch (const drivesim::config::ConfigError& e) {
      const std::string what = e.what();
      std::printf("refused: %s\n", what.c_str());
      EXPECT_NE(what.find("drivesim_multibody14_bad.toml:"), std::string::npos) << what;
      EXPECT_NE(what.find(key), std::string::npos) << what;
    }
    std::filesystem::remove(tmp);
  };
  attempt("spring_rate_n_per_m = 70000.0", "spring_rate_n_per_m = -1.0",
          "rear_axle.spring_rate_n_per_m");
  attempt("integrator = \"rk4\"", "integrator = \"rk5\"", "vehicle.integrator");
  attempt("wheel_centre_m = [-2.67, 0.78, 0.30]", "wheel_centre_m = [-2.67, 0.78]",
          "rear_axle.hard_points.wheel_centre_m");
  // A tie rod 1 cm long: the strut cannot travel ±0.12 m with it.
  attempt("tie_rod_inner_m = [-0.14, 0.33, 0.194]", "tie_rod_inner_m = [-0.14, 0.69, 0.19]",
          "front_axle.hard_points");
}

TEST(Multibody14, CarriedAttitudeAndSteerSinesStayWithinTheirBoundOfLibm) {
  // The step starts from the last step's end-of-step attitude sines and cosines and takes the
  // steer's off the last step's (sincos_step links, re-taken from libm every
  // kMultibody14SincosCarryMax steps). Along a limit step steer (fast yaw, roll and pitch) on a
  // sloped road they stay within that many links' bound (4.5e-16 each) of std::sin / std::cos of
  // the state's angles, and belong to those angles.
  drivesim::road::RoadSpec spec;
  spec.start.x_m = -50.0;
  spec.segments.push_back({});
  spec.segments.back().length_m = 2000.0;
  spec.lanes = 16;
  spec.off_road_mu = 1.0;
  spec.grades.push_back({60.0, 0.06, 40.0});
  spec.cross_slope = 0.03;
  const road::Road rd = road::Road::build(spec);
  const Multibody14Model& m = tsx();
  Multibody14State s = initial_multibody14_state(m, rd, 0, 0, 3.0, 25.0, Selector::N);
  Multibody14Inputs in;
  in.selector = Selector::N;
  const double bound = kMultibody14SincosCarryMax * 4.5e-16;
  double worst = 0.0;
  std::uint32_t max_carried = 0;
  for (int i = 0; i < 4000; ++i) {
    in.steering_wheel_angle_rad = s.time_s > 0.2 ? 2.5 : 0.0;
    ASSERT_EQ(step(m, s, in, rd, kDt), StepStatus::kOk) << "t = " << s.time_s;
    const double angle[3] = {s.x(kMRoll), s.x(kMPitch), s.x(kMYaw)};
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
    max_carried = std::max({max_carried, s.attitude_carried, s.steer_carried});
  }
  std::printf("carried attitude: worst |error| %.2e (bound %.2e), longest chain %u\n", worst, bound,
              max_carried);
  EXPECT_LE(worst, bound);
  EXPECT_EQ(max_carried, kMultibody14SincosCarryMax);  // the carry was exercised
  EXPECT_GT(std::abs(s.x(kMYaw) - 3.0), 0.5);          // the car turned
}

TEST(Multibody14, AvxAndBaselineVariantsOfTheStepGiveTheSameBits) {
  // step() runs its AVX2 variant where the CPU has it and the baseline x86-64 one elsewhere: the
  // same expressions without FMA, so the same bits (the tyre's own paths are the same for both:
  // they are chosen per process). A limit manoeuvre over the sloped road, step by step.
  const road::Road rd = drivesim::test::sloped_test_road();
  const Multibody14Model& m = tsx();
  Multibody14Inputs in;
  in.selector = Selector::D;
  drivesim::test::expect_variants_give_the_same_bits(
      initial_multibody14_state(m, rd, 0, 0, 0, 25.0, Selector::D), in,
      [&](Multibody14State& s, const Multibody14Inputs& u, double dt, bool avx2) {
        return detail::step_variant(m, s, u, rd, dt, avx2) == StepStatus::kOk;
      },
      [](const Multibody14State& s) { return s.x(kMYaw); });
}
