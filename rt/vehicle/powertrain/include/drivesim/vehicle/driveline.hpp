#pragma once
// Power train: engine → static torque converter (with lock-up clutch) → automatic transmission
// (P/R/N/D, shift map, shift time) → final drive → open differential → driven wheels.
// Pure step over constant parameters and a mutable state: no allocation, no I/O, no clock, no
// exceptions (rt-safe). SI units: speeds in rad/s, torques in N·m, vehicle speed in m/s.
//
// Quasi-static: the engine speed (engine + converter pump inertia) is the only integrated state.
// The turbine, the gear train and the differential are massless and kinematic: the turbine
// speed follows from the driven-wheel speeds through the differential (case speed = mean of the
// wheel speeds), the final drive and the gear, and the turbine torque reaches the wheels through
// the same ratios and the gear efficiencies. The wheel model integrates the wheel speeds (with
// the driveline inertia on the wheel side lumped into the wheels).
//
// Torque converter (static, Kotwicki-style maps), speed ratio SR = ω_turbine / ω_pump:
//   pump torque     T_p = (ω_p / K(SR))²            K: capacity factor [rad/s / √(N·m)]
//   turbine torque  T_t = TR(SR) · T_p              TR: torque ratio, TR(0) = stall ratio,
//                                                   TR = 1 from the coupling point on.
// K is given in the file in rpm/√(N·m); (n_rpm / K_rpm)² = (ω / K_SI)² with K_SI = K_rpm·π/30.
// Internally the table is held as C(SR) = 1/K² [N·m/(rad/s)²], which is finite everywhere and
// goes to 0 at SR = 1 (no slip, no torque), so the converter is well defined at zero pump speed.
// Overrun (turbine faster than pump, engine braking): the turbine drives the pump with
// SR' = ω_p/ω_t, T_p = T_t = −r_o·C(SR')·ω_t², TR = 1 (r_o: overrun capacity ratio).
// Turbine turned backwards (ω_t < 0, e.g. rolling back in D): T_p = C(0)·ω_p²,
// T_t = TR(0)·C(0)·ω_p² + r_o·C(0)·ω_t². Continuous over all (ω_p ≥ 0, ω_t) and 0 at (0, 0);
// the turbine power never exceeds the pump power.

#include <array>
#include <cstdint>

#include "drivesim/vehicle/engine.hpp"

