#pragma once
// Multibody 14-DOF vehicle model ("multibody14"): sprung body 6 DOF, four wheel-hop DOF, four
// wheel spins (step_wheel), with suspension kinematics solved from hard points at configure time
// (front MacPherson strut, rear semi-trailing arm): camber, toe, track (contact-point lateral
// shift), wheel-centre longitudinal shift, spring/damper/bar motion ratios and the roll-centre
// height over wheel travel. The steering rack (first-order follow), the steering and
// lateral-force compliance steer (first-order lags) and the engine speed (step_driveline) are
// states too. Sibling of lumped16 with the same API shape. See docs/vehicle/multibody14.md.
//
// Model/data split: Multibody14Model is constant after load_multibody14() (configure time, not
// rt-safe, may throw config::ConfigError); step() is a pure step over it and a mutable
// Multibody14State: no allocation, no I/O, no clock, no exceptions (rt-safe).
//
// Frames (ISO 8855): earth X, Y horizontal, Z up; body x forward, y left, z up at the sprung
// mass's centre of gravity. Attitude: Z-Y-X Euler angles (yaw psi, pitch theta, roll phi); pitch
// positive nose DOWN (rotation about +y), roll positive right side down (about +x).
// Hard points are given in the design frame: origin on the ground under the centre of the front
// axle at static ride, x forward, y left, z up; left side only (the right side is its mirror).
//
// Per tick of dt (operator splitting, in this order):
//   1. rack (exact first-order follow), road-wheel angles from steering_kinematics;
//   2. per corner: travel, kinematic table look-up (camber, toe, contact shift), road plane under
//      the contact point, tyre normal load;
//   3. steer = rack (Ackermann) + bump/roll steer (toe table) + compliance steer, the last an
//      ODE state lagging towards c_s·(sum of front kingpin moments) + c_y·Fy per wheel with the
//      last tick's tyre forces;
//   4. brakes, driveline, step_wheel per corner (+ camber thrust, outside the MF);
//   5. the 24-state ODE of the body and the wheel hop with the configured integrator, the
//      wheel-frame tyre forces held, suspension kinematics and normal loads re-evaluated at each
//      evaluation of the derivative.

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <filesystem>
#include <limits>

#include "drivesim/road/road.hpp"
#include "drivesim/vehicle/driveline.hpp"
#include "drivesim/vehicle/integrators.hpp"
#include "drivesim/vehicle/lumped16.hpp"  // Corner, Lumped16Inputs
#include "drivesim/vehicle/powertrain_config.hpp"
#include "drivesim/vehicle/single_track.hpp"  // StepStatus, SingleTrackParams
#include "drivesim/vehicle/tire.hpp"
#include "drivesim/vehicle/wheel.hpp"

