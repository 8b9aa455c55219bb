// Multibody 14-DOF vehicle model: the pure step (rt-safe) and its configure-time helpers.
// Equations and assumptions: docs/vehicle/multibody14.md.

#include "drivesim/vehicle/multibody14.hpp"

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

const Multibody14Axle& axle(const Multibody14Model& m, int i) noexcept {
  return i < 2 ? m.front : m.rear;
}
const KinematicTable& table(const Multibody14Model& m, int i) noexcept {
  return m.d.kin[i < 2 ? 0 : 1];
}
// +1 left, −1 right (a table: the index arithmetic and select cost more, callgrind).
constexpr std::array<double, kCorners> kSide{1.0, -1.0, 1.0, -1.0};
double side(int i) noexcept { return kSide[static_cast<std::size_t>(i)]; }

// Every element finite: x·0 is 0 for a finite element and NaN for an infinite or NaN one, so
// the sum is 0 exactly when all are finite (a branch-free packed sum; Eigen's allFinite
// reduces with a test per element, 5x the instructions here).
bool all_finite(const Multibody14Vector& v) noexcept { return (v * 0.0).sum() == 0.0; }

// The road's tangent plane under one contact point, held over the step.
struct RoadPlane {
  double x0_m = 0, y0_m = 0, z0_m = 0;  // point of the plane [m]
  double dzdx = 0, dzdy = 0;            // slopes [-]
  Eigen::Vector3d n{0, 0, 1};           // unit normal, earth
  double mu = 1.0;
  double height(double x, double y) const noexcept {
    return z0_m + dzdx * (x - x0_m) + dzdy * (y - y0_m);
  }
};

// What the ODE holds over a step, and the per-tick constants of its derivative (hoisted out of
// the integrator's stages).
using C4 = std::array<double, kCorners>;  // one value per corner (FL, FR, RL, RR)

struct Held {
  std::array<RoadPlane, kCorners> road{};
  // The same planes and the design points side by side (arrays indexed by corner), for the
  // corner loops that step two corners per SSE2 instruction.
  C4 plane_x0{}, plane_y0{}, plane_z0{}, plane_dzdx{}, plane_dzdy{};
  C4 nx{}, ny{}, nz{};        // road normals, earth
  C4 abx{}, aby{}, abz{};     // design wheel centres from the sprung CG, body [m]
  C4 cbx0{}, cby0{}, cbz0{};  // design contact points from the sprung CG, body [m]
  std::array<double, kCorners> steer_cos{}, steer_sin{};  // wheel heading in the body x-y plane
  std::array<double, kCorners> steer_rad{};               // total steer to the body, + left [rad]
  std::array<double, kCorners> fx_n{};                    // wheel frame [N]
  std::array<double, kCorners> fy_n{};                    // wheel frame, with camber thrust [N]
  std::array<double, kCorners> mz_nm{};                   // about the road normal [N·m]
  std::array<double, kCorners> drive_fx_n{};              // part of fx from the (inboard) drive [N]
  std::array<double, kCorners> compliance_target_rad{};   // quasi-static compliance steer [rad]
  double compliance_rate_1ps = 0;                         // 1/tau [1/s]
};

// The body attitude (body_attitude.hpp) of a state vector.
using Attitude = BodyAttitude;
Attitude attitude(const Multibody14Vector& x) noexcept {
  return body_attitude(x(kMRoll), x(kMPitch), x(kMYaw));
}
Attitude attitude_near(const Attitude& ref, const Multibody14Vector& x) noexcept {
  return body_attitude_near(ref, x(kMRoll), x(kMPitch), x(kMYaw));
}

// The step-start attitude: the last step's end values while x holds their angles and the chain
// of sincos_step links is short, else libm's (`carried`: links behind the result, 0 for libm).
Attitude start_attitude(const Multibody14State& s, std::uint32_t& carried) noexcept {
  const std::array<double, 3>& a = s.attitude_angle_rad;
  if (s.attitude_carried < kMultibody14SincosCarryMax && a[0] == s.x(kMRoll) &&
      a[1] == s.x(kMPitch) && a[2] == s.x(kMYaw)) {
    carried = s.attitude_carried;
    return body_attitude_from(a[0], a[1], a[2], {s.attitude_sin[0], s.attitude_cos[0]},
                              {s.attitude_sin[1], s.attitude_cos[1]},
                              {s.attitude_sin[2], s.attitude_cos[2]});
  }
  carried = 0;
  return attitude(s.x);
}

// The four corners' geometry at a state point, side by side (arrays indexed by corner).
struct Corners {
  C4 travel_m{};           // + bump [m]
  C4 travel_rate_mps{};    // [m/s]
  C4 cbx{}, cby{}, cbz{};  // contact point, body [m]
  C4 crx{}, cry{}, crz{};  // contact point from the CG, earth (R·contact_b) [m]
  C4 arx{}, ary{}, arz{};  // design wheel centre from the CG, earth (R·attach_body) [m]
  C4 normal_load_n{};      // >= 0 [N]
  std::array<KinematicTable::Row, kCorners> kin;  // the table interpolated at the travel
};

