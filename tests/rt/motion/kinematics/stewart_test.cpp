// Stewart-platform kinematics: IK, Jacobian, FK and their failure codes
// (rt/motion/kinematics/src/stewart.cpp). No timing assertions.

#include "drivesim/motion/stewart.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>

#include "alloc_counter.hpp"
#include "drivesim/motion/kinematics_config.hpp"
#include "test_geometry.hpp"

using namespace drivesim::motion;
using drivesim::motion::test::envelope;
using drivesim::motion::test::irregular;
using drivesim::motion::test::kDeg;
using drivesim::motion::test::random_pose;
using drivesim::motion::test::shipped;

namespace {

// The pose error of an FK solution: translation [m] and angles [rad], max norm.
double pose_error(const Pose& a, const Pose& b) { return (a - b).cwiseAbs().maxCoeff(); }

// Independent reference: l_i = |(0,0,h) + t + R·p_i − b_i| with R from Eigen's AngleAxis.
StrutLengths reference_lengths(const KinematicsParams& k, const Pose& q) {
  const Eigen::Matrix3d r = (Eigen::AngleAxisd(q[kYaw], Eigen::Vector3d::UnitZ()) *
                             Eigen::AngleAxisd(q[kPitch], Eigen::Vector3d::UnitY()) *
                             Eigen::AngleAxisd(q[kRoll], Eigen::Vector3d::UnitX()))
                                .toRotationMatrix();
  StrutLengths l;
  for (int i = 0; i < kStruts; ++i) {
    const Eigen::Vector3d a =
        Eigen::Vector3d(0, 0, k.neutral_height_m) + q.head<3>() + r * k.platform_joints_m.col(i);
    l[i] = (a - k.base_joints_m.col(i)).norm();
  }
  return l;
}

}  // namespace

// ---------------------------------------------------------------- rotation and E

TEST(Rotation, MatchesRzRyRx) {
  std::mt19937_64 rng(1);
  for (int n = 0; n < 100; ++n) {
    const Pose q = random_pose(rng, 3.0);
    const Eigen::Matrix3d ref = (Eigen::AngleAxisd(q[kYaw], Eigen::Vector3d::UnitZ()) *
                                 Eigen::AngleAxisd(q[kPitch], Eigen::Vector3d::UnitY()) *
                                 Eigen::AngleAxisd(q[kRoll], Eigen::Vector3d::UnitX()))
                                    .toRotationMatrix();
    EXPECT_LT((rotation_matrix(q[kRoll], q[kPitch], q[kYaw]) - ref).cwiseAbs().maxCoeff(), 1e-15);
  }
}

// ω from Ṙ·Rᵀ = [ω]× by central differences must equal E·θ̇.
TEST(Rotation, EulerRateMatrixGivesAngularVelocity) {
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int n = 0; n < 100; ++n) {
    const Eigen::Vector3d th(u(rng) * 1.2, u(rng) * 1.2, u(rng) * 3);
    const Eigen::Vector3d rate(u(rng), u(rng), u(rng));
    const double h = 1e-6;
    const Eigen::Vector3d a = th + rate * h, b = th - rate * h;
    const Eigen::Matrix3d rdot =
        (rotation_matrix(a[0], a[1], a[2]) - rotation_matrix(b[0], b[1], b[2])) / (2 * h);
    const Eigen::Matrix3d w = rdot * rotation_matrix(th[0], th[1], th[2]).transpose();
    const Eigen::Vector3d omega(w(2, 1), w(0, 2), w(1, 0));
    EXPECT_LT((euler_rate_to_angular_velocity(th[1], th[2]) * rate - omega).norm(), 1e-8);
  }
}

// ---------------------------------------------------------------- inverse kinematics

TEST(InverseKinematics, NeutralGivesEqualLengths) {
  const KinematicsParams& k = shipped();
  const IkResult r = inverse_kinematics(k, Pose::Zero());
  ASSERT_TRUE(r.ok());
  for (int i = 0; i < kStruts; ++i) {
    EXPECT_NEAR(r.lengths_m[i], r.lengths_m[0], 1e-12) << "strut " << i + 1;
    EXPECT_NEAR(r.lengths_m[i], k.neutral_lengths_m[i], 1e-15);
  }
  // l² = h² + |p − b|² with both joints on their circles, 60° − αb − αp apart in angle.
  const double rb = 1.65, rp = 0.90, gap = (60 - 11 - 15) * kDeg, h = 1.45;
  EXPECT_NEAR(r.lengths_m[0], std::sqrt(h * h + rb * rb + rp * rp - 2 * rb * rp * std::cos(gap)),
              1e-12);
}

