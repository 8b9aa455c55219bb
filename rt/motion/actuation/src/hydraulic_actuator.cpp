#include "drivesim/motion/hydraulic_actuator.hpp"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>

#include "drivesim/motion/detail/tanh_exp_pair.hpp"
#include "drivesim/rt/cpu_features.hpp"

namespace drivesim::motion {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kInf = std::numeric_limits<double>::infinity();

bool finite(double v) noexcept { return std::isfinite(v); }

// Turbulent orifice characteristic sign(Δp)·sqrt(|Δp|), made laminar below p_tr so the slope at
// Δp = 0 is finite: f(Δp) = Δp / (Δp² + p_tr²)^(1/4). Also returns f'(Δp) ≥ 0.
struct Orifice {
  double f;
  double df;
};
inline Orifice orifice(double dp, double ptr2) noexcept {
  const double s = dp * dp + ptr2;
  const double r4 = std::sqrt(std::sqrt(s));  // s^(1/4)
  const double f = dp / r4;
  const double df = (0.5 * dp * dp + ptr2) / (s * r4);
  return {f, df};
}

// Friction force resisting motion (positive when moving out) and its slope dF/dv ≥ 0 (the
// Stribeck branch's negative slope is left out of the implicit damping: it only adds energy).
// Beyond the model's saturation speeds the tanh is exactly ±1 and the Stribeck peak adds less
// than a quarter ulp to the Coulomb level, so skipping the two calls there changes no bit.
struct Friction {
  double force;
  double slope;
};
inline Friction friction(const HydraulicActuatorParams& p, const ActuatorConstants& m,
                         double v) noexcept {
  const double vs = p.friction_smoothing_m_per_s;
  const bool saturated = std::abs(v) >= m.tanh_saturated_mps;
  const double th = saturated ? std::copysign(1.0, v) : std::tanh(v / vs);
  const double vst = p.stribeck_velocity_m_per_s;
  const double v2 = v * v;
  const double peak =
      v2 >= m.stribeck_negligible_m2ps2
          ? 0.0
          : (p.static_friction_n - p.coulomb_friction_n) * std::exp(-v2 / (vst * vst));
  const double level = p.coulomb_friction_n + peak;
  const double force = p.viscous_friction_n_s_per_m * v + level * th;
  const double slope =
      p.viscous_friction_n_s_per_m + (saturated ? 0.0 : level * (1.0 - th * th) / vs);
  return {force, slope};
}

// friction() of two struts, their tanh and exp from libmvec's pairs: what the derived model's
// step uses (within the bound tests/rt/motion/actuation/hydraulic_actuator_test.cpp states
// against libm). A pair call is skipped when both struts are beyond the speed its result stops
// mattering at, as friction() skips its call per strut; a lane's result does not depend on the
// other lane's, so the one-strut step (both lanes the same strut) gives the six-strut one's bits.
inline void friction_pair(const HydraulicActuatorParams& p, const ActuatorConstants& m, double v0,
                          double v1, Friction& f0, Friction& f1) noexcept {
  const double vs = p.friction_smoothing_m_per_s;
  const double vst = p.stribeck_velocity_m_per_s;
  const double v[2] = {v0, v1};
  bool saturated[2], negligible[2];
  for (int j = 0; j < 2; ++j) {
    saturated[j] = std::abs(v[j]) >= m.tanh_saturated_mps;
    negligible[j] = v[j] * v[j] >= m.stribeck_negligible_m2ps2;
  }
  detail::Double2 th{0.0, 0.0}, ex{0.0, 0.0};
  if (!(saturated[0] && saturated[1])) th = detail::tanh_pair(detail::Double2{v0 / vs, v1 / vs});
  if (!(negligible[0] && negligible[1]))
    ex = detail::exp_pair(detail::Double2{-(v0 * v0) / (vst * vst), -(v1 * v1) / (vst * vst)});
  Friction* out[2] = {&f0, &f1};
  for (int j = 0; j < 2; ++j) {
    const double t = saturated[j] ? std::copysign(1.0, v[j]) : th[j];
    const double peak = negligible[j] ? 0.0 : (p.static_friction_n - p.coulomb_friction_n) * ex[j];
    const double level = p.coulomb_friction_n + peak;
    out[j]->force = p.viscous_friction_n_s_per_m * v[j] + level * t;
    out[j]->slope =
        p.viscous_friction_n_s_per_m + (saturated[j] ? 0.0 : level * (1.0 - t * t) / vs);
  }
}

// End-stop force (positive extending) and its damping slope −dF/dv ≥ 0. x is the piston
// position from full retraction.
struct Stop {
  double force;
  double damping;
};
inline Stop end_stop(const HydraulicActuatorParams& p, double x, double v) noexcept {
  const double k = p.end_stop_stiffness_n_per_m;
  const double c = p.end_stop_damping_n_s_per_m;
  if (x < 0.0) {
    const double f = k * (-x) - c * v;  // pushes out
    return f > 0.0 ? Stop{f, c} : Stop{0.0, 0.0};
  }
  const double over = x - p.stroke_m;
  if (over > 0.0) {
    const double f = k * over + c * v;  // pushes in
    return f > 0.0 ? Stop{-f, c} : Stop{0.0, 0.0};
  }
  return {0.0, 0.0};
}

}  // namespace