namespace drivesim::vehicle {

inline constexpr int kMaxGears = 8;                 // forward gears
inline constexpr std::size_t kMaxShiftPoints = 12;  // throttle breakpoints of the shift map

enum class Selector : std::uint8_t { P = 0, R = 1, N = 2, D = 3 };

struct TorqueConverterParams {
  Curve inverse_capacity;  // C(SR) = 1/K² over SR ∈ [0, 1] [N·m/(rad/s)²], C(1) = 0
  Curve torque_ratio;      // TR(SR), ≥ 1, non-increasing, = 1 at and above the coupling point
  double coupling_speed_ratio = 0.85;   // first SR with TR = 1 (derived from the table) [-]
  double overrun_capacity_ratio = 0.7;  // r_o: capacity in reverse flow / drive capacity [-]
};

struct TorqueConverterOutput {
  double pump_torque_nm = 0.0;     // torque the converter absorbs from the engine [N·m]
  double turbine_torque_nm = 0.0;  // torque it delivers to the turbine shaft [N·m]
  double speed_ratio = 0.0;        // ω_t/ω_p (0 when the pump is at rest) [-]
  double torque_ratio = 1.0;       // T_t/T_p where defined [-]
};

// Static converter maps at pump speed ≥ 0 and any turbine speed [rad/s].
TorqueConverterOutput torque_converter(const TorqueConverterParams& p, double pump_speed_radps,
                                       double turbine_speed_radps) noexcept;
// The same with a speed-ratio segment hint shared by the two maps (Curve::operator()(v, hint)):
// for runs of nearby operating points, the same results bit for bit.
TorqueConverterOutput torque_converter(const TorqueConverterParams& p, double pump_speed_radps,
                                       double turbine_speed_radps, std::size_t& sr_hint) noexcept;
// Its pump torque alone [N·m] (the engine-speed balance needs no more): the same branches and
// expressions, so the same value bit for bit, without the torque-ratio look-up.
double converter_pump_torque(const TorqueConverterParams& p, double pump_speed_radps,
                             double turbine_speed_radps, std::size_t& sr_hint) noexcept;
// And its turbine torque alone [N·m] (the wheel-torque slope's probe), likewise.
double converter_turbine_torque(const TorqueConverterParams& p, double pump_speed_radps,
                                double turbine_speed_radps, std::size_t& sr_hint) noexcept;
// Capacity factor K(SR) [rad/s / √(N·m)]; +∞ at SR ≥ 1.
double capacity_factor(const TorqueConverterParams& p, double speed_ratio) noexcept;

struct LockupParams {
  bool enabled = true;
  int min_gear = 4;              // lowest gear that locks up [1 … gears]
  double on_speed_mps = 19.4;    // locks at or above this vehicle speed [m/s]
  double off_speed_mps = 16.7;   // releases below this vehicle speed [m/s]
  double capacity_nm = 400.0;    // clutch torque capacity, fully applied [N·m]
  double slip_band_radps = 2.1;  // T = c·C·tanh(slip / band): controlled-slip smoothing [rad/s]
  double engage_time_s = 0.8;    // ramp of the apply pressure 0 → 1 [s]
  double release_time_s = 0.2;   // ramp 1 → 0 [s]
};

struct TransmissionParams {
  int gears = 5;                               // forward gears [1 … kMaxGears]
  std::array<double, kMaxGears> ratio{};       // gear ratios, gear 1 at index 0 (> 0) [-]
  std::array<double, kMaxGears> efficiency{};  // mesh efficiency per gear [0 … 1]
  double reverse_ratio = 2.8;                  // magnitude; reverse turns the output backwards
  double reverse_efficiency = 0.93;            // [0 … 1]
  double final_drive_ratio = 4.4;              // [-]
  double final_drive_efficiency = 0.97;        // [0 … 1]

  // Shift map: vehicle-speed thresholds over driver throttle, one row per gear pair:
  // upshift[g] for g+1 → g+2 (gear 1 → 2 in row 0), downshift[g] for g+2 → g+1.
  // Configuration guarantees downshift < upshift for the same pair at every throttle
  // (hysteresis) and thresholds increasing with gear, so a constant speed never hunts.
  std::array<double, kMaxShiftPoints> shift_throttle{};  // breakpoints [0 … 1]
  std::size_t shift_points = 0;
  std::array<std::array<double, kMaxShiftPoints>, kMaxGears - 1> upshift_mps{};
  std::array<std::array<double, kMaxShiftPoints>, kMaxGears - 1> downshift_mps{};
  double shift_tyre_radius_m = 0.31;  // the TCU's rolling radius: vehicle speed from the output

  double shift_time_s = 0.4;               // ratio change from old to new gear [s]
  double shift_torque_dip = 0.3;           // output torque reduction at mid-shift [0 … 1]
  double engage_time_s = 0.4;              // garage shift N → D / N → R [s]
  double park_lock_below_mps = 1.4;        // the park pawl engages only below this speed [m/s]
  double reverse_inhibit_above_mps = 2.2;  // R is refused (acts as N) above this forward speed