TEST(InverseKinematics, MatchesIndependentFormula) {
  std::mt19937_64 rng(3);
  for (const KinematicsParams& k : {shipped(), irregular()}) {
    for (int n = 0; n < 1000; ++n) {
      const Pose q = random_pose(rng, 1.5);
      const StrutLengths ref = reference_lengths(k, q);
      EXPECT_LT((strut_lengths(k, q) - ref).cwiseAbs().maxCoeff(), 1e-14);
      EXPECT_LT((inverse_kinematics(k, q).lengths_m - ref).cwiseAbs().maxCoeff(), 1e-14);
      EXPECT_LT((strut_state(k, q).lengths_m - ref).cwiseAbs().maxCoeff(), 1e-14);
    }
  }
}

TEST(InverseKinematics, PureHeaveKeepsAllLengthsEqual) {
  const KinematicsParams& k = shipped();
  for (double z = -0.25; z <= 0.25; z += 0.05) {
    const StrutLengths l = strut_lengths(k, make_pose(0, 0, z, 0, 0, 0));
    EXPECT_LT(l.maxCoeff() - l.minCoeff(), 1e-12) << "z = " << z;
  }
}

// Pure yaw keeps the three-fold symmetry: struts 1, 3, 5 stay equal and 2, 4, 6 stay equal,
// and the mirror image about each pair's centre line swaps the two groups and the sign of yaw.
TEST(InverseKinematics, PureYawKeepsLengthsEqual) {
  const KinematicsParams& k = shipped();
  for (double yaw = -20 * kDeg; yaw <= 20 * kDeg; yaw += 2.5 * kDeg) {
    const StrutLengths l = strut_lengths(k, make_pose(0, 0, 0, 0, 0, yaw));
    const StrutLengths m = strut_lengths(k, make_pose(0, 0, 0, 0, 0, -yaw));
    for (int i = 2; i < kStruts; ++i) EXPECT_NEAR(l[i], l[i % 2], 1e-12) << "strut " << i + 1;
    EXPECT_NEAR(l[0], m[1], 1e-12);
    EXPECT_NEAR(l[1], m[0], 1e-12);
    if (yaw > 1e-9) {
      EXPECT_LT(l[0], l[1]);  // yawing left shortens struts 1, 3, 5 and stretches 2, 4, 6
    }
  }
}

// The shipped layout is symmetric about the x–z plane: mirroring a pose (y, roll, yaw change
// sign) permutes the struts 1↔2, 3↔6, 4↔5.
TEST(InverseKinematics, LeftRightMirrorPermutesStruts) {
  const KinematicsParams& k = shipped();
  const int mirror[kStruts] = {1, 0, 5, 4, 3, 2};
  std::mt19937_64 rng(4);
  for (int n = 0; n < 1000; ++n) {
    const Pose q = random_pose(rng);
    Pose qm = q;
    qm[kSway] = -q[kSway];
    qm[kRoll] = -q[kRoll];
    qm[kYaw] = -q[kYaw];
    const StrutLengths l = strut_lengths(k, q), lm = strut_lengths(k, qm);
    for (int i = 0; i < kStruts; ++i) EXPECT_NEAR(lm[mirror[i]], l[i], 1e-12);
  }
}

TEST(InverseKinematics, BeyondStrokeMaximumNamesStrutAndLimit) {
  const KinematicsParams& k = shipped();
  // Pitch nose-down past the envelope: the rear struts stretch beyond the stroke.
  const Pose q = make_pose(0, 0, 0.25, 0, 25 * kDeg, 0);
  const IkResult r = inverse_kinematics(k, q);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.violation.kind, LimitKind::kStrokeMax);
  int longest = 0;
  r.lengths_m.maxCoeff(&longest);
  EXPECT_EQ(r.violation.strut, longest);
  EXPECT_DOUBLE_EQ(r.violation.value, r.lengths_m[longest]);
  EXPECT_DOUBLE_EQ(r.violation.limit, k.limits.stroke_max_m);
  EXPECT_GT(r.violation.value, r.violation.limit);
  EXPECT_GE(r.violations, 1);
  char expect[128];
  std::snprintf(expect, sizeof expect, "strut %d: length %.3f m above the stroke maximum 2.200 m",
                longest + 1, r.lengths_m[longest]);
  EXPECT_EQ(describe(r.violation), expect);
}