// Fills k at a state point (v_e, w_e: body velocity and rate in earth axes): every member, of
// the table rows the first `Fields` fields (the stages read only kKinStageFields). The tyre
// normal load comes from the wheel-centre height over the road plane under the contact point,
// along the road normal, with the tyre's damping. The loops over the corners are written so GCC
// steps two corners per SSE2 instruction; the table look-ups between them stay scalar.
template <int Fields>
void corners(const Multibody14Model& m, const Multibody14Vector& x, const Eigen::Matrix3d& R,
             const Held& h, Corners& k) noexcept {
  static_assert(Fields > kKinCDx && Fields > kKinCDy, "the contact point's shifts are read");
  const Eigen::Vector3d v_e = R * x.segment<3>(kMVx);
  const Eigen::Vector3d w_e = R * x.segment<3>(kMP);
  const double r00 = R(0, 0), r01 = R(0, 1), r02 = R(0, 2);
  const double r10 = R(1, 0), r11 = R(1, 1), r12 = R(1, 2);
  const double r20 = R(2, 0), r21 = R(2, 1), r22 = R(2, 2);
  const double vex = v_e.x(), vey = v_e.y(), vez = v_e.z();
  const double wex = w_e.x(), wey = w_e.y(), wez = w_e.z();
  const double cx = x(kMX), cy = x(kMY), cz = x(kMZ);
  C4 zw, vzw;
  for (std::size_t j = 0; j < kCorners; ++j) {
    zw[j] = x(kMWheelZ + static_cast<int>(j));
    vzw[j] = x(kMWheelVz + static_cast<int>(j));
  }
  for (std::size_t j = 0; j < kCorners; ++j) {
    k.arx[j] = r00 * h.abx[j] + r01 * h.aby[j] + r02 * h.abz[j];
    k.ary[j] = r10 * h.abx[j] + r11 * h.aby[j] + r12 * h.abz[j];
    k.arz[j] = r20 * h.abx[j] + r21 * h.aby[j] + r22 * h.abz[j];
    // Only the vertical parts of the attachment's position and velocity set the travel.
    const double attach_vz = vez + (wex * k.ary[j] - wey * k.arx[j]);
    k.travel_m[j] = zw[j] - (cz + k.arz[j]);
    k.travel_rate_mps[j] = vzw[j] - attach_vz;
  }
  C4 cdx, cdy;
  for (std::size_t j = 0; j < kCorners; ++j) {
    table(m, static_cast<int>(j)).row_at<Fields>(k.travel_m[j], k.kin[j]);
    cdx[j] = k.kin[j][kKinCDx];
    cdy[j] = k.kin[j][kKinCDy];
  }
  const double r0 = m.tire.dim.unloaded_radius_m, cz_npm = m.tire.dim.vertical_stiffness_n_per_m,
               cd = m.tyre_vertical_damping_n_s_per_m;
  for (std::size_t j = 0; j < kCorners; ++j) {
    const double bx = h.cbx0[j] + cdx[j], by = h.cby0[j] + kSide[j] * cdy[j],
                 bz = h.cbz0[j] + k.travel_m[j];
    k.cbx[j] = bx;
    k.cby[j] = by;
    k.cbz[j] = bz;
    const double rx = r00 * bx + r01 * by + r02 * bz;
    const double ry = r10 * bx + r11 * by + r12 * bz;
    const double rz = r20 * bx + r21 * by + r22 * bz;
    k.crx[j] = rx;
    k.cry[j] = ry;
    k.crz[j] = rz;
    // The road plane's height under the contact point and its rate along the contact point's
    // horizontal velocity v_e + w_e × rc.
    const double zr = h.plane_z0[j] + h.plane_dzdx[j] * ((cx + rx) - h.plane_x0[j]) +
                      h.plane_dzdy[j] * ((cy + ry) - h.plane_y0[j]);
    const double cvx = vex + (wey * rz - wez * ry);
    const double cvy = vey + (wez * rx - wex * rz);
    const double zr_rate = h.plane_dzdx[j] * cvx + h.plane_dzdy[j] * cvy;
    const double defl = r0 - (zw[j] - zr) * h.nz[j];
    const double defl_rate = -(vzw[j] - zr_rate) * h.nz[j];
    const double fz = defl > 0.0 ? cz_npm * defl + cd * defl_rate : 0.0;
    k.normal_load_n[j] = fz > 0.0 ? fz : 0.0;  // std::max(0.0, fz): 0 for a NaN as well
  }
}

// Generalised suspension force per corner on the travel coordinate (> 0 pushes the body up and
// the wheel down): spring (preload + rate, through its motion ratio), damper, stops, bar [N].
std::array<double, kCorners> suspension_forces(const Multibody14Model& m,
                                               const Corners& k) noexcept {
  std::array<double, kCorners> f{};
  std::array<double, kCorners> bar{};  // bar link displacement [m]
  std::array<double, kCorners> bar_mr{};
  for (int i = 0; i < kCorners; ++i) {
    const Multibody14Axle& a = axle(m, i);
    const auto j = static_cast<std::size_t>(i);
    const KinematicTable::Row& t = k.kin[j];
    const double s = k.travel_m[j];
    const double comp = t[kKinSpringComp];
    const double mr_s = t[kKinSpringMr];
    const double mr_d = t[kKinDamperMr];
    bar_mr[i] = t[kKinBarMr];
    bar[i] = bar_mr[i] * s;
    double fi = (m.d.spring_preload_n[i] + a.spring_rate_n_per_m * comp) * mr_s +
                a.damping_n_s_per_m * mr_d * mr_d * k.travel_rate_mps[j];
    if (s > a.bump_clearance_m) fi += a.bump_stiffness_n_per_m * (s - a.bump_clearance_m);
    if (s < -a.rebound_clearance_m) fi += a.rebound_stiffness_n_per_m * (s + a.rebound_clearance_m);
    f[i] = fi;
  }
  for (int ax = 0; ax < 2; ++ax) {
    const int l = 2 * ax, r = 2 * ax + 1;
    const double fb = axle(m, l).anti_roll_n_per_m * (bar[l] - bar[r]);
    f[l] += fb * bar_mr[l];
    f[r] -= fb * bar_mr[r];
  }
  return f;
}

