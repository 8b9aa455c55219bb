// Reading config/vehicles/*_lumped16.toml (configure time only; not rt-safe, throws
// config::ConfigError naming FILE:LINE:COL and the key).

#include <cmath>
#include <string>

#include "drivesim/config/reader.hpp"
#include "drivesim/vehicle/lumped16.hpp"

namespace drivesim::vehicle {

namespace {

using config::Range;
using config::TableReader;

void read_axle(TableReader t, Lumped16Axle& a) {
  a.unsprung_mass_kg = t.number("unsprung_mass_per_corner_kg", {5, 300}, "kg");
  a.track_m = t.number("track_m", {0.8, 2.5}, "m");
  a.wheel_rate_n_per_m = t.number("wheel_rate_n_per_m", {1000, 1e6}, "N/m");
  a.damping_n_s_per_m = t.number("damping_n_s_per_m", {0, 1e5}, "N·s/m");
  a.anti_roll_n_per_m = t.number("anti_roll_bar_n_per_m", {0, 1e6}, "N/m");
  a.roll_centre_height_m = t.number("roll_centre_height_m", {-0.3, 0.5}, "m");
  a.bump_clearance_m = t.number("bump_stop_clearance_m", {0.0, 0.3}, "m");
  a.bump_stiffness_n_per_m = t.number("bump_stop_stiffness_n_per_m", {0, 1e7}, "N/m");
  a.rebound_clearance_m = t.number("rebound_stop_clearance_m", {0.0, 0.3}, "m");
  a.rebound_stiffness_n_per_m = t.number("rebound_stop_stiffness_n_per_m", {0, 1e7}, "N/m");
  a.wheel_spin_inertia_kgm2 = t.number("wheel_spin_inertia_kgm2", {0.05, 20}, "kg·m²");
  // ±1.1 deg per kN and ±0.5 rad/rad: well beyond any road car's kinematics and compliance.
  a.lateral_force_steer_rad_per_n =
      t.number("lateral_force_steer_rad_per_n", {-2e-5, 2e-5}, "rad/N");
  a.roll_steer_rad_per_rad = t.number("roll_steer_rad_per_rad", {-0.5, 0.5}, "rad/rad");
  t.finish();
}

}  // namespace

Lumped16Model load_lumped16(const std::filesystem::path& file) {
  const config::Document doc = config::Document::load(file);
  TableReader root(doc);
  Lumped16Model m;

  TableReader v = root.table("vehicle");
  v.string("name");
  v.choice("model", {"lumped16"});
  m.integrator =
      parse_integrator(v.choice("integrator", {"euler", "heun", "ab2", "ab3", "ab4", "rk4"}, "rk4"))
          .value();
  const std::filesystem::path tire_file = v.path("tire_file");
  const std::filesystem::path powertrain_file = v.path("powertrain_file");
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
  // 0 … 1 mrad per N·m: a road-wheel stiffness of 1 kN·m/rad and up (real cars: ~5–30).
  m.steering_compliance_rad_per_nm =
      c.number("steering_compliance_rad_per_nm", {0.0, 1e-3}, "rad/(N·m)");
  m.park_lock_torque_nm = c.number("park_lock_torque_nm", {0, 1e5}, "N·m");
  m.max_speed_mps = c.number("max_speed_mps", {10, 150}, "m/s");
  c.finish();

  read_axle(root.table("front_axle"), m.front);
  read_axle(root.table("rear_axle"), m.rear);
  root.finish();

  const double unsprung = 2.0 * (m.front.unsprung_mass_kg + m.rear.unsprung_mass_kg);
  if (unsprung >= 0.5 * m.mass_kg) {
    TableReader(doc)
        .table("front_axle")
        .fail("unsprung_mass_per_corner_kg", "unsprung masses exceed half the vehicle mass");
  }

  m.tire = load_tire(tire_file);
  m.powertrain = load_powertrain(
      powertrain_file, ChassisGeometry{m.cg_to_front_m + m.cg_to_rear_m, m.front.track_m});
  derive_lumped16(m);
  if (m.d.sprung_cg_height_m <= m.tire.dim.unloaded_radius_m * 0.5) {
    TableReader(doc).table("chassis").fail("cg_height_m", "sprung CG below the wheel centres");
  }
  // The compliance steer uses the last tick's tyre forces: with the tyre's response taken as
  // instant, the loop's pole is −C·D per tick (C the axle's tyre stiffness, D its compliance in
  // rad/N), so |C·D| < 1 keeps it stable at any step and speed; the effective stiffness
  // 1/(1/C + D) must also stay positive (a stiffening compliance, D < 0, below the tyre's).
  const Lumped16Cornering cc = lumped16_cornering(m);
  auto check = [&](const Lumped16AxleCornering& a, const char* table, const char* key,
                   const char* name) {
    const double d = a.steering_rad_per_n + a.lateral_force_rad_per_n + a.roll_rad_per_n;
    if (!(std::abs(a.tyre_npr * d) < 1.0)) {
      TableReader(doc).table(table).fail(
          key, std::string("the ") + name + " axle's compliance steer (" + std::to_string(d) +
                   " rad/N with the steering, lateral-force and roll steer) must stay below its "
                   "tyres' own compliance (1/" +
                   std::to_string(a.tyre_npr) + " N/rad)");
    }
  };
  check(cc.front, "chassis", "steering_compliance_rad_per_nm", "front");
  check(cc.rear, "rear_axle", "lateral_force_steer_rad_per_n", "rear");
  return m;
}

}  // namespace drivesim::vehicle
