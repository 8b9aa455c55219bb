#pragma once
// Engine: accelerator pedal → throttle (linear map with a dead band), a torque map over engine
// speed × throttle, idle speed control, rev limiter and stall handling.
// Pure functions over constant parameters and a small mutable state: no allocation, no I/O, no
// clock, no exceptions (rt-safe). The parameters come from the powertrain file at configure time
// (powertrain_config.hpp). SI units throughout: speeds in rad/s, torques in N·m.
//
// Torque at the crank, fuelled:  T(ω, θ) = T_ct(ω) + f(θ, ω) · (T_wot(ω) − T_ct(ω))
//   T_wot  full-load (wide-open-throttle) curve,
//   T_ct   closed-throttle curve: friction + pumping, ≤ 0 (what a motored engine absorbs),
//   f      load fraction, a bilinear table over throttle × speed with f(0, ω) = 0, f(1, ω) = 1.
// Not fuelled (fuel cut, stalled, ignition off): T = T_ct(ω).
//
// This header also holds the fixed-capacity lookup tables that the powertrain models share
// (Curve, Map): arrays, not vectors, so the parameter blocks are trivially copyable.

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>

namespace drivesim::vehicle {

inline constexpr std::size_t kMaxCurvePoints = 32;  // breakpoints of a 1-D curve / map column
inline constexpr std::size_t kMaxMapRows = 16;      // rows of a 2-D map

// y(x), piecewise linear over strictly increasing breakpoints, held constant beyond the ends.
// An empty curve is 0 everywhere; one point is a constant.
struct Curve {
  std::array<double, kMaxCurvePoints> x{};
  std::array<double, kMaxCurvePoints> y{};
  std::size_t n = 0;

  // Index i of the segment [x[i], x[i+1]] holding v (clamped to the first/last segment).
  std::size_t segment(double v) const noexcept {
    if (n < 2 || v <= x[0]) return 0;
    if (v >= x[n - 1]) return n - 2;
    const double* it = std::upper_bound(x.data(), x.data() + n, v);
    return static_cast<std::size_t>(it - x.data()) - 1;
  }
  double operator()(double v) const noexcept {
    if (n == 0) return 0.0;
    if (n == 1 || v <= x[0]) return y[0];
    if (v >= x[n - 1]) return y[n - 1];
    const std::size_t i = segment(v);
    const double t = (v - x[i]) / (x[i + 1] - x[i]);
    return y[i] + t * (y[i + 1] - y[i]);
  }
  // operator() with a segment hint, for look-ups that come in runs a small step apart (a
  // finite-difference probe, the start and the end of a step): the segment search is skipped
  // while `hint` still brackets v, and the hint is updated after a search. The interior
  // segment is unique (x[i] <= v < x[i+1], what segment() returns), so the result is the same
  // as operator()'s, bit for bit. Any hint value is valid; 0 is a fine start.
  double operator()(double v, std::size_t& hint) const noexcept {
    // A hint strictly below v brackets an interior v: the range checks below are decided.
    if (hint + 1 < n && x[hint] < v && v < x[hint + 1]) {
      const double t = (v - x[hint]) / (x[hint + 1] - x[hint]);
      return y[hint] + t * (y[hint + 1] - y[hint]);
    }
    if (n == 0) return 0.0;
    if (n == 1 || v <= x[0]) return y[0];
    if (v >= x[n - 1]) return y[n - 1];
    const std::size_t i = interior_segment(v, hint);
    const double t = (v - x[i]) / (x[i + 1] - x[i]);
    return y[i] + t * (y[i + 1] - y[i]);
  }
  // The segment of an interior v (x[0] < v < x[n-1], or NaN), through `hint` (see above).
  std::size_t interior_segment(double v, std::size_t& hint) const noexcept {
    if (hint + 1 < n && x[hint] <= v && v < x[hint + 1]) return hint;
    hint = static_cast<std::size_t>(std::upper_bound(x.data(), x.data() + n, v) - x.data()) - 1;
    return hint;
  }
  // dy/dx on the segment holding v (0 beyond the ends).
  double slope(double v) const noexcept {
    if (n < 2 || v < x[0] || v > x[n - 1]) return 0.0;
    const std::size_t i = segment(v);
    return (y[i + 1] - y[i]) / (x[i + 1] - x[i]);
  }
};

// z(row, col), bilinear over strictly increasing row and column breakpoints, clamped at the edges.
struct Map {
  std::array<double, kMaxMapRows> row{};      // e.g. throttle [-]
  std::array<double, kMaxCurvePoints> col{};  // e.g. engine speed [rad/s]
  std::array<std::array<double, kMaxCurvePoints>, kMaxMapRows> z{};
  std::size_t rows = 0;
  std::size_t cols = 0;