// The ODE's derivative at x, whose attitude `at` and corners `k` the caller has evaluated (the
// first stage reuses the step's own corner evaluation at x_n). The per-corner work runs over
// arrays indexed by corner (the corners side by side), so GCC steps two corners per SSE2
// instruction; each corner's arithmetic is the same expression in the same order as the vector
// form it replaces (tyre_axes, rotate_xy_horizontal, Eigen's products and crosses), and the sums
// over the corners still run corner 0 to 3, so the result is the same to the bit.
void derivative(const Multibody14Model& m, const Multibody14Vector& x, const Held& h,
                const Attitude& at, const Corners& k, Multibody14Vector& dx) noexcept {
  const Eigen::Matrix3d& R = at.R;
  const Eigen::Vector3d v_b = x.segment<3>(kMVx);
  const Eigen::Vector3d w_b = x.segment<3>(kMP);
  const C4 fs = suspension_forces(m, k);
  const double r00 = R(0, 0), r01 = R(0, 1), r02 = R(0, 2);
  const double r10 = R(1, 0), r11 = R(1, 1), r12 = R(1, 2);
  const double r20 = R(2, 0), r21 = R(2, 1), r22 = R(2, 2);

  // The corners' inputs, side by side.
  const C4 &nx = h.nx, &ny = h.ny, &nz = h.nz, &fz = k.normal_load_n, &travel = k.travel_m;
  const C4 &arx = k.arx, &ary = k.ary, &arz = k.arz;
  C4 dcx, dcy, dwx, dwy, wcx, wcy, mu;
  for (int i = 0; i < kCorners; ++i) {
    const auto j = static_cast<std::size_t>(i);
    const KinematicTable::Row& t = k.kin[j];
    dcx[j] = t[kKinDCxDs];
    dcy[j] = kSide[j] * t[kKinDCyDs];
    dwx[j] = t[kKinDWxDs];
    dwy[j] = kSide[j] * t[kKinDWyDs];
    wcx[j] = t[kKinWcDx];
    wcy[j] = kSide[j] * t[kKinWcDy];
    mu[j] = axle(m, i).unsprung_mass_kg;
  }

  // Tyre forces in earth axes and their work on the travel, per corner.
  C4 ftx, fty, ftz, jack, smz;
  for (std::size_t j = 0; j < kCorners; ++j) {
    // Unit wheel heading in the road plane (tx) and the in-plane lateral direction (ty).
    const double c = h.steer_cos[j], sn = h.steer_sin[j];
    const double hx = r00 * c + r01 * sn, hy = r10 * c + r11 * sn, hz = r20 * c + r21 * sn;
    const double hn = hx * nx[j] + hy * ny[j] + hz * nz[j];
    const double px = hx - hn * nx[j], py = hy - hn * ny[j], pz = hz - hn * nz[j];
    const double len = std::sqrt(px * px + py * py + pz * pz);
    const bool ok = len > 1e-9;
    const double tx = ok ? px / len : 1.0, ty = ok ? py / len : 0.0, tz = ok ? pz / len : 0.0;
    const double lx = ny[j] * tz - nz[j] * ty, ly = nz[j] * tx - nx[j] * tz,
                 lz = nx[j] * ty - ny[j] * tx;
    const double scale = fz[j] > 0.0 ? 1.0 : 0.0;  // only a loaded tyre transmits horizontal force
    const double fx = h.fx_n[j], fy = h.fy_n[j];
    ftx[j] = fz[j] * nx[j] + scale * (fx * tx + fy * lx);
    fty[j] = fz[j] * ny[j] + scale * (fx * ty + fy * ly);
    ftz[j] = fz[j] * nz[j] + scale * (fx * tz + fy * lz);
    // Virtual work of the tyre force on the travel: its vertical part plus the horizontal part
    // along the contact point's path (the jacking force of the linkage); only the horizontal
    // part of the path meets the horizontal force.
    const double path_ex = r00 * dcx[j] + r01 * dcy[j], path_ey = r10 * dcx[j] + r11 * dcy[j];
    // An outboard brake reacts on the carrier: the contact force works on the contact point's
    // path. The drive torque comes through the half-shaft (reacted by the body): that part of
    // Fx works on the wheel centre's path (anti-squat / anti-lift from the geometry).
    const double drive_path_dx = dwx[j] - dcx[j];
    const double tx_dot_x = tx * r00 + ty * r10 + tz * r20;
    jack[j] =
        ftx[j] * path_ex + fty[j] * path_ey + scale * h.drive_fx_n[j] * drive_path_dx * tx_dot_x;
    smz[j] = scale * h.mz_nm[j];
  }

  const double ms = m.d.sprung_mass_kg;
  double f_hx = 0.0, f_hy = 0.0;        // horizontal forces on the car, earth [N]
  double f_z_body = -ms * kG;           // vertical force on the sprung mass [N]
  double mx = 0.0, my = 0.0, mz = 0.0;  // moment about the sprung CG, earth [N·m]
  for (std::size_t j = 0; j < kCorners; ++j) {
    f_hx += ftx[j];
    f_hy += fty[j];
    f_z_body += fs[j] - jack[j];
    // The spring's vertical force at the design wheel centre: r × (0, 0, fs); the aligning
    // moment about the road normal.
    mx += ary[j] * fs[j];
    my -= arx[j] * fs[j];
    mx += smz[j] * nx[j];
    my += smz[j] * ny[j];
    mz += smz[j] * nz[j];
  }
  // Aerodynamic drag at the CG along the body x.
  const double drag = 0.5 * m.air_density_kg_per_m3 * m.drag_area_m2 * v_b.x() * std::abs(v_b.x());
  f_hx -= drag * r00;
  f_hy -= drag * r10;
  f_z_body -= drag * r20;

  // Translation: horizontally the unsprung masses move with the body (whole mass), vertically
  // the sprung mass alone.
  const double a_hx = f_hx / m.mass_kg, a_hy = f_hy / m.mass_kg;
  // The links pass the tyre force to the body at the contact point, less its work on the
  // travel (the jacking reaction). Each carrier's own horizontal inertia −m_u·a_h acts at its
  // wheel centre: the body takes it there, less its work on the travel along the wheel
  // centre's path (so the whole car's load transfer is m·a·h/L with the unsprung masses at
  // their own heights).
  C4 in_x, in_y, q_in, wrx, wry, wrz, wheel_acc;
  for (std::size_t j = 0; j < kCorners; ++j) {
    in_x[j] = -mu[j] * a_hx;
    in_y[j] = -mu[j] * a_hy;
    const double wp_ex = r00 * dwx[j] + r01 * dwy[j], wp_ey = r10 * dwx[j] + r11 * dwy[j];
    q_in[j] = in_x[j] * wp_ex + in_y[j] * wp_ey;
    wheel_acc[j] = (ftz[j] + jack[j] + q_in[j] - fs[j]) / mu[j] - kG;
    // Wheel centre from the CG, earth: the design attachment plus the table's shift.
    wrx[j] = arx[j] + (r00 * wcx[j] + r01 * wcy[j] + r02 * travel[j]);
    wry[j] = ary[j] + (r10 * wcx[j] + r11 * wcy[j] + r12 * travel[j]);
    wrz[j] = arz[j] + (r20 * wcx[j] + r21 * wcy[j] + r22 * travel[j]);
  }
  for (std::size_t j = 0; j < kCorners; ++j) {
    dx(kMWheelZ + static_cast<int>(j)) = x(kMWheelVz + static_cast<int>(j));
    dx(kMWheelVz + static_cast<int>(j)) = wheel_acc[j];
    f_z_body -= q_in[j];
    // contact_r × (ftx, fty, −jack), then wheel_r × (in_x, in_y, −q_inertia).
    const double hz = -jack[j];
    mx += k.cry[j] * hz - k.crz[j] * fty[j];
    my += k.crz[j] * ftx[j] - k.crx[j] * hz;
    mz += k.crx[j] * fty[j] - k.cry[j] * ftx[j];
    const double iz = -q_in[j];
    mx += wry[j] * iz - wrz[j] * in_y[j];
    my += wrz[j] * in_x[j] - wrx[j] * iz;
    mz += wrx[j] * in_y[j] - wry[j] * in_x[j];
  }
  const Eigen::Vector3d mom(mx, my, mz);
  const Eigen::Vector3d a_e(a_hx, a_hy, f_z_body / ms);
  dx.segment<3>(kMX) = R * v_b;
  dx.segment<3>(kMVx) = R.transpose() * a_e - w_b.cross(v_b);

  const Eigen::Vector3d I(m.roll_inertia_kgm2, m.pitch_inertia_kgm2, m.yaw_inertia_kgm2);
  const Eigen::Vector3d mb = R.transpose() * mom;
  const Eigen::Vector3d Iw = I.cwiseProduct(w_b);
  dx.segment<3>(kMP) = (mb - w_b.cross(Iw)).cwiseQuotient(I);

  // Euler-angle rates (Z-Y-X), from the attitude's sines and cosines.
  const double sp = at.sf, cp = at.cf, ct = at.ct, tt = at.st / at.ct;
  const double p = w_b.x(), q = w_b.y(), r = w_b.z();
  dx(kMRoll) = p + (q * sp + r * cp) * tt;
  dx(kMPitch) = q * cp - r * sp;
  dx(kMYaw) = (q * sp + r * cp) / ct;

  // Compliance steer: first-order lag towards the quasi-static value.
  for (int i = 0; i < kCorners; ++i) {
    dx(kMCompliance + i) =
        h.compliance_rate_1ps * (h.compliance_target_rad[i] - x(kMCompliance + i));
  }
}

