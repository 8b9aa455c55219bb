// Suspension kinematics from hard points (configure time): the mechanism is assembled by Newton's
// method at each travel of the table and the tabulated quantities are read off the solved
// positions; derivatives (motion ratios, contact-point path) are central differences of solved
// positions (±0.1 mm). No allocation. Method: docs/vehicle/multibody14.md.

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <algorithm>
#include <array>
#include <cmath>

#include "drivesim/vehicle/multibody14.hpp"

namespace drivesim::vehicle {

namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;

constexpr double kH = 1e-4;  // central-difference step in travel [m]

Matrix3d rotation(const Vector3d& r) noexcept {
  const double n = r.norm();
  if (n < 1e-15) return Matrix3d::Identity();
  return Eigen::AngleAxisd(n, r / n).toRotationMatrix();
}

// Design spin axis (outward, left wheel) from static camber (+ top outward) and toe-in.
Vector3d design_axis(double camber, double toe_in) noexcept {
  const Vector3d flat(std::sin(toe_in), std::cos(toe_in), 0.0);  // z × heading(−toe_in)
  return std::cos(camber) * flat - std::sin(camber) * Vector3d::UnitZ();
}

// What a solved corner pose yields (left side, design frame).
struct Pose {
  Vector3d wheel_centre;
  Vector3d axis;     // spin axis, outward
  Vector3d contact;  // lowest point of the wheel circle at the loaded radius
  double spring_length = 0, damper_length = 0, bar_z = 0;
};

Vector3d contact_point(const Vector3d& w, const Vector3d& a, double radius) noexcept {
  Vector3d down = -Vector3d::UnitZ() + a.z() * a;  // −z projected into the wheel plane
  down.normalize();
  return w + radius * down;
}

// Fills one table row from the poses at s − h, s, s + h.
void fill_row(const Pose& lo, const Pose& mid, const Pose& hi, const Pose& design,
              std::array<double, kKinFields>& row) noexcept {
  row[kKinWcDx] = mid.wheel_centre.x() - design.wheel_centre.x();
  row[kKinCDx] = mid.contact.x() - design.contact.x();
  row[kKinCDy] = mid.contact.y() - design.contact.y();
  const double dczds = (hi.contact.z() - lo.contact.z()) / (2 * kH);
  row[kKinDCxDs] = (hi.contact.x() - lo.contact.x()) / (2 * kH);
  row[kKinDWxDs] = (hi.wheel_centre.x() - lo.wheel_centre.x()) / (2 * kH);
  row[kKinWcDy] = mid.wheel_centre.y() - design.wheel_centre.y();
  row[kKinDWyDs] = (hi.wheel_centre.y() - lo.wheel_centre.y()) / (2 * kH);
  row[kKinDCyDs] = (hi.contact.y() - lo.contact.y()) / (2 * kH);
  row[kKinCamber] = -std::asin(mid.axis.z());
  const Vector3d h = mid.axis.cross(Vector3d::UnitZ());  // heading
  row[kKinToeIn] = -std::atan2(h.y(), h.x());
  row[kKinSpringComp] = design.spring_length - mid.spring_length;
  row[kKinSpringMr] = (lo.spring_length - hi.spring_length) / (2 * kH);
  row[kKinDamperMr] = (lo.damper_length - hi.damper_length) / (2 * kH);
  row[kKinBarMr] = (hi.bar_z - lo.bar_z) / (2 * kH);
  // Force-based roll centre: the normal to the contact point's path (in the y-z plane) meets
  // the vehicle centre plane at this height above the contact point.
  row[kKinRollCentre] = mid.contact.z() + mid.contact.y() * row[kKinDCyDs] / dczds;
}

// ---- MacPherson -------------------------------------------------------------------------------

class MacPherson {
 public:
  MacPherson(const MacPhersonPoints& p, double camber, double toe, double radius) noexcept
      : p_(p), a0_(design_axis(camber, toe)), radius_(radius) {
    u_arm_ = (p.lower_arm_rear_pivot - p.lower_arm_front_pivot).normalized();
    u_strut_ = (p.strut_top_mount - p.strut_lower_mount).normalized();
    e1_ = u_strut_.unitOrthogonal();
    e2_ = u_strut_.cross(e1_);
    tie_rod_length_ = (p.tie_rod_outer - p.tie_rod_inner).norm();
  }

  // Knuckle pose for arm angle theta [rad], from the guess r (rotation vector); false if Newton
  // does not converge.
  bool solve(double theta, Vector3d& r) const noexcept {
    const Vector3d b = ball_joint(theta);
    for (int it = 0; it < 30; ++it) {
      const Vector3d f = residual(b, r);
      if (f.norm() < 1e-13) return true;
      Matrix3d J;
      for (int j = 0; j < 3; ++j) {
        Vector3d rp = r;
        rp(j) += 1e-7;
        J.col(j) = (residual(b, rp) - f) / 1e-7;
      }
      const Eigen::FullPivLU<Matrix3d> lu(J);
      if (!lu.isInvertible()) return false;
      r -= lu.solve(f);
    }
    return residual(b, r).norm() < 1e-10;
  }

  Pose pose(double theta, const Vector3d& r) const noexcept {
    const Vector3d b = ball_joint(theta);
    const Matrix3d R = rotation(r);
    Pose o;
    o.wheel_centre = b + R * (p_.wheel_centre - p_.lower_ball_joint);
    o.axis = R * a0_;
    o.contact = contact_point(o.wheel_centre, o.axis, radius_);
    const Vector3d s = b + R * (p_.strut_lower_mount - p_.lower_ball_joint);
    o.spring_length = (p_.strut_top_mount - s).norm();  // coil-over: spring and damper on the strut
    o.damper_length = o.spring_length;
    o.bar_z = (b + R * (p_.bar_link - p_.lower_ball_joint)).z();
    return o;
  }

