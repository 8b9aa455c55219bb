// Lumped 16-DOF vehicle model: the pure step (rt-safe) and its configure-time helpers.
// Equations and assumptions: docs/vehicle/lumped16.md.

#include "drivesim/vehicle/lumped16.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "drivesim/vehicle/brakes.hpp"
#include "drivesim/vehicle/steering.hpp"

namespace drivesim::vehicle {

namespace {

constexpr double kG = 9.80665;  // [m/s²]

const Lumped16Axle& axle(const Lumped16Model& m, int i) noexcept {
  return i < 2 ? m.front : m.rear;
}

// The road's tangent plane under one wheel, held over the step.
struct RoadPlane {
  double x0_m = 0, y0_m = 0, z0_m = 0;  // point of the plane [m]
  double dzdx = 0, dzdy = 0;            // slopes [-]
  Eigen::Vector3d n{0, 0, 1};           // unit normal, earth
  double mu = 1.0;
  double height(double x, double y) const noexcept {
    return z0_m + dzdx * (x - x0_m) + dzdy * (y - y0_m);
  }
};

// What the ODE holds over a step: road planes, steer angles, wheel-frame tyre forces.
struct Held {
  std::array<RoadPlane, kCorners> road{};
  std::array<double, kCorners> steer_rad{};
  std::array<double, kCorners> steer_cos{}, steer_sin{};  // of steer_rad, once per step
  std::array<double, kCorners> fx_n{};
  std::array<double, kCorners> fy_n{};
  std::array<double, kCorners> mz_nm{};
};

// Per-corner quantities at a state point.
struct CornerKin {
  Eigen::Vector3d attach_e;  // attachment (wheel centre at static) in earth [m]
  Eigen::Vector3d attach_v;  // its velocity, earth [m/s]
  Eigen::Vector3d wheel_e;   // wheel centre, earth [m]
  double tyre_deflection_m;  // along the road normal [m]
  double tyre_rate_mps;      // its rate [m/s]
  double normal_load_n;      // >= 0 [N]
};

CornerKin corner(const Lumped16Model& m, const Lumped16Vector& x, const Eigen::Matrix3d& R,
                 const Eigen::Vector3d& v_e, const Eigen::Vector3d& w_e, const RoadPlane& rp,
                 int i) noexcept {
  CornerKin k;
  const Eigen::Vector3d pos = x.segment<3>(kLX);
  const Eigen::Vector3d r = R * m.d.attach_body[i];
  k.attach_e = pos + r;
  k.attach_v = v_e + w_e.cross(r);
  const double zw = x(kLWheelZ + i);
  const double vzw = x(kLWheelVz + i);
  k.wheel_e = Eigen::Vector3d(k.attach_e.x(), k.attach_e.y(), zw);
  const double zr = rp.height(k.wheel_e.x(), k.wheel_e.y());
  const double zr_rate = rp.dzdx * k.attach_v.x() + rp.dzdy * k.attach_v.y();
  const double nz = rp.n.z();
  k.tyre_deflection_m = m.tire.dim.unloaded_radius_m - (zw - zr) * nz;
  k.tyre_rate_mps = -(vzw - zr_rate) * nz;
  double fz = 0.0;
  if (k.tyre_deflection_m > 0.0) {
    fz = m.tire.dim.vertical_stiffness_n_per_m * k.tyre_deflection_m +
         m.tyre_vertical_damping_n_s_per_m * k.tyre_rate_mps;
  }
  k.normal_load_n = std::max(0.0, fz);
  return k;
}

// Suspension force per corner, earth vertical: pushes the body up and the wheel down (> 0 in
// compression; spring preload, damper, bump/rebound stops and the anti-roll bar) [N].
std::array<double, kCorners> suspension_forces(const Lumped16Model& m, const Lumped16Vector& x,
                                               const std::array<CornerKin, kCorners>& k) noexcept {
  std::array<double, kCorners> travel{};  // compression (wheel up relative to body) [m]
  std::array<double, kCorners> f{};
  for (int i = 0; i < kCorners; ++i) {
    const Lumped16Axle& a = axle(m, i);
    travel[i] = x(kLWheelZ + i) - k[i].attach_e.z();
    const double rate = x(kLWheelVz + i) - k[i].attach_v.z();
    double fi =
        m.d.spring_preload_n[i] + a.wheel_rate_n_per_m * travel[i] + a.damping_n_s_per_m * rate;
    if (travel[i] > a.bump_clearance_m) {
      fi += a.bump_stiffness_n_per_m * (travel[i] - a.bump_clearance_m);
    }
    if (travel[i] < -a.rebound_clearance_m) {
      fi += a.rebound_stiffness_n_per_m * (travel[i] + a.rebound_clearance_m);
    }
    f[i] = fi;
  }
  // Anti-roll bars: force on the left corner k·(s_L − s_R), the opposite on the right.
  for (int ax = 0; ax < 2; ++ax) {
    const int l = 2 * ax, r = 2 * ax + 1;
    const double farb = axle(m, l).anti_roll_n_per_m * (travel[l] - travel[r]);
    f[l] += farb;
    f[r] -= farb;
  }
  return f;
}

// R = Rz(yaw)·Ry(pitch)·Rx(roll) from the angles' sines and cosines.
Eigen::Matrix3d zyx_rotation(double sp, double cp, double st, double ct, double sy,
                             double cy) noexcept {
  Eigen::Matrix3d R;
  R << cy * ct, cy * st * sp - sy * cp, cy * st * cp + sy * sp,  //
      sy * ct, sy * st * sp + cy * cp, sy * st * cp - cy * sp,   //
      -st, ct * sp, ct * cp;
  return R;
}

// Unit wheel heading in the road plane and the in-plane lateral direction (earth).
void tyre_axes(const Eigen::Matrix3d& R, double steer_cos, double steer_sin,
               const Eigen::Vector3d& n, Eigen::Vector3d& tx, Eigen::Vector3d& ty) noexcept {
  const Eigen::Vector3d h = R * Eigen::Vector3d(steer_cos, steer_sin, 0.0);
  Eigen::Vector3d t = h - h.dot(n) * n;
  const double len = t.norm();
  tx = len > 1e-9 ? Eigen::Vector3d(t / len) : Eigen::Vector3d(1, 0, 0);
  ty = n.cross(tx);
}

struct Derivative {
  Lumped16Vector dx;
  std::array<double, kCorners> fz{};
};

Derivative derivative(const Lumped16Model& m, const Lumped16Vector& x, const Held& h) noexcept {
  Derivative out;
  Lumped16Vector& dx = out.dx;
  // The attitude's sines and cosines once per evaluation: the rotation and the Euler rates.
  const double sp = std::sin(x(kLRoll)), cp = std::cos(x(kLRoll));
  const double st = std::sin(x(kLPitch)), ct = std::cos(x(kLPitch));
  const Eigen::Matrix3d R = zyx_rotation(sp, cp, st, ct, std::sin(x(kLYaw)), std::cos(x(kLYaw)));
  const Eigen::Vector3d v_b = x.segment<3>(kLVx);
  const Eigen::Vector3d w_b = x.segment<3>(kLP);
  const Eigen::Vector3d v_e = R * v_b;
  const Eigen::Vector3d w_e = R * w_b;

  std::array<CornerKin, kCorners> k;
  for (int i = 0; i < kCorners; ++i) k[i] = corner(m, x, R, v_e, w_e, h.road[i], i);
  const std::array<double, kCorners> fs = suspension_forces(m, x, k);

  const double ms = m.d.sprung_mass_kg;
  Eigen::Vector3d f_h = Eigen::Vector3d::Zero();  // horizontal forces on the car, earth [N]
  double f_z_body = -ms * kG;                     // vertical force on the sprung mass [N]
  Eigen::Vector3d mom = Eigen::Vector3d::Zero();  // moment about the sprung CG, earth [N·m]
  std::array<Eigen::Vector3d, kCorners> fh;       // horizontal tyre forces, earth [N]
  for (int i = 0; i < kCorners; ++i) {
    Eigen::Vector3d tx, ty;
    tyre_axes(R, h.steer_cos[i], h.steer_sin[i], h.road[i].n, tx, ty);
    const double fz = k[i].normal_load_n;
    out.fz[i] = fz;
    // Only a loaded tyre transmits horizontal force.
    const double scale = fz > 0.0 ? 1.0 : 0.0;
    const Eigen::Vector3d ft = fz * h.road[i].n + scale * (h.fx_n[i] * tx + h.fy_n[i] * ty);
    // Unsprung mass: vertical component of the tyre force, suspension, gravity.
    const double mu_i = axle(m, i).unsprung_mass_kg;
    dx(kLWheelZ + i) = x(kLWheelVz + i);
    dx(kLWheelVz + i) = (ft.z() - fs[i]) / mu_i - kG;
    // Body: the horizontal part enters at the roll-centre point, the suspension at the corner.
    fh[i] = Eigen::Vector3d(ft.x(), ft.y(), 0.0);
    f_h += fh[i];
    f_z_body += fs[i];
    mom += (k[i].attach_e - x.segment<3>(kLX)).cross(Eigen::Vector3d(0.0, 0.0, fs[i]));
    mom += scale * h.mz_nm[i] * h.road[i].n;
  }
  // Aerodynamic drag at the CG along the body x.
  const double drag = 0.5 * m.air_density_kg_per_m3 * m.drag_area_m2 * v_b.x() * std::abs(v_b.x());
  const Eigen::Vector3d f_drag = R * Eigen::Vector3d(-drag, 0.0, 0.0);
  f_h += Eigen::Vector3d(f_drag.x(), f_drag.y(), 0.0);
  f_z_body += f_drag.z();

  // Translation: the unsprung masses move horizontally with the body (whole mass), vertically
  // the sprung mass alone.
  const Eigen::Vector3d a_e(f_h.x() / m.mass_kg, f_h.y() / m.mass_kg, f_z_body / ms);
  // Each corner's links pass to the body what its unsprung mass does not need for its own
  // horizontal acceleration, at the roll-centre point: the body's roll and pitch moments then
  // come from the sprung mass's inertia (the unsprung masses' own share is dropped, not
  // transferred through the suspension).
  const Eigen::Vector3d a_h(a_e.x(), a_e.y(), 0.0);
  for (int i = 0; i < kCorners; ++i) {
    const Eigen::Vector3d f_link = fh[i] - axle(m, i).unsprung_mass_kg * a_h;
    mom += (R * m.d.force_point_body[i]).cross(f_link);
  }
  dx.segment<3>(kLX) = v_e;
  dx.segment<3>(kLVx) = R.transpose() * a_e - w_b.cross(v_b);

  // Rotation (body frame, principal axes).
  const Eigen::Vector3d I(m.roll_inertia_kgm2, m.pitch_inertia_kgm2, m.yaw_inertia_kgm2);
  const Eigen::Vector3d mb = R.transpose() * mom;
  const Eigen::Vector3d Iw = I.cwiseProduct(w_b);
  dx.segment<3>(kLP) = (mb - w_b.cross(Iw)).cwiseQuotient(I);

  // Euler-angle rates (Z-Y-X).
  const double tt = st / ct;
  const double p = w_b.x(), q = w_b.y(), r = w_b.z();
  dx(kLRoll) = p + (q * sp + r * cp) * tt;
  dx(kLPitch) = q * cp - r * sp;
  dx(kLYaw) = (q * sp + r * cp) / ct;
  return out;
}

// Compliance + roll steer of the front and rear axle [rad] (see lumped16.hpp): kingpin moments
// and lateral forces from the tyre outputs `t`, suspension roll from the compressions `travel`.
std::array<double, 2> compliance_steer(const Lumped16Model& m,
                                       const std::array<WheelOutput, kCorners>& t,
                                       const std::array<double, kCorners>& travel) noexcept {
  const SteeringParams& sp = m.powertrain.steering;
  const double mk_l =
      t[kFl].mz_nm - sp.mechanical_trail_m * t[kFl].fy_n - sp.scrub_radius_m * t[kFl].fx_n;
  const double mk_r =
      t[kFr].mz_nm - sp.mechanical_trail_m * t[kFr].fy_n + sp.scrub_radius_m * t[kFr].fx_n;
  // Suspension roll, + right side down: the right wheel compressed more than the left.
  const double roll_f = (travel[kFr] - travel[kFl]) / m.front.track_m;
  const double roll_r = (travel[kRr] - travel[kRl]) / m.rear.track_m;
  const double front = m.steering_compliance_rad_per_nm * (mk_l + mk_r) +
                       m.front.lateral_force_steer_rad_per_n * (t[kFl].fy_n + t[kFr].fy_n) +
                       m.front.roll_steer_rad_per_rad * roll_f;
  const double rear = m.rear.lateral_force_steer_rad_per_n * (t[kRl].fy_n + t[kRr].fy_n) +
                      m.rear.roll_steer_rad_per_rad * roll_r;
  return {front, rear};
}

RoadPlane plane_at(const road::Road& road, double x, double y, road::RoadHint& hint) noexcept {
  const road::SurfacePoint sp = road.surface(x, y, hint);
  RoadPlane rp;
  rp.x0_m = x;
  rp.y0_m = y;
  rp.z0_m = sp.z_m;
  rp.n = sp.normal;
  const double nz = std::max(1e-3, sp.normal.z());
  rp.dzdx = -sp.normal.x() / nz;
  rp.dzdy = -sp.normal.y() / nz;
  rp.mu = sp.mu;
  return rp;
}

}  // namespace

Eigen::Matrix3d body_to_earth(const Lumped16Vector& x) noexcept {
  return zyx_rotation(std::sin(x(kLRoll)), std::cos(x(kLRoll)), std::sin(x(kLPitch)),
                      std::cos(x(kLPitch)), std::sin(x(kLYaw)), std::cos(x(kLYaw)));
}

void derive_lumped16(Lumped16Model& m) {
  Lumped16Model::Derived& d = m.d;
  const double L = m.cg_to_front_m + m.cg_to_rear_m;
  d.wheelbase_m = L;
  const double muf = m.front.unsprung_mass_kg, mur = m.rear.unsprung_mass_kg;
  const double ms = m.mass_kg - 2.0 * (muf + mur);
  d.sprung_mass_kg = ms;
  // Total CG a behind the front axle: ms·a_s + 2·mur·L = m·a.
  const double a_s = (m.mass_kg * m.cg_to_front_m - 2.0 * mur * L) / ms;
  // Static loads: the total weight split b/L : a/L.
  const double wf = m.mass_kg * kG * m.cg_to_rear_m / L / 2.0;
  const double wr = m.mass_kg * kG * m.cg_to_front_m / L / 2.0;
  std::array<double, kCorners> load{wf, wf, wr, wr};
  // Wheel-centre heights at static ride (tyre deflected by its load).
  double zu_sum = 0.0;
  for (int i = 0; i < kCorners; ++i) {
    d.static_load_n[i] = load[i];
    d.static_wheel_centre_height_m[i] =
        m.tire.dim.unloaded_radius_m - load[i] / m.tire.dim.vertical_stiffness_n_per_m;
    zu_sum += axle(m, i).unsprung_mass_kg * d.static_wheel_centre_height_m[i];
  }
  d.sprung_cg_height_m = (m.mass_kg * m.cg_height_m - zu_sum) / ms;
  for (int i = 0; i < kCorners; ++i) {
    const Lumped16Axle& a = axle(m, i);
    const double xb = i < 2 ? a_s : a_s - L;
    const double yb = (i % 2 == 0 ? 0.5 : -0.5) * a.track_m;
    d.attach_body[i] =
        Eigen::Vector3d(xb, yb, d.static_wheel_centre_height_m[i] - d.sprung_cg_height_m);
    d.force_point_body[i] = Eigen::Vector3d(xb, yb, a.roll_centre_height_m - d.sprung_cg_height_m);
    d.spring_preload_n[i] = load[i] - a.unsprung_mass_kg * kG;
    d.wheel[i].spin_inertia_kgm2 = a.wheel_spin_inertia_kgm2;
  }
}

Lumped16Cornering lumped16_cornering(const Lumped16Model& m) noexcept {
  Lumped16Cornering c;
  const Lumped16Model::Derived& d = m.d;
  const double L = d.wheelbase_m, ms = d.sprung_mass_kg;
  // Roll: the sprung mass's moment about the roll axis (through the two roll centres) carried by
  // springs and bars in series with the tyres' vertical stiffness, less the sprung weight's
  // destabilising moment.
  const double a_s = d.attach_body[kFl].x();  // sprung CG behind the front axle [m]
  const double h_axis = m.front.roll_centre_height_m +
                        (m.rear.roll_centre_height_m - m.front.roll_centre_height_m) * a_s / L;
  const double arm = d.sprung_cg_height_m - h_axis;
  const double cz = m.tire.dim.vertical_stiffness_n_per_m;
  auto susp_k = [](const Lumped16Axle& a) {  // springs + bar [N·m/rad of suspension roll]
    const double t2 = a.track_m * a.track_m;
    return a.wheel_rate_n_per_m * t2 / 2.0 + a.anti_roll_n_per_m * t2;
  };
  auto tyre_k = [cz](const Lumped16Axle& a) { return cz * a.track_m * a.track_m / 2.0; };
  const double sf = susp_k(m.front), tf = tyre_k(m.front);
  const double sr = susp_k(m.rear), tr = tyre_k(m.rear);
  const double k_net = sf * tf / (sf + tf) + sr * tr / (sr + tr) - ms * kG * arm;
  c.roll_gradient_rad_per_mps2 = k_net > 0.0 ? ms * arm / k_net : 0.0;
  // In series the same roll moment twists suspension and tyres: the suspension's share of the
  // body roll is tyre / (suspension + tyre).
  c.front_suspension_roll_per_body_roll = tf / (sf + tf);
  c.rear_suspension_roll_per_body_roll = tr / (sr + tr);

  // Steady state: axle lateral force = its share of the mass times a_y (front m·b/L).
  const double mass_f = m.mass_kg * m.cg_to_rear_m / L, mass_r = m.mass_kg * m.cg_to_front_m / L;
  const MfCoefficients cf = mf_coefficients(m.tire, d.static_load_n[kFl], 1.0);
  c.front_pneumatic_trail_m = cf.dt_m;  // the MF trail at zero slip
  const double t_m = m.powertrain.steering.mechanical_trail_m;

  c.front.tyre_npr = 2.0 * cornering_stiffness_n_per_rad(m.tire, d.static_load_n[kFl]);
  c.front.steering_rad_per_n = m.steering_compliance_rad_per_nm * (c.front_pneumatic_trail_m + t_m);
  c.front.lateral_force_rad_per_n = -m.front.lateral_force_steer_rad_per_n;
  c.front.roll_rad_per_n = -m.front.roll_steer_rad_per_rad * c.roll_gradient_rad_per_mps2 *
                           c.front_suspension_roll_per_body_roll / mass_f;
  c.rear.tyre_npr = 2.0 * cornering_stiffness_n_per_rad(m.tire, d.static_load_n[kRl]);
  c.rear.lateral_force_rad_per_n = -m.rear.lateral_force_steer_rad_per_n;
  c.rear.roll_rad_per_n = -m.rear.roll_steer_rad_per_rad * c.roll_gradient_rad_per_mps2 *
                          c.rear_suspension_roll_per_body_roll / mass_r;
  // The aligning moments act on the body's yaw balance: each axle's lateral force acts as if its
  // pneumatic trail behind the axle, which moves force from the rear to the front axle:
  //   Fy_f = m·a_y·(b + t_r)/(L − t_f + t_r),  Fy_r = m·a_y·(a − t_f)/(L − t_f + t_r).
  // The single-track model has no trail; per N of its axle force (m·a_y·b/L front) the slip angle
  // is therefore k_f = (b + t_r)·L/(b·(L − t_f + t_r)) times the series value (k_r likewise).
  const MfCoefficients cr = mf_coefficients(m.tire, d.static_load_n[kRl], 1.0);
  c.rear_pneumatic_trail_m = cr.dt_m;
  const double trail_f = c.front_pneumatic_trail_m, trail_r = c.rear_pneumatic_trail_m;
  const double k_f = (m.cg_to_rear_m + trail_r) * L / (m.cg_to_rear_m * (L - trail_f + trail_r));
  const double k_r = (m.cg_to_front_m - trail_f) * L / (m.cg_to_front_m * (L - trail_f + trail_r));
  auto finish = [](Lumped16AxleCornering& a, double k) {
    const double series =
        1.0 / a.tyre_npr + a.steering_rad_per_n + a.lateral_force_rad_per_n + a.roll_rad_per_n;
    a.aligning_moment_rad_per_n = (k - 1.0) * series;
    a.effective_npr = series * k > 0.0 ? 1.0 / (series * k) : 0.0;
  };
  finish(c.front, k_f);
  finish(c.rear, k_r);
  return c;
}

SingleTrackParams equivalent_single_track(const Lumped16Model& m) noexcept {
  const Lumped16Cornering c = lumped16_cornering(m);
  SingleTrackParams p;
  p.mass_kg = m.mass_kg;
  p.yaw_inertia_kgm2 = m.yaw_inertia_kgm2;
  p.cg_to_front_m = m.cg_to_front_m;
  p.cg_to_rear_m = m.cg_to_rear_m;
  p.front_cornering_stiffness_npr = c.front.effective_npr;
  p.rear_cornering_stiffness_npr = c.rear.effective_npr;
  p.steering_ratio = steering_ratio_at_centre(m.powertrain.steering);
  p.drag_area_m2 = m.drag_area_m2;
  p.air_density_kgpm3 = m.air_density_kg_per_m3;
  p.cg_height_m = m.cg_height_m;
  p.integrator = m.integrator;
  return p;
}

Lumped16State initial_lumped16_state(const Lumped16Model& m, const road::Road& road, double x_m,
                                     double y_m, double yaw_rad, double speed_mps,
                                     Selector selector) {
  Lumped16State s;
  road::RoadHint hint;
  const RoadPlane rp = plane_at(road, x_m, y_m, hint);
  // Attitude from the road plane at the CG: the slopes along and across the heading.
  const double c = std::cos(yaw_rad), sn = std::sin(yaw_rad);
  const double slope_x = rp.dzdx * c + rp.dzdy * sn;   // rise per metre forward
  const double slope_y = -rp.dzdx * sn + rp.dzdy * c;  // rise per metre to the left
  s.x(kLYaw) = yaw_rad;
  s.x(kLPitch) = -std::atan(slope_x);  // nose up (negative pitch) uphill
  s.x(kLRoll) = std::atan(slope_y);    // left side up: positive roll (right side down)
  s.x(kLX) = x_m;
  s.x(kLY) = y_m;
  s.x(kLZ) =
      rp.z0_m + m.d.sprung_cg_height_m / std::sqrt(1.0 + slope_x * slope_x + slope_y * slope_y);
  s.x(kLVx) = speed_mps;
  const Eigen::Matrix3d R = body_to_earth(s.x);
  for (int i = 0; i < kCorners; ++i) {
    const Eigen::Vector3d a = s.x.segment<3>(kLX) + R * m.d.attach_body[i];
    s.x(kLWheelZ + i) = a.z();
    s.wheel[i].omega_radps = speed_mps / effective_rolling_radius_m(m.tire, m.d.static_load_n[i]);
    s.wheel_load_n[i] = m.d.static_load_n[i];
  }
  s.driveline = initial_driveline_state(m.powertrain.driveline);
  s.driveline.range = selector;
  s.driveline.engagement = (selector == Selector::D || selector == Selector::R) ? 1.0 : 0.0;
  s.driveline.park_engaged = selector == Selector::P;
  if (selector == Selector::D) {
    s.driveline.gear = gear_for_speed(m.powertrain.driveline.transmission, speed_mps, 0.0);
    s.driveline.from_gear = s.driveline.gear;
  }
  s.engine_speed_radps = s.driveline.engine.speed_radps;
  return s;
}

StepStatus step(const Lumped16Model& m, Lumped16State& s, const Lumped16Inputs& in,
                const road::Road& road, double dt_s) noexcept {
  // Refuse (and count) a bad step or non-finite driver inputs: nothing of them enters the state.
  if (!(dt_s > 0.0 && dt_s <= 0.1) || !std::isfinite(in.steering_wheel_angle_rad) ||
      !std::isfinite(in.throttle) || !std::isfinite(in.brake)) {
    ++s.non_finite_steps;
    return StepStatus::kNonFinite;
  }
  Lumped16State n = s;  // work on a copy: the state is left unchanged on failure

  // 1. Rack: first-order follow of the command (exact for a held command).
  const SteeringParams& sp = m.powertrain.steering;
  const double rack_cmd = sp.rack_per_rad_m * in.steering_wheel_angle_rad;
  const double follow = 1.0 - std::exp(-dt_s / std::max(1e-6, m.rack_time_constant_s));
  n.rack_travel_m += follow * (rack_cmd - n.rack_travel_m);
  n.rack_travel_m = std::clamp(n.rack_travel_m, -sp.rack_travel_max_m, sp.rack_travel_max_m);
  const SteeringKinematics kin = steering_kinematics(sp, n.rack_travel_m / sp.rack_per_rad_m);
  const Eigen::Matrix3d R = body_to_earth(n.x);
  // Compliance and roll steer from the last tick's tyre outputs and this tick's suspension roll.
  std::array<double, kCorners> travel{};  // suspension compression [m]
  for (int i = 0; i < kCorners; ++i) {
    travel[i] = n.x(kLWheelZ + i) - (n.x(kLZ) + R.row(2).dot(m.d.attach_body[i]));
  }
  const std::array<double, 2> delta_c = compliance_steer(m, s.tyre, travel);
  n.compliance_steer_rad = {delta_c[0], delta_c[0], delta_c[1], delta_c[1]};
  Held h;
  h.steer_rad = {kin.left_angle_rad + delta_c[0], kin.right_angle_rad + delta_c[0], delta_c[1],
                 delta_c[1]};
  for (int i = 0; i < kCorners; ++i) {  // held over the step: once, not in every RK4 stage
    h.steer_cos[i] = std::cos(h.steer_rad[i]);
    h.steer_sin[i] = std::sin(h.steer_rad[i]);
  }

  // 2. Road planes and the corner kinematics at the tick start.
  const Eigen::Vector3d v_b = n.x.segment<3>(kLVx);
  const Eigen::Vector3d w_b = n.x.segment<3>(kLP);
  const Eigen::Vector3d v_e = R * v_b;
  const Eigen::Vector3d w_e = R * w_b;
  std::array<double, kCorners> fz{};
  for (int i = 0; i < kCorners; ++i) {
    const Eigen::Vector3d a = n.x.segment<3>(kLX) + R * m.d.attach_body[i];
    h.road[i] = plane_at(road, a.x(), a.y(), n.hint[i]);
    fz[i] = corner(m, n.x, R, v_e, w_e, h.road[i], i).normal_load_n;
  }

  // 3. Brakes and driveline.
  const BrakeOutputs br = brake_capacity(m.powertrain.brakes, std::clamp(in.brake, 0.0, 1.0));
  DrivelineInputs di;
  di.pedal = std::clamp(in.throttle, 0.0, 1.0);
  di.selector = in.selector;
  di.left_wheel_speed_radps = n.wheel[kFl].omega_radps;
  di.right_wheel_speed_radps = n.wheel[kFr].omega_radps;
  DrivelineOutputs dout;
  step_driveline(m.powertrain.driveline, n.driveline, di, dt_s, dout);

  // 4. Wheels: contact-point velocity in the wheel frame, spin and tyre forces.
  for (int i = 0; i < kCorners; ++i) {
    Eigen::Vector3d pc = m.d.attach_body[i];
    pc.z() = -m.d.sprung_cg_height_m;  // contact point, body frame
    const Eigen::Vector3d vc = v_b + w_b.cross(pc);
    const double c = h.steer_cos[i], sn = h.steer_sin[i];
    WheelInput wi;
    wi.fz_n = fz[i];
    wi.vx_mps = c * vc.x() + sn * vc.y();
    wi.vy_mps = -sn * vc.x() + c * vc.y();
    wi.brake_torque_capacity_nm = br.capacity_nm[i];
    wi.mu = h.road[i].mu;
    if (i < 2) {
      wi.drive_torque_nm = i == kFl ? dout.left_wheel_torque_nm : dout.right_wheel_torque_nm;
      if (dout.park_lock) wi.brake_torque_capacity_nm += m.park_lock_torque_nm;
    }
    WheelOutput& wo = n.tyre[i];
    if (step_wheel(m.d.wheel[i], m.tire, n.wheel[i], wi, dt_s, wo) != WheelStatus::kOk) {
      ++s.non_finite_steps;
      return StepStatus::kNonFinite;
    }
    h.fx_n[i] = wo.fx_n;
    h.fy_n[i] = wo.fy_n;
    h.mz_nm[i] = wo.mz_nm;
  }

  // 5. Sprung and unsprung masses with the file's integrator, the tyre forces held.
  const Lumped16Vector x0 = n.x;
  const Lumped16Vector slope = integrate_slope<kLumped16OdeSize>(
      m.integrator, n.integrator, n.x, dt_s,
      [&](const Lumped16Vector& x) { return derivative(m, x, h).dx; });
  if (!n.x.allFinite() || std::abs(n.x(kLVx)) > m.max_speed_mps) {
    ++s.non_finite_steps;
    return StepStatus::kNonFinite;
  }
  // Keep the yaw angle in (-pi, pi] (the ODE does not see the wrap).
  if (n.x(kLYaw) > M_PI || n.x(kLYaw) <= -M_PI) {
    n.x(kLYaw) = std::remainder(n.x(kLYaw), 2.0 * M_PI);
    n.integrator.rebase(n.x);
  }

  // Outputs: accelerations from the step's slope (CG acceleration = dv/dt + w × v).
  const Eigen::Vector3d w_mid = 0.5 * (x0.segment<3>(kLP) + n.x.segment<3>(kLP));
  const Eigen::Vector3d v_mid = 0.5 * (x0.segment<3>(kLVx) + n.x.segment<3>(kLVx));
  n.accel_body_mps2 = slope.segment<3>(kLVx) + w_mid.cross(v_mid);
  n.angular_accel_body_radps2 = slope.segment<3>(kLP);
  const Derivative dn = derivative(m, n.x, h);
  n.wheel_load_n = dn.fz;
  n.road_wheel_angle_rad = h.steer_rad;
  n.engine_speed_radps = dout.engine_speed_radps;
  n.gear = dout.gear;
  n.time_s += dt_s;
  s = n;
  return StepStatus::kOk;
}

Eigen::Vector3d specific_force_at(const Lumped16State& s,
                                  const Eigen::Vector3d& point_body) noexcept {
  const Eigen::Vector3d w = s.x.segment<3>(kLP);
  const Eigen::Vector3d a = s.accel_body_mps2 + s.angular_accel_body_radps2.cross(point_body) +
                            w.cross(w.cross(point_body));
  const Eigen::Matrix3d R = body_to_earth(s.x);
  return a + R.transpose() * Eigen::Vector3d(0.0, 0.0, kG);
}

}  // namespace drivesim::vehicle