// The derivative at a state the integrator chose (RK stages): attitude and corners first.
Multibody14Vector derivative_at(const Multibody14Model& m, const Multibody14Vector& x,
                                const Held& h, const Attitude& ref) noexcept {
  const Attitude at = attitude_near(ref, x);
  Corners k;
  corners<kKinStageFields>(m, x, at.R, h, k);
  Multibody14Vector dx;
  derivative(m, x, h, at, k, dx);
  return dx;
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

double loaded_radius(const Multibody14Model& m, double fz) noexcept {
  return m.tire.dim.unloaded_radius_m - fz / m.tire.dim.vertical_stiffness_n_per_m;
}

double derivative_at_zero(const KinematicTable& t, int field) noexcept {
  return (t.at(field, t.ds_m) - t.at(field, -t.ds_m)) / (2.0 * t.ds_m);
}

}  // namespace

Eigen::Matrix3d body_to_earth(const Multibody14Vector& x) noexcept { return attitude(x).R; }

bool derive_multibody14(Multibody14Model& m, int* failed_axle) {
  Multibody14Model::Derived& d = m.d;
  const double L = m.cg_to_front_m + m.cg_to_rear_m;
  d.wheelbase_m = L;
  const double muf = m.front.unsprung_mass_kg, mur = m.rear.unsprung_mass_kg;
  const double ms = m.mass_kg - 2.0 * (muf + mur);
  d.sprung_mass_kg = ms;
  const double a_s = (m.mass_kg * m.cg_to_front_m - 2.0 * mur * L) / ms;
  d.sprung_cg_behind_front_m = a_s;
  const double wf = m.mass_kg * kG * m.cg_to_rear_m / L / 2.0;
  const double wr = m.mass_kg * kG * m.cg_to_front_m / L / 2.0;
  const std::array<double, kCorners> load{wf, wf, wr, wr};

  // Place each mechanism so its wheel centre sits on its axle line at the static loaded radius
  // (a rigid translation of the hard points: the kinematics are unchanged).
  const double rf = loaded_radius(m, wf), rr = loaded_radius(m, wr);
  {
    const Eigen::Vector3d shift =
        Eigen::Vector3d(0.0, m.front_points.wheel_centre.y(), rf) - m.front_points.wheel_centre;
    MacPhersonPoints& p = m.front_points;
    for (Point3* q : {&p.lower_arm_front_pivot, &p.lower_arm_rear_pivot, &p.lower_ball_joint,
                      &p.strut_top_mount, &p.strut_lower_mount, &p.tie_rod_inner, &p.tie_rod_outer,
                      &p.wheel_centre, &p.bar_link}) {
      *q += shift;
    }
  }
  {
    const Eigen::Vector3d shift =
        Eigen::Vector3d(-L, m.rear_points.wheel_centre.y(), rr) - m.rear_points.wheel_centre;
    TrailingArmPoints& p = m.rear_points;
    for (Point3* q : {&p.pivot_inner, &p.pivot_outer, &p.wheel_centre, &p.spring_lower,
                      &p.spring_upper, &p.damper_lower, &p.damper_upper, &p.bar_link}) {
      *q += shift;
    }
  }
  const bool front_ok = build_macpherson_table(m.front_points, m.front.static_camber_rad,
                                               m.front.static_toe_in_rad, rf, d.kin[0]);
  const bool rear_ok = build_trailing_arm_table(m.rear_points, m.rear.static_camber_rad,
                                                m.rear.static_toe_in_rad, rr, d.kin[1]);
  if (!front_ok || !rear_ok) {
    if (failed_axle != nullptr) *failed_axle = front_ok ? 1 : 0;
    return false;
  }

  // Wheel-centre heights at static ride and the sprung CG height.
  double zu_sum = 0.0;
  for (int i = 0; i < kCorners; ++i) {
    zu_sum += axle(m, i).unsprung_mass_kg * loaded_radius(m, load[i]);
  }
  d.sprung_cg_height_m = (m.mass_kg * m.cg_height_m - zu_sum) / ms;
  const Eigen::Vector3d cg_design(-a_s, 0.0, d.sprung_cg_height_m);
  for (int i = 0; i < kCorners; ++i) {
    const bool front = i < 2;
    const double sg = side(i);
    const Eigen::Vector3d w = front ? m.front_points.wheel_centre : m.rear_points.wheel_centre;
    const double radius = front ? rf : rr;
    const double camber = axle(m, i).static_camber_rad;
    // Design contact point (left side): below the wheel centre in the cambered wheel plane.
    const Eigen::Vector3d c(w.x(), w.y() + radius * std::sin(camber),
                            w.z() - radius * std::cos(camber));
    auto mirror = [sg](Eigen::Vector3d v) {
      v.y() *= sg;
      return v;
    };
    d.attach_body[i] = mirror(w) - cg_design;
    d.contact_body[i] = mirror(c) - cg_design;
    d.static_load_n[i] = load[i];
    const double mr = table(m, i).at(kKinSpringMr, 0.0);
    d.spring_preload_n[i] = (load[i] - axle(m, i).unsprung_mass_kg * kG) / mr;
    d.wheel[i].spin_inertia_kgm2 = axle(m, i).wheel_spin_inertia_kgm2;
  }
  d.track_m[0] = 2.0 * (d.contact_body[kFl].y());
  d.track_m[1] = 2.0 * (d.contact_body[kRl].y());
  return true;
}