namespace {

// β from the built table at a pressure inside its range [0, p_max] (the caller checks).
inline double table_lookup(const BulkModulusTable& t, double p_pa) noexcept {
  const double s = (std::sqrt(p_pa + t.p_atm_pa) - t.w0) * t.inv_dw;
  // s ≥ 0 here (sqrt is monotonic and p ≥ 0); only p = p_max lands on the last node.
  const int i = std::min(static_cast<int>(s), BulkModulusTable::kIntervals - 1);
  const double x = s - i;
  const std::array<double, 4>& c = t.c[static_cast<std::size_t>(i)];
  return c[0] + x * (c[1] + x * (c[2] + x * c[3]));
}

}  // namespace

double cap_area_m2(const HydraulicActuatorParams& p) noexcept {
  return 0.25 * kPi * p.bore_diameter_m * p.bore_diameter_m;
}

double rod_area_m2(const HydraulicActuatorParams& p) noexcept {
  return 0.25 * kPi * (p.bore_diameter_m * p.bore_diameter_m - p.rod_diameter_m * p.rod_diameter_m);
}

double valve_flow_gain(const HydraulicActuatorParams& p) noexcept {
  return p.valve_discharge_coefficient * p.valve_area_gradient_m * p.valve_max_spool_stroke_m *
         std::sqrt(2.0 / p.oil_density_kg_per_m3);
}

double effective_bulk_modulus_pa(const HydraulicActuatorParams& p, double p_pa) noexcept {
  // Oil volume V_o and free air V_g = V_g0·(p0/p)^(1/n) in the same volume:
  // 1/β = (1 − x)/β_oil + x/(n·p), with x = V_g / (V_o + V_g) the air fraction at p (absolute).
  const double p0 = p.atmospheric_pressure_pa;
  const double pabs = std::max(p_pa + p0, 0.05 * p0);
  const double a0 = p.entrained_air_fraction;
  if (a0 <= 0.0) return p.oil_bulk_modulus_pa;
  const double n = p.air_polytropic_index;
  const double g = a0 * (n == 1.0 ? p0 / pabs : std::pow(p0 / pabs, 1.0 / n));
  const double x = g / (1.0 - a0 + g);
  return 1.0 / ((1.0 - x) / p.oil_bulk_modulus_pa + x / (n * pabs));
}

double no_load_velocity_mps(const HydraulicActuatorParams& p, double spool) noexcept {
  const double xv = std::clamp(spool, -1.0, 1.0);
  const double aa = cap_area_m2(p);
  const double ab = rod_area_m2(p);
  const double dp = p.supply_pressure_pa - p.tank_pressure_pa;
  const double k = valve_flow_gain(p) * std::abs(xv);
  // Extending: k·sqrt(p_s − p_a) = A_a·v, k·sqrt(p_b − p_t) = A_b·v, p_a·A_a = p_b·A_b.
  const double denom = aa * aa * aa + ab * ab * ab;
  const double v = k * std::sqrt(dp * (xv >= 0.0 ? aa : ab) / denom);
  return xv >= 0.0 ? v : -v;
}

double hydraulic_natural_frequency_radps(const HydraulicActuatorParams& p, double length_m,
                                         double moving_mass_kg) noexcept {
  const double aa = cap_area_m2(p);
  const double ab = rod_area_m2(p);
  const double x = std::clamp(length_m - p.min_length_m(), 0.0, p.stroke_m);
  const double va = p.dead_volume_a_m3 + aa * x;
  const double vb = p.dead_volume_b_m3 + ab * (p.stroke_m - x);
  const double beta =
      effective_bulk_modulus_pa(p, 0.5 * (p.supply_pressure_pa + p.tank_pressure_pa));
  return std::sqrt(beta * (aa * aa / va + ab * ab / vb) / moving_mass_kg);
}

double stiffest_mode_radps(const HydraulicActuatorParams& p) noexcept {
  const double aa = cap_area_m2(p);
  const double ab = rod_area_m2(p);
  const double k_oil =
      p.oil_bulk_modulus_pa * (aa * aa / p.dead_volume_a_m3 + ab * ab / p.dead_volume_b_m3);
  const double k = k_oil + p.end_stop_stiffness_n_per_m;
  return std::sqrt(k / p.rod_mass_kg);
}

ActuatorOutput actuator_output(const HydraulicActuatorParams& p,
                               const HydraulicActuatorState& s) noexcept {
  ActuatorOutput o;
  o.length_m = s.length_m;
  o.velocity_mps = s.velocity_mps;
  o.pressure_a_pa = s.pressure_a_pa;
  o.pressure_b_pa = s.pressure_b_pa;
  o.force_n = s.pressure_a_pa * cap_area_m2(p) - s.pressure_b_pa * rod_area_m2(p);
  o.friction_force_n = friction(p, derive_actuator_constants(p), s.velocity_mps).force;
  o.end_stop_force_n = end_stop(p, s.length_m - p.min_length_m(), s.velocity_mps).force;
  o.spool = s.spool;
  return o;
}