  LockupParams lockup;
};

struct DrivelineParams {
  EngineParams engine;
  TorqueConverterParams converter;
  TransmissionParams transmission;
};

struct DrivelineState {
  EngineState engine;
  Selector range = Selector::P;  // the range the transmission has engaged
  int gear = 1;                  // engaged forward gear [1 … gears] (meaningful in D)
  int from_gear = 1;             // gear being left while shifting
  bool shifting = false;
  double shift_elapsed_s = 0.0;  // time into the current shift [s]
  double engagement = 0.0;       // forward/reverse clutch engagement (garage shift) [0 … 1]
  bool lockup_on = false;        // lock-up commanded
  double lockup = 0.0;           // lock-up apply [0 … 1]
  bool park_engaged = false;     // park pawl in (latched until the selector leaves P)
  // Table segment hints carried from step to step (the operating point moves little in 1 ms):
  // they only skip searches, every look-up checks its hint, so they never change a result.
  EngineTableHints engine_hints;
  std::size_t converter_hint = 0;  // speed-ratio segment of the converter maps
};

struct DrivelineInputs {
  double pedal = 0.0;                   // accelerator pedal travel [0 … 1]
  Selector selector = Selector::P;      // driver's selector lever
  double left_wheel_speed_radps = 0.0;  // driven wheels, spin about their axles [rad/s]
  double right_wheel_speed_radps = 0.0;
  bool ignition = true;  // key on
  bool crank = false;    // starter request (only honoured in P or N)
};

struct DrivelineOutputs {
  double left_wheel_torque_nm = 0.0;  // drive torque on each driven wheel (+ forwards) [N·m]
  double right_wheel_torque_nm = 0.0;
  // ∂T_wheel/∂ω_wheel for each wheel at frozen engine speed [N·m·s/rad] (≤ 0 in normal
  // operation): lets the wheel model integrate the converter coupling linearly implicitly.
  double wheel_torque_slope_nms = 0.0;
  bool park_lock = false;  // P engaged: the chassis must hold the driven wheels

  double engine_speed_radps = 0.0;  // at the end of the step [rad/s]
  double engine_torque_nm = 0.0;    // crank torque from combustion/friction (+ starter) [N·m]
  double throttle = 0.0;            // effective throttle (driver and idle control) [0 … 1]
  double driver_throttle = 0.0;     // from the pedal map alone [0 … 1]
  bool fuel_cut = false;            // rev limiter active
  bool engine_running = false;

  double pump_torque_nm = 0.0;       // converter + lock-up clutch load on the engine [N·m]
  double turbine_speed_radps = 0.0;  // [rad/s]
  double turbine_torque_nm = 0.0;    // converter + lock-up clutch torque on the turbine [N·m]
  double tc_speed_ratio = 0.0;       // ω_t/ω_p [-]
  double tc_torque_ratio = 1.0;      // converter torque ratio [-]
  double lockup_torque_nm = 0.0;     // part of the turbine torque through the clutch [N·m]
  double lockup = 0.0;               // lock-up apply [0 … 1]

  int gear = 0;         // engaged gear: 1 … n in D, -1 in R, 0 in P or N
  int target_gear = 0;  // gear being shifted into (= gear when not shifting)
  bool shifting = false;
  double shift_progress = 0.0;      // [0 … 1] through the current shift
  double overall_ratio = 0.0;       // turbine speed / differential-case speed, signed [-]
  double output_speed_radps = 0.0;  // differential-case speed [rad/s]
  double vehicle_speed_mps = 0.0;   // the TCU's estimate (case speed × shift tyre radius)
};

// A started car in P: engine at idle, gear 1.
DrivelineState initial_driveline_state(const DrivelineParams& p) noexcept;

// One step of dt [s]: transmission logic (range, shift map, shift, lock-up), engine management,
// then the engine speed integrated (linearly implicit in the converter and clutch coupling, so
// it is stable for steps well beyond 10 ms), and the wheel torques at the new engine speed.
void step_driveline(const DrivelineParams& p, DrivelineState& s, const DrivelineInputs& in,
                    double dt_s, DrivelineOutputs& out) noexcept;

// Shift-map thresholds [m/s] at a driver throttle, for gear pair g → g+1 (g from 1).
double upshift_speed(const TransmissionParams& p, int gear, double throttle) noexcept;
double downshift_speed(const TransmissionParams& p, int gear_from, double throttle) noexcept;
// The gear the shift map selects from scratch at a vehicle speed and throttle (entering D).
int gear_for_speed(const TransmissionParams& p, double speed_mps, double throttle) noexcept;

}  // namespace drivesim::vehicle