Multibody14Linear linear_figures(const Multibody14Model& m) noexcept {
  Multibody14Linear o;
  const double ms = m.d.sprung_mass_kg, L = m.d.wheelbase_m;
  const double cz = m.tire.dim.vertical_stiffness_n_per_m;
  std::array<double, 2> k_axle{}, k_susp{}, h_rc{}, toe_rate{}, camber_rate{};
  for (int ax = 0; ax < 2; ++ax) {
    const Multibody14Axle& a = ax == 0 ? m.front : m.rear;
    const KinematicTable& t = m.d.kin[static_cast<std::size_t>(ax)];
    const double tr = m.d.track_m[static_cast<std::size_t>(ax)];
    const double mr_s = t.at(kKinSpringMr, 0.0), mr_b = t.at(kKinBarMr, 0.0);
    // Wheel rate: k·MR² plus the preload's share of the motion ratio's progression.
    const double dmr = derivative_at_zero(t, kKinSpringMr);
    const double k_w = a.spring_rate_n_per_m * mr_s * mr_s + m.d.spring_preload_n[2 * ax] * dmr;
    const double k_b = a.anti_roll_n_per_m * mr_b * mr_b;
    k_susp[ax] = (0.5 * k_w + k_b) * tr * tr;
    const double k_t = 0.5 * cz * tr * tr;
    k_axle[ax] = k_susp[ax] * k_t / (k_susp[ax] + k_t);
    h_rc[ax] = t.at(kKinRollCentre, 0.0);
    toe_rate[ax] = derivative_at_zero(t, kKinToeIn);
    camber_rate[ax] = derivative_at_zero(t, kKinCamber);
  }
  const double a_s = m.d.sprung_cg_behind_front_m;
  const double h_axis = h_rc[0] + (h_rc[1] - h_rc[0]) * a_s / L;
  const double arm = m.d.sprung_cg_height_m - h_axis;
  const double g_roll = ms * arm / (k_axle[0] + k_axle[1] - ms * kG * arm);
  o.roll_gradient_rad_per_mps2 = g_roll;
  o.front_roll_centre_m = h_rc[0];
  o.rear_roll_centre_m = h_rc[1];
  const MfCoefficients cf = mf_coefficients(m.tire, m.d.static_load_n[kFl], 1.0);
  o.front_pneumatic_trail_m = cf.dt_m;
  const double trail = cf.dt_m + m.powertrain.steering.mechanical_trail_m;
  for (int ax = 0; ax < 2; ++ax) {
    const Multibody14Axle& a = ax == 0 ? m.front : m.rear;
    const double fz = m.d.static_load_n[ax == 0 ? kFl : kRl];
    const double c = 2.0 * cornering_stiffness_n_per_rad(m.tire, fz);
    const double tr = m.d.track_m[static_cast<std::size_t>(ax)];
    const double m_axle = m.mass_kg * (ax == 0 ? m.cg_to_rear_m : m.cg_to_front_m) / L;
    const double g_susp = g_roll * k_axle[ax] / k_susp[ax];  // suspension roll / ay
    const double roll_steer = toe_rate[ax] * 0.5 * tr;       // steer (+ left) / suspension roll
    // Axle force F = C·(α_geometric + steer(F)) + camber thrust(F), solved for F/α_geometric.
    double denom =
        1.0 - c * roll_steer * g_susp / m_axle - 0.5 * c * a.lateral_compliance_steer_rad_per_n +
        a.camber_thrust_per_rad * fz * (camber_rate[ax] * tr * g_susp + 2.0 * g_roll) / m_axle;
    if (ax == 0) denom += c * m.steering_compliance_rad_per_nm * trail;
    (ax == 0 ? o.tyre_front_npr : o.tyre_rear_npr) = c;
    (ax == 0 ? o.front_npr : o.rear_npr) = c / denom;
    (ax == 0 ? o.front_roll_steer : o.rear_roll_steer) = roll_steer;
  }
  // The aligning moments (Mz = −t·Fy, pneumatic trail t) also act on the body's yaw: the axle
  // forces balance as F_f·(a − t_f) = F_r·(b + t_r), so K = m/(L + t_r − t_f)·((b + t_r)/C_f −
  // (a − t_f)/C_r). Folded into the axle stiffnesses so the single-track model with the same a,
  // b has that K and the same axle-force ratios.
  o.front_axle_force_npr = o.front_npr;
  o.rear_axle_force_npr = o.rear_npr;
  const double tf = cf.dt_m;
  const double tr = mf_coefficients(m.tire, m.d.static_load_n[kRl], 1.0).dt_m;
  o.rear_pneumatic_trail_m = tr;
  const double lt = (L + tr - tf) / L;
  o.front_npr *= m.cg_to_rear_m / (m.cg_to_rear_m + tr) * lt;
  o.rear_npr *= m.cg_to_front_m / (m.cg_to_front_m - tf) * lt;
  return o;
}

