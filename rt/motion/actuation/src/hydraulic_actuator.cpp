#include "drivesim/motion/hydraulic_actuator.hpp"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>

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
    const FrictionForce f = friction_tabulated(m, v);
    return Friction{f.force_n, f.slope_n_s_per_m};
  };
  return step_impl(m.params, m.k, beta, fric, s, command, load, dt_s);
}

// ---- Six actuators together -------------------------------------------------------------------

namespace {

// The six-strut step in explicit lanes (GCC's vector extensions): a Pack holds the struts as K
// native vectors of W lanes (AVX2: two of four, the last two lanes padding; SSE2: three of
// two), and each operation on a Pack is K adjacent instructions on independent values, so the
// long division and square-root chains of the K parts overlap. Every lane goes through
// step_impl's expressions in step_impl's order, both sides of every select computed, no FMA
// (the file is compiled with -ffp-contract=off and neither target has FMA anyway), so every
// lane gives step_impl's bits whatever the vector width.
typedef double Double2v __attribute__((vector_size(16)));
typedef double Double4v __attribute__((vector_size(32)));
typedef std::int64_t Mask2v __attribute__((vector_size(16)));
typedef std::int64_t Mask4v __attribute__((vector_size(32)));
typedef int Int2v __attribute__((vector_size(8)));
typedef int Int4v __attribute__((vector_size(16)));
template <class V>
struct Native;
template <>
struct Native<Double2v> {
  static constexpr int kWidth = 2;
  using Mask = Mask2v;
  using Index = Int2v;
};
template <>
struct Native<Double4v> {
  static constexpr int kWidth = 4;
  using Mask = Mask4v;
  using Index = Int4v;
};

template <class V, int K>
struct Pack {
  static constexpr int kWidth = Native<V>::kWidth, kLanes = K * kWidth;
  V part[K];
};
template <class V, int K>
struct MaskPack {
  typename Native<V>::Mask part[K];
};

// Part-wise operators: a Pack with a Pack or a scalar (the scalar in every lane).
#define DRIVESIM_PACK_OP(op)                                                                     \
  template <class V, int K>                                                                      \
  [[gnu::always_inline]] inline Pack<V, K> operator op(const Pack<V, K>& a,                      \
                                                       const Pack<V, K>& b) noexcept {           \
    Pack<V, K> r;                                                                                \
    for (int k = 0; k < K; ++k) r.part[k] = a.part[k] op b.part[k];                              \
    return r;                                                                                    \
  }                                                                                              \
  template <class V, int K>                                                                      \
  [[gnu::always_inline]] inline Pack<V, K> operator op(const Pack<V, K>& a, double b) noexcept { \
    Pack<V, K> r;                                                                                \
    for (int k = 0; k < K; ++k) r.part[k] = a.part[k] op b;                                      \
    return r;                                                                                    \
  }                                                                                              \
  template <class V, int K>                                                                      \
  [[gnu::always_inline]] inline Pack<V, K> operator op(double a, const Pack<V, K>& b) noexcept { \
    Pack<V, K> r;                                                                                \
    for (int k = 0; k < K; ++k) r.part[k] = a op b.part[k];                                      \
    return r;                                                                                    \
  }
DRIVESIM_PACK_OP(+)
DRIVESIM_PACK_OP(-)
DRIVESIM_PACK_OP(*)
DRIVESIM_PACK_OP(/)
#undef DRIVESIM_PACK_OP
#define DRIVESIM_PACK_CMP(op)                                                              \
  template <class V, int K>                                                                \
  [[gnu::always_inline]] inline MaskPack<V, K> operator op(const Pack<V, K>& a,            \
                                                           const Pack<V, K>& b) noexcept { \
    MaskPack<V, K> r;                                                                      \
    for (int k = 0; k < K; ++k) r.part[k] = a.part[k] op b.part[k];                        \
    return r;                                                                              \
  }                                                                                        \
  template <class V, int K>                                                                \
  [[gnu::always_inline]] inline MaskPack<V, K> operator op(const Pack<V, K>& a,            \
                                                           double b) noexcept {            \
    MaskPack<V, K> r;                                                                      \
    for (int k = 0; k < K; ++k) r.part[k] = a.part[k] op b;                                \
    return r;                                                                              \
  }
DRIVESIM_PACK_CMP(<)
DRIVESIM_PACK_CMP(>)
DRIVESIM_PACK_CMP(>=)
#undef DRIVESIM_PACK_CMP
template <class V, int K>
[[gnu::always_inline]] inline Pack<V, K> operator-(const Pack<V, K>& a) noexcept {
  Pack<V, K> r;
  for (int k = 0; k < K; ++k) r.part[k] = -a.part[k];
  return r;
}
template <class V, int K>
[[gnu::always_inline]] inline Pack<V, K>& operator+=(Pack<V, K>& a, const Pack<V, K>& b) noexcept {
  a = a + b;
  return a;
}
template <class V, int K>
[[gnu::always_inline]] inline MaskPack<V, K> operator&(const MaskPack<V, K>& a,
                                                       const MaskPack<V, K>& b) noexcept {
  MaskPack<V, K> r;
  for (int k = 0; k < K; ++k) r.part[k] = a.part[k] & b.part[k];
  return r;
}
template <class V, int K>
[[gnu::always_inline]] inline MaskPack<V, K> operator|(const MaskPack<V, K>& a,
                                                       const MaskPack<V, K>& b) noexcept {
  MaskPack<V, K> r;
  for (int k = 0; k < K; ++k) r.part[k] = a.part[k] | b.part[k];
  return r;
}
template <class V, int K>
[[gnu::always_inline]] inline MaskPack<V, K> operator~(const MaskPack<V, K>& a) noexcept {
  MaskPack<V, K> r;
  for (int k = 0; k < K; ++k) r.part[k] = ~a.part[k];
  return r;
}
// m ? a : b per lane (both computed, as the scalar step's selects).
template <class V, int K>
[[gnu::always_inline]] inline Pack<V, K> sel(const MaskPack<V, K>& m, const Pack<V, K>& a,
                                             const Pack<V, K>& b) noexcept {
  Pack<V, K> r;
  for (int k = 0; k < K; ++k) r.part[k] = m.part[k] ? a.part[k] : b.part[k];
  return r;
}
template <class P>
[[gnu::always_inline]] inline P splat(double x) noexcept {
  P r;
  for (auto& v : r.part)
    for (int j = 0; j < P::kWidth; ++j) v[j] = x;
  return r;
}
template <class P>
[[gnu::always_inline]] inline P load(const double* p) noexcept {
  P r;
  std::memcpy(r.part, p, sizeof r.part);
  return r;
}
template <class P>
[[gnu::always_inline]] inline void store(double* p, const P& x) noexcept {
  std::memcpy(p, x.part, sizeof x.part);
}
template <class V, int K>
[[gnu::always_inline]] inline Pack<V, K> sqrt(const Pack<V, K>& x) noexcept {
  Pack<V, K> r;
  for (int k = 0; k < K; ++k)
    for (int j = 0; j < Pack<V, K>::kWidth; ++j)
      r.part[k][j] = std::sqrt(x.part[k][j]);  // one sqrtpd a part (-fno-math-errno)
  return r;
}
// std::abs(x) and std::copysign(1.0, x) on the bits (what they do).
template <class V, int K>
[[gnu::always_inline]] inline Pack<V, K> abs(const Pack<V, K>& x) noexcept {
  using Mv = typename Native<V>::Mask;
  Pack<V, K> r;
  for (int k = 0; k < K; ++k)
    r.part[k] = reinterpret_cast<V>(reinterpret_cast<Mv>(x.part[k]) & INT64_MAX);
  return r;
}
template <class V, int K>
[[gnu::always_inline]] inline Pack<V, K> sign_of(const Pack<V, K>& x) noexcept {
  using Mv = typename Native<V>::Mask;
  const Mv one = reinterpret_cast<Mv>(splat<Pack<V, 1>>(1.0).part[0]);
  Pack<V, K> r;
  for (int k = 0; k < K; ++k)
    r.part[k] = reinterpret_cast<V>((reinterpret_cast<Mv>(x.part[k]) & INT64_MIN) | one);
  return r;
}
// std::clamp(x, lo, hi) as selects (the value std::clamp returns).
template <class P>
[[gnu::always_inline]] inline P clamp(const P& x, const P& lo, const P& hi) noexcept {
  const P a = sel(x < lo, lo, x);
  return sel(hi < x, hi, a);
}

// The struts of one step in structure-of-arrays form, padded to eight lanes (lanes 6 and 7
// repeat strut 5, so they are as valid as a real strut and are never written back).
constexpr int kPadded = 8;
struct SixStrutLanes {
  alignas(64) double u[kPadded], mass[kPadded], load_force[kPadded];
  alignas(64) double xv[kPadded], pa[kPadded], pb[kPadded], len[kPadded], v[kPadded];
  alignas(64) double friction_force[kPadded], stop_force[kPadded];
};

// The rows (c0, c1, c2, c3) of a Hermite table at one native vector's indices, transposed into
// the four coefficient vectors over the lanes (four 32-byte loads and eight shuffles for four
// lanes instead of sixteen scalar loads).
template <class V, class Index>
[[gnu::always_inline]] inline void table_rows(const std::array<double, 4>* rows, Index i,
                                              V (&c)[4]) noexcept {
  const auto row = [rows](int k) noexcept {
    Double4v r;
    std::memcpy(&r, rows[static_cast<std::size_t>(k)].data(), sizeof r);
    return r;
  };
  if constexpr (Native<V>::kWidth == 2) {
    const Double4v r0 = row(i[0]), r1 = row(i[1]);
    c[0] = __builtin_shufflevector(r0, r1, 0, 4);
    c[1] = __builtin_shufflevector(r0, r1, 1, 5);
    c[2] = __builtin_shufflevector(r0, r1, 2, 6);
    c[3] = __builtin_shufflevector(r0, r1, 3, 7);
  } else {
    static_assert(Native<V>::kWidth == 4);
    const Double4v r0 = row(i[0]), r1 = row(i[1]), r2 = row(i[2]), r3 = row(i[3]);
    const Double4v t0 = __builtin_shufflevector(r0, r1, 0, 4, 2, 6);
    const Double4v t1 = __builtin_shufflevector(r0, r1, 1, 5, 3, 7);
    const Double4v t2 = __builtin_shufflevector(r2, r3, 0, 4, 2, 6);
    const Double4v t3 = __builtin_shufflevector(r2, r3, 1, 5, 3, 7);
    c[0] = __builtin_shufflevector(t0, t2, 0, 1, 4, 5);
    c[1] = __builtin_shufflevector(t1, t3, 0, 1, 4, 5);
    c[2] = __builtin_shufflevector(t0, t2, 2, 3, 6, 7);
    c[3] = __builtin_shufflevector(t1, t3, 2, 3, 6, 7);
  }
}

// β from the table for chambers whose pressures are inside its range (table_lookup() in
// lanes): the index in lanes, each lane's four coefficients loaded as one row and transposed
// into four coefficient vectors. A NaN pressure reads row 0 and stays NaN (the step then
// rejects its state).
template <class V, int K>
[[gnu::always_inline]] inline Pack<V, K> table_lookup_lanes(const BulkModulusTable& t,
                                                            const Pack<V, K>& pr) noexcept {
  using P = Pack<V, K>;
  using Index = typename Native<V>::Index;
  const P s = (sqrt(pr + t.p_atm_pa) - t.w0) * t.inv_dw;
  // s ≥ 0 here (sqrt is monotonic and p ≥ 0); only p = p_max lands on the last node.
  const P s0 = sel(s >= 0.0, s, splat<P>(0.0));  // (a NaN to 0: an index in the table)
  P c0, c1, c2, c3, fi;
  for (int k = 0; k < K; ++k) {
    Index i = __builtin_convertvector(s0.part[k], Index);
    i = i < BulkModulusTable::kIntervals - 1 ? i : BulkModulusTable::kIntervals - 1;
    fi.part[k] = __builtin_convertvector(i, V);
    V c[4];
    table_rows<V>(t.c.data(), i, c);
    c0.part[k] = c[0];
    c1.part[k] = c[1];
    c2.part[k] = c[2];
    c3.part[k] = c[3];
  }
  const P x = s - fi;
  return c0 + x * (c1 + x * (c2 + x * c3));
}

// friction_tabulated() in lanes (the same expressions): the index in lanes, each lane's four
// coefficients of both tables loaded as rows and transposed.
template <class V, int K>
[[gnu::always_inline]] inline void friction_lanes(const ActuatorModel& m, const Pack<V, K>& v,
                                                  Pack<V, K>& force, Pack<V, K>& slope) noexcept {
  using P = Pack<V, K>;
  using Index = typename Native<V>::Index;
  const FrictionTable& t = m.friction;
  const HydraulicActuatorParams& p = m.params;
  const P zero = splat<P>(0.0);
  const P av = abs(v);
  const auto outside = (av >= m.k.tanh_saturated_mps) & (v * v >= m.k.stribeck_negligible_m2ps2);
  const P s = sel(av < t.v_split, av * t.inv_h1,
                  static_cast<double>(FrictionTable::kFine) + (av - t.v_split) * t.inv_h2);
  constexpr double kLast = FrictionTable::kIntervals - 1;
  const P s0 = sel(s >= 0.0, s, zero);  // (a NaN to 0)
  const P s1 = sel(s0 < kLast, s0, splat<P>(kLast));
  P n, sl;
  for (int k = 0; k < K; ++k) {
    const Index i = __builtin_convertvector(s1.part[k], Index);
    const V x = s.part[k] - __builtin_convertvector(i, V);
    V c[2][4];
    table_rows<V>(t.force.data(), i, c[0]);
    table_rows<V>(t.slope.data(), i, c[1]);
    n.part[k] = c[0][0] + x * (c[0][1] + x * (c[0][2] + x * c[0][3]));
    sl.part[k] = c[1][0] + x * (c[1][1] + x * (c[1][2] + x * c[1][3]));
  }
  const P sign = sign_of(v);
  force = p.viscous_friction_n_s_per_m * v + sel(outside, p.coulomb_friction_n * sign, sign * n);
  slope = p.viscous_friction_n_s_per_m + sel(outside, zero, sl);
}

// One sub-step h for the struts in the Pack (step_impl's loop body). in_table: every chamber's
// pressure was inside the β table's range on entry, so it stays inside (the sub-steps clamp the
// pressures to [0, relief], the table's range) and bulk_modulus_tabulated_pa's check is not
// needed; otherwise each chamber takes it. Either way each gets its bits.
template <class P>
[[gnu::always_inline]] inline void substep_lanes(const ActuatorModel& m, SixStrutLanes& a, double h,
                                                 double spool_decay, bool in_table) noexcept {
  const HydraulicActuatorParams& p = m.params;
  const ActuatorConstants& d = m.k;
  const P zero = splat<P>(0.0);
  const double ps = p.supply_pressure_pa, pt = p.tank_pressure_pa;
  const double cl = p.valve_leakage_m3_per_s_pa, ci = p.piston_leakage_m3_per_s_pa;
  const P pmax = splat<P>(p.relief_pressure_pa), stroke = splat<P>(p.stroke_m);
  const double aa = d.area_a_m2, ab = d.area_b_m2, gain = d.valve_gain;
  const double ptr2 = d.transition2_pa2;
  const double kstop = p.end_stop_stiffness_n_per_m, cstop = p.end_stop_damping_n_s_per_m;
  const P u = load<P>(a.u), mass = load<P>(a.mass), load_force = load<P>(a.load_force);
  P xv = load<P>(a.xv), pa = load<P>(a.pa), pb = load<P>(a.pb), len = load<P>(a.len);
  P v = load<P>(a.v);

  // Friction at the old velocity: friction_tabulated()'s expressions in lanes, or friction()
  // lane by lane without a table.
  P fr_force, fr_slope;
  if (m.friction.built) {
    friction_lanes(m, v, fr_force, fr_slope);
  } else {
    for (int k = 0; k < static_cast<int>(std::size(v.part)); ++k) {
      for (int j = 0; j < P::kWidth; ++j) {
        const Friction f = friction(p, d, v.part[k][j]);
        fr_force.part[k][j] = f.force;
        fr_slope.part[k][j] = f.slope;
      }
    }
  }

  // Spool, openings, volumes and the two open edges' characteristics (orifice() inlined).
  xv = u + (xv - u) * spool_decay;
  const auto pos = xv > 0.0, neg = xv < 0.0;
  const P open_pos = sel(pos, gain * xv, zero);
  const P open_neg = sel(neg, -gain * xv, zero);
  const P x = len - d.min_length_m;
  const P xc = clamp(x, zero, stroke);
  const P va = p.dead_volume_a_m3 + aa * xc;
  const P vb = p.dead_volume_b_m3 + ab * (stroke - xc);
  const P dpa = sel(pos, ps - pa, pa - pt);
  const P dpb = sel(pos, pb - pt, ps - pb);
  const P sa = dpa * dpa + ptr2, sb = dpb * dpb + ptr2;
  const P ra = sqrt(sqrt(sa)), rb = sqrt(sqrt(sb));
  const auto open = pos | neg;  // a closed spool: no orifice flow (step_impl's {0, 0})
  const P fa = sel(open, dpa / ra, zero),
          dfa = sel(open, (0.5 * dpa * dpa + ptr2) / (sa * ra), zero);
  const P fb = sel(open, dpb / rb, zero),
          dfb = sel(open, (0.5 * dpb * dpb + ptr2) / (sb * rb), zero);

  // β at the old pressures.
  P beta_a, beta_b;
  if (in_table) {
    beta_a = table_lookup_lanes(m.bulk, pa);
    beta_b = table_lookup_lanes(m.bulk, pb);
  } else {
    for (int k = 0; k < static_cast<int>(std::size(pa.part)); ++k) {
      for (int j = 0; j < P::kWidth; ++j) {
        beta_a.part[k][j] = bulk_modulus_tabulated_pa(m, pa.part[k][j]);
        beta_b.part[k][j] = bulk_modulus_tabulated_pa(m, pb.part[k][j]);
      }
    }
  }

  // Chambers (b sees a's new pressure across the piston, as in step_impl), then the rod.
  {
    const P q = sel(pos, open_pos * fa, -(open_neg * fa)) + cl * (ps - pa) - cl * (pa - pt) -
                ci * (pa - pb);
    const P dq = -(open_pos + open_neg) * dfa - 2.0 * cl - ci;
    const P g = beta_a / va;
    const P rate = g * (q - aa * v);
    pa += h * rate / (1.0 - h * g * dq);
  }
  {
    const P q = sel(neg, open_neg * fb, -(open_pos * fb)) + cl * (ps - pb) - cl * (pb - pt) +
                ci * (pa - pb);
    const P dq = -(open_pos + open_neg) * dfb - 2.0 * cl - ci;
    const P g = beta_b / vb;
    const P rate = g * (q + ab * v);
    pb += h * rate / (1.0 - h * g * dq);
  }
  pa = clamp(pa, zero, pmax);
  pb = clamp(pb, zero, pmax);
  // end_stop() as selects: at most one of the two ends is in contact.
  const P f_lo = kstop * (-x) - cstop * v;
  const P over = x - stroke;
  const P f_hi = kstop * over + cstop * v;
  const auto lo = x < 0.0, hi = ~lo & (over > 0.0);
  const auto lo_push = lo & (f_lo > 0.0), hi_push = hi & (f_hi > 0.0);
  const P st_force = sel(lo_push, f_lo, sel(hi_push, -f_hi, zero));
  const P st_damping = sel(lo_push | hi_push, splat<P>(cstop), zero);
  const P force = pa * aa - pb * ab + load_force - fr_force + st_force;
  v += h * force / (mass + h * (fr_slope + st_damping));
  len += h * v;
  store(a.xv, xv);
  store(a.pa, pa);
  store(a.pb, pb);
  store(a.len, len);
  store(a.v, v);
  store(a.friction_force, fr_force);
  store(a.stop_force, st_force);
}

// The sub-step of step_impl above, for the six struts at once: the entry checks and the exit
// strut by strut, the sub-steps in lane groups (Groups: the widths, e.g. 4 then 2 for AVX2).
template <class P>
[[gnu::always_inline]] inline void six_strut_step(
    const ActuatorModel& m, std::array<HydraulicActuatorState, kActuatorCount>& s,
    const std::array<double, kActuatorCount>& command,
    const std::array<ActuatorLoad, kActuatorCount>& load, double dt_s,
    std::array<ActuatorOutput, kActuatorCount>& out) noexcept {
  constexpr int kN = kActuatorCount;
  static_assert(kN % 2 == 0, "the friction goes by pairs of struts");
  static_assert(P::kLanes >= kN && P::kLanes <= kPadded, "a Pack holds the six struts");
  const HydraulicActuatorParams& p = m.params;
  const ActuatorConstants& d = m.k;
  if (!(dt_s > 0.0) || !finite(dt_s)) {
    for (int i = 0; i < kN; ++i) {
      out[i] = actuator_output(p, s[i]);
      out[i].status = ActuatorStatus::kNonFiniteInput;
    }
    return;
  }
  SixStrutLanes a;
  ActuatorStatus status[kN];
  for (int i = 0; i < kPadded; ++i) {
    const int si = std::min(i, kN - 1);  // the padding lanes repeat strut 5
    if (i < kN) status[i] = ActuatorStatus::kOk;
    double c = command[si];
    if (!finite(c)) {
      c = 0.0;
      if (i < kN) status[i] = ActuatorStatus::kNonFiniteInput;
    }
    double lm = load[si].effective_mass_kg, lf = load[si].force_n;
    if (!finite(lm) || !finite(lf)) {
      lm = 0.0;
      lf = 0.0;
      if (i < kN) status[i] = ActuatorStatus::kNonFiniteInput;
    }
    a.u[i] = std::clamp(c, -1.0, 1.0);
    a.mass[i] = p.rod_mass_kg + std::max(lm, 0.0);
    a.load_force[i] = lf;
    a.xv[i] = s[si].spool;
    a.pa[i] = s[si].pressure_a_pa;
    a.pb[i] = s[si].pressure_b_pa;
    a.len[i] = s[si].length_m;
    a.v[i] = s[si].velocity_mps;
    a.friction_force[i] = a.stop_force[i] = 0.0;
  }
  int n = static_cast<int>(std::ceil(dt_s / p.substep_s - 1e-9));
  n = std::clamp(n, 1, std::max(p.max_substeps, 1));
  const double h = dt_s / n;
  const double spool_decay =
      h == d.tick_substep_s ? d.tick_spool_decay : std::exp(-h / d.spool_tau_s);
  // The β table's range check once for the step (see substep_lanes).
  const BulkModulusTable& tab = m.bulk;
  bool in_table = tab.built && tab.p_max_pa >= p.relief_pressure_pa;
  for (int i = 0; i < kN; ++i)
    in_table &=
        (a.pa[i] >= 0.0) & (a.pa[i] <= tab.p_max_pa) & (a.pb[i] >= 0.0) & (a.pb[i] <= tab.p_max_pa);
  for (int k = 0; k < n; ++k) {
    substep_lanes<P>(m, a, h, spool_decay, in_table);
  }

  const double aa = d.area_a_m2, ab = d.area_b_m2;
  for (int i = 0; i < kN; ++i) {
    if (!finite(a.xv[i]) || !finite(a.pa[i]) || !finite(a.pb[i]) || !finite(a.len[i]) ||
        !finite(a.v[i])) {
      out[i] = actuator_output(p, s[i]);  // the state is left as it was
      out[i].status = ActuatorStatus::kNonFiniteState;
      continue;
    }
    s[i].spool = a.xv[i];
    s[i].pressure_a_pa = a.pa[i];
    s[i].pressure_b_pa = a.pb[i];
    s[i].length_m = a.len[i];
    s[i].velocity_mps = a.v[i];
    ActuatorOutput& o = out[i];
    o.length_m = a.len[i];
    o.velocity_mps = a.v[i];
    o.pressure_a_pa = a.pa[i];
    o.pressure_b_pa = a.pb[i];
    o.force_n = a.pa[i] * aa - a.pb[i] * ab;
    o.friction_force_n = a.friction_force[i];
    o.end_stop_force_n = a.stop_force[i];
    o.spool = a.xv[i];
    o.status = status[i];
  }
}

// The same step compiled twice: for AVX2 (where the CPU has it, rt::kUseAvx2; two 4-lane
// vectors) and for the baseline x86-64 (three 2-lane vectors). The results are the same to the
// bit (tested with DRIVESIM_NO_AVX2=1 as well).
__attribute__((target("avx2"))) void six_strut_step_avx2(
    const ActuatorModel& m, std::array<HydraulicActuatorState, kActuatorCount>& s,
    const std::array<double, kActuatorCount>& command,
    const std::array<ActuatorLoad, kActuatorCount>& load, double dt_s,
    std::array<ActuatorOutput, kActuatorCount>& out) noexcept {
  six_strut_step<Pack<Double4v, 2>>(m, s, command, load, dt_s, out);
}
void six_strut_step_sse2(const ActuatorModel& m,
                         std::array<HydraulicActuatorState, kActuatorCount>& s,
                         const std::array<double, kActuatorCount>& command,
                         const std::array<ActuatorLoad, kActuatorCount>& load, double dt_s,
                         std::array<ActuatorOutput, kActuatorCount>& out) noexcept {
  six_strut_step<Pack<Double2v, 3>>(m, s, command, load, dt_s, out);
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

namespace {

// The friction table (FrictionTable): nodes of N(|v|) = level·tanh(|v|/v_s) and
// S(|v|) = level·(1 − tanh²)/v_s with their exact slopes (libm), Hermite per interval.
void build_friction_table(ActuatorModel& m) noexcept {
  const HydraulicActuatorParams& p = m.params;
  FrictionTable& t = m.friction;
  t.built = false;
  const double vs = p.friction_smoothing_m_per_s, vst = p.stribeck_velocity_m_per_s;
  const double tsat = m.k.tanh_saturated_mps, sneg = m.k.stribeck_negligible_m2ps2;
  if (!(vs > 0.0) || !(vst > 0.0) || !finite(tsat) || !finite(sneg) || !(sneg >= 0.0)) return;
  // Beyond v_max both cut-offs hold (sqrt rounded up a step, so v² ≥ sneg there).
  t.v_max = std::max(tsat, std::nextafter(std::sqrt(sneg), kInf));
  t.v_split = std::min(8.0 * vs, 0.5 * t.v_max);
  t.inv_h1 = FrictionTable::kFine / t.v_split;
  t.inv_h2 = FrictionTable::kCoarse / (t.v_max - t.v_split);
  const double fc = p.coulomb_friction_n, dfs = p.static_friction_n - p.coulomb_friction_n;
  struct Node {
    double n, dn, s, ds;
  };
  const auto node = [&](double v) noexcept {
    const double th = std::tanh(v / vs), e = std::exp(-(v * v) / (vst * vst));
    const double level = fc + dfs * e, dlevel = dfs * e * (-2.0 * v / (vst * vst));
    const double sech2 = 1.0 - th * th;
    return Node{level * th, dlevel * th + level * sech2 / vs, level * sech2 / vs,
                dlevel * sech2 / vs - level * 2.0 * th * sech2 / (vs * vs)};
  };
  const auto fill = [&t](int i, const Node& a, const Node& b, double h) noexcept {
    const auto hermite = [h](double f0, double d0, double f1, double d1) noexcept {
      return std::array<double, 4>{f0, h * d0, 3.0 * (f1 - f0) - 2.0 * h * d0 - h * d1,
                                   2.0 * (f0 - f1) + h * d0 + h * d1};
    };
    t.force[static_cast<std::size_t>(i)] = hermite(a.n, a.dn, b.n, b.dn);
    t.slope[static_cast<std::size_t>(i)] = hermite(a.s, a.ds, b.s, b.ds);
  };
  const double h1 = t.v_split / FrictionTable::kFine;
  const double h2 = (t.v_max - t.v_split) / FrictionTable::kCoarse;
  Node a = node(0.0);
  for (int i = 0; i < FrictionTable::kFine; ++i) {
    const Node b = node(i + 1 == FrictionTable::kFine ? t.v_split : (i + 1) * h1);
    fill(i, a, b, h1);
    a = b;
  }
  for (int j = 0; j < FrictionTable::kCoarse; ++j) {
    const Node b = node(j + 1 == FrictionTable::kCoarse ? t.v_max : t.v_split + (j + 1) * h2);
    fill(FrictionTable::kFine + j, a, b, h2);
    a = b;
  }
  t.built = true;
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
  build_friction_table(m);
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

FrictionForce friction_tabulated(const ActuatorModel& m, double v) noexcept {
  const FrictionTable& t = m.friction;
  const HydraulicActuatorParams& p = m.params;
  if (!t.built) {
    const Friction f = friction(p, m.k, v);
    return {f.force, f.slope};
  }
  // The same expressions as friction_lanes() (the six-strut step), so both give the same bits.
  const double av = std::abs(v);
  const bool outside = (av >= m.k.tanh_saturated_mps) & (v * v >= m.k.stribeck_negligible_m2ps2);
  const double s = av < t.v_split
                       ? av * t.inv_h1
                       : static_cast<double>(FrictionTable::kFine) + (av - t.v_split) * t.inv_h2;
  constexpr double kLast = FrictionTable::kIntervals - 1;
  const double s0 = s >= 0.0 ? s : 0.0;  // (a NaN to 0)
  const double s1 = s0 < kLast ? s0 : kLast;
  const int i = static_cast<int>(s1);
  const double x = s - i;
  const std::array<double, 4>& cf = t.force[static_cast<std::size_t>(i)];
  const std::array<double, 4>& cs = t.slope[static_cast<std::size_t>(i)];
  const double n = cf[0] + x * (cf[1] + x * (cf[2] + x * cf[3]));
  const double sl = cs[0] + x * (cs[1] + x * (cs[2] + x * cs[3]));
  const double sign = std::copysign(1.0, v);
  FrictionForce o;
  o.force_n = p.viscous_friction_n_s_per_m * v + (outside ? p.coulomb_friction_n * sign : sign * n);
  o.slope_n_s_per_m = p.viscous_friction_n_s_per_m + (outside ? 0.0 : sl);
  return o;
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

namespace {

// What strut_loads() computes, on plain arrays so that the compiler vectorises the row
// operations (an AVX2 variant measured no faster):
// - J^{-1} by Gauss–Jordan elimination with partial pivoting on [Jᵀ | I], whose rows are J's
//   columns as Eigen stores them: one pass over six 12-wide rows instead of a factorisation
//   through Eigen's run-time-sized kernel and six solves. The right half ends as (Jᵀ)^{-1}, whose
//   rows are J^{-1}'s columns x_i, again in Eigen's order;
// - the exact 1-norm reciprocal condition number 1/(‖J‖₁·‖J^{-1}‖₁) (PartialPivLU::rcond() would
//   estimate it at the cost of a factorisation);
// - diag(J^{-T}·M·J^{-1}): entry i is x_iᵀ·M·x_i (the off-diagonal entries are not used, so the
//   second product is not formed), and J^{-T}·g: entry i is x_iᵀ·g.
// False when a pivot is zero or not finite, or the condition number is below 1e-12.
struct LoadsCore {
  alignas(32) double x[6][6];  // x[i] = column i of J^{-1}
  alignas(32) double mass[6];
  alignas(32) double force[6];  // J^{-T}·g
};
bool loads_core(const Matrix6d& J, const Matrix6d& M, const Vector6d& g, LoadsCore& o) noexcept {
  alignas(32) double a[6][12];
  double norm_j = 0.0;
  for (int r = 0; r < 6; ++r) {
    double sum = 0.0;  // column r of J: the 1-norm's column sum
    for (int c = 0; c < 6; ++c) {
      a[r][c] = J(c, r);
      a[r][6 + c] = r == c ? 1.0 : 0.0;
      sum += std::abs(a[r][c]);
    }
    norm_j = std::max(norm_j, sum);
  }
  for (int c = 0; c < 6; ++c) {
    int p = c;
    double best = std::abs(a[c][c]);
    for (int r = c + 1; r < 6; ++r) {
      const double m = std::abs(a[r][c]);
      if (m > best) {
        best = m;
        p = r;
      }
    }
    if (!(best > 0.0) || !finite(best)) return false;
    if (p != c) {
      for (int k = 0; k < 12; ++k) std::swap(a[c][k], a[p][k]);
    }
    const double inv = 1.0 / a[c][c];
    for (int k = 0; k < 12; ++k) a[c][k] *= inv;
    for (int r = 0; r < 6; ++r) {
      if (r == c) continue;
      const double f = a[r][c];
      for (int k = 0; k < 12; ++k) a[r][k] -= f * a[c][k];
    }
  }
  double norm_jinv = 0.0;
  for (int i = 0; i < 6; ++i) {
    double sum = 0.0;
    for (int k = 0; k < 6; ++k) {
      o.x[i][k] = a[i][6 + k];
      sum += std::abs(o.x[i][k]);
    }
    norm_jinv = std::max(norm_jinv, sum);
  }
  if (!(1.0 / (norm_j * norm_jinv) > 1e-12)) return false;
  for (int i = 0; i < 6; ++i) {
    alignas(32) double y[6];  // M·x_i, M column by column
    for (int r = 0; r < 6; ++r) y[r] = M(r, 0) * o.x[i][0];
    for (int k = 1; k < 6; ++k)
      for (int r = 0; r < 6; ++r) y[r] += M(r, k) * o.x[i][k];
    double mass = o.x[i][0] * y[0], force = o.x[i][0] * g[0];
    for (int r = 1; r < 6; ++r) {
      mass += o.x[i][r] * y[r];
      force += o.x[i][r] * g[r];
    }
    o.mass[i] = mass;
    o.force[i] = force;
  }
  return true;
}

}  // namespace

StrutLoads strut_loads(const Matrix6d& J, const Matrix6d& M, const Vector6d& gravity_wrench,
                       Matrix6d* j_inverse) noexcept {
  StrutLoads out;
  // all_finite of the three without the early exits: x·0 is 0 for a finite x and NaN otherwise,
  // so the sum is 0 exactly when every entry is finite (the same answer).
  const double z =
      (J.array() * 0.0).sum() + (M.array() * 0.0).sum() + (gravity_wrench.array() * 0.0).sum();
  if (!(z == 0.0)) return out;
  LoadsCore core;
  if (!loads_core(J, M, gravity_wrench, core)) return out;
  for (int i = 0; i < 6; ++i) {
    out.effective_mass_kg[i] = core.mass[i];
    out.force_n[i] = -core.force[i];
  }
  if (!((out.effective_mass_kg.array() * 0.0).sum() + (out.force_n.array() * 0.0).sum() == 0.0)) {
    out.effective_mass_kg.setZero();
    out.force_n.setZero();
    return out;
  }
  out.ok = true;
  if (j_inverse) {
    for (int c = 0; c < 6; ++c)
      for (int r = 0; r < 6; ++r) (*j_inverse)(r, c) = core.x[c][r];
  }
  return out;
}

}  // namespace drivesim::motion