HydraulicActuatorState actuator_rest_state(const HydraulicActuatorParams& p, double length_m,
                                           double load_force_n) noexcept {
  HydraulicActuatorState s;
  s.spool = 0.0;
  s.length_m = length_m;
  s.velocity_mps = 0.0;
  s.pressure_b_pa = 0.5 * (p.supply_pressure_pa + p.tank_pressure_pa);
  s.pressure_a_pa = std::clamp((s.pressure_b_pa * rod_area_m2(p) - load_force_n) / cap_area_m2(p),
                               0.0, p.relief_pressure_pa);
  return s;
}

namespace {

// The step, shared by both entry points; Beta gives β(p) for the chamber pressures, Fric the
// friction at a velocity.
template <class Beta, class Fric>
ActuatorOutput step_impl(const HydraulicActuatorParams& p, const ActuatorConstants& d,
                         const Beta& beta, const Fric& friction_at, HydraulicActuatorState& s,
                         double command, const ActuatorLoad& load, double dt_s) noexcept {
  ActuatorStatus status = ActuatorStatus::kOk;
  if (!(dt_s > 0.0) || !finite(dt_s)) {
    ActuatorOutput o = actuator_output(p, s);
    o.status = ActuatorStatus::kNonFiniteInput;
    return o;
  }
  if (!finite(command)) {
    command = 0.0;
    status = ActuatorStatus::kNonFiniteInput;
  }
  double load_mass = load.effective_mass_kg;
  double load_force = load.force_n;
  if (!finite(load_mass) || !finite(load_force)) {
    load_mass = 0.0;
    load_force = 0.0;
    status = ActuatorStatus::kNonFiniteInput;
  }

  const double u = std::clamp(command, -1.0, 1.0);
  const double mass = p.rod_mass_kg + std::max(load_mass, 0.0);
  int n = static_cast<int>(std::ceil(dt_s / p.substep_s - 1e-9));
  n = std::clamp(n, 1, std::max(p.max_substeps, 1));
  const double h = dt_s / n;
  // The spool's decay over h; the model holds it for the 1 ms tick's sub-step (same bits).
  const double spool_decay =
      h == d.tick_substep_s ? d.tick_spool_decay : std::exp(-h / d.spool_tau_s);
  const double ps = p.supply_pressure_pa;
  const double pt = p.tank_pressure_pa;
  const double cl = p.valve_leakage_m3_per_s_pa;
  const double ci = p.piston_leakage_m3_per_s_pa;
  const double pmax = p.relief_pressure_pa;

  const HydraulicActuatorState before = s;
  double xv = s.spool, pa = s.pressure_a_pa, pb = s.pressure_b_pa;
  double len = s.length_m, v = s.velocity_mps;
  double friction_force = 0.0, stop_force = 0.0;

  for (int i = 0; i < n; ++i) {
    // Spool: first order, integrated exactly (a convex blend, so |xv| ≤ 1 always).
    xv = u + (xv - u) * spool_decay;
    const double open_pos = xv > 0.0 ? d.valve_gain * xv : 0.0;   // P→A and B→T
    const double open_neg = xv < 0.0 ? -d.valve_gain * xv : 0.0;  // P→B and A→T

    // Chamber volumes at the current piston position (kept positive past the end stops).
    const double x = len - d.min_length_m;
    const double xc = std::clamp(x, 0.0, p.stroke_m);
    const double va = p.dead_volume_a_m3 + d.area_a_m2 * xc;
    const double vb = p.dead_volume_b_m3 + d.area_b_m2 * (p.stroke_m - xc);

    // Only the two edges the spool opens carry orifice flow (the other two are multiplied by
    // an opening of exactly 0), so only those two characteristics are evaluated.
    Orifice a_edge{0.0, 0.0}, b_edge{0.0, 0.0};  // a: P→A or A→T; b: P→B or B→T
    if (xv > 0.0) {
      a_edge = orifice(ps - pa, d.transition2_pa2);
      b_edge = orifice(pb - pt, d.transition2_pa2);
    } else if (xv < 0.0) {
      a_edge = orifice(pa - pt, d.transition2_pa2);
      b_edge = orifice(ps - pb, d.transition2_pa2);
    }
    // Chamber a: in from supply, out to tank, out across the piston.
    {
      const double q = (xv > 0.0 ? open_pos * a_edge.f : -(open_neg * a_edge.f)) + cl * (ps - pa) -
                       cl * (pa - pt) - ci * (pa - pb);
      const double dq = -(open_pos + open_neg) * a_edge.df - 2.0 * cl - ci;  // ∂q/∂p_a ≤ 0
      const double g = beta(pa) / va;
      const double rate = g * (q - d.area_a_m2 * v);
      pa += h * rate / (1.0 - h * g * dq);  // linearly implicit in its own pressure
    }
    // Chamber b: in from supply, out to tank, in across the piston.
    {
      const double q = (xv < 0.0 ? open_neg * b_edge.f : -(open_pos * b_edge.f)) + cl * (ps - pb) -
                       cl * (pb - pt) + ci * (pa - pb);
      const double dq = -(open_pos + open_neg) * b_edge.df - 2.0 * cl - ci;
      const double g = beta(pb) / vb;
      const double rate = g * (q + d.area_b_m2 * v);
      pb += h * rate / (1.0 - h * g * dq);
    }
    pa = std::clamp(pa, 0.0, pmax);
    pb = std::clamp(pb, 0.0, pmax);

    // Rod: forces at the new pressures, linearly implicit in the velocity (friction and
    // end-stop damping), then the position with the new velocity (symplectic Euler).
    const Friction fr = friction_at(v);
    const Stop st = end_stop(p, x, v);
    const double force = pa * d.area_a_m2 - pb * d.area_b_m2 + load_force - fr.force + st.force;
    v += h * force / (mass + h * (fr.slope + st.damping));
    len += h * v;
    friction_force = fr.force;
    stop_force = st.force;
  }

  if (!finite(xv) || !finite(pa) || !finite(pb) || !finite(len) || !finite(v)) {
    s = before;
    ActuatorOutput o = actuator_output(p, s);
    o.status = ActuatorStatus::kNonFiniteState;
    return o;
  }
  s.spool = xv;
  s.pressure_a_pa = pa;
  s.pressure_b_pa = pb;
  s.length_m = len;
  s.velocity_mps = v;

  ActuatorOutput o;
  o.length_m = len;
  o.velocity_mps = v;
  o.pressure_a_pa = pa;
  o.pressure_b_pa = pb;
  o.force_n = pa * d.area_a_m2 - pb * d.area_b_m2;
  o.friction_force_n = friction_force;
  o.end_stop_force_n = stop_force;
  o.spool = xv;
  o.status = status;
  return o;
}

}  // namespace

