#pragma once
// Lumped 16-DOF vehicle model ("lumped16"): sprung mass 6 DOF, four unsprung vertical (wheel-hop)
// DOF, four wheel spins (step_wheel), the steering rack (first-order follow of the driver's
// command) and the engine speed (step_driveline). See docs/vehicle/lumped16.md.
//
// Model/data split: Lumped16Model is constant after load_lumped16() (configure time, not
// rt-safe, may throw config::ConfigError); step() is a pure step over it and a mutable
// Lumped16State: no allocation, no I/O, no clock, no exceptions (rt-safe).
//
// Frames (ISO 8855): earth X, Y horizontal, Z up; body x forward, y left, z up at the sprung
// mass's centre of gravity. Attitude: Z-Y-X Euler angles (yaw psi, pitch theta, roll phi); pitch
// positive nose DOWN (rotation about +y), roll positive right side down (about +x).
//
// Operator splitting per tick of dt (order):
//   1. rack: exact first-order follow of the steering-wheel command (time constant);
//      road-wheel angles from steering_kinematics (Ackermann per wheel);
//   2. road plane under each wheel from road.surface() (height, normal, mu) at the tick start;
//      tyre normal loads from the tyre deflection of the current state (>= 0: lift-off);
//   3. brake capacities (brake_capacity), driveline (step_driveline, engine speed state) from
//      the front wheel speeds, park lock as a large brake capacity on the driven wheels;
//   4. step_wheel per corner (spin, contact deflections, Fx/Fy/Mz in the wheel frame);
//   5. the sprung + unsprung ODE (20 states) with the vehicle file's integrator (model.integrator:
//      euler, heun, ab2, ab3, ab4 or rk4, default rk4), the wheel-frame tyre forces and Mz held
//      over the step; the normal loads and the suspension forces are re-evaluated at every stage,
//      the road being its tangent plane at each wheel (from step 2).
//
// Compliance steer (step 1, added to the kinematic road-wheel angles, all four corners):
//   front  d_delta = c_s·(M_k,FL + M_k,FR) + e_f·(Fy_FL + Fy_FR) + eps_f·phi_s,f
//   rear   d_delta = e_r·(Fy_RL + Fy_RR) + eps_r·phi_s,r
// with the kingpin moments M_k = Mz − t_m·Fy ∓ r_s·Fx (left −, right +; t_m, r_s from the
// power train's steering) from the last tick's tyre outputs (an explicit loop with the pole
// −C_tyre·D per tick at worst: the loader requires |C_tyre·D| < 1 per axle; see the doc), and
// phi_s the axle's suspension roll (from the wheel travels, + right side down).

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <filesystem>
#include <limits>

#include "drivesim/road/road.hpp"
#include "drivesim/vehicle/driveline.hpp"
#include "drivesim/vehicle/integrators.hpp"
#include "drivesim/vehicle/powertrain_config.hpp"
#include "drivesim/vehicle/single_track.hpp"  // StepStatus, SingleTrackParams
#include "drivesim/vehicle/tire.hpp"
#include "drivesim/vehicle/wheel.hpp"

