#pragma once
// Rack-and-pinion steering, both directions, quasi-static (the steering system's inertia is the
// cab's to render). Pure functions: no allocation, no I/O, no clock, no exceptions (rt-safe).
//
// Signs (ISO 8855, z up): steering-wheel angle and road-wheel angles positive to the left;
// rack travel s is counted positive in the direction that steers left (whichever way the rack
// physically moves); moments about the kingpins positive about +z.
//
// Forward path
//   s   = c · θ_sw, |s| ≤ s_max             c: rack travel per steering-wheel angle [m/rad]
//   δ0  = asin(s / l_arm)                   effective steering arm lever l_arm: the equivalent
//                                           single-track (centre) angle
//   Ackermann from the geometry: with the turn centre on the rear-axle line at R = L / tan|δ0|,
//   tan δ_in* = L / (R − d/2),  tan δ_out* = L / (R + d/2)   (L wheelbase, d kingpin track)
//   δ_in = |δ0| + A·(δ_in* − |δ0|),  δ_out = |δ0| + A·(δ_out* − |δ0|),  A the Ackermann
//   fraction: 1 puts the wheel axes' intersection on the rear-axle line, 0 is parallel steer.
//   The inner wheel (the left one in a left turn) steers more for A > 0.
// Inverse path (virtual work through the same kinematics)
//   M_k   = M_z − t·F_y ∓ r_s·F_x            kingpin moment (left −, right +), t mechanical
//                                           trail, r_s scrub radius, forces in the wheel frame
//   T_tyre = Σ M_k · ∂δ_k/∂θ_sw              tyre torque on the column (< 0 in a left turn:
//                                           self-centring); rack force F = Σ M_k·∂δ_k/∂s
//   Power assist on the torsion-bar torque T_tb: T_tb + a·A(T_tb) = −T_tyre + F_rf·c·φ(ω)
//   Driver torque T_drv = T_tb + T_cf·φ(ω) + b·ω,  φ(ω) = tanh(ω / ω_f)
//   (F_rf rack friction, assisted; T_cf column friction and b column damping, not assisted).

#include "drivesim/vehicle/engine.hpp"  // Curve

namespace drivesim::vehicle {

struct SteeringParams {
  double rack_per_rad_m = 0.00912;   // rack travel per steering-wheel radian (c-factor/2π) [m/rad]
  double arm_length_m = 0.135;       // effective steering-arm lever [m]
  double rack_travel_max_m = 0.075;  // rack stop, each side of centre [m]
  double ackermann = 0.6;            // Ackermann fraction [-] (1 = 100 %)
  double wheelbase_m = 2.67;         // from the chassis [m]
  double kingpin_track_m = 1.45;     // kingpin axes at the ground, left to right [m]
  double mechanical_trail_m = 0.020;  // caster trail: contact patch behind the kingpin [m]
  double scrub_radius_m = 0.010;      // contact patch outboard of the kingpin [m]
  double column_friction_nm = 0.3;    // Coulomb, steering wheel side of the torsion bar [N·m]
  double rack_friction_n = 150.0;     // Coulomb, at the rack (assisted) [N]
  double friction_rate_radps = 0.05;  // friction smoothing over steering-wheel rate [rad/s]
  double column_damping_nms = 0.05;   // viscous, at the steering wheel [N·m·s/rad]
  Curve assist_nm;                    // assist at the pinion over torsion-bar torque ≥ 0 [N·m];
                                      // odd-symmetric, non-decreasing, A(0) = 0; empty = manual
};

struct SteeringKinematics {
  double rack_travel_m = 0.0;     // [m], positive steers left
  double centre_angle_rad = 0.0;  // δ0, the single-track equivalent [rad]
  double left_angle_rad = 0.0;    // road-wheel angles, positive left [rad]
  double right_angle_rad = 0.0;
  double dleft_dsw = 0.0;  // ∂δ_left/∂θ_sw [-] (the local inverse steering ratio)
  double dright_dsw = 0.0;
  double dleft_ds_m = 0.0;  // ∂δ_left/∂(rack travel), also on the stop [rad/m]
  double dright_ds_m = 0.0;
  bool at_stop = false;  // the rack is against its stop
};

// Steering-wheel angle [rad] → rack travel and road-wheel angles.
SteeringKinematics steering_kinematics(const SteeringParams& p,
                                       double steering_wheel_angle_rad) noexcept;

// Forces and moments from one front tyre, in the steered wheel's frame (ISO: x forward along
// the wheel, y left, z up), acting at the contact patch.
struct KingpinLoad {
  double aligning_moment_nm = 0.0;    // tyre self-aligning moment M_z about +z [N·m]
  double lateral_force_n = 0.0;       // F_y [N]
  double longitudinal_force_n = 0.0;  // F_x (braking < 0) [N]
};

struct SteeringInputs {
  double steering_wheel_angle_rad = 0.0;
  double steering_wheel_rate_radps = 0.0;
  KingpinLoad left;
  KingpinLoad right;
  double assist_scale = 1.0;  // 1 normal, 0 assist lost (e.g. engine off with hydraulic PAS)
};

struct SteeringTorque {
  double driver_torque_nm = 0.0;        // torque the driver applies to hold/move the wheel;
                                        // the cab renders its opposite (+ left) [N·m]
  double tyre_torque_nm = 0.0;          // T_tyre: the tyres' torque on the column [N·m]
  double rack_force_n = 0.0;            // the tyres' force on the rack, + in +s [N]
  double torsion_bar_torque_nm = 0.0;   // [N·m]
  double assist_torque_nm = 0.0;        // assist at the pinion [N·m]
  double friction_torque_nm = 0.0;      // column + rack friction and damping at the wheel [N·m]
  double left_kingpin_moment_nm = 0.0;  // M_k [N·m]
  double right_kingpin_moment_nm = 0.0;
  SteeringKinematics kinematics;
};

// The inverse path: what the driver must apply (and the control-loading cab should render).
SteeringTorque steering_wheel_torque(const SteeringParams& p, const SteeringInputs& in) noexcept;

// Overall steering ratio at centre, θ_sw / δ0 = l_arm / c [-].
double steering_ratio_at_centre(const SteeringParams& p) noexcept;

}  // namespace drivesim::vehicle
