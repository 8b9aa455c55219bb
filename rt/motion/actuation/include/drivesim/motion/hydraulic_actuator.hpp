#pragma once
// Hydraulic servo actuator: one strut of the Stewart platform as the simulated servo DAQ runs it.
// Pure step over constant parameters and a mutable state: no allocation, no I/O, no clock, no
// exceptions (rt-safe). See docs/motion/actuation.md for the equations and the stability argument.
//
// Model (one single-rod cylinder with a four-way, critically centred servo valve):
//   spool      τ·ẋv = clamp(u, −1, 1) − xv,  τ = 1/(2π·bandwidth)     (first order, saturated;
//              integrated exactly, so xv stays inside [−1, 1])
//   orifices   q = Cd·w·(|xv|·x_max)·sign(Δp)·sqrt(2|Δp|/ρ) on the two open edges, plus a laminar
//              leakage c_leak·Δp on all four edges (well-posed at xv = 0: the null pressures are
//              (p_s + p_t)/2); near Δp = 0 the square root turns laminar below p_transition so
//              its slope stays finite
//   chambers   ṗ_a = β(p_a)/V_a(x)·(q_a − A_a·ẋ),  ṗ_b = β(p_b)/V_b(x)·(q_b + A_b·ẋ),
//              β(p): oil bulk modulus derated by entrained air (polytropic gas in the oil),
//              pressures bounded to [0, relief] (anti-cavitation check valves from the tank
//              line, cross-port relief valves; both ideal)
//   mechanics  (m_rod + m_load)·ẍ = p_a·A_a − p_b·A_b + F_load − F_friction(ẋ) + F_end_stop
//              friction: viscous + Coulomb with a Stribeck (break-away) peak, smoothed by tanh;
//              end stops: stiff spring-dampers at both ends of the stroke (push only)
//   sub-steps  the step splits dt into ceil(dt / substep) sub-steps; inside one: exact spool,
//              linearly-implicit pressures, linearly-implicit velocity, then position
//              (symplectic ordering). Stable for ω_max·h < 2; the loader demands ≤ 0.5.
//
// Sign convention: the strut length grows when the rod extends; the cap-side chamber (a) extends
// it; a positive command opens supply → a and b → tank; F_load is the external force along the
// strut, positive extending (a payload resting on the platform gives a negative F_load).

#include <Eigen/Core>
#include <array>
#include <cstdint>

namespace drivesim::config {
class TableReader;
}

namespace drivesim::motion {

inline constexpr int kActuatorCount = 6;

struct HydraulicActuatorParams {
  // Geometry: strut length = min_length + piston position; neutral at mid-stroke.
  double neutral_length_m = 1.30;    // strut length at mid-stroke [m]
  double stroke_m = 0.50;            // piston stroke between the end stops [m]
  double bore_diameter_m = 0.040;    // piston [m]
  double rod_diameter_m = 0.025;     // rod (annulus side b) [m]
  double dead_volume_a_m3 = 6.0e-5;  // cap side at full retraction, incl. manifold [m³]
  double dead_volume_b_m3 = 6.0e-5;  // rod side at full extension, incl. manifold [m³]
  double rod_mass_kg = 12.0;         // piston + rod + moving joint parts [kg]
  // Hydraulic supply and oil.
  double supply_pressure_pa = 14.0e6;         // p_s [Pa, gauge]
  double tank_pressure_pa = 0.2e6;            // p_t, return line [Pa, gauge]
  double relief_pressure_pa = 16.0e6;         // cross-port relief, chamber ceiling [Pa, gauge]
  double atmospheric_pressure_pa = 101325.0;  // [Pa, absolute]
  double oil_density_kg_per_m3 = 870.0;       // ρ [kg/m³]
  double oil_bulk_modulus_pa = 1.4e9;         // air-free oil [Pa]
  double entrained_air_fraction = 0.005;  // free-air volume fraction at atmospheric pressure [-]
  double air_polytropic_index = 1.4;      // 1 isothermal … 1.4 adiabatic [-]
  // Servo valve.
  double valve_bandwidth_hz = 40.0;             // first-order spool, −3 dB [Hz]
  double valve_discharge_coefficient = 0.61;    // Cd [-]
  double valve_area_gradient_m = 0.021;         // w, port width per unit spool travel [m]
  double valve_max_spool_stroke_m = 0.5e-3;     // spool travel at |u| = 1 [m]
  double valve_leakage_m3_per_s_pa = 4.8e-13;   // laminar leakage per metering edge [m³/(s·Pa)]
  double valve_laminar_transition_pa = 5.0e4;   // Δp below which orifice flow turns laminar [Pa]
  double piston_leakage_m3_per_s_pa = 1.0e-13;  // across the piston seal, a ↔ b [m³/(s·Pa)]
  // Friction (seals, guides) along the strut.
  double viscous_friction_n_s_per_m = 800.0;  // [N·s/m]
  double coulomb_friction_n = 150.0;          // sliding [N]
  double static_friction_n = 250.0;           // break-away peak (Stribeck) [N]
  double stribeck_velocity_m_per_s = 0.005;   // decay of the break-away peak [m/s]
  double friction_smoothing_m_per_s = 0.001;  // tanh width of the Coulomb sign [m/s]
  // End stops (cushions), both ends of the stroke.
  double end_stop_stiffness_n_per_m = 2.0e7;  // [N/m]
  double end_stop_damping_n_s_per_m = 2.0e5;  // [N·s/m], only while in contact, push only
  // Integration.
  double substep_s = 1.0e-4;  // largest internal sub-step h [s]
  int max_substeps = 200;     // cap per call (a 20 ms step at h = 0.1 ms)