  double operator()(double r, double c) const noexcept {
    if (rows == 0 || cols == 0) return 0.0;
    std::size_t i = 0, j = 0;
    double tr = 0.0, tc = 0.0;
    locate(row.data(), rows, r, i, tr);
    locate(col.data(), cols, c, j, tc);
    const std::size_t i1 = rows > 1 ? i + 1 : i;
    const std::size_t j1 = cols > 1 ? j + 1 : j;
    const double a = z[i][j] + tc * (z[i][j1] - z[i][j]);
    const double b = z[i1][j] + tc * (z[i1][j1] - z[i1][j]);
    return a + tr * (b - a);
  }

  // A row coordinate located once, for several look-ups at the same r (see at_row()).
  struct RowAt {
    std::size_t i = 0, i1 = 0;  // the two rows to blend
    double t = 0.0;             // weight of row i1 [-]
  };
  // With a row hint (as Curve's): the same i and t as operator()'s own locate.
  RowAt locate_row(double r, std::size_t& row_hint) const noexcept {
    RowAt ra;
    if (rows == 0) return ra;
    if (rows < 2 || r <= row[0]) {
      ra.i = 0;
      ra.t = 0.0;
    } else if (r >= row[rows - 1]) {
      ra.i = rows - 2;
      ra.t = 1.0;
    } else {
      if (!(row_hint + 1 < rows && row[row_hint] <= r && r < row[row_hint + 1])) {
        row_hint = static_cast<std::size_t>(std::upper_bound(row.data(), row.data() + rows, r) -
                                            row.data()) -
                   1;
      }
      ra.i = row_hint;
      ra.t = (r - row[ra.i]) / (row[ra.i + 1] - row[ra.i]);
    }
    ra.i1 = rows > 1 ? ra.i + 1 : ra.i;
    return ra;
  }
  // operator()(r, c) with r located by locate_row(r) and a column hint (as Curve's): the same
  // arithmetic in the same order, so the same result bit for bit.
  double at_row(const RowAt& ra, double c, std::size_t& col_hint) const noexcept {
    if (rows == 0 || cols == 0) return 0.0;
    std::size_t j = 0;
    double tc = 0.0;
    if (col_hint + 1 < cols && col[col_hint] < c && c < col[col_hint + 1]) {
      j = col_hint;  // strictly inside the hinted interior segment (as Curve's)
      tc = (c - col[j]) / (col[j + 1] - col[j]);
    } else if (cols < 2 || c <= col[0]) {
      j = 0;
      tc = 0.0;
    } else if (c >= col[cols - 1]) {
      j = cols - 2;
      tc = 1.0;
    } else {
      if (!(col_hint + 1 < cols && col[col_hint] <= c && c < col[col_hint + 1])) {
        col_hint = static_cast<std::size_t>(std::upper_bound(col.data(), col.data() + cols, c) -
                                            col.data()) -
                   1;
      }
      j = col_hint;
      tc = (c - col[j]) / (col[j + 1] - col[j]);
    }
    const std::size_t j1 = cols > 1 ? j + 1 : j;
    const double a = z[ra.i][j] + tc * (z[ra.i][j1] - z[ra.i][j]);
    const double b = z[ra.i1][j] + tc * (z[ra.i1][j1] - z[ra.i1][j]);
    return a + ra.t * (b - a);
  }

 private:
  static void locate(const double* axis, std::size_t n, double v, std::size_t& i,
                     double& t) noexcept {
    if (n < 2 || v <= axis[0]) {
      i = 0;
      t = 0.0;
      return;
    }
    if (v >= axis[n - 1]) {
      i = n - 2;
      t = 1.0;
      return;
    }
    i = static_cast<std::size_t>(std::upper_bound(axis, axis + n, v) - axis) - 1;
    t = (v - axis[i]) / (axis[i + 1] - axis[i]);
  }
};

struct EngineParams {
  // Accelerator pedal → throttle: θ = clamp((pedal − dead_band) / (full_throttle − dead_band)).
  double pedal_dead_band = 0.02;      // pedal travel before the throttle opens [0 … 1]
  double pedal_full_throttle = 0.98;  // pedal travel at which the throttle is wide open [0 … 1]

  Curve full_load_nm;        // T_wot over engine speed [rad/s] → [N·m]
  Curve closed_throttle_nm;  // T_ct over engine speed [rad/s] → [N·m], ≤ 0
  Map load_fraction;         // f over throttle [-] (rows) × engine speed [rad/s] (columns)

  double inertia_kgm2 = 0.17;  // crank, flywheel/flex plate and converter pump with its oil

