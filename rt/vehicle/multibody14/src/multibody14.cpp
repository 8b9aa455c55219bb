// Multibody 14-DOF vehicle model: the pure step (rt-safe) and its configure-time helpers.
// Equations and assumptions: docs/vehicle/multibody14.md.

#include "drivesim/vehicle/multibody14.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "drivesim/vehicle/brakes.hpp"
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
double side(int i) noexcept { return i % 2 == 0 ? 1.0 : -1.0; }  // +1 left, −1 right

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

// What the ODE holds over a step.
struct Held {
  std::array<RoadPlane, kCorners> road{};
  std::array<Eigen::Vector3d, kCorners> heading_b{};  // wheel heading (cos, sin of steer, 0), body
  std::array<double, kCorners> steer_rad{};           // total steer to the body, + left [rad]
  std::array<double, kCorners> fx_n{};                // wheel frame [N]
  std::array<double, kCorners> fy_n{};                // wheel frame, with camber thrust [N]
  std::array<double, kCorners> mz_nm{};               // about the road normal [N·m]
  std::array<double, kCorners> drive_fx_n{};          // part of fx from the (inboard) drive [N]
  std::array<double, kCorners> compliance_target_rad{};  // quasi-static compliance steer [rad]
  double compliance_rate_1ps = 0;                        // 1/tau [1/s]
};

// Per-corner geometry at a state point.
struct CornerKin {
  double travel_m = 0;           // + bump [m]
  double travel_rate_mps = 0;    // [m/s]
  Eigen::Vector3d contact_b;     // contact point, body [m]
  Eigen::Vector3d path_b;        // d(contact)/ds horizontal part, body [-]
  double drive_path_dx = 0;      // d(wheel centre x)/ds − d(contact x)/ds [-]
  Eigen::Vector3d wheel_b;       // wheel centre, body [m]
  Eigen::Vector3d wheel_path_b;  // d(wheel centre)/ds horizontal part, body [-]
  Eigen::Vector3d attach_e;      // body point of the design wheel centre, earth [m]
  Eigen::Vector3d attach_v;      // its velocity, earth [m/s]
  double normal_load_n = 0;      // >= 0 [N]
  KinematicTable::Row kin{};     // the table interpolated at the travel
};

CornerKin corner(const Multibody14Model& m, const Multibody14Vector& x, const Eigen::Matrix3d& R,
                 const Eigen::Vector3d& v_e, const Eigen::Vector3d& w_e, const RoadPlane& rp,
                 int i) noexcept {
  CornerKin k;
  const Eigen::Vector3d pos = x.segment<3>(kMX);
  const Eigen::Vector3d r = R * m.d.attach_body[i];
  k.attach_e = pos + r;
  k.attach_v = v_e + w_e.cross(r);
  const double zw = x(kMWheelZ + i);
  const double vzw = x(kMWheelVz + i);
  k.travel_m = zw - k.attach_e.z();
  k.travel_rate_mps = vzw - k.attach_v.z();
  k.kin = table(m, i).row_at(k.travel_m);
  const KinematicTable::Row& t = k.kin;
  const double sg = side(i);
  const double s = k.travel_m;
  k.contact_b = m.d.contact_body[i] + Eigen::Vector3d(t[kKinCDx], sg * t[kKinCDy], s);
  k.path_b = Eigen::Vector3d(t[kKinDCxDs], sg * t[kKinDCyDs], 0.0);
  k.drive_path_dx = t[kKinDWxDs] - k.path_b.x();
  k.wheel_b = m.d.attach_body[i] + Eigen::Vector3d(t[kKinWcDx], sg * t[kKinWcDy], s);
  k.wheel_path_b = Eigen::Vector3d(t[kKinDWxDs], sg * t[kKinDWyDs], 0.0);
  // Tyre deflection along the road normal, from the wheel-centre height over the road under the
  // contact point.
  const Eigen::Vector3d ce = pos + R * k.contact_b;
  const double zr = rp.height(ce.x(), ce.y());
  const Eigen::Vector3d cv = v_e + w_e.cross(R * k.contact_b);
  const double zr_rate = rp.dzdx * cv.x() + rp.dzdy * cv.y();
  const double nz = rp.n.z();
  const double defl = m.tire.dim.unloaded_radius_m - (zw - zr) * nz;
  const double defl_rate = -(vzw - zr_rate) * nz;
  double fz = 0.0;
  if (defl > 0.0) {
    fz = m.tire.dim.vertical_stiffness_n_per_m * defl +
         m.tyre_vertical_damping_n_s_per_m * defl_rate;
  }
  k.normal_load_n = std::max(0.0, fz);
  return k;
}