namespace drivesim::vehicle {

// Corner index: front left, front right, rear left, rear right (as BrakeWheel).
enum Corner : int { kFl = 0, kFr = 1, kRl = 2, kRr = 3 };
inline constexpr int kCorners = 4;

struct Lumped16Axle {
  double unsprung_mass_kg = 45.0;               // per corner [kg]
  double track_m = 1.56;                        // between the contact-patch centres [m]
  double wheel_rate_n_per_m = 42000.0;          // spring, at the wheel centre [N/m]
  double damping_n_s_per_m = 3000.0;            // damper, at the wheel centre [N·s/m]
  double anti_roll_n_per_m = 15000.0;           // bar: force per metre of left-right travel [N/m]
  double roll_centre_height_m = 0.08;           // height at which horizontal tyre forces enter [m]
  double bump_clearance_m = 0.06;               // compression before the bump stop [m]
  double bump_stiffness_n_per_m = 200000.0;     // bump stop, linear beyond clearance [N/m]
  double rebound_clearance_m = 0.08;            // extension before the rebound stop [m]
  double rebound_stiffness_n_per_m = 200000.0;  // [N/m]
  double wheel_spin_inertia_kgm2 = 1.0;         // wheel + brake + hub (+ driveline share) [kg·m²]
  // Compliance and roll steer of this axle (ISO signs: steer + left, lateral force + left, roll
  // + right side down). Understeer is a front steer against the force (< 0) and a rear steer
  // with it (> 0).
  double lateral_force_steer_rad_per_n = 0.0;  // road-wheel steer per N of axle lateral force
  double roll_steer_rad_per_rad = 0.0;         // road-wheel steer per rad of suspension roll
};

struct Lumped16Model {
  // Whole vehicle.
  double mass_kg = 1619.0;             // total [kg]
  double yaw_inertia_kgm2 = 2746.0;    // whole vehicle about z (used for the sprung yaw) [kg·m²]
  double cg_to_front_m = 1.041;        // a, total CG to front axle [m]
  double cg_to_rear_m = 1.629;         // b [m]
  double cg_height_m = 0.55;           // total CG above ground at static ride [m]
  double roll_inertia_kgm2 = 500.0;    // sprung mass about its x [kg·m²]
  double pitch_inertia_kgm2 = 2400.0;  // sprung mass about its y [kg·m²]
  double tyre_vertical_damping_n_s_per_m = 150.0;  // per tyre [N·s/m]
  double drag_area_m2 = 0.68;                      // Cd·A [m²]
  double air_density_kg_per_m3 = 1.2;              // [kg/m³]
  double rack_time_constant_s = 0.02;              // rack follow of the driver's command [s]
  double park_lock_torque_nm = 8000.0;  // holding capacity of the park pawl per wheel [N·m]
  double max_speed_mps = 90.0;          // state sanity limit [m/s]
  Lumped16Axle front;
  Lumped16Axle rear{40.0,     1.56, 28000.0,  1900.0, 6000.0, 0.12, 0.06,
                    200000.0, 0.08, 200000.0, 0.9,    0.0,    0.0};
  // Steering-system compliance: front road-wheel steer per N·m of total kingpin moment (both
  // wheels; rack, tie rods, column and torsion bar with the steering wheel held) [rad/(N·m)].
  double steering_compliance_rad_per_nm = 0.0;
  Integrator integrator = Integrator::kRk4;  // method for the 20-state ODE (vehicle file)

  MagicFormulaParams tire;      // the same tyre on all four corners
  PowertrainConfig powertrain;  // driveline, brakes, steering (front-wheel drive)