ActuatorOutput actuator_step(const HydraulicActuatorParams& p, HydraulicActuatorState& s,
                             double command, const ActuatorLoad& load, double dt_s) noexcept {
  const ActuatorConstants d = derive_actuator_constants(p);
  const auto beta = [&p](double pr) noexcept { return effective_bulk_modulus_pa(p, pr); };
  const auto fric = [&p, &d](double v) noexcept { return friction(p, d, v); };
  return step_impl(p, d, beta, fric, s, command, load, dt_s);
}

ActuatorOutput actuator_step(const ActuatorModel& m, HydraulicActuatorState& s, double command,
                             const ActuatorLoad& load, double dt_s) noexcept {
  const auto beta = [&m](double pr) noexcept { return bulk_modulus_tabulated_pa(m, pr); };
  const auto fric = [&m](double v) noexcept {
    Friction f, same;
    friction_pair(m.params, m.k, v, v, f, same);
    return f;
  };
  return step_impl(m.params, m.k, beta, fric, s, command, load, dt_s);
}

// ---- Six actuators together -------------------------------------------------------------------

namespace {

// std::clamp's result as a select of values (std::clamp returns a reference, which keeps GCC's
// if-conversion, hence the vectoriser, out of the loop).
inline double clamp_sel(double x, double lo, double hi) noexcept {
  const double a = x < lo ? lo : x;
  return hi < x ? hi : a;
}

// The sub-step of step_impl above, for the six struts at once. Each lane loop holds only
// arithmetic and selects (no branch, no call) so GCC vectorises it, two struts per SSE2
// instruction (four per AVX2 instruction in six_strut_step_avx2 below); the β table look-ups (a
// gather) stay scalar and the friction goes by pairs (libmvec's tanh/exp, the same 2-lane calls
// in either variant). Both sides of every select are computed (as the vectoriser would), and the
// lanes keep step_impl's expressions in its order, so every lane gives step_impl's bits whatever
// the vector width (no FMA: AVX2 alone does not contract a·b + c).
[[gnu::always_inline]] inline void six_strut_step(
    const ActuatorModel& m, std::array<HydraulicActuatorState, kActuatorCount>& s,
    const std::array<double, kActuatorCount>& command,
    const std::array<ActuatorLoad, kActuatorCount>& load, double dt_s,
    std::array<ActuatorOutput, kActuatorCount>& out) noexcept {
  constexpr int kN = kActuatorCount;
  static_assert(kN % 2 == 0, "the friction goes by pairs of struts");
  const HydraulicActuatorParams& p = m.params;
  const ActuatorConstants& d = m.k;
  if (!(dt_s > 0.0) || !finite(dt_s)) {
    for (int i = 0; i < kN; ++i) {
      out[i] = actuator_output(p, s[i]);
      out[i].status = ActuatorStatus::kNonFiniteInput;
    }
    return;
  }
  alignas(16) double u[kN], mass[kN], load_force[kN];
  alignas(16) double xv[kN], pa[kN], pb[kN], len[kN], v[kN];
  alignas(16) double friction_force[kN], stop_force[kN];
  ActuatorStatus status[kN];
  for (int i = 0; i < kN; ++i) {
    status[i] = ActuatorStatus::kOk;
    double c = command[i];
    if (!finite(c)) {
      c = 0.0;
      status[i] = ActuatorStatus::kNonFiniteInput;
    }
    double lm = load[i].effective_mass_kg, lf = load[i].force_n;
    if (!finite(lm) || !finite(lf)) {
      lm = 0.0;
      lf = 0.0;
      status[i] = ActuatorStatus::kNonFiniteInput;
    }
    u[i] = std::clamp(c, -1.0, 1.0);
    mass[i] = p.rod_mass_kg + std::max(lm, 0.0);
    load_force[i] = lf;
    xv[i] = s[i].spool;
    pa[i] = s[i].pressure_a_pa;
    pb[i] = s[i].pressure_b_pa;
    len[i] = s[i].length_m;
    v[i] = s[i].velocity_mps;
    friction_force[i] = stop_force[i] = 0.0;
  }
  int n = static_cast<int>(std::ceil(dt_s / p.substep_s - 1e-9));
  n = std::clamp(n, 1, std::max(p.max_substeps, 1));
  const double h = dt_s / n;
  const double spool_decay =
      h == d.tick_substep_s ? d.tick_spool_decay : std::exp(-h / d.spool_tau_s);
  const double ps = p.supply_pressure_pa, pt = p.tank_pressure_pa;
  const double cl = p.valve_leakage_m3_per_s_pa, ci = p.piston_leakage_m3_per_s_pa;
  const double pmax = p.relief_pressure_pa, stroke = p.stroke_m;
  const double aa = d.area_a_m2, ab = d.area_b_m2, gain = d.valve_gain, ptr2 = d.transition2_pa2;
  const double kstop = p.end_stop_stiffness_n_per_m, cstop = p.end_stop_damping_n_s_per_m;
  const BulkModulusTable& tab = m.bulk;
  const double vs = p.friction_smoothing_m_per_s, vst = p.stribeck_velocity_m_per_s;

  for (int k = 0; k < n; ++k) {
    alignas(16) double x[kN], va[kN], vb[kN], open_pos[kN], open_neg[kN];
    alignas(16) double fa[kN], dfa[kN], fb[kN], dfb[kN], beta_a[kN], beta_b[kN];
    alignas(16) double fr_force[kN], fr_slope[kN];
    // Spool, openings, volumes and the two open edges' characteristics (orifice() inlined).
    for (int i = 0; i < kN; ++i) {
      xv[i] = u[i] + (xv[i] - u[i]) * spool_decay;
      const bool pos = xv[i] > 0.0, neg = xv[i] < 0.0;
      const double gx = gain * xv[i], ngx = -gain * xv[i];
      open_pos[i] = pos ? gx : 0.0;
      open_neg[i] = neg ? ngx : 0.0;
      x[i] = len[i] - d.min_length_m;
      const double xc = clamp_sel(x[i], 0.0, stroke);
      va[i] = p.dead_volume_a_m3 + aa * xc;
      vb[i] = p.dead_volume_b_m3 + ab * (stroke - xc);
      const double dpa = pos ? ps - pa[i] : pa[i] - pt;
      const double dpb = pos ? pb[i] - pt : ps - pb[i];
      const double sa = dpa * dpa + ptr2, sb = dpb * dpb + ptr2;
      const double ra = std::sqrt(std::sqrt(sa)), rb = std::sqrt(std::sqrt(sb));
      const double fa_i = dpa / ra, dfa_i = (0.5 * dpa * dpa + ptr2) / (sa * ra);
      const double fb_i = dpb / rb, dfb_i = (0.5 * dpb * dpb + ptr2) / (sb * rb);
      const bool open = pos | neg;  // a closed spool: no orifice flow (step_impl's {0, 0})
      fa[i] = open ? fa_i : 0.0;
      dfa[i] = open ? dfa_i : 0.0;
      fb[i] = open ? fb_i : 0.0;
      dfb[i] = open ? dfb_i : 0.0;
    }
    // Table look-ups strut by strut, friction by pairs (the old pressures and velocity). After
    // the first sub-step the pressures are the last one's clamped ones, inside the table's
    // range, so bulk_modulus_tabulated_pa's range check is made once for all twelve chambers
    // (and fails for a NaN); an entry state from outside the range or no table takes it per
    // chamber.
    bool in_table = tab.built;
    for (int i = 0; i < kN; ++i)
      in_table &=
          (pa[i] >= 0.0) & (pa[i] <= tab.p_max_pa) & (pb[i] >= 0.0) & (pb[i] <= tab.p_max_pa);
    if (in_table) {
      for (int i = 0; i < kN; ++i) {
        beta_a[i] = table_lookup(tab, pa[i]);
        beta_b[i] = table_lookup(tab, pb[i]);
      }
    } else {
      for (int i = 0; i < kN; ++i) {
        beta_a[i] = bulk_modulus_tabulated_pa(m, pa[i]);
        beta_b[i] = bulk_modulus_tabulated_pa(m, pb[i]);
      }
    }
    // Friction (the old velocity): friction_pair()'s expressions in lane loops around its pair
    // calls, each call skipped when both of its struts are past the speed it matters at.
    alignas(16) double targ[kN], earg[kN], th[kN], ex[kN];
    for (int i = 0; i < kN; ++i) {
      targ[i] = v[i] / vs;
      earg[i] = -(v[i] * v[i]) / (vst * vst);
    }
    for (int i = 0; i < kN; i += 2) {
      detail::Double2 t2{0.0, 0.0}, e2{0.0, 0.0};
      if (!((std::abs(v[i]) >= d.tanh_saturated_mps) &
            (std::abs(v[i + 1]) >= d.tanh_saturated_mps)))
        t2 = detail::tanh_pair(detail::Double2{targ[i], targ[i + 1]});
      if (!((v[i] * v[i] >= d.stribeck_negligible_m2ps2) &
            (v[i + 1] * v[i + 1] >= d.stribeck_negligible_m2ps2)))
        e2 = detail::exp_pair(detail::Double2{earg[i], earg[i + 1]});
      th[i] = t2[0];
      th[i + 1] = t2[1];
      ex[i] = e2[0];
      ex[i + 1] = e2[1];
    }
    for (int i = 0; i < kN; ++i) {
      const bool saturated = std::abs(v[i]) >= d.tanh_saturated_mps;
      const bool negligible = v[i] * v[i] >= d.stribeck_negligible_m2ps2;
      const double sign = std::copysign(1.0, v[i]);
      const double t = saturated ? sign : th[i];
      const double peak_full = (p.static_friction_n - p.coulomb_friction_n) * ex[i];
      const double peak = negligible ? 0.0 : peak_full;
      const double level = p.coulomb_friction_n + peak;
      fr_force[i] = p.viscous_friction_n_s_per_m * v[i] + level * t;
      const double smooth = level * (1.0 - t * t) / vs;
      fr_slope[i] = p.viscous_friction_n_s_per_m + (saturated ? 0.0 : smooth);
    }
    // Chambers (b sees a's new pressure across the piston, as in step_impl), then the rod.
    for (int i = 0; i < kN; ++i) {
      const bool pos = xv[i] > 0.0, neg = xv[i] < 0.0;
      {
        const double in = open_pos[i] * fa[i], out_ = -(open_neg[i] * fa[i]);
        const double q =
            (pos ? in : out_) + cl * (ps - pa[i]) - cl * (pa[i] - pt) - ci * (pa[i] - pb[i]);
        const double dq = -(open_pos[i] + open_neg[i]) * dfa[i] - 2.0 * cl - ci;
        const double g = beta_a[i] / va[i];
        const double rate = g * (q - aa * v[i]);
        pa[i] += h * rate / (1.0 - h * g * dq);
      }
      {
        const double in = open_neg[i] * fb[i], out_ = -(open_pos[i] * fb[i]);
        const double q =
            (neg ? in : out_) + cl * (ps - pb[i]) - cl * (pb[i] - pt) + ci * (pa[i] - pb[i]);
        const double dq = -(open_pos[i] + open_neg[i]) * dfb[i] - 2.0 * cl - ci;
        const double g = beta_b[i] / vb[i];
        const double rate = g * (q + ab * v[i]);
        pb[i] += h * rate / (1.0 - h * g * dq);
      }
      pa[i] = clamp_sel(pa[i], 0.0, pmax);
      pb[i] = clamp_sel(pb[i], 0.0, pmax);
      // end_stop() as selects: at most one of the two ends is in contact.
      const double f_lo = kstop * (-x[i]) - cstop * v[i];
      const double over = x[i] - stroke;
      const double f_hi = kstop * over + cstop * v[i];
      // (| and & rather than || and &&: every comparison made, no branch for the vectoriser)
      const bool lo = x[i] < 0.0, hi = !lo & (over > 0.0);
      const bool lo_push = lo & (f_lo > 0.0), hi_push = hi & (f_hi > 0.0);
      const double st_force = lo_push ? f_lo : (hi_push ? -f_hi : 0.0);
      const double st_damping = lo_push | hi_push ? cstop : 0.0;
      const double force = pa[i] * aa - pb[i] * ab + load_force[i] - fr_force[i] + st_force;
      v[i] += h * force / (mass[i] + h * (fr_slope[i] + st_damping));
      len[i] += h * v[i];
      friction_force[i] = fr_force[i];
      stop_force[i] = st_force;
    }
  }

  for (int i = 0; i < kN; ++i) {
    if (!finite(xv[i]) || !finite(pa[i]) || !finite(pb[i]) || !finite(len[i]) || !finite(v[i])) {
      out[i] = actuator_output(p, s[i]);  // the state is left as it was
      out[i].status = ActuatorStatus::kNonFiniteState;
      continue;
    }
    s[i].spool = xv[i];
    s[i].pressure_a_pa = pa[i];
    s[i].pressure_b_pa = pb[i];
    s[i].length_m = len[i];
    s[i].velocity_mps = v[i];
    ActuatorOutput& o = out[i];
    o.length_m = len[i];
    o.velocity_mps = v[i];
    o.pressure_a_pa = pa[i];
    o.pressure_b_pa = pb[i];
    o.force_n = pa[i] * aa - pb[i] * ab;
    o.friction_force_n = friction_force[i];
    o.end_stop_force_n = stop_force[i];
    o.spool = xv[i];
    o.status = status[i];
  }
}

// The same step compiled twice: for AVX2 (where the CPU has it, rt::kUseAvx2) and for the
// baseline x86-64. The results are the same to the bit (tested with DRIVESIM_NO_AVX2=1 as well).
__attribute__((target("avx2"))) void six_strut_step_avx2(
    const ActuatorModel& m, std::array<HydraulicActuatorState, kActuatorCount>& s,
    const std::array<double, kActuatorCount>& command,
    const std::array<ActuatorLoad, kActuatorCount>& load, double dt_s,
    std::array<ActuatorOutput, kActuatorCount>& out) noexcept {
  six_strut_step(m, s, command, load, dt_s, out);
}
void six_strut_step_sse2(const ActuatorModel& m,
                         std::array<HydraulicActuatorState, kActuatorCount>& s,
                         const std::array<double, kActuatorCount>& command,
                         const std::array<ActuatorLoad, kActuatorCount>& load, double dt_s,
                         std::array<ActuatorOutput, kActuatorCount>& out) noexcept {
  six_strut_step(m, s, command, load, dt_s, out);
}

}  // namespace