 private:
  Vector3d ball_joint(double theta) const noexcept {
    return p_.lower_arm_front_pivot +
           Eigen::AngleAxisd(theta, u_arm_) * (p_.lower_ball_joint - p_.lower_arm_front_pivot);
  }
  // Strut axis through the top mount (2 equations) and tie-rod length (1), in metres.
  Vector3d residual(const Vector3d& b, const Vector3d& r) const noexcept {
    const Matrix3d R = rotation(r);
    const Vector3d s = b + R * (p_.strut_lower_mount - p_.lower_ball_joint);
    const Vector3d d = R * u_strut_;
    const Vector3d ts = p_.strut_top_mount - s;
    const Vector3d w = ts - ts.dot(d) * d;
    const Vector3d o = b + R * (p_.tie_rod_outer - p_.lower_ball_joint);
    const double l = (o - p_.tie_rod_inner).norm();
    return Vector3d(w.dot(R * e1_), w.dot(R * e2_), l - tie_rod_length_);
  }

  MacPhersonPoints p_;
  Vector3d a0_;
  double radius_;
  Vector3d u_arm_, u_strut_, e1_, e2_;
  double tie_rod_length_ = 0;
};

// ---- semi-trailing arm ------------------------------------------------------------------------

class TrailingArm {
 public:
  TrailingArm(const TrailingArmPoints& p, double camber, double toe, double radius) noexcept
      : p_(p), a0_(design_axis(camber, toe)), radius_(radius) {
    u_ = (p.pivot_outer - p.pivot_inner).normalized();
  }
  bool solve(double, Vector3d&) const noexcept { return true; }  // one revolute joint: explicit
  Pose pose(double theta, const Vector3d&) const noexcept {
    const Matrix3d R = Eigen::AngleAxisd(theta, u_).toRotationMatrix();
    auto on_arm = [&](const Vector3d& x) -> Vector3d {
      return p_.pivot_inner + R * (x - p_.pivot_inner);
    };
    Pose o;
    o.wheel_centre = on_arm(p_.wheel_centre);
    o.axis = R * a0_;
    o.contact = contact_point(o.wheel_centre, o.axis, radius_);
    o.spring_length = (p_.spring_upper - on_arm(p_.spring_lower)).norm();
    o.damper_length = (p_.damper_upper - on_arm(p_.damper_lower)).norm();
    o.bar_z = on_arm(p_.bar_link).z();
    return o;
  }

 private:
  TrailingArmPoints p_;
  Vector3d a0_;
  double radius_;
  Vector3d u_;
};

// Travel s(theta) = wheel-centre rise; solves theta (and the inner pose guess r) for a target s.
template <class Mech>
bool solve_travel(const Mech& mech, double z0, double s_target, double& theta, Vector3d& r,
                  Pose& out) noexcept {
  for (int it = 0; it < 50; ++it) {
    Vector3d r1 = r;
    if (!mech.solve(theta, r1)) return false;
    const Pose p = mech.pose(theta, r1);
    const double f = p.wheel_centre.z() - z0 - s_target;
    if (std::abs(f) < 1e-12) {
      r = r1;
      out = p;
      return true;
    }
    Vector3d r2 = r1;
    const double dth = 1e-6;
    if (!mech.solve(theta + dth, r2)) return false;
    const double dfdth = (mech.pose(theta + dth, r2).wheel_centre.z() - p.wheel_centre.z()) / dth;
    if (std::abs(dfdth) < 1e-9) return false;
    theta -= f / dfdth;
    r = r1;
  }
  return false;
}

template <class Mech>
bool build(const Mech& mech, KinematicTable& t) noexcept {
  Vector3d r0 = Vector3d::Zero();
  if (!mech.solve(0.0, r0) || r0.norm() > 1e-9) return false;  // must assemble at design
  const Pose design = mech.pose(0.0, r0);
  const double z0 = design.wheel_centre.z();
  const int centre = static_cast<int>(std::lround(-t.s_min_m / t.ds_m));
  // March outwards from the design row in both directions (the last solution is the guess).
  for (const int dir : {+1, -1}) {
    double theta = 0.0;
    Vector3d r = r0;
    for (int i = centre; i >= 0 && i < KinematicTable::kRows; i += dir) {
      const double s = t.s_min_m + t.ds_m * i;
      Pose lo, mid, hi;
      double th_lo = theta, th_hi = theta;
      Vector3d r_lo = r, r_hi = r;
      if (!solve_travel(mech, z0, s, theta, r, mid)) return false;
      th_lo = theta;
      th_hi = theta;
      r_lo = r;
      r_hi = r;
      if (!solve_travel(mech, z0, s - kH, th_lo, r_lo, lo)) return false;
      if (!solve_travel(mech, z0, s + kH, th_hi, r_hi, hi)) return false;
      fill_row(lo, mid, hi, design, t.row[static_cast<std::size_t>(i)]);
    }
  }
  for (const auto& row : t.row) {
    for (double v : row) {
      if (!std::isfinite(v)) return false;
    }
  }
  return true;
}

}  // namespace

bool build_macpherson_table(const MacPhersonPoints& p, double static_camber_rad,
                            double static_toe_in_rad, double loaded_radius_m,
                            KinematicTable& t) noexcept {
  return build(MacPherson(p, static_camber_rad, static_toe_in_rad, loaded_radius_m), t);
}

bool build_trailing_arm_table(const TrailingArmPoints& p, double static_camber_rad,
                              double static_toe_in_rad, double loaded_radius_m,
                              KinematicTable& t) noexcept {
  return build(TrailingArm(p, static_camber_rad, static_toe_in_rad, loaded_radius_m), t);
}

}  // namespace drivesim::vehicle