namespace drivesim::vehicle {

// The same driver inputs as lumped16 (so the core feeds either model the same way).
using Multibody14Inputs = Lumped16Inputs;

// ---- suspension kinematics (configure time) -----------------------------------------------------

// Quantities of one (left) corner over wheel travel s (wheel-centre rise relative to the body,
// positive in bump) [m], tabulated at configure time and interpolated linearly in the step.
// The fields the derivative's stages read come first (kKinStageFields of them): a stage
// interpolates only those; the step start takes the whole row (camber and toe for the held
// steer and camber), the roll centre serves the configure-time figures.
enum KinField : int {
  kKinWcDx = 0,        // wheel-centre longitudinal shift from design, + forward [m]
  kKinCDx = 1,         // contact-point longitudinal shift [m]
  kKinCDy = 2,         // contact-point lateral shift, + outward (track change / 2) [m]
  kKinDCxDs = 3,       // d(contact x)/ds [-]
  kKinDCyDs = 4,       // d(contact y outward)/ds [-] (roll-centre height = half track · this)
  kKinSpringComp = 5,  // spring compression from design [m]
  kKinSpringMr = 6,    // d(spring compression)/ds [-]
  kKinDamperMr = 7,    // d(damper compression)/ds [-]
  kKinBarMr = 8,       // d(bar link vertical)/ds [-]
  kKinDWxDs = 9,       // d(wheel-centre x)/ds [-] (the path an inboard drive force works on)
  kKinWcDy = 10,       // wheel-centre lateral shift, + outward [m]
  kKinDWyDs = 11,      // d(wheel-centre y outward)/ds [-]
  kKinStageFields = 12,
  kKinCamber = 12,      // camber to the body, + top outward [rad]
  kKinToeIn = 13,       // toe-in to the body, + front of the wheel inward [rad]
  kKinRollCentre = 14,  // roll-centre height above ground (force-based, this corner) [m]
  kKinFields = 15,
};

struct KinematicTable {
  static constexpr int kRows = 49;  // every 5 mm over ±120 mm
  double s_min_m = -0.12;           // first row's travel [m]
  double ds_m = 0.005;              // row spacing [m]
  std::array<std::array<double, kKinFields>, kRows> row{};
  using Row = std::array<double, kKinFields>;
  // Linear interpolation of one field / of every field at travel s (clamped to the table)
  // (rt-safe). Inline: the step interpolates a row per corner and derivative evaluation, and
  // row_at then writes straight into the caller's row.
  double at(int field, double s_m) const noexcept {
    const Interval iv = interval(s_m);
    const auto fi = static_cast<std::size_t>(field);
    const double a = row[iv.i][fi];
    return a + iv.f * (row[iv.i + 1][fi] - a);
  }
  // The first `Fields` fields into r (the rest untouched).
  template <int Fields = kKinFields>
  void row_at(double s_m, Row& r) const noexcept {
    static_assert(Fields > 0 && Fields <= kKinFields, "a row has kKinFields fields");
    const Interval iv = interval(s_m);
    const Row& a = row[iv.i];
    const Row& b = row[iv.i + 1];
    for (std::size_t k = 0; k < static_cast<std::size_t>(Fields); ++k) {
      r[k] = a[k] + iv.f * (b[k] - a[k]);
    }
  }