TEST(InverseKinematics, BelowStrokeMinimumNamesStrutAndLimit) {
  const KinematicsParams& k = shipped();
  const IkResult r = inverse_kinematics(k, make_pose(0, 0, -0.55, 0, 0, 0));
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.violation.kind, LimitKind::kStrokeMin);
  EXPECT_EQ(r.violations, 6);  // pure heave: all six at once
  EXPECT_DOUBLE_EQ(r.violation.limit, 1.40);
  EXPECT_LT(r.violation.value, 1.40);
  EXPECT_NE(describe(r.violation).find("below the stroke minimum 1.400 m"), std::string::npos);
}

// The stroke violation with the largest excess is reported, whichever strut it is.
TEST(InverseKinematics, ReportsTheWorstStrokeViolation) {
  const KinematicsParams& k = shipped();
  std::mt19937_64 rng(5);
  int seen = 0;
  for (int n = 0; n < 20000; ++n) {
    const Pose q = random_pose(rng, 1.6);
    const IkResult r = inverse_kinematics(k, q);
    const StrutLengths& l = r.lengths_m;
    const double over = l.maxCoeff() - k.limits.stroke_max_m;
    const double under = k.limits.stroke_min_m - l.minCoeff();
    if (over <= 0 && under <= 0) continue;
    ++seen;
    ASSERT_FALSE(r.ok());
    if (over >= under) {
      EXPECT_EQ(r.violation.kind, LimitKind::kStrokeMax);
      EXPECT_DOUBLE_EQ(r.violation.value, l.maxCoeff());
    } else {
      EXPECT_EQ(r.violation.kind, LimitKind::kStrokeMin);
      EXPECT_DOUBLE_EQ(r.violation.value, l.minCoeff());
    }
    EXPECT_DOUBLE_EQ(r.lengths_m[r.violation.strut], r.violation.value);
  }
  EXPECT_GT(seen, 1000);
}

TEST(InverseKinematics, JointAngleLimitNamesTheJoint) {
  // The shipped platform with 15° joints: yaw bends the platform joints (18.7° at 20°) well
  // before the stroke ends.
  KinematicsParams k = shipped();
  KinematicLimits lim = k.limits;
  lim.base_joint_max_angle_rad = 15 * kDeg;
  lim.platform_joint_max_angle_rad = 15 * kDeg;
  k = make_kinematics(k.base_joints_m, k.platform_joints_m, k.neutral_height_m, lim);
  const Pose q = make_pose(0, 0, 0, 0, 0, 20 * kDeg);
  const StrutState s = strut_state(k, q);
  const IkResult r = inverse_kinematics(k, q);
  ASSERT_FALSE(r.ok());
  ASSERT_GE(s.lengths_m.minCoeff(), lim.stroke_min_m);
  ASSERT_LE(s.lengths_m.maxCoeff(), lim.stroke_max_m);
  EXPECT_EQ(r.violation.kind, LimitKind::kPlatformJointAngle);
  int worst = 0;
  s.platform_joint_angle_rad.maxCoeff(&worst);
  EXPECT_NEAR(r.violation.value, s.platform_joint_angle_rad[worst], 1e-12);
  EXPECT_NEAR(r.violation.value, s.platform_joint_angle_rad[r.violation.strut], 1e-12);
  EXPECT_DOUBLE_EQ(r.violation.limit, 15 * kDeg);
  EXPECT_NE(describe(r.violation).find("platform joint angle"), std::string::npos);

  // And the base joints, made the weaker ones, are reported for a large surge.
  lim.base_joint_max_angle_rad = 5 * kDeg;
  lim.platform_joint_max_angle_rad = 60 * kDeg;
  k = make_kinematics(k.base_joints_m, k.platform_joints_m, k.neutral_height_m, lim);
  const IkResult rb = inverse_kinematics(k, make_pose(0.25, 0, 0, 0, 0, 0));
  ASSERT_FALSE(rb.ok());
  EXPECT_EQ(rb.violation.kind, LimitKind::kBaseJointAngle);
  EXPECT_GT(rb.violation.value, 5 * kDeg);
}

