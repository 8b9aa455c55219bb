// Stewart-platform kinematics: the rt-safe part (no heap, no exceptions, no I/O), plus
// make_kinematics() which validates the model at configure time.

#include "drivesim/motion/stewart.hpp"

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>

namespace drivesim::motion {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kMaxPitchRad = 80.0 * kPi / 180.0;  // FK domain: away from gimbal lock
constexpr double kPivotRatioGate = 1e-2;             // below this pivot ratio FK checks J's rcond

// Angle between two unit vectors, accurate near 0.
double angle_between(const Eigen::Vector3d& a, const Eigen::Vector3d& b) noexcept {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

// The translation of the platform frame origin in the base frame.
Eigen::Vector3d origin(const KinematicsParams& k, const Pose& q) noexcept {
  return Eigen::Vector3d(q[kSurge], q[kSway], k.neutral_height_m + q[kHeave]);
}

}  // namespace

const char* to_string(LimitKind kind) noexcept {
  switch (kind) {
    case LimitKind::kNone:
      return "none";
    case LimitKind::kStrokeMin:
      return "stroke_min";
    case LimitKind::kStrokeMax:
      return "stroke_max";
    case LimitKind::kBaseJointAngle:
      return "base_joint_angle";
    case LimitKind::kPlatformJointAngle:
      return "platform_joint_angle";
    case LimitKind::kNonFinite:
      return "non_finite";
  }
  return "unknown";
}

const char* to_string(FkStatus status) noexcept {
  switch (status) {
    case FkStatus::kConverged:
      return "converged";
    case FkStatus::kNotConverged:
      return "not_converged";
    case FkStatus::kSingularJacobian:
      return "singular_jacobian";
    case FkStatus::kDiverged:
      return "diverged";
    case FkStatus::kOutOfWorkspace:
      return "out_of_workspace";
    case FkStatus::kInvalidLengths:
      return "invalid_lengths";
  }
  return "unknown";
}

namespace {

// The six sines and cosines of a pose's angles, computed once for R and E.
struct Trig {
  double cr, sr, cp, sp, cy, sy;
  Trig(double roll, double pitch, double yaw) noexcept
      : cr(std::cos(roll)),
        sr(std::sin(roll)),
        cp(std::cos(pitch)),
        sp(std::sin(pitch)),
        cy(std::cos(yaw)),
        sy(std::sin(yaw)) {}
  explicit Trig(const Pose& q) noexcept : Trig(q[kRoll], q[kPitch], q[kYaw]) {}