void actuator_step(const ActuatorModel& m, std::array<HydraulicActuatorState, kActuatorCount>& s,
                   const std::array<double, kActuatorCount>& command,
                   const std::array<ActuatorLoad, kActuatorCount>& load, double dt_s,
                   std::array<ActuatorOutput, kActuatorCount>& out) noexcept {
  if (rt::kUseAvx2) {
    six_strut_step_avx2(m, s, command, load, dt_s, out);
  } else {
    six_strut_step_sse2(m, s, command, load, dt_s, out);
  }
}

// ---- Derived model ----------------------------------------------------------------------------

ActuatorConstants derive_actuator_constants(const HydraulicActuatorParams& p) noexcept {
  ActuatorConstants d{};
  d.area_a_m2 = cap_area_m2(p);
  d.area_b_m2 = rod_area_m2(p);
  d.valve_gain = valve_flow_gain(p);
  d.transition2_pa2 = p.valve_laminar_transition_pa * p.valve_laminar_transition_pa;
  d.spool_tau_s = 1.0 / (2.0 * kPi * p.valve_bandwidth_hz);
  d.min_length_m = p.min_length_m();
  {
    constexpr double kTick = 1e-3;  // the core's period, the step nearly every call makes
    int n = static_cast<int>(std::ceil(kTick / p.substep_s - 1e-9));
    n = std::clamp(n, 1, std::max(p.max_substeps, 1));
    d.tick_substep_s = kTick / n;
    d.tick_spool_decay = std::exp(-d.tick_substep_s / d.spool_tau_s);
  }
  // glibc's tanh returns exactly ±1 from |x| = 22 on (and rounds to it from ~19.1); the factor
  // keeps v/v_s ≥ 22 after the division's rounding.
  d.tanh_saturated_mps = 22.0 * (1.0 + 1e-12) * p.friction_smoothing_m_per_s;
  if (!(d.tanh_saturated_mps > 0.0)) d.tanh_saturated_mps = kInf;  // never skip
  // (p_static − p_coulomb)·exp(−v²/v_st²) < ulp(coulomb)/4 ⇒ coulomb + peak == coulomb.
  const double c = p.coulomb_friction_n;
  const double quarter_ulp = 0.25 * (std::nextafter(std::abs(c), kInf) - std::abs(c));
  const double diff = std::abs(p.static_friction_n - c);
  const double vst2 = p.stribeck_velocity_m_per_s * p.stribeck_velocity_m_per_s;
  if (diff == 0.0) {
    d.stribeck_negligible_m2ps2 = 0.0;
  } else if (vst2 > 0.0 && std::isfinite(vst2)) {
    // exp(−x) for x from 0 to ~745 is accurate to 1 ulp; 1 + 1e-9 and + 1 cover the roundings.
    d.stribeck_negligible_m2ps2 = vst2 * (std::log(diff / quarter_ulp) * (1.0 + 1e-9) + 1.0);
  } else {
    d.stribeck_negligible_m2ps2 = kInf;  // never skip
  }
  if (!(d.stribeck_negligible_m2ps2 >= 0.0)) d.stribeck_negligible_m2ps2 = kInf;
  return d;
}