 private:
  struct Interval {
    std::size_t i;  // row below s
    double f;       // fraction of the way to the next row [0, 1)
  };
  Interval interval(double s_m) const noexcept {
    double u = (s_m - s_min_m) / ds_m;
    u = u < 0.0 ? 0.0 : (u > kUMax ? kUMax : u);  // std::clamp, without <algorithm> here
    const int i = static_cast<int>(u);
    return {static_cast<std::size_t>(i), u - i};
  }
  static constexpr double kUMax = static_cast<double>(kRows - 1) - 1e-9;
};

using Point3 = Eigen::Vector3d;  // a hard point, design frame [m]

// Front MacPherson strut, left side. The knuckle is one rigid body carrying the ball joint, the
// strut's lower mount (the strut axis is fixed in it), the tie-rod outer joint, the wheel centre
// and spin axis, and the bar link; the strut is a sliding joint through the top mount.
struct MacPhersonPoints {
  Point3 lower_arm_front_pivot{0.10, 0.36, 0.13};
  Point3 lower_arm_rear_pivot{-0.25, 0.38, 0.14};
  Point3 lower_ball_joint{0.0, 0.745, 0.12};
  Point3 strut_top_mount{-0.04, 0.61, 0.72};
  Point3 strut_lower_mount{-0.015, 0.66, 0.40};  // on the knuckle, on the strut axis
  Point3 tie_rod_inner{-0.14, 0.33, 0.194};
  Point3 tie_rod_outer{-0.14, 0.70, 0.19};
  Point3 wheel_centre{0.0, 0.78, 0.30};
  Point3 bar_link{-0.02, 0.64, 0.40};  // anti-roll bar drop link on the strut/knuckle
};

// Rear semi-trailing arm, left side: one rigid arm + carrier rotating about the axis through its
// two bushes (a swept, inclined axis gives camber, toe and track change).
struct TrailingArmPoints {
  Point3 pivot_inner{-2.33, 0.25, 0.30};
  Point3 pivot_outer{-2.27, 0.62, 0.303};
  Point3 wheel_centre{-2.67, 0.78, 0.30};
  Point3 spring_lower{-2.55, 0.55, 0.20};  // on the arm
  Point3 spring_upper{-2.55, 0.53, 0.45};  // on the body
  Point3 damper_lower{-2.60, 0.62, 0.22};  // on the arm
  Point3 damper_upper{-2.62, 0.60, 0.62};  // on the body
  Point3 bar_link{-2.50, 0.50, 0.22};      // on the arm
};

// Solves the mechanism over travel and fills the table (configure time; no allocation). The
// static camber and toe-in [rad] set the spin axis at design; the loaded radius [m] places the
// contact point. Returns false if the mechanism does not assemble over the table's range.
bool build_macpherson_table(const MacPhersonPoints& p, double static_camber_rad,
                            double static_toe_in_rad, double loaded_radius_m,
                            KinematicTable& t) noexcept;
bool build_trailing_arm_table(const TrailingArmPoints& p, double static_camber_rad,
                              double static_toe_in_rad, double loaded_radius_m,
                              KinematicTable& t) noexcept;

// ---- model --------------------------------------------------------------------------------------

struct Multibody14Axle {
  double unsprung_mass_kg = 45.0;            // per corner [kg]
  double wheel_spin_inertia_kgm2 = 1.0;      // wheel + brake + hub (+ driveline share) [kg·m²]
  double spring_rate_n_per_m = 48000.0;      // at the spring, along its axis [N/m]
  double damping_n_s_per_m = 3400.0;         // at the damper, along its axis (linear) [N·s/m]
  double anti_roll_n_per_m = 22000.0;        // bar: force per metre of left-right link travel [N/m]
  double bump_clearance_m = 0.06;            // wheel travel before the bump stop [m]
  double bump_stiffness_n_per_m = 200000.0;  // bump stop, at the wheel, beyond clearance [N/m]
  double rebound_clearance_m = 0.08;         // extension before the rebound stop [m]
  double rebound_stiffness_n_per_m = 200000.0;      // [N/m]
  double static_camber_rad = -0.00873;              // at design, + top outward [rad]
  double static_toe_in_rad = 0.0;                   // at design [rad]
  double lateral_compliance_steer_rad_per_n = 0.0;  // steer per lateral tyre force, + steers
                                                    // with the force (left for Fy > 0) [rad/N]
  double camber_thrust_per_rad = 1.0;               // camber stiffness / Fz [1/rad]
};

struct Multibody14Model {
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
  double steering_compliance_rad_per_nm = 7.8e-5;  // front steer per N·m of the summed kingpin
                                                   // moments (rack, column, bushes) [rad/(N·m)]
  double compliance_time_constant_s = 0.03;        // lag of the compliance steer [s]
  double camber_thrust_fade_mps = 1.0;  // camber thrust ramps in from 0 over this speed [m/s]
  Integrator integrator = Integrator::kRk4;
  Multibody14Axle front;
  // Defaults: the shipped TSX file's values (the loader requires every key anyway).
  Multibody14Axle rear{40.0, 0.9,      70000.0,  4000.0,  16000.0, 0.06, 200000.0,
                       0.08, 200000.0, -0.01745, 0.00175, 0.0,     1.0};
  MacPhersonPoints front_points;
  TrailingArmPoints rear_points;

  MagicFormulaParams tire;      // the same tyre on all four corners
  PowertrainConfig powertrain;  // driveline, brakes, steering (front-wheel drive)