TEST(InverseKinematics, JointAnglesAreZeroAtNeutralAndMatchTheCheck) {
  const KinematicsParams& k = shipped();
  const StrutState s0 = strut_state(k, Pose::Zero());
  EXPECT_LT(s0.base_joint_angle_rad.maxCoeff(), 1e-7);
  EXPECT_LT(s0.platform_joint_angle_rad.maxCoeff(), 1e-7);
  // The cosine test in inverse_kinematics agrees with the angles from strut_state.
  std::mt19937_64 rng(6);
  for (int n = 0; n < 20000; ++n) {
    const Pose q = random_pose(rng, 1.8);
    const StrutState s = strut_state(k, q);
    const bool stroke_ok = s.lengths_m.minCoeff() >= k.limits.stroke_min_m &&
                           s.lengths_m.maxCoeff() <= k.limits.stroke_max_m;
    const bool joints_ok =
        s.base_joint_angle_rad.maxCoeff() <= k.limits.base_joint_max_angle_rad &&
        s.platform_joint_angle_rad.maxCoeff() <= k.limits.platform_joint_max_angle_rad;
    EXPECT_EQ(inverse_kinematics(k, q).ok(), stroke_ok && joints_ok);
  }
}

TEST(InverseKinematics, NonFinitePoseIsRefused) {
  Pose q = Pose::Zero();
  q[kPitch] = std::numeric_limits<double>::quiet_NaN();
  const IkResult r = inverse_kinematics(shipped(), q);
  EXPECT_EQ(r.violation.kind, LimitKind::kNonFinite);
  EXPECT_TRUE(r.lengths_m.array().isNaN().all());
  q[kPitch] = std::numeric_limits<double>::infinity();
  EXPECT_EQ(inverse_kinematics(shipped(), q).violation.kind, LimitKind::kNonFinite);
}

// ---------------------------------------------------------------- Jacobian

TEST(Jacobian, MatchesFiniteDifferences) {
  std::mt19937_64 rng(7);
  for (const KinematicsParams& k : {shipped(), irregular()}) {
    for (int n = 0; n < 500; ++n) {
      const Pose q = random_pose(rng, 1.2);
      const Matrix6 j = strut_jacobian(k, q);
      Matrix6 fd;
      const double h = 1e-6;
      for (int c = 0; c < 6; ++c) {
        Pose a = q, b = q;
        a[c] += h;
        b[c] -= h;
        fd.col(c) = (strut_lengths(k, a) - strut_lengths(k, b)) / (2 * h);
      }
      EXPECT_LT((j - fd).cwiseAbs().maxCoeff(), 1e-8) << "at pose " << q.transpose();
    }
  }
}

TEST(Jacobian, StrutVelocitiesFromPoseRates) {
  std::mt19937_64 rng(8);
  std::uniform_real_distribution<double> u(-1, 1);
  const KinematicsParams& k = irregular();
  for (int n = 0; n < 500; ++n) {
    const Pose q = random_pose(rng);
    Vector6 rate;  // Table 1 velocities: 0.6 m/s, 60°/s
    for (int i = 0; i < 6; ++i) rate[i] = u(rng) * (i < 3 ? 0.6 : 60 * kDeg);
    const double dt = 1e-6;
    const Vector6 fd =
        (strut_lengths(k, q + rate * dt) - strut_lengths(k, q - rate * dt)) / (2 * dt);
    EXPECT_LT((strut_velocities(k, q, rate) - fd).cwiseAbs().maxCoeff(), 1e-8);
  }
  // At neutral a pure heave rate moves every strut by ż·(h / l).
  const KinematicsParams& s = shipped();
  const Vector6 v = strut_velocities(s, Pose::Zero(), make_pose(0, 0, 0.6, 0, 0, 0));
  for (int i = 0; i < kStruts; ++i) {
    EXPECT_NEAR(v[i], 0.6 * s.neutral_height_m / s.neutral_lengths_m[i], 1e-12);
  }
}

// ---------------------------------------------------------------- forward kinematics

// 10^5 random poses in the whole envelope box: IK, then FK from neutral, must give the pose
// back and match every strut within 1e-9 m.
// IK with the strut rates gives exactly what IK and strut_velocities() give separately.
TEST(InverseKinematics, WithRatesMatchesIkAndStrutVelocitiesBitForBit) {
  const KinematicsParams& k = shipped();
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> rate(-1.0, 1.0);
  for (int n = 0; n < 200; ++n) {
    const Pose q = random_pose(rng);
    Vector6 qd;
    for (int i = 0; i < 6; ++i) qd[i] = rate(rng);
    Vector6 rates;
    const IkResult a = inverse_kinematics(k, q, qd, rates);
    const IkResult b = inverse_kinematics(k, q);
    EXPECT_EQ(a.lengths_m, b.lengths_m);
    EXPECT_EQ(a.violation.kind, b.violation.kind);
    EXPECT_EQ(a.violations, b.violations);
    EXPECT_EQ(rates, strut_velocities(k, q, qd));
  }
  Vector6 rates;
  const Pose bad = make_pose(std::nan(""), 0, 0, 0, 0, 0);
  EXPECT_EQ(inverse_kinematics(k, bad, Vector6::Zero(), rates).violation.kind,
            LimitKind::kNonFinite);
  EXPECT_TRUE(rates.array().isNaN().all());
}