  // Idle speed control: a PI on the speed error that opens the throttle (the idle air valve)
  // as far as needed, in parallel with the driver: θ = max(θ_driver, θ_idle).
  double idle_speed_radps = 73.3;    // target [rad/s] (700 rpm)
  double idle_kp_per_radps = 0.004;  // throttle per rad/s of error [1/(rad/s)]
  double idle_ki_per_rad = 0.02;     // throttle per rad of integrated error [1/rad]
  double idle_max_throttle = 0.15;   // authority of the idle controller [0 … 1]

  // Stall: a running engine below this speed dies (fuel off) unless idle control holds it.
  double stall_speed_radps = 31.4;  // [rad/s] (300 rpm)
  // Start: cranking (starter torque) until the engine reaches start speed, then fuel on.
  double start_speed_radps = 47.1;  // [rad/s] (450 rpm)
  double starter_torque_nm = 60.0;  // at the crank while cranking [N·m]

  // Rev limiter: fuel is cut at or above cut-off and restored below resume (hysteresis).
  double cutoff_speed_radps = 743.6;  // [rad/s] (7100 rpm)
  double resume_speed_radps = 722.6;  // [rad/s] (6900 rpm)
};

struct EngineState {
  double speed_radps = 0.0;    // crank speed, never negative [rad/s]
  bool running = false;        // combustion enabled (not stalled, ignition on)
  bool fuel_cut = false;       // rev limiter active
  double idle_integral = 0.0;  // idle PI integrator, as throttle [0 … idle_max_throttle]
};

// What the engine controls command for this step (from engine_control()).
struct EngineCommand {
  double throttle = 0.0;           // effective throttle, driver and idle control [0 … 1]
  double driver_throttle = 0.0;    // from the pedal alone [0 … 1]
  double idle_throttle = 0.0;      // idle controller output [0 … 1]
  bool fuelled = false;            // running and not cut by the rev limiter
  double starter_torque_nm = 0.0;  // cranking torque [N·m]
};

// An engine running at idle speed: the initial state of a car that has been started.
EngineState running_engine(const EngineParams& p) noexcept;

// Pedal travel [0 … 1] → throttle [0 … 1].
double pedal_to_throttle(const EngineParams& p, double pedal) noexcept;

// Crank torque [N·m] at speed [rad/s] and throttle [0 … 1], fuelled or not (see the top).
double engine_torque(const EngineParams& p, double speed_radps, double throttle,
                     bool fuelled) noexcept;

// Segment hints for the engine's tables: one speed segment shared by the three speed tables
// (each checks it against its own axis) and the throttle-map row. Carried from one look-up to
// the next (and from step to step), they skip searches; they never change a result.
struct EngineTableHints {
  std::size_t speed = 0;
  std::size_t throttle = 0;
};

// engine_torque() at several speeds for one throttle and fuel state (the driveline's step and
// its finite-difference probe): the throttle row located once, the speed segments through the
// hints, so a run of nearby speeds skips the searches. Same arithmetic as engine_torque(): the
// same results bit for bit.
class EngineTorqueAt {
 public:
  EngineTorqueAt(const EngineParams& p, double throttle, bool fuelled,
                 EngineTableHints& hints) noexcept;
  double operator()(double speed_radps) noexcept;

 private:
  const EngineParams* p_;
  EngineTableHints* hints_;
  Map::RowAt row_;
  bool fuelled_;
};

// Engine management for one step at the current speed: stall and start transitions, rev
// limiter, idle PI (advances its integrator by dt). `crank` requests the starter (the caller
// applies the neutral-safety interlock); ignition off stops the engine.
EngineCommand engine_control(const EngineParams& p, EngineState& s, double pedal, bool ignition,
                             bool crank, double dt_s) noexcept;
// The same with the pedal already mapped: driver_throttle = pedal_to_throttle(p, pedal).
EngineCommand engine_control_at_throttle(const EngineParams& p, EngineState& s,
                                         double driver_throttle, bool ignition, bool crank,
                                         double dt_s) noexcept;

struct EngineStepResult {
  EngineCommand command;
  double torque_nm = 0.0;  // crank torque delivered over the step (incl. starter) [N·m]
};

// A free engine on a dynamometer: one step against an external load torque [N·m] (positive
// absorbs power). Integrates J·dω/dt = T − T_load, ω ≥ 0. The driveline has its own,
// converter-coupled integration (driveline.hpp); this one is for tests and tools.
EngineStepResult step_engine(const EngineParams& p, EngineState& s, double pedal,
                             double load_torque_nm, double dt_s, bool ignition = true,
                             bool crank = false) noexcept;

}  // namespace drivesim::vehicle