  // Derived by derive_multibody14() (done by load_multibody14()).
  struct Derived {
    double sprung_mass_kg = 0;
    double wheelbase_m = 0;
    double sprung_cg_height_m = 0;        // above ground at static ride [m]
    double sprung_cg_behind_front_m = 0;  // [m]
    std::array<double, 2> track_m{};      // front, rear: contact-patch centres at design [m]
    std::array<Eigen::Vector3d, kCorners> attach_body{};   // wheel centre at static ride, body [m]
    std::array<Eigen::Vector3d, kCorners> contact_body{};  // contact point at static ride, body
    std::array<double, kCorners> static_load_n{};          // tyre normal load at static ride [N]
    std::array<double, kCorners> spring_preload_n{};  // spring force at static ride, at the spring
    std::array<WheelParams, kCorners> wheel{};
    std::array<KinematicTable, 2> kin{};  // front, rear (left-side geometry)
  } d;
};

// ODE vector x (24): earth position of the sprung CG [m] (0-2), Euler angles roll, pitch, yaw
// [rad] (3-5), body velocity [m/s] (6-8), body rates p, q, r [rad/s] (9-11) — the same as
// lumped16's first 12 — then the earth heights of the wheel centres [m] (12-15), their
// vertical velocities [m/s] (16-19) and the compliance steer angles, + left [rad] (20-23).
inline constexpr int kMultibody14OdeSize = 24;
using Multibody14Vector = Eigen::Matrix<double, kMultibody14OdeSize, 1>;
enum Multibody14Index : int {
  kMX = 0,
  kMY = 1,
  kMZ = 2,
  kMRoll = 3,
  kMPitch = 4,
  kMYaw = 5,
  kMVx = 6,
  kMVy = 7,
  kMVz = 8,
  kMP = 9,
  kMQ = 10,
  kMR = 11,
  kMWheelZ = 12,
  kMWheelVz = 16,
  kMCompliance = 20,
};
static_assert(int{kMRoll} == int{kLRoll} && int{kMVx} == int{kLVx} && int{kMR} == int{kLR},
              "the same first 12 indices as lumped16");

// Steps whose start attitude and steer sines and cosines may come from the last one's (each
// link within 4.5e-16 of libm, sincos_step.hpp; the chain within 8 · 4.5e-16, tested).
inline constexpr std::uint32_t kMultibody14SincosCarryMax = 8;

struct Multibody14State {
  Multibody14Vector x = Multibody14Vector::Zero();  // see Multibody14Index
  IntegratorState<kMultibody14OdeSize> integrator{};
  std::array<WheelState, kCorners> wheel{};
  DrivelineState driveline{};
  double rack_travel_m = 0;  // rack position, positive steers left [m] (state)
  std::array<road::RoadHint, kCorners> hint{};

  // Outputs of the last step.
  std::array<double, kCorners> wheel_load_n{};          // tyre normal loads [N]
  std::array<double, kCorners> road_wheel_angle_rad{};  // total steer to the body, + left [rad]
  std::array<WheelOutput, kCorners> tyre{};  // per-corner tyre output (with camber thrust)
  std::array<double, kCorners> suspension_travel_m{};         // + bump [m]
  std::array<double, kCorners> camber_to_road_rad{};          // + top outward [rad]
  Eigen::Vector3d accel_body_mps2 = Eigen::Vector3d::Zero();  // sprung CG acceleration, body
  Eigen::Vector3d angular_accel_body_radps2 = Eigen::Vector3d::Zero();  // body [rad/s²]
  double engine_speed_radps = 0;
  int gear = 0;  // 1 … n in D, -1 in R, 0 in P/N
  double time_s = 0;
  std::uint64_t non_finite_steps = 0;  // steps refused for a non-finite input or result