namespace {

// dβ/dp of the exact formula (effective_bulk_modulus_pa), for the Hermite table [-].
double bulk_modulus_slope(const HydraulicActuatorParams& p, double p_pa) noexcept {
  const double p0 = p.atmospheric_pressure_pa;
  const double pabs = p_pa + p0;
  const double a0 = p.entrained_air_fraction;
  const double n = p.air_polytropic_index;
  const double g = a0 * std::pow(p0 / pabs, 1.0 / n);
  const double dg = -g / (n * pabs);
  const double x = g / (1.0 - a0 + g);
  const double dx = (1.0 - a0) / ((1.0 - a0 + g) * (1.0 - a0 + g)) * dg;
  const double inv = (1.0 - x) / p.oil_bulk_modulus_pa + x / (n * pabs);
  const double dinv = dx * (1.0 / (n * pabs) - 1.0 / p.oil_bulk_modulus_pa) - x / (n * pabs * pabs);
  return -dinv / (inv * inv);
}

}  // namespace

ActuatorModel make_actuator_model(const HydraulicActuatorParams& p) noexcept {
  ActuatorModel m;
  m.params = p;
  m.k = derive_actuator_constants(p);
  BulkModulusTable& t = m.bulk;
  t.built = false;
  const double p0 = p.atmospheric_pressure_pa;
  const double pmax = p.relief_pressure_pa;
  if (!(p.entrained_air_fraction > 0.0) || !(p0 > 0.0) || !(pmax > 0.0) || !std::isfinite(pmax))
    return m;  // β is the oil's constant (or the parameters are odd): the exact formula
  constexpr int n = BulkModulusTable::kIntervals;
  t.p_max_pa = pmax;
  t.p_atm_pa = p0;
  t.w0 = std::sqrt(p0);
  const double dw = (std::sqrt(pmax + p0) - t.w0) / n;
  t.inv_dw = 1.0 / dw;
  // Node i at w_i = w0 + i·dw, p_i = w_i² − p_atm; f(w) = β(p(w)), f'(w) = β'(p)·2w.
  auto node = [&](int i, double& f, double& fw) {
    const double w = i == n ? std::sqrt(pmax + p0) : t.w0 + i * dw;
    const double pr = i == 0 ? 0.0 : (i == n ? pmax : w * w - p0);
    f = effective_bulk_modulus_pa(p, pr);
    fw = bulk_modulus_slope(p, pr) * 2.0 * w * dw;  // per unit of the local coordinate
  };
  double f0, d0;
  node(0, f0, d0);
  for (int i = 0; i < n; ++i) {
    double f1, d1;
    node(i + 1, f1, d1);
    t.c[i] = {f0, d0, 3.0 * (f1 - f0) - 2.0 * d0 - d1, 2.0 * (f0 - f1) + d0 + d1};
    f0 = f1;
    d0 = d1;
  }
  t.built = true;
  return m;
}