TEST(ForwardKinematics, RoundTripOverRandomEnvelopePoses) {
  const KinematicsParams& k = shipped();
  std::mt19937_64 rng(9);
  double worst_len = 0, worst_pose = 0;
  int worst_it = 0;
  for (int n = 0; n < 100000; ++n) {
    const Pose q = random_pose(rng);
    const StrutLengths l = strut_lengths(k, q);
    const FkResult r = forward_kinematics(k, l, Pose::Zero());
    ASSERT_TRUE(r.ok()) << to_string(r.status) << " at pose " << q.transpose();
    const double len_err = (strut_lengths(k, r.pose) - l).cwiseAbs().maxCoeff();
    EXPECT_LE(r.max_error_m, 1e-9);
    ASSERT_LT(len_err, 1e-9) << "at pose " << q.transpose();
    ASSERT_LT(pose_error(r.pose, q), 1e-8) << "at pose " << q.transpose();
    worst_len = std::max(worst_len, len_err);
    worst_pose = std::max(worst_pose, pose_error(r.pose, q));
    worst_it = std::max(worst_it, r.iterations);
  }
  EXPECT_LE(worst_it, 8);  // from neutral, anywhere in the envelope
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.3g", worst_len);
  RecordProperty("worst_length_error_m", buf);
  std::snprintf(buf, sizeof buf, "%.3g", worst_pose);
  RecordProperty("worst_pose_error", buf);
  RecordProperty("worst_iterations_from_neutral", worst_it);
}

TEST(ForwardKinematics, RoundTripOnAnIrregularGeometry) {
  const KinematicsParams& k = irregular();
  std::mt19937_64 rng(10);
  for (int n = 0; n < 20000; ++n) {
    const Pose q = random_pose(rng);
    const StrutLengths l = strut_lengths(k, q);
    const FkResult r = forward_kinematics(k, l, Pose::Zero());
    ASSERT_TRUE(r.ok()) << to_string(r.status) << " at pose " << q.transpose();
    ASSERT_LT((strut_lengths(k, r.pose) - l).cwiseAbs().maxCoeff(), 1e-9);
    ASSERT_LT(pose_error(r.pose, q), 1e-8);
  }
}

// From the previous 1 kHz pose (Table 1 peak rates: 0.6 mm and 1.05 mrad per millisecond on
// every axis at once) FK converges in at most 4 updates, in practice 2.
TEST(ForwardKinematics, FromTheLastPoseConvergesInAtMostFourIterations) {
  const KinematicsParams& k = shipped();
  std::mt19937_64 rng(11);
  std::bernoulli_distribution sign(0.5);
  const Vector6 step = make_pose(0.6, 0.6, 0.6, 60 * kDeg, 60 * kDeg, 60 * kDeg) * 1e-3;
  int worst = 0, total = 0;
  const int n = 20000;
  for (int i = 0; i < n; ++i) {
    const Pose last = random_pose(rng);
    Pose next = last;
    for (int a = 0; a < 6; ++a) next[a] += sign(rng) ? step[a] : -step[a];
    const FkResult r = forward_kinematics(k, strut_lengths(k, next), last);
    ASSERT_TRUE(r.ok());
    ASSERT_LE(r.iterations, 4);
    EXPECT_LT(pose_error(r.pose, next), 1e-9);
    worst = std::max(worst, r.iterations);
    total += r.iterations;
  }
  EXPECT_LE(worst, 2);
  RecordProperty("mean_iterations_x1000", total * 1000 / n);
}

// A 10 s trajectory at 1 kHz through the envelope, each FK starting from the previous FK
// result (feedback monitoring): always converged, ≤ 4 updates, tracking the true pose.
TEST(ForwardKinematics, TracksASmoothTrajectoryAtOneKilohertz) {
  const KinematicsParams& k = shipped();
  const double f[6] = {0.35, 0.41, 0.53, 0.29, 0.37, 0.47};  // Hz, below 0.6 m/s / 60°/s peaks
  Pose est = Pose::Zero();
  int worst = 0;
  for (int tick = 1; tick <= 10000; ++tick) {
    const double t = tick * 1e-3;
    Pose q;
    for (int a = 0; a < 6; ++a) q[a] = 0.6 * envelope()[a] * std::sin(2 * M_PI * f[a] * t);
    const FkResult r = forward_kinematics(k, strut_lengths(k, q), est);
    ASSERT_TRUE(r.ok()) << "tick " << tick;
    ASSERT_LE(r.iterations, 4);
    ASSERT_LT(pose_error(r.pose, q), 1e-9);
    worst = std::max(worst, r.iterations);
    est = r.pose;
  }
  EXPECT_LE(worst, 2);
}

