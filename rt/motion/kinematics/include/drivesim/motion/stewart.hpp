#pragma once
// Stewart-platform (6-6 hexapod) kinematics for the motion platform: closed-form inverse
// kinematics with limit checks, the strut Jacobian (strut velocities from pose rates) and
// Newton–Raphson forward kinematics from the last pose, after LinuxCNC's genhexkins but with
// the full Jacobian with respect to the Euler angles (so Newton converges quadratically).
// See docs/motion/kinematics.md.
//
// Frames (ISO 8855-like): x forward (surge), y left (sway), z up (heave), SI units.
//  - Base frame: fixed to the floor; base joint b_i in it.
//  - Platform frame: fixed to the moving platform; platform joint p_i in it. At the neutral
//    pose the platform frame is the base frame lifted by (0, 0, neutral_height_m).
//  - Pose q = (x, y, z, roll, pitch, yaw) [m, m, m, rad, rad, rad] of the platform frame
//    relative to its neutral pose, R = Rz(yaw)·Ry(pitch)·Rx(roll). Platform joint i in the base
//    frame: a_i = (0, 0, neutral_height_m) + (x, y, z) + R·p_i; strut length l_i = |a_i − b_i|.
//  - Struts are indexed 0…5 in code and numbered 1…6 in messages and in the platform file.
//
// Model/data split: `KinematicsParams` is the constant model (built once at configure time by
// make_kinematics() or the loader in kinematics_config.hpp; not rt-safe). Every function taking
// it below is rt-safe: noexcept, no heap, no I/O, fixed-size Eigen types only, unless it says
// otherwise.

#include <Eigen/Core>
#include <cstdint>

namespace drivesim::motion {

inline constexpr int kStruts = 6;

using Vector6 = Eigen::Matrix<double, 6, 1>;
using Matrix6 = Eigen::Matrix<double, 6, 6>;
using JointArray = Eigen::Matrix<double, 3, kStruts>;  // one joint per column [m]

// (x m, y m, z m, roll rad, pitch rad, yaw rad) relative to the neutral pose.
using Pose = Vector6;
// Strut lengths l_1…l_6 [m], joint centre to joint centre.
using StrutLengths = Vector6;

enum StewartAxis : int { kSurge = 0, kSway = 1, kHeave = 2, kRoll = 3, kPitch = 4, kYaw = 5 };

inline Pose make_pose(double x_m, double y_m, double z_m, double roll_rad, double pitch_rad,
                      double yaw_rad) noexcept {
  Pose q;
  q << x_m, y_m, z_m, roll_rad, pitch_rad, yaw_rad;
  return q;
}

struct KinematicLimits {
  double stroke_min_m = 0;                  // shortest strut length (fully retracted) [m]
  double stroke_max_m = 0;                  // longest strut length (fully extended) [m]
  double base_joint_max_angle_rad = 0;      // cone half-angle of the base joints [rad]
  double platform_joint_max_angle_rad = 0;  // cone half-angle of the platform joints [rad]
};

// The constant model. Build it with make_kinematics(); do not edit the derived members.
struct KinematicsParams {
  JointArray base_joints_m;      // b_i, base frame [m]
  JointArray platform_joints_m;  // p_i, platform frame [m]
  double neutral_height_m = 0;   // platform frame origin above the base frame at neutral [m]
  KinematicLimits limits;