  // Derived by derive_lumped16() (done by load_lumped16()).
  struct Derived {
    double sprung_mass_kg = 0;
    double wheelbase_m = 0;
    double sprung_cg_height_m = 0;                        // above ground at static ride [m]
    std::array<Eigen::Vector3d, kCorners> attach_body{};  // wheel centre at static ride, body [m]
    std::array<Eigen::Vector3d, kCorners> force_point_body{};  // roll-centre points, body [m]
    std::array<double, kCorners> static_load_n{};     // tyre normal load at static ride [N]
    std::array<double, kCorners> spring_preload_n{};  // spring force at static ride [N]
    std::array<double, kCorners> static_wheel_centre_height_m{};  // above ground [m]
    std::array<WheelParams, kCorners> wheel{};
  } d;
};

// ODE vector x (20): earth position of the sprung CG [m] (0-2), Euler angles roll, pitch, yaw
// [rad] (3-5), body velocity [m/s] (6-8), body rates p, q, r [rad/s] (9-11), unsprung earth
// heights of the wheel centres [m] (12-15), their vertical velocities [m/s] (16-19).
inline constexpr int kLumped16OdeSize = 20;
using Lumped16Vector = Eigen::Matrix<double, kLumped16OdeSize, 1>;
enum Lumped16Index : int {
  kLX = 0,
  kLY = 1,
  kLZ = 2,
  kLRoll = 3,
  kLPitch = 4,
  kLYaw = 5,
  kLVx = 6,
  kLVy = 7,
  kLVz = 8,
  kLP = 9,
  kLQ = 10,
  kLR = 11,
  kLWheelZ = 12,
  kLWheelVz = 16,
};

struct Lumped16Inputs {
  double steering_wheel_angle_rad = 0;  // positive left [rad]
  double throttle = 0;                  // accelerator pedal [0 … 1]
  double brake = 0;                     // brake pedal travel [0 … 1]
  Selector selector = Selector::N;
};

// Steps in a row whose attitude and steer sines and cosines come from sincos_step off the last
// step's (each within a few ulp of libm's: sincos_step.hpp) before libm's are taken again.
inline constexpr std::uint32_t kLumped16SincosCarryMax = 8;

struct Lumped16State {
  Lumped16Vector x = Lumped16Vector::Zero();  // see Lumped16Index
  IntegratorState<kLumped16OdeSize> integrator{};
  std::array<WheelState, kCorners> wheel{};
  DrivelineState driveline{};
  double rack_travel_m = 0;  // rack position, positive steers left [m] (state)
  std::array<road::RoadHint, kCorners> hint{};
  // The rack follow's factor 1 − exp(−dt/τ) and the dt and τ it is for (a cache: the ticks are
  // all alike, so one exp per run, not one per tick; 0/0 until the first step).
  double rack_follow_dt_s = 0, rack_follow_tau_s = 0, rack_follow = 0;

  // Outputs of the last step.
  std::array<double, kCorners> wheel_load_n{};          // tyre normal loads [N]
  std::array<double, kCorners> road_wheel_angle_rad{};  // positive left, incl. compliance [rad]
  std::array<double, kCorners> compliance_steer_rad{};  // its compliance + roll steer part [rad]
  std::array<WheelOutput, kCorners> tyre{};             // per-corner tyre output
  Eigen::Vector3d accel_body_mps2 = Eigen::Vector3d::Zero();  // sprung CG acceleration, body
  Eigen::Vector3d angular_accel_body_radps2 = Eigen::Vector3d::Zero();  // body [rad/s²]
  double engine_speed_radps = 0;
  int gear = 0;  // 1 … n in D, -1 in R, 0 in P/N
  double time_s = 0;
  std::uint64_t non_finite_steps = 0;  // steps refused for a non-finite result