TEST(ForwardKinematics, AlreadyAtThePoseTakesNoIteration) {
  const KinematicsParams& k = shipped();
  const Pose q = make_pose(0.1, -0.05, 0.02, 0.1, -0.2, 0.05);
  const FkResult r = forward_kinematics(k, strut_lengths(k, q), q);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r.iterations, 0);
  EXPECT_EQ(r.pose, q);
}

// The Jacobian FK hands back is the one strut_jacobian() gives at the solution, bit for bit;
// on failure it is left alone.
TEST(ForwardKinematics, HandsBackTheJacobianAtTheSolution) {
  const KinematicsParams& k = shipped();
  const Pose q = make_pose(0.1, -0.05, 0.02, 0.1, -0.2, 0.05);
  Matrix6 j = Matrix6::Constant(7.0);
  const FkResult r = forward_kinematics(k, strut_lengths(k, q), Pose::Zero(), {}, &j);
  ASSERT_TRUE(r.ok());
  EXPECT_GT(r.iterations, 0);
  EXPECT_EQ(j, strut_jacobian(k, r.pose));
  StrutLengths bad = k.neutral_lengths_m;
  bad[2] = -1.0;
  Matrix6 untouched = Matrix6::Constant(7.0);
  EXPECT_FALSE(forward_kinematics(k, bad, Pose::Zero(), {}, &untouched).ok());
  EXPECT_EQ(untouched, Matrix6::Constant(7.0));
}

// Along a 1 kHz trajectory, FK from pose + J^{-1}·Δl with the chord step first (what the rig
// plant does) converges to the same tolerance and the same pose as plain Newton from the last
// pose, mostly without a factorisation.
TEST(ForwardKinematics, ChordFirstUpdateFromThePredictorConverges) {
  const KinematicsParams& k = shipped();
  Pose last = Pose::Zero();
  int chord_only = 0, n = 0, worst_iterations = 0;
  for (int t = 1; t <= 2000; ++t) {
    const double s = 1e-3 * t;
    const Pose q = make_pose(0.2 * std::sin(2.1 * s), 0.15 * std::sin(3.3 * s),
                             0.1 * std::sin(5.0 * s), 0.2 * std::sin(1.7 * s),
                             0.25 * std::sin(2.9 * s), 0.15 * std::sin(4.1 * s));
    const StrutLengths target = strut_lengths(k, q);
    const Matrix6 x = strut_jacobian(k, last).inverse();
    const Pose predicted = last + x * (target - strut_lengths(k, last));
    Matrix6 j;
    const FkResult chord = forward_kinematics(k, target, predicted, {}, &j, &x);
    const FkResult newton = forward_kinematics(k, target, last, {});
    ASSERT_TRUE(chord.ok()) << t;
    ASSERT_TRUE(newton.ok()) << t;
    EXPECT_LE(chord.max_error_m, FkOptions{}.tolerance_m);
    EXPECT_LT(pose_error(chord.pose, newton.pose), 1e-8);
    EXPECT_EQ(j, strut_jacobian(k, chord.pose));
    chord_only += chord.iterations <= 1;
    worst_iterations = std::max(worst_iterations, chord.iterations);
    ++n;
    last = chord.pose;
  }
  std::printf("chord-first FK: %d of %d ticks with the chord step alone, at most %d updates\n",
              chord_only, n, worst_iterations);
  EXPECT_GT(chord_only, n / 2);
  EXPECT_LE(worst_iterations, 3);
}

TEST(ForwardKinematics, InvalidLengths) {
  const KinematicsParams& k = shipped();
  StrutLengths l = k.neutral_lengths_m;
  l[3] = -1;
  FkResult r = forward_kinematics(k, l, Pose::Zero());
  EXPECT_EQ(r.status, FkStatus::kInvalidLengths);
  EXPECT_STREQ(to_string(r.status), "invalid_lengths");
  l[3] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(forward_kinematics(k, l, Pose::Zero()).status, FkStatus::kInvalidLengths);
  l[3] = 0;
  EXPECT_EQ(forward_kinematics(k, l, Pose::Zero()).status, FkStatus::kInvalidLengths);
}