  // The end-of-step attitude's sines and cosines (roll, pitch, yaw) and the angles they are of:
  // the next step starts from them instead of three libm sincos calls, if x still holds those
  // angles. They come from sincos_step off the step-start values, so they are re-taken from libm
  // every kMultibody14SincosCarryMax steps to keep the chain's rounding bounded (the NaN angles
  // make the first step take them from libm).
  std::array<double, 3> attitude_angle_rad{std::numeric_limits<double>::quiet_NaN(),
                                           std::numeric_limits<double>::quiet_NaN(),
                                           std::numeric_limits<double>::quiet_NaN()};
  std::array<double, 3> attitude_sin{}, attitude_cos{};
  std::uint32_t attitude_carried = 0;  // steps since they were last taken from libm
  // The same for the road-wheel angles (road_wheel_angle_rad): the held steer's sines and
  // cosines, from sincos_step off the last step's (the first step takes them from libm).
  std::array<double, kCorners> steer_sin{}, steer_cos{};
  std::uint32_t steer_carried = kMultibody14SincosCarryMax;  // the next step takes libm's
};

// Fills model.d from the parameters (configure time; builds the kinematic tables). Returns
// false if a suspension does not assemble (failed_axle: 0 front, 1 rear). Called by
// load_multibody14().
bool derive_multibody14(Multibody14Model& m, int* failed_axle = nullptr);

// Reads config/vehicles/*_multibody14.toml and the tyre and power-train files it names
// (relative paths from its directory). Throws config::ConfigError "FILE:LINE:COL: key '…': rule".
Multibody14Model load_multibody14(const std::filesystem::path& file);

// At static ride height on the road at earth (x, y), heading yaw_rad, moving forward at speed
// (wheels rolling), driveline started (engine at idle) with `selector` engaged. Not rt-safe.
Multibody14State initial_multibody14_state(const Multibody14Model& m, const road::Road& road,
                                           double x_m, double y_m, double yaw_rad, double speed_mps,
                                           Selector selector = Selector::N);

// One tick (rt-safe). Non-finite driver inputs, dt outside (0, 0.1] s or a non-finite result
// (or |vx| beyond max_speed_mps): the state is left unchanged but for non_finite_steps (counted)
// and kNonFinite is returned; the caller decides the safe reaction.
StepStatus step(const Multibody14Model& m, Multibody14State& s, const Multibody14Inputs& in,
                const road::Road& road, double dt_s) noexcept;

namespace detail {
// step() is compiled twice, for AVX2 and for the baseline x86-64, and picks one once at start-up
// (rt/cpu_features.hpp). This runs the one asked for (the baseline where the CPU lacks AVX2),
// for the test that both give the same bits.
StepStatus step_variant(const Multibody14Model& m, Multibody14State& s, const Multibody14Inputs& in,
                        const road::Road& road, double dt_s, bool avx2) noexcept;
}  // namespace detail

// Specific force (acceleration minus gravity) at a point fixed to the sprung body, body frame
// [m/s²] (at rest on flat ground: (0, 0, +g)). point_body: from the sprung CG [m] (rt-safe).
Eigen::Vector3d specific_force_at(const Multibody14State& s,
                                  const Eigen::Vector3d& point_body) noexcept;

// Body-to-earth rotation of the sprung mass (Z-Y-X Euler angles of the state).
Eigen::Matrix3d body_to_earth(const Multibody14Vector& x) noexcept;

// Linear steady-state figures of the model at static load (for validation and reports).
struct Multibody14Linear {
  double tyre_front_npr = 0, tyre_rear_npr = 0;  // 2·Ky(static corner load) per axle [N/rad]
  double front_npr = 0, rear_npr = 0;            // effective axle cornering stiffness [N/rad]
  // Axle lateral force per geometric axle slip angle (steering-wheel angle / ratio − (v ± l·r)/u
  // at the axle), compliance, roll steer and camber thrust included, before the aligning
  // moments' yaw share is folded into front_npr / rear_npr [N/rad].
  double front_axle_force_npr = 0, rear_axle_force_npr = 0;
  double roll_gradient_rad_per_mps2 = 0;                   // body roll / ay [rad/(m/s²)]
  double front_roll_centre_m = 0, rear_roll_centre_m = 0;  // at design [m]
  double front_roll_steer = 0, rear_roll_steer = 0;  // steer / suspension roll, + left [rad/rad]
  double front_pneumatic_trail_m = 0;                // at static load, small slip [m]
  double rear_pneumatic_trail_m = 0;                 // [m]
};
Multibody14Linear linear_figures(const Multibody14Model& m) noexcept;

// The single-track model with the same mass, inertia, geometry and steering ratio, and the
// effective axle cornering stiffnesses of linear_figures(): the tyres at static load with the
// steering and lateral-force compliance steer, roll steer, roll camber thrust and the aligning
// moments' yaw moment folded in.
SingleTrackParams equivalent_single_track(const Multibody14Model& m) noexcept;

}  // namespace drivesim::vehicle