double bulk_modulus_tabulated_pa(const ActuatorModel& m, double p_pa) noexcept {
  const BulkModulusTable& t = m.bulk;
  if (!t.built || !(p_pa >= 0.0 && p_pa <= t.p_max_pa))
    return effective_bulk_modulus_pa(m.params, p_pa);
  return table_lookup(t, p_pa);
}

// ---- Load mapping ----------------------------------------------------------------------------

namespace {
bool all_finite(const Matrix6d& m) noexcept { return m.allFinite(); }
bool all_finite(const Vector6d& v) noexcept { return v.allFinite(); }
}  // namespace

bool strut_forces(const Matrix6d& J, const Matrix6d& M, const Vector6d& gravity_wrench,
                  const Vector6d& pose_accel, Vector6d& forces_n) noexcept {
  forces_n.setZero();
  if (!all_finite(J) || !all_finite(M) || !all_finite(gravity_wrench) || !all_finite(pose_accel))
    return false;
  const Eigen::PartialPivLU<Matrix6d> lu(J.transpose());
  if (!(lu.rcond() > 1e-12)) return false;
  const Vector6d w = M * pose_accel + gravity_wrench;
  const Vector6d f = lu.solve(w);  // J^T·F = w
  if (!all_finite(f)) return false;
  forces_n = f;
  return true;
}

