#pragma once
// The chassis models' body attitude (Z-Y-X Euler angles, ISO 8855): the rotation
// R = Rz(yaw)·Ry(pitch)·Rx(roll), body to earth, and the roll and pitch sines and cosines the
// Euler rates need, from one sincos per angle; at an integrator stage or the step's end, from a
// known attitude nearby by sincos_step (within 4.5e-16 of libm, sincos_step.hpp). Header only,
// rt-safe. Used by lumped16 and multibody14.

#include <Eigen/Core>

#include "drivesim/vehicle/sincos_step.hpp"

namespace drivesim::vehicle {

struct BodyAttitude {
  Eigen::Matrix3d R;                    // body to earth
  double sf = 0, cf = 1;                // roll
  double st = 0, ct = 1;                // pitch
  double roll = 0, pitch = 0, yaw = 0;  // the angles these are of [rad]
  SinCos yaw_sc;                        // yaw
};

// From the angles and their sines and cosines.
inline BodyAttitude body_attitude_from(double roll, double pitch, double yaw, const SinCos& r,
                                       const SinCos& p, const SinCos& y) noexcept {
  BodyAttitude a;
  a.roll = roll;
  a.pitch = pitch;
  a.yaw = yaw;
  a.sf = r.s;
  a.cf = r.c;
  a.st = p.s;
  a.ct = p.c;
  a.yaw_sc = y;
  const double sf = r.s, cf = r.c, st = p.s, ct = p.c, sy = y.s, cy = y.c;
  a.R << cy * ct, cy * st * sf - sy * cf, cy * st * cf + sy * sf,  //
      sy * ct, sy * st * sf + cy * cf, sy * st * cf - cy * sf,     //
      -st, ct * sf, ct * cf;
  return a;
}

// One libm sincos per angle.
inline BodyAttitude body_attitude(double roll, double pitch, double yaw) noexcept {
  return body_attitude_from(roll, pitch, yaw, sincos_of(roll), sincos_of(pitch), sincos_of(yaw));
}

// Near a known attitude: sincos_step from its values instead of three libm calls.
inline BodyAttitude body_attitude_near(const BodyAttitude& ref, double roll, double pitch,
                                       double yaw) noexcept {
  return body_attitude_from(roll, pitch, yaw, sincos_step(ref.roll, {ref.sf, ref.cf}, roll),
                            sincos_step(ref.pitch, {ref.st, ref.ct}, pitch),
                            sincos_step(ref.yaw, ref.yaw_sc, yaw));
}

}  // namespace drivesim::vehicle