TEST(ForwardKinematics, IterationLimitGivesNotConverged) {
  const KinematicsParams& k = shipped();
  const Pose q = make_pose(0.2, -0.2, 0.1, 0.2, -0.3, 0.25);
  FkOptions opt;
  opt.max_iterations = 1;
  const FkResult r = forward_kinematics(k, strut_lengths(k, q), Pose::Zero(), opt);
  EXPECT_EQ(r.status, FkStatus::kNotConverged);
  EXPECT_EQ(r.iterations, 1);
  EXPECT_GT(r.max_error_m, 1e-9);
  EXPECT_EQ(r.pose, Pose::Zero());  // on failure the initial pose comes back unchanged
  opt.max_iterations = 120;
  EXPECT_TRUE(forward_kinematics(k, strut_lengths(k, q), Pose::Zero(), opt).ok());
}

// The paired layout is singular at ±90° yaw (the platform can twist without changing any length).
TEST(ForwardKinematics, SingularJacobian) {
  const KinematicsParams& k = shipped();
  const Pose twisted = make_pose(0, 0, 0, 0, 0, M_PI / 2);
  const Eigen::PartialPivLU<Matrix6> lu(strut_jacobian(k, twisted));
  EXPECT_LT(lu.rcond(), 1e-12);
  const FkResult r = forward_kinematics(k, k.neutral_lengths_m, twisted);
  EXPECT_EQ(r.status, FkStatus::kSingularJacobian);
  EXPECT_EQ(r.pose, twisted);
}

TEST(ForwardKinematics, Diverged) {
  const KinematicsParams& k = shipped();
  // Lengths far from anything near the start: the error exceeds divergence_m at once.
  const StrutLengths far = StrutLengths::Constant(5.0);
  FkResult r = forward_kinematics(k, far, Pose::Zero());
  EXPECT_EQ(r.status, FkStatus::kDiverged);
  EXPECT_STREQ(to_string(r.status), "diverged");
  // A start far outside the workspace (pitched 86°) runs away.
  r = forward_kinematics(k, k.neutral_lengths_m, make_pose(0, 0, 0, 0, 1.5, 0));
  EXPECT_EQ(r.status, FkStatus::kDiverged);
  // A non-finite start.
  r = forward_kinematics(k, k.neutral_lengths_m,
                         make_pose(0, 0, std::numeric_limits<double>::infinity(), 0, 0, 0));
  EXPECT_EQ(r.status, FkStatus::kDiverged);
}

// Started below the base, Newton finds the mirror image of the neutral pose (same lengths,
// platform under the floor): refused as out of the workspace.
TEST(ForwardKinematics, MirrorSolutionIsOutOfWorkspace) {
  const KinematicsParams& k = shipped();
  const Pose below = make_pose(0, 0, -2 * k.neutral_height_m + 0.05, 0.02, 0, 0);
  const FkResult r = forward_kinematics(k, k.neutral_lengths_m, below);
  EXPECT_EQ(r.status, FkStatus::kOutOfWorkspace);
  EXPECT_LE(r.max_error_m, 1e-9);  // it did converge, to the wrong branch
  EXPECT_EQ(r.pose, below);
}

// ---------------------------------------------------------------- no heap on the rt path

TEST(RtPath, NoHeapAllocation) {
  const KinematicsParams& k = shipped();
  std::mt19937_64 rng(12);
  Pose poses[64];
  for (Pose& q : poses) q = random_pose(rng);
  double sink = 0;
  drivesim::test::alloc_counting(true);
  const std::uint64_t before = drivesim::test::alloc_count();
  Pose last = Pose::Zero();
  for (int rep = 0; rep < 100; ++rep) {
    for (const Pose& q : poses) {
      const IkResult ik = inverse_kinematics(k, q);
      const FkResult fk = forward_kinematics(k, ik.lengths_m, last);
      sink += ik.lengths_m.sum() + fk.pose.sum() + strut_jacobian(k, q).sum() +
              strut_velocities(k, q, q).sum() + strut_state(k, q).lengths_m.sum() +
              strut_lengths(k, q).sum();
      last = fk.pose;
    }
    sink += forward_kinematics(k, StrutLengths::Constant(5.0), Pose::Zero()).max_error_m;
    sink +=
        forward_kinematics(k, k.neutral_lengths_m, make_pose(0, 0, 0, 0, 0, M_PI / 2)).max_error_m;
  }
  const std::uint64_t after = drivesim::test::alloc_count();
  drivesim::test::alloc_counting(false);
  EXPECT_EQ(after - before, 0u);
  EXPECT_TRUE(std::isfinite(sink));
}

