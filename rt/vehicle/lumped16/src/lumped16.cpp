// Lumped 16-DOF vehicle model: the pure step (rt-safe) and its configure-time helpers.
// Equations and assumptions: docs/vehicle/lumped16.md.

#include "drivesim/vehicle/lumped16.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "drivesim/rt/cpu_features.hpp"
#include "drivesim/vehicle/body_attitude.hpp"
#include "drivesim/vehicle/brakes.hpp"
#include "drivesim/vehicle/sincos_step.hpp"
#include "drivesim/vehicle/steering.hpp"

namespace drivesim::vehicle {

namespace {

constexpr double kG = 9.80665;  // [m/s²]

const Lumped16Axle& axle(const Lumped16Model& m, int i) noexcept {
  return i < 2 ? m.front : m.rear;
}

// Every element finite: x·0 is 0 for a finite element and NaN for an infinite or NaN one, so
// the sum is 0 exactly when all are finite (a branch-free packed sum, as multibody14's; Eigen's
// allFinite reduces with a test per element, callgrind: 179 instructions a tick against ~40).
bool all_finite(const Lumped16Vector& v) noexcept { return (v * 0.0).sum() == 0.0; }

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

// What the ODE holds over a step: road planes, steer angles, wheel-frame tyre forces. No
// initialisers (here and in Corners): the step writes every field before it reads it, and
// zeroing them would cost more than the corner loops that fill them (callgrind).
using C4 = std::array<double, kCorners>;  // one value per corner (FL, FR, RL, RR)

struct Held {
  // The road planes and the design attachments side by side (arrays indexed by corner), for the
  // corner loops that step two corners per SSE2 instruction.
  C4 plane_x0, plane_y0, plane_z0, plane_dzdx, plane_dzdy;
  C4 nx, ny, nz;     // road normals, earth
  C4 road_mu;        // friction coefficients under the wheels [-]
  C4 abx, aby, abz;  // attachments (wheel centre at static) from the CG, body [m]
  // The axles' parameters per corner (once per step, so that the stages' corner loops step
  // four corners per instruction instead of picking the front or rear axle per corner).
  C4 fpx, fpy, fpz;  // force points (roll centres) from the CG, body [m]
  C4 unsprung_kg, preload_n, rate_npm, damping_nspm;
  C4 bump_m, bump_npm, rebound_m, rebound_npm;  // clearances [m] and stop stiffnesses [N/m]
  std::array<double, kCorners> steer_rad;
  std::array<double, kCorners> steer_cos, steer_sin;  // of steer_rad, once per step
  std::array<double, kCorners> fx_n;
  std::array<double, kCorners> fy_n;
  std::array<double, kCorners> mz_nm;
};

// The four corners at a state point, side by side (arrays indexed by corner).
struct Corners {
  C4 arx, ary, arz;    // attachment (wheel centre at static) from the CG, earth [m]
  C4 travel_m;         // suspension compression (wheel up relative to the body) [m]
  C4 travel_rate_mps;  // its rate [m/s]
  C4 normal_load_n;    // >= 0 [N]
};

// The corners at a state point (tyre deflection along the road normal under the wheel centre).
// Written as loops over the corners' arrays so GCC steps two corners per SSE2 instruction.
void corners(const Lumped16Model& m, const Lumped16Vector& x, const Eigen::Matrix3d& R,
             const Held& h, Corners& k) noexcept {
  const Eigen::Vector3d v_e = R * x.segment<3>(kLVx);
  const Eigen::Vector3d w_e = R * x.segment<3>(kLP);
  const double r00 = R(0, 0), r01 = R(0, 1), r02 = R(0, 2);
  const double r10 = R(1, 0), r11 = R(1, 1), r12 = R(1, 2);
  const double r20 = R(2, 0), r21 = R(2, 1), r22 = R(2, 2);
  const double vex = v_e.x(), vey = v_e.y(), vez = v_e.z();
  const double wex = w_e.x(), wey = w_e.y(), wez = w_e.z();
  const double cx = x(kLX), cy = x(kLY), cz = x(kLZ);
  const double r0 = m.tire.dim.unloaded_radius_m, cz_npm = m.tire.dim.vertical_stiffness_n_per_m,
               cd = m.tyre_vertical_damping_n_s_per_m;
  C4 zw, vzw;
  for (std::size_t j = 0; j < kCorners; ++j) {
    zw[j] = x(kLWheelZ + static_cast<int>(j));
    vzw[j] = x(kLWheelVz + static_cast<int>(j));
  }
  for (std::size_t j = 0; j < kCorners; ++j) {
    const double rx = r00 * h.abx[j] + r01 * h.aby[j] + r02 * h.abz[j];
    const double ry = r10 * h.abx[j] + r11 * h.aby[j] + r12 * h.abz[j];
    const double rz = r20 * h.abx[j] + r21 * h.aby[j] + r22 * h.abz[j];
    k.arx[j] = rx;
    k.ary[j] = ry;
    k.arz[j] = rz;
    // The attachment's earth position and velocity (v_e + w_e × r), component by component.
    const double ax = cx + rx, ay = cy + ry, az = cz + rz;
    const double avx = vex + (wey * rz - wez * ry);
    const double avy = vey + (wez * rx - wex * rz);
    const double avz = vez + (wex * ry - wey * rx);
    k.travel_m[j] = zw[j] - az;
    k.travel_rate_mps[j] = vzw[j] - avz;
    // Tyre deflection along the road normal under the wheel centre.
    const double zr = h.plane_z0[j] + h.plane_dzdx[j] * (ax - h.plane_x0[j]) +
                      h.plane_dzdy[j] * (ay - h.plane_y0[j]);
    const double zr_rate = h.plane_dzdx[j] * avx + h.plane_dzdy[j] * avy;
    const double defl = r0 - (zw[j] - zr) * h.nz[j];
    const double defl_rate = -(vzw[j] - zr_rate) * h.nz[j];
    const double fz = defl > 0.0 ? cz_npm * defl + cd * defl_rate : 0.0;
    k.normal_load_n[j] = fz > 0.0 ? fz : 0.0;  // std::max(0.0, fz): 0 for a NaN as well
  }
}

// Suspension force per corner, earth vertical: pushes the body up and the wheel down (> 0 in
// compression; spring preload, damper, bump/rebound stops and the anti-roll bar) [N].
std::array<double, kCorners> suspension_forces(const Lumped16Model& m, const Held& h,
                                               const Corners& k) noexcept {
  std::array<double, kCorners> f;
  for (std::size_t j = 0; j < kCorners; ++j) {
    const double travel = k.travel_m[j];
    double fi = h.preload_n[j] + h.rate_npm[j] * travel + h.damping_nspm[j] * k.travel_rate_mps[j];
    // The stops as selects (the sum or the value as it was), not branches: four corners at once.
    const double bump = fi + h.bump_npm[j] * (travel - h.bump_m[j]);
    fi = travel > h.bump_m[j] ? bump : fi;
    const double rebound = fi + h.rebound_npm[j] * (travel + h.rebound_m[j]);
    fi = travel < -h.rebound_m[j] ? rebound : fi;
    f[j] = fi;
  }
  // Anti-roll bars: force on the left corner k·(s_L − s_R), the opposite on the right.
  for (int ax = 0; ax < 2; ++ax) {
    const int l = 2 * ax, r = 2 * ax + 1;
    const double farb = axle(m, l).anti_roll_n_per_m * (k.travel_m[static_cast<std::size_t>(l)] -
                                                        k.travel_m[static_cast<std::size_t>(r)]);
    f[l] += farb;
    f[r] -= farb;
  }
  return f;
}

// The body attitude (body_attitude.hpp) of a state vector.
using Attitude = BodyAttitude;
Attitude attitude(const Lumped16Vector& x) noexcept {
  return body_attitude(x(kLRoll), x(kLPitch), x(kLYaw));
}
Attitude attitude_near(const Attitude& ref, const Lumped16Vector& x) noexcept {
  return body_attitude_near(ref, x(kLRoll), x(kLPitch), x(kLYaw));
}

// The step-start attitude: the last step's end values while x holds their angles and the chain
// of sincos_step links is short, else libm's (`carried`: links behind the result, 0 for libm).
Attitude start_attitude(const Lumped16State& s, std::uint32_t& carried) noexcept {
  const std::array<double, 3>& a = s.attitude_angle_rad;
  if (s.attitude_carried < kLumped16SincosCarryMax && a[0] == s.x(kLRoll) && a[1] == s.x(kLPitch) &&
      a[2] == s.x(kLYaw)) {
    carried = s.attitude_carried;
    return body_attitude_from(a[0], a[1], a[2], {s.attitude_sin[0], s.attitude_cos[0]},
                              {s.attitude_sin[1], s.attitude_cos[1]},
                              {s.attitude_sin[2], s.attitude_cos[2]});
  }
  carried = 0;
  return attitude(s.x);
}

// The ODE's derivative at x, whose attitude and corners the caller has evaluated (the first
// stage reuses the step's own corner evaluation at x_n).
void derivative(const Lumped16Model& m, const Lumped16Vector& x, const Held& h, const Attitude& at,
                const Corners& k, Lumped16Vector& dx) noexcept {
  const Eigen::Matrix3d& R = at.R;
  const Eigen::Vector3d v_b = x.segment<3>(kLVx);
  const Eigen::Vector3d w_b = x.segment<3>(kLP);
  const std::array<double, kCorners> fs = suspension_forces(m, h, k);

  const double ms = m.d.sprung_mass_kg;
  const double r00 = R(0, 0), r01 = R(0, 1), r10 = R(1, 0), r11 = R(1, 1), r20 = R(2, 0),
               r21 = R(2, 1);
  const C4 &nx = h.nx, &ny = h.ny, &nz = h.nz, &fz = k.normal_load_n;
  const C4& mu = h.unsprung_kg;
  // The tyre forces in earth axes, per corner (two corners per SSE2 instruction).
  C4 fhx, fhy, fhz, smz, wheel_acc;
  for (std::size_t j = 0; j < kCorners; ++j) {
    // Unit wheel heading in the road plane (tx) and the in-plane lateral direction (n × tx).
    const double c = h.steer_cos[j], sn = h.steer_sin[j];
    const double hx = r00 * c + r01 * sn, hy = r10 * c + r11 * sn, hz = r20 * c + r21 * sn;
    const double hn = hx * nx[j] + hy * ny[j] + hz * nz[j];
    const double px = hx - hn * nx[j], py = hy - hn * ny[j], pz = hz - hn * nz[j];
    const double len = std::sqrt(px * px + py * py + pz * pz);
    const bool ok = len > 1e-9;
    const double tx = ok ? px / len : 1.0, ty = ok ? py / len : 0.0, tz = ok ? pz / len : 0.0;
    const double lx = ny[j] * tz - nz[j] * ty, ly = nz[j] * tx - nx[j] * tz,
                 lz = nx[j] * ty - ny[j] * tx;
    // Only a loaded tyre transmits horizontal force.
    const double scale = fz[j] > 0.0 ? 1.0 : 0.0;
    const double fx = h.fx_n[j], fy = h.fy_n[j];
    fhx[j] = fz[j] * nx[j] + scale * (fx * tx + fy * lx);
    fhy[j] = fz[j] * ny[j] + scale * (fx * ty + fy * ly);
    fhz[j] = fz[j] * nz[j] + scale * (fx * tz + fy * lz);
    smz[j] = scale * h.mz_nm[j];
  }
  for (std::size_t j = 0; j < kCorners; ++j) {
    // Unsprung mass: vertical component of the tyre force, suspension, gravity.
    wheel_acc[j] = (fhz[j] - fs[j]) / mu[j] - kG;
  }
  for (int i = 0; i < kCorners; ++i) {
    dx(kLWheelZ + i) = x(kLWheelVz + i);
    dx(kLWheelVz + i) = wheel_acc[static_cast<std::size_t>(i)];
  }
  // The moments' products four corners at a time; the sums below in corner order, as before.
  C4 sus_mx, sus_my, smz_x, smz_y, smz_z;
  for (std::size_t j = 0; j < kCorners; ++j) {
    sus_mx[j] = k.ary[j] * fs[j];
    sus_my[j] = k.arx[j] * fs[j];
    smz_x[j] = smz[j] * nx[j];
    smz_y[j] = smz[j] * ny[j];
    smz_z[j] = smz[j] * nz[j];
  }
  double f_hx = 0.0, f_hy = 0.0;        // horizontal forces on the car, earth [N]
  double f_z_body = -ms * kG;           // vertical force on the sprung mass [N]
  double mx = 0.0, my = 0.0, mz = 0.0;  // moment about the sprung CG, earth [N·m]
  for (std::size_t j = 0; j < kCorners; ++j) {
    // Body: the horizontal part enters at the roll-centre point, the suspension at the corner
    // (r × (0, 0, fs) with r the attachment from the CG).
    f_hx += fhx[j];
    f_hy += fhy[j];
    f_z_body += fs[j];
    mx += sus_mx[j];
    my -= sus_my[j];
    mx += smz_x[j];
    my += smz_y[j];
    mz += smz_z[j];
  }
  // Aerodynamic drag at the CG along the body x (R·(−drag, 0, 0)).
  const double drag = 0.5 * m.air_density_kg_per_m3 * m.drag_area_m2 * v_b.x() * std::abs(v_b.x());
  f_hx -= drag * R(0, 0);
  f_hy -= drag * R(1, 0);
  f_z_body -= drag * R(2, 0);

  // Translation: the unsprung masses move horizontally with the body (whole mass), vertically
  // the sprung mass alone.
  const Eigen::Vector3d a_e(f_hx / m.mass_kg, f_hy / m.mass_kg, f_z_body / ms);
  // Each corner's links pass to the body what its unsprung mass does not need for its own
  // horizontal acceleration, at the roll-centre point: the body's roll and pitch moments then
  // come from the sprung mass's inertia (the unsprung masses' own share is dropped, not
  // transferred through the suspension).
  // (R·force point) × f_link with f_link = (lx, ly, 0), per corner side by side, summed in corner
  // order: Eigen's product and cross product term by term, the zero terms kept, so the same bits
  // (Eigen's 3x3 product sums rows 0 and 1 left to right as one packet, row 2 as a reduction).
  const double r02 = R(0, 2), r12 = R(1, 2), r22 = R(2, 2);
  C4 tqx, tqy, tqz;
  for (std::size_t j = 0; j < kCorners; ++j) {
    const double lx = fhx[j] - mu[j] * a_e.x(), ly = fhy[j] - mu[j] * a_e.y();
    const double px = r00 * h.fpx[j] + r01 * h.fpy[j] + r02 * h.fpz[j];
    const double py = r10 * h.fpx[j] + r11 * h.fpy[j] + r12 * h.fpz[j];
    const double pz = r20 * h.fpx[j] + (r21 * h.fpy[j] + r22 * h.fpz[j]);
    tqx[j] = py * 0.0 - pz * ly;
    tqy[j] = pz * lx - px * 0.0;
    tqz[j] = px * ly - py * lx;
  }
  Eigen::Vector3d mom(mx, my, mz);
  for (std::size_t j = 0; j < kCorners; ++j) {
    mom.x() += tqx[j];
    mom.y() += tqy[j];
    mom.z() += tqz[j];
  }
  dx.segment<3>(kLX) = R * v_b;
  dx.segment<3>(kLVx) = R.transpose() * a_e - w_b.cross(v_b);

  // Rotation (body frame, principal axes).
  const Eigen::Vector3d I(m.roll_inertia_kgm2, m.pitch_inertia_kgm2, m.yaw_inertia_kgm2);
  const Eigen::Vector3d mb = R.transpose() * mom;
  const Eigen::Vector3d Iw = I.cwiseProduct(w_b);
  dx.segment<3>(kLP) = (mb - w_b.cross(Iw)).cwiseQuotient(I);

  // Euler-angle rates (Z-Y-X).
  const double sp = at.sf, cp = at.cf, ct = at.ct, tt = at.st / at.ct;
  const double p = w_b.x(), q = w_b.y(), r = w_b.z();
  dx(kLRoll) = p + (q * sp + r * cp) * tt;
  dx(kLPitch) = q * cp - r * sp;
  dx(kLYaw) = (q * sp + r * cp) / ct;
}

// The derivative at a state the integrator chose (RK stages): attitude and corners first.
Lumped16Vector derivative_at(const Lumped16Model& m, const Lumped16Vector& x, const Held& h,
                             const Attitude& ref) noexcept {
  const Attitude at = attitude_near(ref, x);
  Corners k;
  corners(m, x, at.R, h, k);
  Lumped16Vector dx;
  derivative(m, x, h, at, k, dx);
  return dx;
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

Eigen::Matrix3d body_to_earth(const Lumped16Vector& x) noexcept { return attitude(x).R; }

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

namespace {

// The step, compiled twice below (AVX2 and baseline x86-64).
[[gnu::always_inline]] inline StepStatus step_body(const Lumped16Model& m, Lumped16State& s,
                                                   const Lumped16Inputs& in, const road::Road& road,
                                                   double dt_s) noexcept {
  // Refuse (and count) a bad step or non-finite driver inputs: nothing of them enters the state.
  if (!(dt_s > 0.0 && dt_s <= 0.1) || !std::isfinite(in.steering_wheel_angle_rad) ||
      !std::isfinite(in.throttle) || !std::isfinite(in.brake)) {
    ++s.non_finite_steps;
    return StepStatus::kNonFinite;
  }
  // A refused step leaves the state unchanged: work in place on s (as n) and restore this copy
  // on failure (one copy per step, not a working copy and a copy back).
  const Lumped16State backup = s;
  Lumped16State& n = s;

  // 1. Rack: first-order follow of the command (exact for a held command).
  const SteeringParams& sp = m.powertrain.steering;
  const double rack_cmd = sp.rack_per_rad_m * in.steering_wheel_angle_rad;
  if (dt_s != n.rack_follow_dt_s || m.rack_time_constant_s != n.rack_follow_tau_s) {
    n.rack_follow_dt_s = dt_s;
    n.rack_follow_tau_s = m.rack_time_constant_s;
    n.rack_follow = 1.0 - std::exp(-dt_s / std::max(1e-6, m.rack_time_constant_s));
  }
  n.rack_travel_m += n.rack_follow * (rack_cmd - n.rack_travel_m);
  n.rack_travel_m = std::clamp(n.rack_travel_m, -sp.rack_travel_max_m, sp.rack_travel_max_m);
  const SteeringKinematics kin = steering_kinematics(sp, n.rack_travel_m / sp.rack_per_rad_m);
  std::uint32_t carried0 = 0;
  const Attitude at0 = start_attitude(n, carried0);
  const Eigen::Matrix3d& R = at0.R;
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
  // Held over the step: once, not in every RK4 stage; off the last step's (a short chain of
  // sincos_step links, as multibody14's) or libm's. The rear wheels share one angle.
  const bool steer_carry = n.steer_carried < kLumped16SincosCarryMax;
  n.steer_carried = steer_carry ? n.steer_carried + 1 : 1;
  for (int i = 0; i < 3; ++i) {
    const SinCos sc = steer_carry ? sincos_step(n.road_wheel_angle_rad[i],
                                                {n.steer_sin[i], n.steer_cos[i]}, h.steer_rad[i])
                                  : sincos_of(h.steer_rad[i]);
    h.steer_sin[i] = sc.s;
    h.steer_cos[i] = sc.c;
  }
  h.steer_sin[kRr] = h.steer_sin[kRl];
  h.steer_cos[kRr] = h.steer_cos[kRl];
  n.steer_sin = h.steer_sin;
  n.steer_cos = h.steer_cos;

  // 2. Road planes and the corner kinematics at the tick start (also the first stage's).
  const Eigen::Vector3d v_b = n.x.segment<3>(kLVx);
  const Eigen::Vector3d w_b = n.x.segment<3>(kLP);
  for (int i = 0; i < kCorners; ++i) {
    const auto j = static_cast<std::size_t>(i);
    const Eigen::Vector3d a = n.x.segment<3>(kLX) + R * m.d.attach_body[i];
    const RoadPlane rp = plane_at(road, a.x(), a.y(), n.hint[i]);
    h.plane_x0[j] = rp.x0_m;
    h.plane_y0[j] = rp.y0_m;
    h.plane_z0[j] = rp.z0_m;
    h.plane_dzdx[j] = rp.dzdx;
    h.plane_dzdy[j] = rp.dzdy;
    h.nx[j] = rp.n.x();
    h.ny[j] = rp.n.y();
    h.nz[j] = rp.n.z();
    h.road_mu[j] = rp.mu;
    h.abx[j] = m.d.attach_body[j].x();
    h.aby[j] = m.d.attach_body[j].y();
    h.abz[j] = m.d.attach_body[j].z();
    h.fpx[j] = m.d.force_point_body[j].x();
    h.fpy[j] = m.d.force_point_body[j].y();
    h.fpz[j] = m.d.force_point_body[j].z();
    const Lumped16Axle& ax = axle(m, i);
    h.unsprung_kg[j] = ax.unsprung_mass_kg;
    h.preload_n[j] = m.d.spring_preload_n[j];
    h.rate_npm[j] = ax.wheel_rate_n_per_m;
    h.damping_nspm[j] = ax.damping_n_s_per_m;
    h.bump_m[j] = ax.bump_clearance_m;
    h.bump_npm[j] = ax.bump_stiffness_n_per_m;
    h.rebound_m[j] = ax.rebound_clearance_m;
    h.rebound_npm[j] = ax.rebound_stiffness_n_per_m;
  }
  Corners ck;
  corners(m, n.x, R, h, ck);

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
    wi.fz_n = ck.normal_load_n[static_cast<std::size_t>(i)];
    wi.vx_mps = c * vc.x() + sn * vc.y();
    wi.vy_mps = -sn * vc.x() + c * vc.y();
    wi.brake_torque_capacity_nm = br.capacity_nm[i];
    wi.mu = h.road_mu[i];
    if (i < 2) {
      wi.drive_torque_nm = i == kFl ? dout.left_wheel_torque_nm : dout.right_wheel_torque_nm;
      if (dout.park_lock) wi.brake_torque_capacity_nm += m.park_lock_torque_nm;
    }
    WheelOutput& wo = n.tyre[i];
    if (step_wheel(m.d.wheel[i], m.tire, n.wheel[i], wi, dt_s, wo) != WheelStatus::kOk) {
      s = backup;
      ++s.non_finite_steps;
      return StepStatus::kNonFinite;
    }
    h.fx_n[i] = wo.fx_n;
    h.fy_n[i] = wo.fy_n;
    h.mz_nm[i] = wo.mz_nm;
  }

  // 5. Sprung and unsprung masses with the file's integrator, the tyre forces held. The first
  // stage, f(x_n), reuses the corners of step 2 (the same state, road planes and attitude).
  Lumped16Vector f0;
  derivative(m, n.x, h, at0, ck, f0);
  const Eigen::Vector3d w0 = n.x.segment<3>(kLP), v0 = n.x.segment<3>(kLVx);
  const Lumped16Vector slope = integrate_slope<kLumped16OdeSize>(
      m.integrator, n.integrator, n.x, dt_s, f0,
      [&](const Lumped16Vector& x) { return derivative_at(m, x, h, at0); });
  if (!all_finite(n.x) || std::abs(n.x(kLVx)) > m.max_speed_mps) {
    s = backup;
    ++s.non_finite_steps;
    return StepStatus::kNonFinite;
  }
  // Keep the yaw angle in (-pi, pi] (the ODE does not see the wrap).
  if (n.x(kLYaw) > M_PI || n.x(kLYaw) <= -M_PI) {
    n.x(kLYaw) = std::remainder(n.x(kLYaw), 2.0 * M_PI);
    n.integrator.rebase(n.x);
  }

  // Outputs: accelerations from the step's slope (CG acceleration = dv/dt + w × v).
  const Eigen::Vector3d w_mid = 0.5 * (w0 + n.x.segment<3>(kLP));
  const Eigen::Vector3d v_mid = 0.5 * (v0 + n.x.segment<3>(kLVx));
  n.accel_body_mps2 = slope.segment<3>(kLVx) + w_mid.cross(v_mid);
  n.angular_accel_body_radps2 = slope.segment<3>(kLP);
  // Loads at the end of the step: the corners only, not a whole derivative. Its attitude is the
  // next step's start (start_attitude) and specific_force_at()'s.
  {
    const Attitude at1 = attitude_near(at0, n.x);
    Corners ke;
    corners(m, n.x, at1.R, h, ke);
    n.wheel_load_n = ke.normal_load_n;
    n.attitude_angle_rad = {at1.roll, at1.pitch, at1.yaw};
    n.attitude_sin = {at1.sf, at1.st, at1.yaw_sc.s};
    n.attitude_cos = {at1.cf, at1.ct, at1.yaw_sc.c};
    n.attitude_carried = carried0 + 1;
  }
  n.road_wheel_angle_rad = h.steer_rad;
  n.engine_speed_radps = dout.engine_speed_radps;
  n.gear = dout.gear;
  n.time_s += dt_s;
  return StepStatus::kOk;
}

// The step with everything it calls in this file inlined (flatten), for AVX2 (the corner loops
// four corners per instruction, where the CPU has it: rt::kUseAvx2) and for the baseline x86-64.
// No FMA either way, so both give the same bits (tested with DRIVESIM_NO_AVX2=1 as well).
__attribute__((target("avx2"), flatten)) StepStatus step_avx2(const Lumped16Model& m,
                                                              Lumped16State& s,
                                                              const Lumped16Inputs& in,
                                                              const road::Road& road,
                                                              double dt_s) noexcept {
  return step_body(m, s, in, road, dt_s);
}
__attribute__((flatten)) StepStatus step_sse2(const Lumped16Model& m, Lumped16State& s,
                                              const Lumped16Inputs& in, const road::Road& road,
                                              double dt_s) noexcept {
  return step_body(m, s, in, road, dt_s);
}

}  // namespace

StepStatus step(const Lumped16Model& m, Lumped16State& s, const Lumped16Inputs& in,
                const road::Road& road, double dt_s) noexcept {
  return rt::kUseAvx2 ? step_avx2(m, s, in, road, dt_s) : step_sse2(m, s, in, road, dt_s);
}

namespace detail {
StepStatus step_variant(const Lumped16Model& m, Lumped16State& s, const Lumped16Inputs& in,
                        const road::Road& road, double dt_s, bool avx2) noexcept {
  return avx2 && rt::cpu_has_avx2() ? step_avx2(m, s, in, road, dt_s)
                                    : step_sse2(m, s, in, road, dt_s);
}
}  // namespace detail

Eigen::Vector3d specific_force_at(const Lumped16State& s,
                                  const Eigen::Vector3d& point_body) noexcept {
  const Eigen::Vector3d w = s.x.segment<3>(kLP);
  const Eigen::Vector3d a = s.accel_body_mps2 + s.angular_accel_body_radps2.cross(point_body) +
                            w.cross(w.cross(point_body));
  // Gravity in body axes, Rᵀ·(0, 0, g) = g·(third row of R): roll and pitch only. The step
  // leaves the end-of-step sines and cosines in the state (the next step starts from them);
  // libm's only when x no longer holds their angles.
  const bool held =
      s.attitude_angle_rad[0] == s.x(kLRoll) && s.attitude_angle_rad[1] == s.x(kLPitch);
  const SinCos r = held ? SinCos{s.attitude_sin[0], s.attitude_cos[0]} : sincos_of(s.x(kLRoll));
  const SinCos p = held ? SinCos{s.attitude_sin[1], s.attitude_cos[1]} : sincos_of(s.x(kLPitch));
  return a + kG * Eigen::Vector3d(-p.s, p.c * r.s, p.c * r.c);
}

}  // namespace drivesim::vehicle