  // The end-of-step attitude's sines and cosines (roll, pitch, yaw) and the angles they are of:
  // the next step starts from them instead of three libm sincos calls, if x still holds those
  // angles (as multibody14's). They come from sincos_step off the step-start values, so they
  // are re-taken from libm every kLumped16SincosCarryMax steps to keep the chain's rounding
  // bounded (the NaN angles make the first step take them from libm).
  std::array<double, 3> attitude_angle_rad{std::numeric_limits<double>::quiet_NaN(),
                                           std::numeric_limits<double>::quiet_NaN(),
                                           std::numeric_limits<double>::quiet_NaN()};
  std::array<double, 3> attitude_sin{}, attitude_cos{};
  std::uint32_t attitude_carried = 0;  // steps since they were last taken from libm
  // The same for the road-wheel angles (road_wheel_angle_rad): the held steer's sines and
  // cosines, from sincos_step off the last step's (the first step takes them from libm).
  std::array<double, kCorners> steer_sin{}, steer_cos{};
  std::uint32_t steer_carried = kLumped16SincosCarryMax;  // the next step takes libm's
};

// Fills model.d from the parameters (not rt-safe only in that it may be called at configure time;
// it does not allocate). Called by load_lumped16().
void derive_lumped16(Lumped16Model& m);

// Reads config/vehicles/*_lumped16.toml and the tyre and power-train files it names (relative
// paths from its directory). Throws config::ConfigError "FILE:LINE:COL: key '…': rule".
Lumped16Model load_lumped16(const std::filesystem::path& file);

// At static ride height on the road at earth (x, y), heading yaw_rad, moving forward at speed
// (wheels rolling), driveline started (engine at idle) with `selector` engaged. Not rt-safe.
Lumped16State initial_lumped16_state(const Lumped16Model& m, const road::Road& road, double x_m,
                                     double y_m, double yaw_rad, double speed_mps,
                                     Selector selector = Selector::N);

// One tick (rt-safe). Non-finite driver inputs, dt outside (0, 0.1] s or a non-finite result
// (or |vx| beyond max_speed_mps, which only a diverging state reaches): the state is left
// unchanged but for non_finite_steps (counted) and kNonFinite is returned; the caller decides
// the safe reaction.
StepStatus step(const Lumped16Model& m, Lumped16State& s, const Lumped16Inputs& in,
                const road::Road& road, double dt_s) noexcept;

namespace detail {
// step() is compiled twice, for AVX2 and for the baseline x86-64, and picks one once at start-up
// (rt/cpu_features.hpp). This runs the one asked for (the baseline where the CPU lacks AVX2),
// for the test that both give the same bits.
StepStatus step_variant(const Lumped16Model& m, Lumped16State& s, const Lumped16Inputs& in,
                        const road::Road& road, double dt_s, bool avx2) noexcept;
}  // namespace detail

// Specific force (acceleration minus gravity) at a point fixed to the sprung body, body frame
// [m/s²] (at rest on flat ground: (0, 0, +g)). point_body: from the sprung CG [m]. Uses the last
// step's accelerations (rt-safe).
Eigen::Vector3d specific_force_at(const Lumped16State& s,
                                  const Eigen::Vector3d& point_body) noexcept;

// Body-to-earth rotation of the sprung mass (Z-Y-X Euler angles of the state).
Eigen::Matrix3d body_to_earth(const Lumped16Vector& x) noexcept;

// Linear-range cornering of one axle (both tyres) at static load, steady state, as the
// single-track model sees it: slip angle per N of its axle force (m·a_y·b/L front, m·a_y·a/L rear)
// from each source. The sum is the axle's cornering compliance; D·W_axle is Bundorf's D in
// rad/g, and the understeer gradient is D_f·W_f − D_r·W_r.
struct Lumped16AxleCornering {
  double tyre_npr = 0;  // 2·Ky(static corner load) [N/rad]
  // Slip angle per N [rad/N]; > 0 makes the axle softer (for the front: more understeer).
  double steering_rad_per_n = 0;         // c_s·(t_p0 + t_m), front only
  double lateral_force_rad_per_n = 0;    // −e
  double roll_rad_per_n = 0;             // −eps·(phi_s / a_y) / (axle mass share)
  double aligning_moment_rad_per_n = 0;  // the aligning moments' share of the yaw balance
  double effective_npr = 0;  // 1 / (1/tyre + the four above): the single-track stiffness [N/rad]
};
struct Lumped16Cornering {
  Lumped16AxleCornering front, rear;
  double roll_gradient_rad_per_mps2 = 0;  // body roll / a_y (springs, bars, tyres in series)
  double front_suspension_roll_per_body_roll = 0;  // phi_s,f / phi [-]
  double rear_suspension_roll_per_body_roll = 0;   // phi_s,r / phi [-]
  double front_pneumatic_trail_m = 0;              // t_p0 = Dt at the static front corner load [m]
  double rear_pneumatic_trail_m = 0;               // the same at the rear [m]
};
Lumped16Cornering lumped16_cornering(const Lumped16Model& m) noexcept;

// The linear single-track model with the same mass, inertia, geometry and steering ratio, and
// the effective axle cornering stiffnesses of lumped16_cornering(): the tyres 2·Ky(static corner
// load) in series with the compliance, roll and steering-system steer (for validation).
SingleTrackParams equivalent_single_track(const Lumped16Model& m) noexcept;

}  // namespace drivesim::vehicle
