#include "drivesim/vehicle/steering.hpp"

#include <algorithm>
#include <cmath>

// glibc's vector maths (libmvec, rt/vector_math.hpp; linked by
// rt/vehicle/powertrain/CMakeLists.txt), as the tyre's atan pairs use it: two arctangents for about
// the cost of one scalar call, at most 4 ulp (tests/rt/vehicle/powertrain/steering_test.cpp bounds
// it).
#include "drivesim/rt/vector_math.hpp"

namespace drivesim::vehicle {

namespace {

// atan of two arguments at once (rt::atan_pair).
void atan_pair(double a, double b, double& atan_a, double& atan_b) noexcept {
  const rt::Double2 r = rt::atan_pair(rt::Double2{a, b});
  atan_a = r[0];
  atan_b = r[1];
}

struct WheelAngles {
  double left, right;    // [rad]
  double dleft, dright;  // ∂/∂δ0 [-]
};

// Ackermann from the geometry for a centre angle δ0 with tan|δ0| = tan_abs (see the header).
WheelAngles ackermann_angles(const SteeringParams& p, double delta0, double tan_abs) noexcept {
  const double a = std::abs(delta0);
  const double L = p.wheelbase_m;
  const double h = 0.5 * p.kingpin_track_m;
  const double t = tan_abs;
  const double lt = L * t;
  const double in_den = L - h * t;  // > 0 by configuration (the turn centre stays outboard)
  const double out_den = L + h * t;
  // Both denominators are positive, so atan2(lt, den) = atan(lt / den): one pair call.
  double in_star = 0.0, out_star = 0.0;
  atan_pair(lt / in_den, lt / out_den, in_star, out_star);
  const double k = (1.0 + t * t) * L * L;
  const double din_star = k / (in_den * in_den + lt * lt);
  const double dout_star = k / (out_den * out_den + lt * lt);
  const double A = p.ackermann;
  const double in = a + A * (in_star - a);
  const double out = a + A * (out_star - a);
  const double din = 1.0 + A * (din_star - 1.0);
  const double dout = 1.0 + A * (dout_star - 1.0);
  if (delta0 >= 0.0) return {in, out, din, dout};  // left turn: the left wheel is inner
  return {-out, -in, dout, din};
}

}  // namespace

double steering_ratio_at_centre(const SteeringParams& p) noexcept {
  return p.arm_length_m / p.rack_per_rad_m;
}

SteeringKinematics steering_kinematics(const SteeringParams& p,
                                       double steering_wheel_angle_rad) noexcept {
  SteeringKinematics k;
  const double sw = std::isfinite(steering_wheel_angle_rad) ? steering_wheel_angle_rad : 0.0;
  double s = p.rack_per_rad_m * sw;
  double ds_dsw = p.rack_per_rad_m;
  if (std::abs(s) >= p.rack_travel_max_m) {
    s = std::copysign(p.rack_travel_max_m, s);
    k.at_stop = true;
    ds_dsw = 0.0;
  }
  k.rack_travel_m = s;
  const double q = s / p.arm_length_m;  // |q| < 1 by configuration
  k.centre_angle_rad = std::asin(q);
  const double cos_delta0 = std::sqrt(1.0 - q * q);  // cos(asin q)
  const double ddelta0_ds = 1.0 / (p.arm_length_m * cos_delta0);
  // tan|δ0| = |q| / cos δ0 (tan(asin q) = q / √(1 − q²)): no tan call.
  const WheelAngles w = ackermann_angles(p, k.centre_angle_rad, std::abs(q) / cos_delta0);
  k.left_angle_rad = w.left;
  k.right_angle_rad = w.right;
  k.dleft_ds_m = w.dleft * ddelta0_ds;
  k.dright_ds_m = w.dright * ddelta0_ds;
  k.dleft_dsw = k.dleft_ds_m * ds_dsw;
  k.dright_dsw = k.dright_ds_m * ds_dsw;
  return k;
}

SteeringTorque steering_wheel_torque(const SteeringParams& p, const SteeringInputs& in) noexcept {
  SteeringTorque o;
  o.kinematics = steering_kinematics(p, in.steering_wheel_angle_rad);
  const SteeringKinematics& k = o.kinematics;

  // Moments about the kingpins from the contact-patch forces (trail behind, scrub outboard).
  const double t = p.mechanical_trail_m;
  const double rs = p.scrub_radius_m;
  o.left_kingpin_moment_nm =
      in.left.aligning_moment_nm - t * in.left.lateral_force_n - rs * in.left.longitudinal_force_n;
  o.right_kingpin_moment_nm = in.right.aligning_moment_nm - t * in.right.lateral_force_n +
                              rs * in.right.longitudinal_force_n;

  // Virtual work: the rack force from the kinematic derivatives w.r.t. rack travel (those of
  // steering_kinematics, not evaluated again), the column torque through the pinion (none while
  // the rack sits on its stop).
  o.rack_force_n =
      o.left_kingpin_moment_nm * k.dleft_ds_m + o.right_kingpin_moment_nm * k.dright_ds_m;
  o.tyre_torque_nm =
      o.left_kingpin_moment_nm * k.dleft_dsw + o.right_kingpin_moment_nm * k.dright_dsw;

  // Friction (smoothed Coulomb) and damping oppose the steering-wheel motion.
  const double rate =
      std::isfinite(in.steering_wheel_rate_radps) ? in.steering_wheel_rate_radps : 0.0;
  // tanh(±0) = ±0: at rest (the core's rack-torque call always passes 0) no libm call.
  const double rate_ratio = rate / p.friction_rate_radps;
  const double phi = rate_ratio == 0.0 ? rate_ratio : std::tanh(rate_ratio);
  const double rack_friction = p.rack_friction_n * p.rack_per_rad_m * phi;
  const double load = -o.tyre_torque_nm + rack_friction;  // to be balanced at the pinion

  // Torsion-bar torque: invert T_tb + a·A(T_tb) = load on the assist curve's breakpoints.
  const double a = std::clamp(in.assist_scale, 0.0, 1.0);
  const Curve& c = p.assist_nm;
  const double y = std::abs(load);
  double x = y;
  if (c.n >= 2 && a > 0.0) {
    double g_prev = c.x[0] + a * c.y[0];
    x = c.x[c.n - 1] + (y - (c.x[c.n - 1] + a * c.y[c.n - 1]));  // beyond: assist saturated
    for (std::size_t i = 1; i < c.n; ++i) {
      const double g = c.x[i] + a * c.y[i];
      if (y <= g) {
        x = c.x[i - 1] + (y - g_prev) * (c.x[i] - c.x[i - 1]) / (g - g_prev);
        break;
      }
      g_prev = g;
    }
  }
  o.torsion_bar_torque_nm = std::copysign(x, load);
  o.assist_torque_nm = load - o.torsion_bar_torque_nm;
  const double column = p.column_friction_nm * phi + p.column_damping_nms * rate;
  o.friction_torque_nm = column + rack_friction;
  o.driver_torque_nm = o.torsion_bar_torque_nm + column;
  return o;
}

}  // namespace drivesim::vehicle