// Generalised suspension force per corner on the travel coordinate (> 0 pushes the body up and
// the wheel down): spring (preload + rate, through its motion ratio), damper, stops, bar [N].
std::array<double, kCorners> suspension_forces(const Multibody14Model& m,
                                               const std::array<CornerKin, kCorners>& k) noexcept {
  std::array<double, kCorners> f{};
  std::array<double, kCorners> bar{};  // bar link displacement [m]
  std::array<double, kCorners> bar_mr{};
  for (int i = 0; i < kCorners; ++i) {
    const Multibody14Axle& a = axle(m, i);
    const KinematicTable::Row& t = k[i].kin;
    const double s = k[i].travel_m;
    const double comp = t[kKinSpringComp];
    const double mr_s = t[kKinSpringMr];
    const double mr_d = t[kKinDamperMr];
    bar_mr[i] = t[kKinBarMr];
    bar[i] = bar_mr[i] * s;
    double fi = (m.d.spring_preload_n[i] + a.spring_rate_n_per_m * comp) * mr_s +
                a.damping_n_s_per_m * mr_d * mr_d * k[i].travel_rate_mps;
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

// Unit wheel heading in the road plane and the in-plane lateral direction (earth).
void tyre_axes(const Eigen::Matrix3d& R, const Eigen::Vector3d& heading_b, const Eigen::Vector3d& n,
               Eigen::Vector3d& tx, Eigen::Vector3d& ty) noexcept {
  const Eigen::Vector3d h = R * heading_b;
  Eigen::Vector3d t = h - h.dot(n) * n;
  const double len = t.norm();
  tx = len > 1e-9 ? Eigen::Vector3d(t / len) : Eigen::Vector3d(1, 0, 0);
  ty = n.cross(tx);
}

struct Derivative {
  Multibody14Vector dx;
  std::array<double, kCorners> fz{};
  std::array<double, kCorners> travel{};
};

Derivative derivative(const Multibody14Model& m, const Multibody14Vector& x,
                      const Held& h) noexcept {
  Derivative out;
  Multibody14Vector& dx = out.dx;
  const Eigen::Matrix3d R = body_to_earth(x);
  const Eigen::Vector3d pos = x.segment<3>(kMX);
  const Eigen::Vector3d v_b = x.segment<3>(kMVx);
  const Eigen::Vector3d w_b = x.segment<3>(kMP);
  const Eigen::Vector3d v_e = R * v_b;
  const Eigen::Vector3d w_e = R * w_b;

  std::array<CornerKin, kCorners> k;
  for (int i = 0; i < kCorners; ++i) k[i] = corner(m, x, R, v_e, w_e, h.road[i], i);
  const std::array<double, kCorners> fs = suspension_forces(m, k);

  const double ms = m.d.sprung_mass_kg;
  Eigen::Vector3d f_h = Eigen::Vector3d::Zero();  // horizontal forces on the car, earth [N]
  double f_z_body = -ms * kG;                     // vertical force on the sprung mass [N]
  Eigen::Vector3d mom = Eigen::Vector3d::Zero();  // moment about the sprung CG, earth [N·m]
  std::array<Eigen::Vector3d, kCorners> fh;       // horizontal tyre forces, earth [N]
  std::array<Eigen::Vector3d, kCorners> rc;       // contact points from the CG, earth [m]
  std::array<double, kCorners> q_tyre{};          // the tyre force's work on the travel [N]
  for (int i = 0; i < kCorners; ++i) {
    Eigen::Vector3d tx, ty;
    tyre_axes(R, h.heading_b[i], h.road[i].n, tx, ty);
    const double fz = k[i].normal_load_n;
    out.fz[i] = fz;
    out.travel[i] = k[i].travel_m;
    const double scale = fz > 0.0 ? 1.0 : 0.0;  // only a loaded tyre transmits horizontal force
    const Eigen::Vector3d ft = fz * h.road[i].n + scale * (h.fx_n[i] * tx + h.fy_n[i] * ty);
    // Virtual work of the tyre force on the travel: its vertical part plus the horizontal part
    // along the contact point's path (the jacking force of the linkage).
    const Eigen::Vector3d path_e = R * k[i].path_b;
    // An outboard brake reacts on the carrier: the contact force works on the contact point's
    // path. The drive torque comes through the half-shaft (reacted by the body): that part of
    // Fx works on the wheel centre's path (anti-squat / anti-lift from the geometry).
    const Eigen::Vector3d drive_path_e = R * Eigen::Vector3d(k[i].drive_path_dx, 0.0, 0.0);
    const double jack =
        ft.x() * path_e.x() + ft.y() * path_e.y() + scale * h.drive_fx_n[i] * tx.dot(drive_path_e);
    q_tyre[i] = ft.z() + jack;
    fh[i] = Eigen::Vector3d(ft.x(), ft.y(), -jack);  // to the body at the contact point
    rc[i] = R * k[i].contact_b;
    f_h.x() += ft.x();
    f_h.y() += ft.y();
    f_z_body += fs[i] - jack;
    const Eigen::Vector3d r_spring = k[i].attach_e - pos;
    mom += r_spring.cross(Eigen::Vector3d(0.0, 0.0, fs[i]));
    mom += scale * h.mz_nm[i] * h.road[i].n;
  }
  // Aerodynamic drag at the CG along the body x.
  const double drag = 0.5 * m.air_density_kg_per_m3 * m.drag_area_m2 * v_b.x() * std::abs(v_b.x());
  const Eigen::Vector3d f_drag = R * Eigen::Vector3d(-drag, 0.0, 0.0);
  f_h.x() += f_drag.x();
  f_h.y() += f_drag.y();
  f_z_body += f_drag.z();

  // Translation: horizontally the unsprung masses move with the body (whole mass), vertically
  // the sprung mass alone.
  const Eigen::Vector3d a_h(f_h.x() / m.mass_kg, f_h.y() / m.mass_kg, 0.0);
  // The links pass the tyre force to the body at the contact point, less its work on the
  // travel (the jacking reaction). Each carrier's own horizontal inertia −m_u·a_h acts at its
  // wheel centre: the body takes it there, less its work on the travel along the wheel
  // centre's path (so the whole car's load transfer is m·a·h/L with the unsprung masses at
  // their own heights).
  for (int i = 0; i < kCorners; ++i) {
    const double mu_i = axle(m, i).unsprung_mass_kg;
    const Eigen::Vector3d inertia = -mu_i * a_h;
    const double q_inertia = inertia.dot(R * k[i].wheel_path_b);
    dx(kMWheelZ + i) = x(kMWheelVz + i);
    dx(kMWheelVz + i) = (q_tyre[i] + q_inertia - fs[i]) / mu_i - kG;
    f_z_body -= q_inertia;
    mom += rc[i].cross(fh[i]);
    mom += (R * k[i].wheel_b).cross(inertia - Eigen::Vector3d(0.0, 0.0, q_inertia));
  }
  const Eigen::Vector3d a_e(a_h.x(), a_h.y(), f_z_body / ms);
  dx.segment<3>(kMX) = v_e;
  dx.segment<3>(kMVx) = R.transpose() * a_e - w_b.cross(v_b);

  const Eigen::Vector3d I(m.roll_inertia_kgm2, m.pitch_inertia_kgm2, m.yaw_inertia_kgm2);
  const Eigen::Vector3d mb = R.transpose() * mom;
  const Eigen::Vector3d Iw = I.cwiseProduct(w_b);
  dx.segment<3>(kMP) = (mb - w_b.cross(Iw)).cwiseQuotient(I);

  // Euler-angle rates (Z-Y-X).
  const double phi = x(kMRoll), th = x(kMPitch);
  const double sp = std::sin(phi), cp = std::cos(phi), ct = std::cos(th), tt = std::tan(th);
  const double p = w_b.x(), q = w_b.y(), r = w_b.z();
  dx(kMRoll) = p + (q * sp + r * cp) * tt;
  dx(kMPitch) = q * cp - r * sp;
  dx(kMYaw) = (q * sp + r * cp) / ct;

  // Compliance steer: first-order lag towards the quasi-static value.
  for (int i = 0; i < kCorners; ++i) {
    dx(kMCompliance + i) =
        h.compliance_rate_1ps * (h.compliance_target_rad[i] - x(kMCompliance + i));
  }
  return out;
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

Eigen::Matrix3d body_to_earth(const Multibody14Vector& x) noexcept {
  // Rz(yaw)·Ry(pitch)·Rx(roll), written out (three sin/cos pairs instead of three AngleAxis).
  const double sf = std::sin(x(kMRoll)), cf = std::cos(x(kMRoll));
  const double st = std::sin(x(kMPitch)), ct = std::cos(x(kMPitch));
  const double sp = std::sin(x(kMYaw)), cp = std::cos(x(kMYaw));
  Eigen::Matrix3d R;
  R << cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf,  //
      sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf,   //
      -st, ct * sf, ct * cf;
  return R;
}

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

StepStatus step(const Multibody14Model& m, Multibody14State& s, const Multibody14Inputs& in,
                const road::Road& road, double dt_s) noexcept {
  if (!(dt_s > 0.0 && dt_s <= 0.1) || !std::isfinite(in.steering_wheel_angle_rad) ||
      !std::isfinite(in.throttle) || !std::isfinite(in.brake) || !s.x.allFinite()) {
    ++s.non_finite_steps;
    return StepStatus::kNonFinite;
  }
  Multibody14State n = s;  // work on a copy: the state is left unchanged on failure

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
  const Eigen::Matrix3d R = body_to_earth(n.x);
  const Eigen::Vector3d v_b = n.x.segment<3>(kMVx);
  const Eigen::Vector3d w_b = n.x.segment<3>(kMP);
  const Eigen::Vector3d v_e = R * v_b;
  const Eigen::Vector3d w_e = R * w_b;
  const Eigen::Vector3d y_e = R.col(1);
  std::array<CornerKin, kCorners> ck;
  std::array<double, kCorners> camber_road{};
  for (int i = 0; i < kCorners; ++i) {
    // The road under the contact point at the current travel.
    const double s_guess = n.x(kMWheelZ + i) - (n.x.segment<3>(kMX) + R * m.d.attach_body[i]).z();
    const KinematicTable& t = table(m, i);
    const Eigen::Vector3d cb =
        m.d.contact_body[i] +
        Eigen::Vector3d(t.at(kKinCDx, s_guess), side(i) * t.at(kKinCDy, s_guess), s_guess);
    const Eigen::Vector3d ce = n.x.segment<3>(kMX) + R * cb;
    h.road[i] = plane_at(road, ce.x(), ce.y(), n.hint[i]);
    ck[i] = corner(m, n.x, R, v_e, w_e, h.road[i], i);
    const double travel = ck[i].travel_m;
    // Steer: rack + bump/roll steer (toe-in steers the left wheel right) + compliance.
    h.steer_rad[i] = rack_steer[i] - side(i) * t.at(kKinToeIn, travel) + n.x(kMCompliance + i);
    // Camber to the road: the body's lean (its y axis against the road normal) adds to the
    // right wheel's camber and subtracts from the left's.
    const double lean = std::asin(std::clamp(y_e.dot(h.road[i].n), -1.0, 1.0));
    camber_road[i] = t.at(kKinCamber, travel) - side(i) * lean;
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
  const double fade =
      std::clamp(std::abs(v_b.x()) / std::max(1e-3, m.camber_thrust_fade_mps), 0.0, 1.0);
  for (int i = 0; i < kCorners; ++i) {
    // Contact-point velocity in the body frame, with the linkage's scrub along its path.
    const Eigen::Vector3d vc =
        v_b + w_b.cross(ck[i].contact_b) + ck[i].path_b * ck[i].travel_rate_mps;
    const double c = std::cos(h.steer_rad[i]), sn = std::sin(h.steer_rad[i]);
    h.heading_b[i] = Eigen::Vector3d(c, sn, 0.0);
    WheelInput wi;
    wi.fz_n = ck[i].normal_load_n;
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

  // 5. Body and wheel hop with the configured integrator, the tyre forces held.
  const Multibody14Vector x0 = n.x;
  const Multibody14Vector slope = integrate_slope<kMultibody14OdeSize>(
      m.integrator, n.integrator, n.x, dt_s,
      [&](const Multibody14Vector& x) { return derivative(m, x, h).dx; });
  if (!n.x.allFinite() || std::abs(n.x(kMVx)) > m.max_speed_mps) {
    ++s.non_finite_steps;
    return StepStatus::kNonFinite;
  }
  if (n.x(kMYaw) > M_PI || n.x(kMYaw) <= -M_PI) {
    n.x(kMYaw) = std::remainder(n.x(kMYaw), 2.0 * M_PI);
    n.integrator.rebase(n.x);
  }

  const Eigen::Vector3d w_mid = 0.5 * (x0.segment<3>(kMP) + n.x.segment<3>(kMP));
  const Eigen::Vector3d v_mid = 0.5 * (x0.segment<3>(kMVx) + n.x.segment<3>(kMVx));
  n.accel_body_mps2 = slope.segment<3>(kMVx) + w_mid.cross(v_mid);
  n.angular_accel_body_radps2 = slope.segment<3>(kMP);
  const Derivative dn = derivative(m, n.x, h);
  n.wheel_load_n = dn.fz;
  n.suspension_travel_m = dn.travel;
  n.camber_to_road_rad = camber_road;
  n.road_wheel_angle_rad = h.steer_rad;
  n.engine_speed_radps = dout.engine_speed_radps;
  n.gear = dout.gear;
  n.time_s += dt_s;
  s = n;
  return StepStatus::kOk;
}

Eigen::Vector3d specific_force_at(const Multibody14State& s,
                                  const Eigen::Vector3d& point_body) noexcept {
  const Eigen::Vector3d w = s.x.segment<3>(kMP);
  const Eigen::Vector3d a = s.accel_body_mps2 + s.angular_accel_body_radps2.cross(point_body) +
                            w.cross(w.cross(point_body));
  const Eigen::Matrix3d R = body_to_earth(s.x);
  return a + R.transpose() * Eigen::Vector3d(0.0, 0.0, kG);
}

}  // namespace drivesim::vehicle