TEST(RtPath, FunctionsAreNoexcept) {
  const KinematicsParams& k = shipped();
  const Pose q = Pose::Zero();
  static_assert(noexcept(inverse_kinematics(k, q)));
  static_assert(noexcept(strut_lengths(k, q)));
  static_assert(noexcept(strut_state(k, q)));
  static_assert(noexcept(strut_jacobian(k, q)));
  static_assert(noexcept(strut_velocities(k, q, q)));
  static_assert(noexcept(forward_kinematics(k, q, q)));
  static_assert(noexcept(to_string(FkStatus::kConverged)));
  static_assert(noexcept(to_string(LimitKind::kNone)));
  SUCCEED();
}

// ---------------------------------------------------------------- model validation

TEST(MakeKinematics, RefusesBadGeometry) {
  const KinematicsParams& s = shipped();
  auto make = [&](JointArray b, JointArray p, double h, KinematicLimits lim) {
    return make_kinematics(b, p, h, lim);
  };
  KinematicLimits lim = s.limits;
  EXPECT_NO_THROW(make(s.base_joints_m, s.platform_joints_m, s.neutral_height_m, lim));
  EXPECT_THROW(make(s.base_joints_m, s.platform_joints_m, -1, lim), std::invalid_argument);
  KinematicLimits bad = lim;
  bad.stroke_min_m = 1.9;  // neutral 1.781 m below the stroke
  EXPECT_THROW(make(s.base_joints_m, s.platform_joints_m, s.neutral_height_m, bad),
               std::invalid_argument);
  bad = lim;
  bad.stroke_max_m = bad.stroke_min_m;
  EXPECT_THROW(make(s.base_joints_m, s.platform_joints_m, s.neutral_height_m, bad),
               std::invalid_argument);
  bad = lim;
  bad.platform_joint_max_angle_rad = 0;
  EXPECT_THROW(make(s.base_joints_m, s.platform_joints_m, s.neutral_height_m, bad),
               std::invalid_argument);
  JointArray b = s.base_joints_m;
  b.col(1) = b.col(0);
  EXPECT_THROW(make(b, s.platform_joints_m, s.neutral_height_m, lim), std::invalid_argument);
  b = s.base_joints_m;
  b(0, 2) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(make(b, s.platform_joints_m, s.neutral_height_m, lim), std::invalid_argument);
  // A platform yawed 90° against its base is singular: refused.
  JointArray p90;
  paired_circle_joints({1.65, 11 * kDeg, 0.90, 15 * kDeg, 0}, b, p90);
  p90 = rotation_matrix(0, 0, M_PI / 2) * p90;
  try {
    make(b, p90, s.neutral_height_m, {0.5, 3.0, 80 * kDeg, 80 * kDeg});
    ADD_FAILURE() << "a singular geometry was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("singular"), std::string::npos) << e.what();
  }
}

TEST(PairedCircles, LayoutAsDocumented) {
  JointArray b, p;
  const double ab = 11 * kDeg, ap = 15 * kDeg;
  paired_circle_joints({1.65, ab, 0.90, ap, 0}, b, p);
  for (int pair = 0; pair < 3; ++pair) {
    const double c = pair * 120 * kDeg;
    const double base_a[2] = {c - ab, c + ab};
    const double plat_a[2] = {c - 60 * kDeg + ap, c + 60 * kDeg - ap};
    for (int j = 0; j < 2; ++j) {
      const int i = 2 * pair + j;
      EXPECT_NEAR(b(0, i), 1.65 * std::cos(base_a[j]), 1e-15);
      EXPECT_NEAR(b(1, i), 1.65 * std::sin(base_a[j]), 1e-15);
      EXPECT_EQ(b(2, i), 0);
      EXPECT_NEAR(p(0, i), 0.90 * std::cos(plat_a[j]), 1e-15);
      EXPECT_NEAR(p(1, i), 0.90 * std::sin(plat_a[j]), 1e-15);
      EXPECT_EQ(p(2, i), 0);
    }
  }
  // Struts 2 and 3 (different base pairs) share a platform pair.
  EXPECT_NEAR((p.col(1) - p.col(2)).norm(), 2 * 0.90 * std::sin(ap), 1e-12);
  EXPECT_NEAR((b.col(0) - b.col(1)).norm(), 2 * 1.65 * std::sin(ab), 1e-12);
}