  double min_length_m() const noexcept { return neutral_length_m - 0.5 * stroke_m; }
  double max_length_m() const noexcept { return neutral_length_m + 0.5 * stroke_m; }
};

struct HydraulicActuatorState {
  double spool = 0.0;          // normalised spool position xv [−1 … 1]
  double pressure_a_pa = 0.0;  // cap-side chamber [Pa, gauge]
  double pressure_b_pa = 0.0;  // rod-side chamber [Pa, gauge]
  double length_m = 1.30;      // strut length [m]
  double velocity_mps = 0.0;   // strut length rate [m/s]
};

// The payload's share on this strut for one step, computed by the caller through the
// kinematics' Jacobian (see strut_loads below).
struct ActuatorLoad {
  double effective_mass_kg = 0.0;  // inertia share moving with the rod [kg], ≥ 0
  double force_n = 0.0;            // external force along the strut, positive extending [N]
};

enum class ActuatorStatus : std::uint8_t {
  kOk = 0,
  kNonFiniteInput = 1,  // command or load not finite: valve commanded to null, load ignored
  kNonFiniteState = 2,  // the step diverged: state left unchanged
};

struct ActuatorOutput {
  double length_m = 0;          // [m]
  double velocity_mps = 0;      // [m/s]
  double pressure_a_pa = 0;     // [Pa]
  double pressure_b_pa = 0;     // [Pa]
  double force_n = 0;           // hydraulic force on the piston, p_a·A_a − p_b·A_b [N]
  double friction_force_n = 0;  // opposing the motion (positive resists extension) [N]
  double end_stop_force_n = 0;  // from the cushions, positive extending [N]
  double spool = 0;             // normalised spool position [−1 … 1]
  ActuatorStatus status = ActuatorStatus::kOk;
};

// Advances the actuator by dt_s under the normalised spool command u (clamped to [−1, 1]).
// rt-safe. dt_s ≤ 0 leaves the state unchanged and reports it.
ActuatorOutput actuator_step(const HydraulicActuatorParams& p, HydraulicActuatorState& s,
                             double command, const ActuatorLoad& load, double dt_s) noexcept;

// ---- The same step over a derived model (what the simulated rig runs) ---------------------
// The constants the sub-steps need, derived once from the parameters (configure time), and the
// bulk modulus β(p) tabulated over the chambers' whole pressure range [0, relief]: the exact
// formula costs two pow calls per sub-step, a third of the step. The table is a cubic Hermite
// interpolant of the exact β and β' on a grid uniform in w = sqrt(p + p_atm) (the curve bends
// hardest at low pressure, where the grid is finest); its error against the exact formula is
// below 1e-8 relative over the whole range for 0.1–10 % air and n = 1…1.4, 3.6e-10 for the
// shipped oil (BulkModulusTable test: a 400 000-point sweep). Pressures outside the range (only
// a state set from outside) take the exact formula.
struct BulkModulusTable {
  static constexpr int kIntervals = 1024;
  bool built = false;         // false: no entrained air (β constant) or not built
  double p_max_pa = 0;        // the range's upper end (the relief pressure) [Pa, gauge]
  double p_atm_pa = 0;        // [Pa, absolute]
  double w0 = 0, inv_dw = 0;  // grid in w = sqrt(p + p_atm) [√Pa], its inverse spacing [1/√Pa]
  std::array<std::array<double, 4>, kIntervals> c{};  // Horner coefficients per interval [Pa]
};

struct ActuatorConstants {
  double area_a_m2 = 0, area_b_m2 = 0;
  double valve_gain = 0;       // valve_flow_gain() [m³/(s·√Pa)]
  double transition2_pa2 = 0;  // p_transition² [Pa²]
  double spool_tau_s = 0;      // 1/(2π·bandwidth) [s]
  double min_length_m = 0;
  double tick_substep_s = 0;    // the sub-step of a 1 ms call [s]
  double tick_spool_decay = 0;  // exp(−tick_substep_s / spool_tau_s) [-]
  // Friction: beyond these speeds tanh(v/v_s) is exactly ±1 and the Stribeck peak is below a
  // quarter ulp of the Coulomb level, so skipping those two calls gives bit-identical forces.
  double tanh_saturated_mps = 0;         // on |v| [m/s]
  double stribeck_negligible_m2ps2 = 0;  // on v² [m²/s²]
};
ActuatorConstants derive_actuator_constants(const HydraulicActuatorParams& p) noexcept;

// The friction's nonlinear part tabulated over the speeds where it needs tanh or exp
// (|v| < v_max, beyond which tanh(v/v_s) is exactly ±1 and the Stribeck peak adds nothing, see
// ActuatorConstants): N(|v|) = (F_c + (F_s − F_c)·e^{−v²/v_st²})·tanh(|v|/v_s) and the implicit
// damping's S(|v|) = that level·(1 − tanh²)/v_s, as cubic Hermite interpolants of the exact
// values and slopes: 1536 intervals on [0, 8·v_s] (the tanh bends within a few v_s) and 512
// on the rest. Friction = b·v + sign(v)·N(|v|), slope b + S(|v|). Error against the exact
// formula (libm): below 5e-9 N and 2e-5 N·s/m for the shipped seals (FrictionTable test: a
// 10⁶-point sweep). Not built (the exact formula) for parameters without both cut-offs.
struct FrictionTable {
  static constexpr int kFine = 1536, kCoarse = 512, kIntervals = kFine + kCoarse;
  bool built = false;
  double v_split = 0, v_max = 0;  // [m/s]: the fine grid below v_split, the coarse one above
  double inv_h1 = 0, inv_h2 = 0;  // inverse spacings [s/m]
  std::array<std::array<double, 4>, kIntervals> force{}, slope{};  // Horner coefficients
};
struct ActuatorModel {
  HydraulicActuatorParams params;
  ActuatorConstants k;     // derive_actuator_constants(params)
  BulkModulusTable bulk;   // β(p) over [0, relief]
  FrictionTable friction;  // the friction's tanh/exp part over |v| < v_max
};
// The derived model's friction at a velocity: force (positive resists extension) [N] and its
// slope dF/dv ≥ 0 without the Stribeck branch's negative part [N·s/m]: the table inside its
// range, the exact saturated values beyond it (rt-safe).
struct FrictionForce {
  double force_n = 0;
  double slope_n_s_per_m = 0;
};
FrictionForce friction_tabulated(const ActuatorModel& m, double v_mps) noexcept;

// Derives the constants and builds the table (configure time; no allocation, but ~0.1 ms).
ActuatorModel make_actuator_model(const HydraulicActuatorParams& p) noexcept;

// β from the table (the exact formula outside its range) [Pa].
double bulk_modulus_tabulated_pa(const ActuatorModel& m, double p_pa) noexcept;

// actuator_step() over the derived model, β and the friction from their tables (rt-safe).
ActuatorOutput actuator_step(const ActuatorModel& m, HydraulicActuatorState& s, double command,
                             const ActuatorLoad& load, double dt_s) noexcept;

// The platform's six actuators over one model and one dt together (what the simulated rig
// runs): the sub-steps laid out strut by strut over arrays (structure of arrays) so the compiler
// takes two struts per SSE2 instruction. Every strut goes through the same operations in the
// same order as actuator_step(m, …) above, so the results are bit for bit the same (tested).
// rt-safe.
void actuator_step(const ActuatorModel& m, std::array<HydraulicActuatorState, kActuatorCount>& s,
                   const std::array<double, kActuatorCount>& command,
                   const std::array<ActuatorLoad, kActuatorCount>& load, double dt_s,
                   std::array<ActuatorOutput, kActuatorCount>& out) noexcept;
// The outputs of a state without stepping.
ActuatorOutput actuator_output(const HydraulicActuatorParams& p,
                               const HydraulicActuatorState& s) noexcept;

// A state at rest at length_m, holding load_force_n with the spool at null: the rod-side
// pressure at the valve's null pressure (p_s + p_t)/2, the cap side balancing the load.
HydraulicActuatorState actuator_rest_state(const HydraulicActuatorParams& p, double length_m,
                                           double load_force_n) noexcept;

double cap_area_m2(const HydraulicActuatorParams& p) noexcept;  // A_a
double rod_area_m2(const HydraulicActuatorParams& p) noexcept;  // A_b (annulus)
// Cd·w·x_max·sqrt(2/ρ): q = k·|xv|·sqrt(Δp) on a fully open edge [m³/(s·√Pa)].
double valve_flow_gain(const HydraulicActuatorParams& p) noexcept;
// Effective bulk modulus at gauge pressure p_pa (oil with entrained air) [Pa].
double effective_bulk_modulus_pa(const HydraulicActuatorParams& p, double p_pa) noexcept;
// Steady rod velocity with no load and no friction at spool xv (the valve's q/A): extending
// v = k·xv·sqrt((p_s − p_t)·A_a / (A_a³ + A_b³)), retracting with A_a ↔ A_b [m/s].
double no_load_velocity_mps(const HydraulicActuatorParams& p, double spool) noexcept;
// Hydraulic natural frequency sqrt(β·(A_a²/V_a + A_b²/V_b) / m) at a length and moving mass,
// with β at the null pressure [rad/s].
double hydraulic_natural_frequency_radps(const HydraulicActuatorParams& p, double length_m,
                                         double moving_mass_kg) noexcept;
// The stiffest mode the sub-step must resolve: air-free oil, both chambers at their dead
// volumes, an end stop engaged, the rod's own mass only [rad/s]. Stable when
// stiffest_mode_radps · substep_s < 2 (symplectic Euler); the loader requires ≤ 0.5.
double stiffest_mode_radps(const HydraulicActuatorParams& p) noexcept;

// ---- The platform's load mapped onto the struts (Eigen fixed-size, no allocation) ----------
using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Vector6d = Eigen::Matrix<double, 6, 1>;

// Per-strut forces F = J^{-T}·(M·q̈ + g) that the six struts must exert (positive extending) to
// give the payload the pose acceleration q̈ against its gravity wrench g. J maps pose rates to
// strut rates (L̇ = J·q̇); M is the payload's 6×6 mass matrix in the same pose coordinates; g is
// the generalised force that holds the payload still (for a payload of mass m with its CG at the
// pose origin and z up: (0, 0, m·g0, 0, 0, 0)). Returns false (forces zeroed) when J is singular
// (reciprocal condition < 1e-12) or anything is not finite.
bool strut_forces(const Matrix6d& J, const Matrix6d& M, const Vector6d& gravity_wrench,
                  const Vector6d& pose_accel, Vector6d& forces_n) noexcept;

// What actuator_step takes per strut: the diagonal of the strut-space mass matrix
// J^{-T}·M·J^{-1} as the effective mass, and −J^{-T}·g as the load force (the payload's weight
// pushes the struts in). The off-diagonal inertia coupling is left out (a strut feels only its own
// share; see the doc). ok = false (all zero) when J is singular or anything is not finite.
struct StrutLoads {
  Vector6d effective_mass_kg = Vector6d::Zero();
  Vector6d force_n = Vector6d::Zero();
  bool ok = false;
};
// j_inverse, when given, receives J^{-1} (computed on the way) when ok.
StrutLoads strut_loads(const Matrix6d& J, const Matrix6d& M, const Vector6d& gravity_wrench,
                       Matrix6d* j_inverse = nullptr) noexcept;

// ---- Configure time (not rt-safe) ---------------------------------------------------------
// Reads the [actuators] table; throws config::ConfigError naming file:line:key. Checks the
// derived limits too (rod < bore, relief ≥ supply > tank, the sub-step stability margin).
HydraulicActuatorParams read_actuator_params(config::TableReader& t);

}  // namespace drivesim::motion