  // R = Rz(yaw)·Ry(pitch)·Rx(roll)
  Eigen::Matrix3d rotation() const noexcept {
    Eigen::Matrix3d r;
    r << cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr,  //
        sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr,   //
        -sp, cp * sr, cp * cr;
    return r;
  }
  // ω = yaw˙·ez + pitch˙·Rz·ey + roll˙·Rz·Ry·ex = E·(roll˙, pitch˙, yaw˙)
  Eigen::Matrix3d euler_rates() const noexcept {
    Eigen::Matrix3d e;
    e << cy * cp, -sy, 0,  //
        sy * cp, cy, 0,    //
        -sp, 0, 1;
    return e;
  }
};

}  // namespace

Eigen::Matrix3d rotation_matrix(double roll_rad, double pitch_rad, double yaw_rad) noexcept {
  return Trig(roll_rad, pitch_rad, yaw_rad).rotation();
}

Eigen::Matrix3d euler_rate_to_angular_velocity(double pitch_rad, double yaw_rad) noexcept {
  return Trig(0, pitch_rad, yaw_rad).euler_rates();
}

void paired_circle_joints(const PairedCircleLayout& layout, JointArray& base_joints_m,
                          JointArray& platform_joints_m) noexcept {
  constexpr double kThird = 2.0 * kPi / 3.0;
  constexpr double kSixth = kPi / 3.0;
  for (int pair = 0; pair < 3; ++pair) {
    const double c = layout.base_pair_center_rad + pair * kThird;
    const double base_angle[2] = {c - layout.base_half_separation_rad,
                                  c + layout.base_half_separation_rad};
    const double plat_angle[2] = {c - kSixth + layout.platform_half_separation_rad,
                                  c + kSixth - layout.platform_half_separation_rad};
    for (int j = 0; j < 2; ++j) {
      const int i = 2 * pair + j;
      base_joints_m.col(i) << layout.base_radius_m * std::cos(base_angle[j]),
          layout.base_radius_m * std::sin(base_angle[j]), 0.0;
      platform_joints_m.col(i) << layout.platform_radius_m * std::cos(plat_angle[j]),
          layout.platform_radius_m * std::sin(plat_angle[j]), 0.0;
    }
  }
}

KinematicsParams make_kinematics(const JointArray& base_joints_m,
                                 const JointArray& platform_joints_m, double neutral_height_m,
                                 const KinematicLimits& limits) {
  auto refuse = [](const std::string& what) { throw std::invalid_argument(what); };
  if (!base_joints_m.allFinite() || !platform_joints_m.allFinite()) {
    refuse("joint coordinates must be finite");
  }
  if (!std::isfinite(neutral_height_m) || neutral_height_m <= 0) {
    refuse("neutral height must be positive");
  }
  if (!(limits.stroke_min_m > 0 && limits.stroke_min_m < limits.stroke_max_m &&
        std::isfinite(limits.stroke_max_m))) {
    refuse("the stroke needs 0 < minimum length < maximum length");
  }
  for (double a : {limits.base_joint_max_angle_rad, limits.platform_joint_max_angle_rad}) {
    if (!(a > 0 && a < kPi / 2)) refuse("joint angle limits must be in (0, 90°)");
  }
  for (int i = 0; i < kStruts; ++i) {
    for (int j = i + 1; j < kStruts; ++j) {
      if ((base_joints_m.col(i) - base_joints_m.col(j)).norm() < 1e-6) {
        refuse("base joints of struts " + std::to_string(i + 1) + " and " + std::to_string(j + 1) +
               " coincide");
      }
      if ((platform_joints_m.col(i) - platform_joints_m.col(j)).norm() < 1e-6) {
        refuse("platform joints of struts " + std::to_string(i + 1) + " and " +
               std::to_string(j + 1) + " coincide");
      }
    }
  }

  KinematicsParams k;
  k.base_joints_m = base_joints_m;
  k.platform_joints_m = platform_joints_m;
  k.neutral_height_m = neutral_height_m;
  k.limits = limits;
  k.cos_base_joint_max = std::cos(limits.base_joint_max_angle_rad);
  k.cos_platform_joint_max = std::cos(limits.platform_joint_max_angle_rad);
  const Eigen::Vector3d lift(0, 0, neutral_height_m);
  for (int i = 0; i < kStruts; ++i) {
    const Eigen::Vector3d d = lift + platform_joints_m.col(i) - base_joints_m.col(i);
    const double l = d.norm();
    if (l < 1e-6) refuse("strut " + std::to_string(i + 1) + " has zero length at neutral");
    k.neutral_lengths_m[i] = l;
    k.base_joint_axes.col(i) = d / l;
    k.platform_joint_axes.col(i) = d / l;  // R = I at neutral
    if (d.z() <= 0) {
      refuse("strut " + std::to_string(i + 1) +
             ": the platform joint is not above the base joint at neutral");
    }
    if (l < limits.stroke_min_m || l > limits.stroke_max_m) {
      std::ostringstream os;
      os << "strut " << i + 1 << ": neutral length " << l << " m is outside the stroke ["
         << limits.stroke_min_m << ", " << limits.stroke_max_m << "] m";
      refuse(os.str());
    }
  }
  const Eigen::PartialPivLU<Matrix6> lu(strut_jacobian(k, Pose::Zero()));
  if (!(lu.rcond() > 1e-6)) {
    std::ostringstream os;
    os << "the geometry is (nearly) singular at the neutral pose (reciprocal condition number "
       << lu.rcond() << ")";
    refuse(os.str());
  }
  return k;
}

StrutLengths strut_lengths(const KinematicsParams& k, const Pose& q) noexcept {
  const Eigen::Matrix3d r = Trig(q).rotation();
  const Eigen::Vector3d t = origin(k, q);
  StrutLengths l;
  for (int i = 0; i < kStruts; ++i) {
    l[i] = (t + r * k.platform_joints_m.col(i) - k.base_joints_m.col(i)).norm();
  }
  return l;
}

namespace {

// IK with the checks; with `j` given, also the Jacobian rows from the same strut vectors (as
// lengths_and_jacobian() forms them, so the rows are the same bits).
IkResult ik_impl(const KinematicsParams& k, const Pose& q, Matrix6* j) noexcept {
  IkResult res;
  if (!q.allFinite()) {
    res.lengths_m.setConstant(std::numeric_limits<double>::quiet_NaN());
    res.violation = {LimitKind::kNonFinite, -1, 0, 0};
    res.violations = 1;
    return res;
  }
  const Trig trig(q);
  const Eigen::Matrix3d r = trig.rotation();
  const Eigen::Vector3d t = origin(k, q);
  const Eigen::Matrix3d e = j ? trig.euler_rates() : Eigen::Matrix3d::Zero();
  double worst_stroke_m = 0, worst_angle_rad = 0;  // largest excess so far, per family
  LimitViolation stroke, angle;
  for (int i = 0; i < kStruts; ++i) {
    const Eigen::Vector3d rp = r * k.platform_joints_m.col(i);
    const Eigen::Vector3d d = t + rp - k.base_joints_m.col(i);
    const double l = d.norm();
    res.lengths_m[i] = l;
    if (j) {
      const Eigen::Vector3d u = d / l;
      j->block<1, 3>(i, 0) = u.transpose();
      j->block<1, 3>(i, 3) = rp.cross(u).transpose() * e;
    }
    if (l < k.limits.stroke_min_m || l > k.limits.stroke_max_m) {
      ++res.violations;
      const bool low = l < k.limits.stroke_min_m;
      const double excess = low ? k.limits.stroke_min_m - l : l - k.limits.stroke_max_m;
      if (excess > worst_stroke_m || stroke.kind == LimitKind::kNone) {
        worst_stroke_m = excess;
        stroke = {low ? LimitKind::kStrokeMin : LimitKind::kStrokeMax, i, l,
                  low ? k.limits.stroke_min_m : k.limits.stroke_max_m};
      }
    }
    if (l <= 0) continue;  // degenerate strut: no direction, the stroke check caught it
    // Joint angles: compare cosines (cheap); compute the angle only when a limit is broken.
    const double cos_base = d.dot(k.base_joint_axes.col(i)) / l;
    const Eigen::Vector3d axis_p = r * k.platform_joint_axes.col(i);  // in the base frame
    const double cos_plat = d.dot(axis_p) / l;
    if (cos_base < k.cos_base_joint_max) {
      ++res.violations;
      const double a = angle_between(d / l, k.base_joint_axes.col(i));
      const double excess = a - k.limits.base_joint_max_angle_rad;
      if (excess > worst_angle_rad || angle.kind == LimitKind::kNone) {
        worst_angle_rad = excess;
        angle = {LimitKind::kBaseJointAngle, i, a, k.limits.base_joint_max_angle_rad};
      }
    }
    if (cos_plat < k.cos_platform_joint_max) {
      ++res.violations;
      const double a = angle_between(d / l, axis_p);
      const double excess = a - k.limits.platform_joint_max_angle_rad;
      if (excess > worst_angle_rad || angle.kind == LimitKind::kNone) {
        worst_angle_rad = excess;
        angle = {LimitKind::kPlatformJointAngle, i, a, k.limits.platform_joint_max_angle_rad};
      }
    }
  }
  res.violation = stroke.kind != LimitKind::kNone ? stroke : angle;
  return res;
}

}  // namespace

IkResult inverse_kinematics(const KinematicsParams& k, const Pose& q) noexcept {
  return ik_impl(k, q, nullptr);
}

IkResult inverse_kinematics(const KinematicsParams& k, const Pose& q, const Vector6& pose_rate,
                            Vector6& strut_rates) noexcept {
  if (!q.allFinite() || !pose_rate.allFinite()) {
    strut_rates.setConstant(std::numeric_limits<double>::quiet_NaN());
    return ik_impl(k, q, nullptr);
  }
  Matrix6 j;
  const IkResult res = ik_impl(k, q, &j);
  strut_rates = j * pose_rate;
  return res;
}

StrutState strut_state(const KinematicsParams& k, const Pose& q) noexcept {
  StrutState s;
  const Eigen::Matrix3d r = Trig(q).rotation();
  const Eigen::Vector3d t = origin(k, q);
  for (int i = 0; i < kStruts; ++i) {
    const Eigen::Vector3d d = t + r * k.platform_joints_m.col(i) - k.base_joints_m.col(i);
    const double l = d.norm();
    s.lengths_m[i] = l;
    const Eigen::Vector3d u = d / l;
    s.base_joint_angle_rad[i] = angle_between(u, k.base_joint_axes.col(i));
    s.platform_joint_angle_rad[i] = angle_between(u, r * k.platform_joint_axes.col(i));
  }
  return s;
}

namespace {

// Strut lengths and the Jacobian at q in one pass (shared rotation and strut vectors).
void lengths_and_jacobian(const KinematicsParams& k, const Pose& q, StrutLengths& l,
                          Matrix6& j) noexcept {
  const Trig trig(q);
  const Eigen::Matrix3d r = trig.rotation();
  const Eigen::Matrix3d e = trig.euler_rates();
  const Eigen::Vector3d t = origin(k, q);
  for (int i = 0; i < kStruts; ++i) {
    const Eigen::Vector3d rp = r * k.platform_joints_m.col(i);
    const Eigen::Vector3d d = t + rp - k.base_joints_m.col(i);
    l[i] = d.norm();
    const Eigen::Vector3d u = d / l[i];
    // dl = u·dt + u·(ω × R·p) = u·dt + (R·p × u)·E·dθ
    j.block<1, 3>(i, 0) = u.transpose();
    j.block<1, 3>(i, 3) = rp.cross(u).transpose() * e;
  }
}

}  // namespace

Matrix6 strut_jacobian(const KinematicsParams& k, const Pose& q) noexcept {
  StrutLengths l;
  Matrix6 j;
  lengths_and_jacobian(k, q, l, j);
  return j;
}

Vector6 strut_velocities(const KinematicsParams& k, const Pose& q,
                         const Vector6& pose_rate) noexcept {
  return strut_jacobian(k, q) * pose_rate;
}

FkResult forward_kinematics(const KinematicsParams& k, const StrutLengths& target,
                            const Pose& initial_pose, const FkOptions& opt,
                            Matrix6* jacobian_at_solution,
                            const Matrix6* first_update_inverse) noexcept {
  FkResult res;
  res.pose = initial_pose;
  if (!target.allFinite() || (target.array() <= 0).any()) {
    res.status = FkStatus::kInvalidLengths;
    return res;
  }
  if (!initial_pose.allFinite()) {
    res.status = FkStatus::kDiverged;
    return res;
  }
  Pose q = initial_pose;
  StrutLengths l;
  Matrix6 j;
  for (int it = 0;; ++it) {
    lengths_and_jacobian(k, q, l, j);
    const Vector6 err = l - target;
    res.max_error_m = err.cwiseAbs().maxCoeff();
    res.iterations = it;
    if (!(res.max_error_m <= opt.divergence_m)) {  // also catches NaN
      res.status = FkStatus::kDiverged;
      return res;
    }
    if (res.max_error_m <= opt.tolerance_m) {
      if (k.neutral_height_m + q[kHeave] <= 0) {
        res.status = FkStatus::kOutOfWorkspace;
        return res;
      }
      res.status = FkStatus::kConverged;
      res.pose = q;
      if (jacobian_at_solution) *jacobian_at_solution = j;
      return res;
    }
    if (it >= opt.max_iterations) {
      res.status = FkStatus::kNotConverged;
      return res;
    }
    if (it == 0 && first_update_inverse) {
      q -= *first_update_inverse * err;  // chord step: no factorisation
    } else {
      const Eigen::PartialPivLU<Matrix6> lu(j);
      // The reciprocal condition estimate costs as much as the factorisation, so it is only
      // computed when the pivots hint at trouble (their ratio bounds rcond from above, up to the
      // growth of L: well-conditioned Jacobians have ratios near 0.1–1, singular ones near 0).
      const auto pivots = lu.matrixLU().diagonal().cwiseAbs();
      if (!(pivots.minCoeff() >= kPivotRatioGate * pivots.maxCoeff()) &&
          !(lu.rcond() >= opt.min_rcond)) {
        res.status = FkStatus::kSingularJacobian;
        return res;
      }
      q -= lu.solve(err);
    }
    if (!q.allFinite()) {
      res.status = FkStatus::kDiverged;
      return res;
    }
    if (std::abs(q[kPitch]) > kMaxPitchRad) {
      res.status = FkStatus::kOutOfWorkspace;
      return res;
    }
  }
}

}  // namespace drivesim::motion
