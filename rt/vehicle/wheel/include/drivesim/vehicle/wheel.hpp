#pragma once
// One wheel corner: spin dynamics, brake/rolling-resistance stick-slip friction and the
// transient (relaxation-length) tyre that is well defined at and through zero speed.
// step_wheel() is a pure step over constant parameters and a mutable state: no allocation, no
// I/O, no clock, no exceptions, no Eigen (rt-safe).
//
// Frames and signs: as in tire.hpp (ISO-W wheel frame: x along the wheel heading, y left, z up).
// omega > 0 is forward rolling (rotation about +y). Torques act about the spin axis +y: a drive
// torque > 0 accelerates forward rolling; the brake is a capacity (>= 0) that always opposes the
// spin. The outputs Fx, Fy, Mz are what the road exerts on the tyre at the contact point, in the
// wheel frame: the caller rotates them by the steer angle into the vehicle frame and applies
// them to the sprung/unsprung mass. The rolling resistance is already part of the spin balance
// (Fx carries its effect to the chassis): do not apply my_nm a second time.
//
// Low/zero speed (Pacejka 2012 ch.7 single-contact-point transient model, as in Bernard &
// Clover SAE 950311): the contact deflections u (x) and v (y) [m] are states,
//   du/dt = -Vsx - |Vx|·u/sigma_x,   Vsx = Vx - omega·Re,
//   dv/dt = -Vsy - |Vx|·v/sigma_y,   Vsy = Vy,
// with sigma_x = Kx/Cx, sigma_y = Ky/Cy (slip stiffness over carcass stiffness, so the
// relaxation lengths grow with load as MF 6.1 does), and the MF is fed
//   kappa'' = u/sigma_x - w(V)·c_x·Vsx/Kx,   tan(alpha'') = v/sigma_y - w(V)·c_y·Vsy/Ky,
// where w(V) = (1 + cos(pi·V/V_fade))/2 below V_fade (0 above) adds the low-speed damping that
// keeps a stopped car from ringing on its tyre springs. In steady state u = sigma_x·kappa and
// v = sigma_y·tan(alpha): the steady-state MF is recovered at speed. Nothing divides by |Vx|, so
// Vx = 0 and omega = 0 are ordinary points: at rest the tyre is a spring (Cx, Cy) with damping,
// which is what holds a braked car on a slope without creep. When the contact slides at low
// speed the deflection would grow without bound (the integrator has no decay at Vx = 0), so it
// is limited (ellipse in (u, v)) to sliding_limit_peak_fraction of the peak-slip deflection
// below sliding_limit_low_speed_mps, widening to kappa, tan(alpha) = 1 above
// sliding_limit_high_speed_mps. The fraction sets what the tyre spring can hold at rest (0.5:
// ~0.89 of the peak force for the shipped tyre) and how far a car that skidded to a stop rocks
// back when the stored deflection relaxes (see docs/vehicle/tire.md).
//
// Integration (dt = 1 ms nominal, accepted 0 < dt <= 0.1 s): (omega, u) are advanced together
// with a linearly implicit Euler step using the local MF slope dFx/dkappa'' (>= 0), so the stiff
// tyre-spring/wheel-inertia mode (~30 Hz at rest, damping rate ~2000 1/s from c_x) does not limit
// dt; v with the decay term implicit. The brake and the rolling resistance are one Coulomb torque
// of capacity T_brake + |My| treated implicitly (maximal dissipation): if the torque needed to
// bring omega to exactly 0 within the step is within the capacity, the wheel sticks (omega = 0.0
// exactly, stuck = true) and that torque is applied; otherwise the full capacity opposes the
// spin. It is a stateful stick/slip friction: a wheel still slowing under that torque whose
// spin falls below 1e-5 rad/s (3 µm/s at the rim; the approach to rest can be asymptotic while
// the tyre winds up) sticks too, and a stuck wheel breaks away only above the static capacity
// (1 % + 0.01 N·m above the kinetic one). omega can therefore never change sign through the
// brake, and it never chatters.
// What stays explicit is the coupling to the chassis mass m_c the caller integrates with these
// forces: stable for dt < 2·sqrt(m_c/Cx) and dt < m_c/c_x (1 ms: any corner mass above ~25 kg).

