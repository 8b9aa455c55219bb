// Reading config/vehicles/*_multibody14.toml (configure time only; not rt-safe, throws
// config::ConfigError naming FILE:LINE:COL and the key).

#include <cmath>
#include <string>
#include <vector>

#include "drivesim/config/reader.hpp"
#include "drivesim/vehicle/multibody14.hpp"

namespace drivesim::vehicle {

namespace {

using config::Range;
using config::TableReader;

constexpr double kDeg = M_PI / 180.0;

Point3 point(TableReader& t, std::string_view key) {
  const std::vector<double> v = t.numbers(key, {-6.0, 6.0}, "m", 3, 3);
  return Point3(v[0], v[1], v[2]);
}

void read_axle(TableReader& t, Multibody14Axle& a) {
  a.unsprung_mass_kg = t.number("unsprung_mass_per_corner_kg", {5, 300}, "kg");
  a.wheel_spin_inertia_kgm2 = t.number("wheel_spin_inertia_kgm2", {0.05, 20}, "kg·m²");
  a.spring_rate_n_per_m = t.number("spring_rate_n_per_m", {1000, 1e6}, "N/m");
  a.damping_n_s_per_m = t.number("damping_n_s_per_m", {0, 1e5}, "N·s/m");
  a.anti_roll_n_per_m = t.number("anti_roll_bar_n_per_m", {0, 1e6}, "N/m");
  a.bump_clearance_m = t.number("bump_stop_clearance_m", {0.0, 0.11}, "m");
  a.bump_stiffness_n_per_m = t.number("bump_stop_stiffness_n_per_m", {0, 1e7}, "N/m");
  a.rebound_clearance_m = t.number("rebound_stop_clearance_m", {0.0, 0.11}, "m");
  a.rebound_stiffness_n_per_m = t.number("rebound_stop_stiffness_n_per_m", {0, 1e7}, "N/m");
  a.static_camber_rad = kDeg * t.number("static_camber_deg", {-5, 5}, "deg");
  a.static_toe_in_rad = kDeg * t.number("static_toe_in_deg", {-2, 2}, "deg");
  a.lateral_compliance_steer_rad_per_n =
      t.number("lateral_force_compliance_steer_rad_per_n", {-1e-5, 1e-5}, "rad/N");
  a.camber_thrust_per_rad = t.number("camber_thrust_per_load_per_rad", {0, 3}, "1/rad");
}

}  // namespace

Multibody14Model load_multibody14(const std::filesystem::path& file) {
  const config::Document doc = config::Document::load(file);
  TableReader root(doc);
  Multibody14Model m;

  TableReader v = root.table("vehicle");
  v.string("name");
  v.choice("model", {"multibody14"});
  const std::filesystem::path tire_file = v.path("tire_file");
  const std::filesystem::path powertrain_file = v.path("powertrain_file");
  const std::string integ = v.choice("integrator", {"euler", "heun", "ab2", "ab3", "ab4", "rk4"});
  m.integrator = *parse_integrator(integ);
  v.finish();

  TableReader c = root.table("chassis");
  m.mass_kg = c.number("mass_kg", {200, 10000}, "kg");
  m.yaw_inertia_kgm2 = c.number("yaw_inertia_kgm2", {50, 50000}, "kg·m²");
  m.roll_inertia_kgm2 = c.number("sprung_roll_inertia_kgm2", {20, 20000}, "kg·m²");
  m.pitch_inertia_kgm2 = c.number("sprung_pitch_inertia_kgm2", {50, 50000}, "kg·m²");
  m.cg_to_front_m = c.number("cg_to_front_axle_m", {0.2, 4.0}, "m");
  m.cg_to_rear_m = c.number("cg_to_rear_axle_m", {0.2, 4.0}, "m");
  m.cg_height_m = c.number("cg_height_m", {0.1, 2.0}, "m");
  m.tyre_vertical_damping_n_s_per_m =
      c.number("tyre_vertical_damping_n_s_per_m", {0, 5000}, "N·s/m");
  m.drag_area_m2 = c.number("drag_area_m2", {0, 10}, "m²");
  m.air_density_kg_per_m3 = c.number("air_density_kg_per_m3", {0.5, 1.5}, "kg/m³");
  m.rack_time_constant_s = c.number("rack_time_constant_s", {0.001, 0.5}, "s");
  m.park_lock_torque_nm = c.number("park_lock_torque_nm", {0, 1e5}, "N·m");
  m.max_speed_mps = c.number("max_speed_mps", {10, 150}, "m/s");
  m.camber_thrust_fade_mps = c.number("camber_thrust_fade_mps", {0.01, 10}, "m/s");
  c.finish();

  TableReader sc = root.table("steering_compliance");
  m.steering_compliance_rad_per_nm =
      sc.number("kingpin_moment_compliance_rad_per_nm", {0, 1e-3}, "rad/(N·m)");
  m.compliance_time_constant_s = sc.number("time_constant_s", {0.002, 0.5}, "s");
  sc.finish();

  TableReader fa = root.table("front_axle");
  read_axle(fa, m.front);
  {
    TableReader hp = fa.table("hard_points");
    MacPhersonPoints& p = m.front_points;
    p.lower_arm_front_pivot = point(hp, "lower_arm_front_pivot_m");
    p.lower_arm_rear_pivot = point(hp, "lower_arm_rear_pivot_m");
    p.lower_ball_joint = point(hp, "lower_ball_joint_m");
    p.strut_top_mount = point(hp, "strut_top_mount_m");
    p.strut_lower_mount = point(hp, "strut_lower_mount_m");
    p.tie_rod_inner = point(hp, "tie_rod_inner_m");
    p.tie_rod_outer = point(hp, "tie_rod_outer_m");
    p.wheel_centre = point(hp, "wheel_centre_m");
    p.bar_link = point(hp, "anti_roll_bar_link_m");
    hp.finish();
  }
  fa.finish();

  TableReader ra = root.table("rear_axle");
  read_axle(ra, m.rear);
  {
    TableReader hp = ra.table("hard_points");
    TrailingArmPoints& p = m.rear_points;
    p.pivot_inner = point(hp, "arm_pivot_inner_m");
    p.pivot_outer = point(hp, "arm_pivot_outer_m");
    p.wheel_centre = point(hp, "wheel_centre_m");
    p.spring_lower = point(hp, "spring_lower_m");
    p.spring_upper = point(hp, "spring_upper_m");
    p.damper_lower = point(hp, "damper_lower_m");
    p.damper_upper = point(hp, "damper_upper_m");
    p.bar_link = point(hp, "anti_roll_bar_link_m");
    hp.finish();
  }
  ra.finish();
  root.finish();

  const double unsprung = 2.0 * (m.front.unsprung_mass_kg + m.rear.unsprung_mass_kg);
  if (unsprung >= 0.5 * m.mass_kg) {
    TableReader(doc)
        .table("front_axle")
        .fail("unsprung_mass_per_corner_kg", "unsprung masses exceed half the vehicle mass");
  }
  // The wheel centres must sit on their axle lines (within 5 cm: the loader then places them
  // exactly, moving the whole mechanism with them).
  const double L = m.cg_to_front_m + m.cg_to_rear_m;
  if (std::abs(m.front_points.wheel_centre.x()) > 0.05) {
    TableReader(doc)
        .table("front_axle")
        .table("hard_points")
        .fail("wheel_centre_m",
              "front wheel centre more than 0.05 m from the front axle line (x = 0)");
  }
  if (std::abs(m.rear_points.wheel_centre.x() + L) > 0.05) {
    TableReader(doc)
        .table("rear_axle")
        .table("hard_points")
        .fail("wheel_centre_m",
              "rear wheel centre more than 0.05 m from the rear axle line (x = -a-b)");
  }

  m.tire = load_tire(tire_file);
  m.powertrain =
      load_powertrain(powertrain_file, ChassisGeometry{L, 2.0 * m.front_points.wheel_centre.y()});
  int failed = 0;
  if (!derive_multibody14(m, &failed)) {
    TableReader(doc)
        .table(failed == 0 ? "front_axle" : "rear_axle")
        .fail("hard_points", "the suspension does not assemble over ±0.12 m of wheel travel");
  }
  if (m.d.sprung_cg_height_m <= m.tire.dim.unloaded_radius_m * 0.5) {
    TableReader(doc).table("chassis").fail("cg_height_m", "sprung CG below the wheel centres");
  }
  for (int ax = 0; ax < 2; ++ax) {
    const KinematicTable& t = m.d.kin[static_cast<std::size_t>(ax)];
    if (!(t.at(kKinSpringMr, 0.0) > 0.2 && t.at(kKinDamperMr, 0.0) > 0.2)) {
      TableReader(doc)
          .table(ax == 0 ? "front_axle" : "rear_axle")
          .fail("hard_points",
                "spring or damper motion ratio below 0.2 at design (check the mounts)");
    }
  }
  return m;
}

}  // namespace drivesim::vehicle