StrutLoads strut_loads(const Matrix6d& J, const Matrix6d& M, const Vector6d& gravity_wrench,
                       Matrix6d* j_inverse) noexcept {
  StrutLoads out;
  if (!all_finite(J) || !all_finite(M) || !all_finite(gravity_wrench)) return out;
  const Eigen::PartialPivLU<Matrix6d> lu(J);
  // X = J^{-1} column by column (Eigen's inverse() of a fixed 6×6 takes its general blocked
  // path, twice the cost of six vector solves).
  Matrix6d jinv;
  for (int i = 0; i < 6; ++i) jinv.col(i) = lu.solve(Vector6d::Unit(i));
  // With the inverse at hand the reciprocal condition number in the 1-norm is exact and cheap
  // (1/(‖J‖₁·‖J^{-1}‖₁)), where PartialPivLU::rcond() would estimate it at the cost of a
  // factorisation.
  const double norm_j = J.cwiseAbs().colwise().sum().maxCoeff();
  const double norm_jinv = jinv.cwiseAbs().colwise().sum().maxCoeff();
  if (!(1.0 / (norm_j * norm_jinv) > 1e-12)) return out;
  // diag(J^{-T}·M·J^{-1}): entry i is x_iᵀ·M·x_i with x_i column i of J^{-1}; the off-diagonal
  // entries are not used, so the second product is not formed.
  const Matrix6d mx = M * jinv;
  for (int i = 0; i < 6; ++i) out.effective_mass_kg[i] = jinv.col(i).dot(mx.col(i));
  const Vector6d f = jinv.transpose() * gravity_wrench;
  if (!all_finite(out.effective_mass_kg) || !all_finite(f)) {
    out.effective_mass_kg.setZero();
    return out;
  }
  out.force_n = -f;
  out.ok = true;
  if (j_inverse) *j_inverse = jinv;
  return out;
}

}  // namespace drivesim::motion