SingleTrackParams equivalent_single_track(const Multibody14Model& m) noexcept {
  const Multibody14Linear lin = linear_figures(m);
  SingleTrackParams p;
  p.mass_kg = m.mass_kg;
  p.yaw_inertia_kgm2 = m.yaw_inertia_kgm2;
  p.cg_to_front_m = m.cg_to_front_m;
  p.cg_to_rear_m = m.cg_to_rear_m;
  p.front_cornering_stiffness_npr = lin.front_npr;
  p.rear_cornering_stiffness_npr = lin.rear_npr;
  p.steering_ratio = steering_ratio_at_centre(m.powertrain.steering);
  p.drag_area_m2 = m.drag_area_m2;
  p.air_density_kgpm3 = m.air_density_kg_per_m3;
  p.cg_height_m = m.cg_height_m;
  p.max_speed_mps = m.max_speed_mps;
  p.integrator = m.integrator;
  return p;
}

Multibody14State initial_multibody14_state(const Multibody14Model& m, const road::Road& road,
                                           double x_m, double y_m, double yaw_rad, double speed_mps,
                                           Selector selector) {
  Multibody14State s;
  road::RoadHint hint;
  const RoadPlane rp = plane_at(road, x_m, y_m, hint);
  const double c = std::cos(yaw_rad), sn = std::sin(yaw_rad);
  const double slope_x = rp.dzdx * c + rp.dzdy * sn;   // rise per metre forward
  const double slope_y = -rp.dzdx * sn + rp.dzdy * c;  // rise per metre to the left
  s.x(kMYaw) = yaw_rad;
  s.x(kMPitch) = -std::atan(slope_x);
  s.x(kMRoll) = std::atan(slope_y);
  s.x(kMX) = x_m;
  s.x(kMY) = y_m;
  s.x(kMZ) =
      rp.z0_m + m.d.sprung_cg_height_m / std::sqrt(1.0 + slope_x * slope_x + slope_y * slope_y);
  s.x(kMVx) = speed_mps;
  const Eigen::Matrix3d R = body_to_earth(s.x);
  for (int i = 0; i < kCorners; ++i) {
    const Eigen::Vector3d a = s.x.segment<3>(kMX) + R * m.d.attach_body[i];
    s.x(kMWheelZ + i) = a.z();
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
[[gnu::always_inline]] inline StepStatus step_body(const Multibody14Model& m, Multibody14State& s,
                                                   const Multibody14Inputs& in,
                                                   const road::Road& road, double dt_s) noexcept {
  if (!(dt_s > 0.0 && dt_s <= 0.1) || !std::isfinite(in.steering_wheel_angle_rad) ||
      !std::isfinite(in.throttle) || !std::isfinite(in.brake) || !all_finite(s.x)) {
    ++s.non_finite_steps;
    return StepStatus::kNonFinite;
  }
  // A refused step leaves the state unchanged: work in place on s (as n) and restore this copy
  // on failure (one copy per step, not a working copy and a copy back).
  const Multibody14State backup = s;
  Multibody14State& n = s;

  // 1. Rack and the steering linkage's road-wheel angles.
  const SteeringParams& sp = m.powertrain.steering;
  const double rack_cmd = sp.rack_per_rad_m * in.steering_wheel_angle_rad;
  const double follow = 1.0 - std::exp(-dt_s / std::max(1e-6, m.rack_time_constant_s));
  n.rack_travel_m += follow * (rack_cmd - n.rack_travel_m);
  n.rack_travel_m = std::clamp(n.rack_travel_m, -sp.rack_travel_max_m, sp.rack_travel_max_m);
  const SteeringKinematics kin = steering_kinematics(sp, n.rack_travel_m / sp.rack_per_rad_m);
  const std::array<double, kCorners> rack_steer{kin.left_angle_rad, kin.right_angle_rad, 0.0, 0.0};

  // 2. Corner geometry, road planes and normal loads at the tick start.
  Held h;
  h.compliance_rate_1ps = 1.0 / std::max(1e-4, m.compliance_time_constant_s);
  std::uint32_t carried0 = 0;
  const Attitude at0 = start_attitude(n, carried0);
  const Eigen::Matrix3d& R = at0.R;
  const Eigen::Vector3d v_b = n.x.segment<3>(kMVx);
  const Eigen::Vector3d w_b = n.x.segment<3>(kMP);
  const Eigen::Vector3d y_e = R.col(1);
  for (int i = 0; i < kCorners; ++i) {
    const auto j = static_cast<std::size_t>(i);
    const Eigen::Vector3d& ab = m.d.attach_body[j];
    const Eigen::Vector3d& cb0 = m.d.contact_body[j];
    h.abx[j] = ab.x();
    h.aby[j] = ab.y();
    h.abz[j] = ab.z();
    h.cbx0[j] = cb0.x();
    h.cby0[j] = cb0.y();
    h.cbz0[j] = cb0.z();
    // The road under the contact point at the current travel.
    const double s_guess = n.x(kMWheelZ + i) - (n.x(kMZ) + R.row(2).dot(m.d.attach_body[i]));
    KinematicTable::Row t;  // fields 0…2 (kKinCDx, kKinCDy among them): one interval look-up
    table(m, i).row_at<kKinCDy + 1>(s_guess, t);
    const Eigen::Vector3d cb =
        m.d.contact_body[i] + Eigen::Vector3d(t[kKinCDx], side(i) * t[kKinCDy], s_guess);
    const Eigen::Vector3d ce = n.x.segment<3>(kMX) + R * cb;
    const RoadPlane& rp = h.road[j] = plane_at(road, ce.x(), ce.y(), n.hint[i]);
    h.plane_x0[j] = rp.x0_m;
    h.plane_y0[j] = rp.y0_m;
    h.plane_z0[j] = rp.z0_m;
    h.plane_dzdx[j] = rp.dzdx;
    h.plane_dzdy[j] = rp.dzdy;
    h.nx[j] = rp.n.x();
    h.ny[j] = rp.n.y();
    h.nz[j] = rp.n.z();
  }
  Corners ck;
  corners<kKinFields>(m, n.x, R, h, ck);
  std::array<double, kCorners> camber_road{};
  double lean = 0.0;  // the body's lean over the road normal [rad]
  for (int i = 0; i < kCorners; ++i) {
    const KinematicTable::Row& row = ck.kin[static_cast<std::size_t>(i)];  // at this travel
    // Steer: rack + bump/roll steer (toe-in steers the left wheel right) + compliance.
    h.steer_rad[i] = rack_steer[i] - side(i) * row[kKinToeIn] + n.x(kMCompliance + i);
    // Camber to the road: the body's lean (its y axis against the road normal) adds to the
    // right wheel's camber and subtracts from the left's. The same normal as the last corner's
    // (a plane road) gives the same lean: the asin is taken again only for a new normal.
    const Eigen::Vector3d& nrm = h.road[i].n;
    if (i == 0 || nrm != h.road[i - 1].n) lean = std::asin(std::clamp(y_e.dot(nrm), -1.0, 1.0));
    camber_road[i] = row[kKinCamber] - side(i) * lean;
  }

  // 3. Compliance steer targets from the last tick's tyre forces (kingpin moments, wheel frame).
  {
    const double tm = sp.mechanical_trail_m, rs = sp.scrub_radius_m;
    const WheelOutput& l = n.tyre[kFl];
    const WheelOutput& r = n.tyre[kFr];
    const double mk = (l.mz_nm - tm * l.fy_n - rs * l.fx_n) + (r.mz_nm - tm * r.fy_n + rs * r.fx_n);
    const double steer_c = m.steering_compliance_rad_per_nm * mk;
    for (int i = 0; i < kCorners; ++i) {
      h.compliance_target_rad[i] =
          (i < 2 ? steer_c : 0.0) + axle(m, i).lateral_compliance_steer_rad_per_n * n.tyre[i].fy_n;
    }
  }

  // 4. Brakes, driveline and wheels.
  const BrakeOutputs br = brake_capacity(m.powertrain.brakes, std::clamp(in.brake, 0.0, 1.0));
  DrivelineInputs di;
  di.pedal = std::clamp(in.throttle, 0.0, 1.0);
  di.selector = in.selector;
  di.left_wheel_speed_radps = n.wheel[kFl].omega_radps;
  di.right_wheel_speed_radps = n.wheel[kFr].omega_radps;
  DrivelineOutputs dout;
  step_driveline(m.powertrain.driveline, n.driveline, di, dt_s, dout);
  const bool steer_carry = n.steer_carried < kMultibody14SincosCarryMax;
  n.steer_carried = steer_carry ? n.steer_carried + 1 : 1;
  const double fade =
      std::clamp(std::abs(v_b.x()) / std::max(1e-3, m.camber_thrust_fade_mps), 0.0, 1.0);
  for (int i = 0; i < kCorners; ++i) {
    // Contact-point velocity in the body frame, with the linkage's scrub along its path.
    const auto j = static_cast<std::size_t>(i);
    const KinematicTable::Row& row = ck.kin[j];
    const Eigen::Vector3d path_b(row[kKinDCxDs], side(i) * row[kKinDCyDs], 0.0);
    const Eigen::Vector3d contact_b(ck.cbx[j], ck.cby[j], ck.cbz[j]);
    const Eigen::Vector3d vc = v_b + w_b.cross(contact_b) + path_b * ck.travel_rate_mps[j];
    // Held over the step: once, not in every stage; off the last step's (a short chain of
    // sincos_step links) or libm's.
    const SinCos sc = steer_carry ? sincos_step(n.road_wheel_angle_rad[i],
                                                {n.steer_sin[i], n.steer_cos[i]}, h.steer_rad[i])
                                  : sincos_of(h.steer_rad[i]);
    const double sn = sc.s, c = sc.c;
    n.steer_sin[i] = sn;
    n.steer_cos[i] = c;
    h.steer_cos[i] = c;
    h.steer_sin[i] = sn;
    WheelInput wi;
    wi.fz_n = ck.normal_load_n[j];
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
      s = backup;
      ++s.non_finite_steps;
      return StepStatus::kNonFinite;
    }
    // Camber thrust (the MF has no camber): towards the lean, within the tyre's peak.
    const double thrust =
        side(i) * axle(m, i).camber_thrust_per_rad * wi.fz_n * camber_road[i] * fade;
    const double peak = peak_lateral_force_n(m.tire, wi.fz_n, wi.mu);
    wo.fy_n = std::clamp(wo.fy_n + thrust, -peak, peak);
    h.fx_n[i] = wo.fx_n;
    h.drive_fx_n[i] = wi.drive_torque_nm / std::max(0.05, wo.loaded_radius_m);
    h.fy_n[i] = wo.fy_n;
    h.mz_nm[i] = wo.mz_nm;
  }

  // 5. Body and wheel hop with the configured integrator, the tyre forces held. The first stage,
  // f(x_n), reuses the corners of step 2 (the same state, road planes and attitude).
  Multibody14Vector f0;
  derivative(m, n.x, h, at0, ck, f0);
  const Eigen::Vector3d w0 = n.x.segment<3>(kMP), v0 = n.x.segment<3>(kMVx);
  const Multibody14Vector slope = integrate_slope<kMultibody14OdeSize>(
      m.integrator, n.integrator, n.x, dt_s, f0,
      [&](const Multibody14Vector& x) { return derivative_at(m, x, h, at0); });
  if (!all_finite(n.x) || std::abs(n.x(kMVx)) > m.max_speed_mps) {
    s = backup;
    ++s.non_finite_steps;
    return StepStatus::kNonFinite;
  }
  if (n.x(kMYaw) > M_PI || n.x(kMYaw) <= -M_PI) {
    n.x(kMYaw) = std::remainder(n.x(kMYaw), 2.0 * M_PI);
    n.integrator.rebase(n.x);
  }

  const Eigen::Vector3d w_mid = 0.5 * (w0 + n.x.segment<3>(kMP));
  const Eigen::Vector3d v_mid = 0.5 * (v0 + n.x.segment<3>(kMVx));
  n.accel_body_mps2 = slope.segment<3>(kMVx) + w_mid.cross(v_mid);
  n.angular_accel_body_radps2 = slope.segment<3>(kMP);
  // Loads and travels at the end of the step: not a whole derivative evaluation.
  const Attitude at1 = attitude_near(at0, n.x);
  // (Of the table only the contact point's fields: one interval look-up, three fields.)
  Corners k1;
  corners<kKinCDy + 1>(m, n.x, at1.R, h, k1);
  n.wheel_load_n = k1.normal_load_n;
  n.suspension_travel_m = k1.travel_m;
  n.attitude_angle_rad = {at1.roll, at1.pitch, at1.yaw};
  n.attitude_sin = {at1.sf, at1.st, at1.yaw_sc.s};
  n.attitude_cos = {at1.cf, at1.ct, at1.yaw_sc.c};
  n.attitude_carried = carried0 + 1;
  n.camber_to_road_rad = camber_road;
  n.road_wheel_angle_rad = h.steer_rad;
  n.engine_speed_radps = dout.engine_speed_radps;
  n.gear = dout.gear;
  n.time_s += dt_s;
  return StepStatus::kOk;
}

// The step with everything it calls in this file inlined (flatten), for AVX2 (the corner loops
// four corners per instruction, where the CPU has it: rt::kUseAvx2) and for the baseline x86-64.
// No FMA either way, so both give the same bits (tested with DRIVESIM_NO_AVX2=1 as well).
__attribute__((target("avx2"), flatten)) StepStatus step_avx2(const Multibody14Model& m,
                                                              Multibody14State& s,
                                                              const Multibody14Inputs& in,
                                                              const road::Road& road,
                                                              double dt_s) noexcept {
  return step_body(m, s, in, road, dt_s);
}
__attribute__((flatten)) StepStatus step_sse2(const Multibody14Model& m, Multibody14State& s,
                                              const Multibody14Inputs& in, const road::Road& road,
                                              double dt_s) noexcept {
  return step_body(m, s, in, road, dt_s);
}

}  // namespace