#include <cstdint>

#include "drivesim/vehicle/tire.hpp"

namespace drivesim::vehicle {

struct WheelParams {
  // Wheel, tyre, brake disc and hub about the spin axis [kg·m²]. A driven wheel's share of the
  // driveline inertia belongs to the driveline model (it supplies drive_torque_nm).
  double spin_inertia_kgm2 = 1.0;
};

struct WheelState {
  double omega_radps = 0;     // spin rate, > 0 rolling forward [rad/s]
  double deflection_x_m = 0;  // u: longitudinal contact deflection [m]
  double deflection_y_m = 0;  // v: lateral contact deflection [m]
  bool stuck = false;         // held at exactly omega = 0 by the Coulomb friction (stick state)
};

struct WheelInput {
  double fz_n = 0;                      // normal load on the tyre, >= 0 [N]
  double vx_mps = 0;                    // contact-point velocity, wheel frame x [m/s]
  double vy_mps = 0;                    // contact-point velocity, wheel frame y [m/s]
  double drive_torque_nm = 0;           // from the driveline, about +y [N·m]
  double brake_torque_capacity_nm = 0;  // Coulomb capacity of the brake, >= 0 [N·m]
  double mu = 1.0;                      // road friction factor (1 = reference surface) [-]
};

struct WheelOutput {
  double fx_n = 0;                // road on tyre at the contact, wheel frame x [N]
  double fy_n = 0;                // road on tyre at the contact, wheel frame y [N]
  double mz_nm = 0;               // aligning moment about z [N·m]
  double my_nm = 0;               // rolling resistance moment in the spin balance, about +y [N·m]
  double friction_torque_nm = 0;  // brake + rolling resistance torque applied, about +y [N·m]
  double kappa = 0;               // transient longitudinal slip u/sigma_x [-]
  double alpha_rad = 0;           // transient slip angle atan(v/sigma_y) [rad]
  double omega_radps = 0;         // spin rate after the step [rad/s]
  double loaded_radius_m = 0;     // Rl: moment arm of Fx about the spin axis [m]
  double effective_radius_m = 0;  // Re: omega·Re is the rolling speed [m]
  double relaxation_length_x_m = 0;  // sigma_x [m]
  double relaxation_length_y_m = 0;  // sigma_y [m]
  bool stuck = false;                // omega held at exactly 0 by brake/rolling resistance
};

enum class WheelStatus : std::uint8_t {
  kOk = 0,
  kInvalidInput = 1,  // a non-finite input or dt outside (0, 0.1] s: state unchanged, zero forces
  kNonFinite = 2,     // the step produced a non-finite value: state unchanged, zero forces
};

// Advances `s` by dt_s [s] and writes the contact forces for the new state to `out` (the caller
// integrates its masses with them over the same step). Inputs are clamped to their physical
// ranges (fz_n, mu and the brake capacity at >= 0).
WheelStatus step_wheel(const WheelParams& wp, const MagicFormulaParams& tp, WheelState& s,
                       const WheelInput& in, double dt_s, WheelOutput& out) noexcept;

namespace detail {
// step_wheel() in its AVX2 variant (avx2 true, where rt::kUseAvx2 is set) or its baseline x86-64
// one, for the test that they give the same bits (step_wheel() picks the AVX2 one where it can).
WheelStatus step_wheel_variant(const WheelParams& wp, const MagicFormulaParams& tp, WheelState& s,
                               const WheelInput& in, double dt_s, WheelOutput& out,
                               bool avx2) noexcept;
}  // namespace detail

}  // namespace drivesim::vehicle