  // Derived by make_kinematics():
  // A joint's angle is measured from its centred direction, which is the strut's direction
  // at the neutral pose (base joints in the base frame, platform joints in the platform frame,
  // both pointing from the base joint to the platform joint).
  JointArray base_joint_axes;      // unit vectors, base frame
  JointArray platform_joint_axes;  // unit vectors, platform frame
  StrutLengths neutral_lengths_m;  // strut lengths at the neutral pose [m]
  double cos_base_joint_max = 1;   // cos(limits.base_joint_max_angle_rad)
  double cos_platform_joint_max = 1;
};

// Builds and validates the model (not rt-safe: throws std::invalid_argument naming the rule
// broken): finite joints, 0 < stroke_min < stroke_max, angle limits in (0, 90°), the neutral pose
// within every limit, and a well-conditioned Jacobian at the neutral pose.
KinematicsParams make_kinematics(const JointArray& base_joints_m,
                                 const JointArray& platform_joints_m, double neutral_height_m,
                                 const KinematicLimits& limits);

// The usual paired-triangle 6-6 layout on two circles (z = 0 in each frame). Base pair k
// (k = 0, 1, 2) is centred at θ_k = base_pair_center_rad + k·120° from +x towards +y; its struts
// 2k and 2k+1 sit at θ_k ∓ base_half_separation_rad. Platform pairs are centred midway between
// base pairs (θ_k ± 60°): strut 2k's platform joint at θ_k − 60° + platform_half_separation_rad,
// strut 2k+1's at θ_k + 60° − platform_half_separation_rad, so each base pair feeds two
// different platform pairs (the struts zig-zag). rt-safe.
struct PairedCircleLayout {
  double base_radius_m = 0;
  double base_half_separation_rad = 0;  // half the angle between the two joints of a pair
  double platform_radius_m = 0;
  double platform_half_separation_rad = 0;
  double base_pair_center_rad = 0;  // centre of base pair 0 (struts 1 and 2)
};
void paired_circle_joints(const PairedCircleLayout& layout, JointArray& base_joints_m,
                          JointArray& platform_joints_m) noexcept;

// ---- Rotation helpers (rt-safe) ----

// R = Rz(yaw)·Ry(pitch)·Rx(roll).
Eigen::Matrix3d rotation_matrix(double roll_rad, double pitch_rad, double yaw_rad) noexcept;
// E with ω = E·(roll˙, pitch˙, yaw˙), ω the platform's angular velocity in the base frame.
// Singular at pitch = ±90°.
Eigen::Matrix3d euler_rate_to_angular_velocity(double pitch_rad, double yaw_rad) noexcept;

// ---- Inverse kinematics (rt-safe) ----

enum class LimitKind : std::uint8_t {
  kNone = 0,
  kStrokeMin,           // strut shorter than stroke_min_m
  kStrokeMax,           // strut longer than stroke_max_m
  kBaseJointAngle,      // base joint bent beyond its cone
  kPlatformJointAngle,  // platform joint bent beyond its cone
  kNonFinite,           // the pose (or pose rate) is not finite
};
const char* to_string(LimitKind kind) noexcept;  // "stroke_min", "stroke_max", …

struct LimitViolation {
  LimitKind kind = LimitKind::kNone;
  int strut = -1;    // 0…5 (-1 for kNone / kNonFinite)
  double value = 0;  // the strut length [m] or joint angle [rad]
  double limit = 0;  // the limit it broke [m] or [rad]
};

struct IkResult {
  StrutLengths lengths_m;    // always filled (even when a limit is broken), NaN if not finite
  LimitViolation violation;  // the most relevant broken limit (see inverse_kinematics)
  int violations = 0;        // how many (strut, limit) pairs are broken
  bool ok() const noexcept { return violation.kind == LimitKind::kNone; }
};

// Strut lengths for a pose, no checks. ~0.05 µs.
StrutLengths strut_lengths(const KinematicsParams& k, const Pose& pose) noexcept;

// Strut lengths with the validity checks. When limits are broken, `violation` is the stroke
// violation with the largest excess [m] if any strut is outside its stroke, otherwise the joint
// with the largest excess angle. ~0.1 µs.
IkResult inverse_kinematics(const KinematicsParams& k, const Pose& pose) noexcept;

// The same, plus the strut rates J(q)·q˙ of a pose rate [m/s] from the same rotation and strut
// vectors (bit for bit strut_velocities(k, pose, pose_rate), without evaluating the pose again);
// NaN when the pose is not finite.
IkResult inverse_kinematics(const KinematicsParams& k, const Pose& pose, const Vector6& pose_rate,
                            Vector6& strut_rates) noexcept;

// Everything about each strut at a pose, for monitoring and tools.
struct StrutState {
  StrutLengths lengths_m;
  Vector6 base_joint_angle_rad;      // angle of each base joint from its centred direction
  Vector6 platform_joint_angle_rad;  // angle of each platform joint from its centred direction
};
StrutState strut_state(const KinematicsParams& k, const Pose& pose) noexcept;

// ---- Jacobian (rt-safe) ----

// J = ∂l/∂q (6×6): row i = [u_iᵀ, ((R·p_i) × u_i)ᵀ·E], u_i the unit strut vector, so that
// l˙ = J(q)·q˙ with q˙ = (x˙, y˙, z˙ [m/s], roll˙, pitch˙, yaw˙ [rad/s]). Columns 0–2 in m/m,
// 3–5 in m/rad. ~0.1 µs.
Matrix6 strut_jacobian(const KinematicsParams& k, const Pose& pose) noexcept;

// l˙ = J(q)·q˙ [m/s], for checking the actuators' velocity limits.
Vector6 strut_velocities(const KinematicsParams& k, const Pose& pose,
                         const Vector6& pose_rate) noexcept;

// ---- Forward kinematics (rt-safe) ----

enum class FkStatus : std::uint8_t {
  kConverged = 0,
  kNotConverged,      // iteration limit reached before every strut was within tolerance
  kSingularJacobian,  // J's reciprocal condition number fell below min_rcond
  kDiverged,          // a strut error grew beyond divergence_m, or the estimate became non-finite
  kOutOfWorkspace,    // the estimate left the parametrisation's domain (|pitch| > 80°) or
                      // converged to the mirror solution below the base (neutral_height + z ≤ 0)
  kInvalidLengths,    // a measured length is not finite or not positive
};
const char* to_string(FkStatus status) noexcept;  // "converged", "not_converged", …

struct FkOptions {
  double tolerance_m = 1e-9;  // converged when |l_i(q) − L_i| ≤ this on every strut [m]
  int max_iterations = 120;   // Newton updates allowed
  double divergence_m = 1.0;  // a strut error above this means the iteration diverged [m]
  // J counts as singular when its estimated reciprocal condition number (1-norm) is below this.
  // The estimate is only made when the LU's smallest/largest pivot ratio is below 1e-2 (it
  // costs as much as the factorisation), so values above ~1e-3 have no effect.
  double min_rcond = 1e-9;
};

struct FkResult {
  Pose pose;  // the solution; on failure the initial pose, unchanged
  FkStatus status = FkStatus::kNotConverged;
  int iterations = 0;      // Newton updates made (0: the initial pose already matched)
  double max_error_m = 0;  // largest |l_i(q) − L_i| at the last evaluated estimate [m]
  bool ok() const noexcept { return status == FkStatus::kConverged; }
};

// Newton–Raphson on l(q) = L from `initial_pose` (the last pose, or neutral = zero): each update
// solves J(q)·Δ = l(q) − L by LU with partial pivoting and sets q ← q − Δ. From the previous
// 1 kHz pose it converges in 2 updates (~0.8 µs); from neutral to anywhere in the envelope in
// 3–6 (~1.4 µs).
// jacobian_at_solution, when given, receives J at the converged pose (the iteration evaluates it
// there anyway, so a caller that needs J at the new pose, e.g. the rig's load mapping, gets it
// without another evaluation); untouched when FK fails.
// first_update_inverse, when given, is an inverse of J near the initial pose (the rig has J^{-1}
// at its last pose from the load mapping): the first update is the chord step q ← q − X·Δl
// instead of a factorisation; convergence is judged on the lengths as always, and the later
// updates (if any) are Newton's.
FkResult forward_kinematics(const KinematicsParams& k, const StrutLengths& lengths_m,
                            const Pose& initial_pose, const FkOptions& options = {},
                            Matrix6* jacobian_at_solution = nullptr,
                            const Matrix6* first_update_inverse = nullptr) noexcept;

}  // namespace drivesim::motion