StepStatus step(const Multibody14Model& m, Multibody14State& s, const Multibody14Inputs& in,
                const road::Road& road, double dt_s) noexcept {
  return rt::kUseAvx2 ? step_avx2(m, s, in, road, dt_s) : step_sse2(m, s, in, road, dt_s);
}

namespace detail {
StepStatus step_variant(const Multibody14Model& m, Multibody14State& s, const Multibody14Inputs& in,
                        const road::Road& road, double dt_s, bool avx2) noexcept {
  return avx2 && rt::cpu_has_avx2() ? step_avx2(m, s, in, road, dt_s)
                                    : step_sse2(m, s, in, road, dt_s);
}
}  // namespace detail

Eigen::Vector3d specific_force_at(const Multibody14State& s,
                                  const Eigen::Vector3d& point_body) noexcept {
  const Eigen::Vector3d w = s.x.segment<3>(kMP);
  const Eigen::Vector3d a = s.accel_body_mps2 + s.angular_accel_body_radps2.cross(point_body) +
                            w.cross(w.cross(point_body));
  // Gravity in body axes, Rᵀ·(0, 0, g) = g·(third row of R): roll and pitch only. The step
  // leaves the end-of-step sines and cosines in the state (the next step starts from them);
  // libm's only when x no longer holds their angles.
  const bool held =
      s.attitude_angle_rad[0] == s.x(kMRoll) && s.attitude_angle_rad[1] == s.x(kMPitch);
  const SinCos r = held ? SinCos{s.attitude_sin[0], s.attitude_cos[0]} : sincos_of(s.x(kMRoll));
  const SinCos p = held ? SinCos{s.attitude_sin[1], s.attitude_cos[1]} : sincos_of(s.x(kMPitch));
  return a + kG * Eigen::Vector3d(-p.s, p.c * r.s, p.c * r.c);
}

}  // namespace drivesim::vehicle
