#pragma once
// Discrete filters and limiters for motion cueing. Everything here is rt-safe (no allocation, no
// I/O, no exceptions) except the design helpers marked "configure time".
//
// Linear filters are continuous-time systems in companion (controllable canonical) form
//
//     ξ⁽ⁿ⁾ + c[n−1]·ξ⁽ⁿ⁻¹⁾ + … + c[1]·ξ′ + c[0]·ξ = u,         D(s) = sⁿ + c[n−1]sⁿ⁻¹ + … + c[0]
//
// whose state is (ξ, ξ′, …, ξ⁽ⁿ⁻¹⁾). Every derivative ξ⁽ᵏ⁾ (0 ≤ k ≤ n) is an output, with transfer
// function sᵏ/D(s) from u: k = n is the proper high-pass sⁿ/D(s), and "high-pass, then integrate
// twice" is read off at k = n − 2 (position) and k = n − 1 (velocity) without separate integrators,
// so the position inherits the high-pass's zero at s = 0 exactly and re-centres.
//
// Discretisation: the bilinear (Tustin) rule applied to the state equation,
//     x[k+1] = x[k] + (h/2)·(A·(x[k] + x[k+1]) + B·(u[k] + u[k+1])),
// which is exactly the substitution s ← (2/h)(z−1)/(z+1) for every output. With pre-warping at
// ω_p the step h is replaced by h′ = (2/ω_p)·tan(ω_p·h/2), so that the discrete frequency response
// equals the continuous one at ω_p exactly (s ← ω_p/tan(ω_p h/2)·(z−1)/(z+1)). Because the state is
// the continuous one, a change of step size (the loop takes a longer step after an overrun) only
// changes the matrices, never the meaning of the state: no transient.

#include <Eigen/Core>
#include <array>
#include <algorithm>
#include <cmath>
#include <limits>

namespace drivesim::motion {

// A continuous-time SISO system of order 1 … 3 in companion form (see above).
struct CompanionModel {
  int order = 0;                // n, 1 … 3
  std::array<double, 3> c{};    // c[0] … c[n−1] of D(s); the leading coefficient is 1
  double prewarp_radps = 0.0;   // ω_p: frequency matched exactly by the discretisation, 0 = none
};

// Its state and the cached discretisation for the last step size (recomputed by
// companion_step when the step size changes: arithmetic only, rt-safe).
struct CompanionState {
  Eigen::Vector3d x = Eigen::Vector3d::Zero();  // (ξ, ξ′, ξ″) of the continuous system
  double u_prev = 0.0;                          // input at the previous sample
  double h_s = 0.0;                             // step the matrices below were made for [s]
  Eigen::Matrix3d M = Eigen::Matrix3d::Identity();  // x[k+1] = M·x[k] + N·(u[k] + u[k+1])
  Eigen::Vector3d N = Eigen::Vector3d::Zero();
};

// Design helpers (configure time; no validation: see validate() of the users).
//   D(s) = s + ω                                          (first order)
//   D(s) = s² + 2ζω_n·s + ω_n²                            (second order)
//   D(s) = (s² + 2ζω_n·s + ω_n²)(s + ω_b)                 (third order)
// Pre-warping (when `prewarp`) is at ω_n (at ω for the first order).
CompanionModel first_order(double w_radps, bool prewarp) noexcept;
CompanionModel second_order(double wn_radps, double zeta, bool prewarp) noexcept;
CompanionModel third_order(double wn_radps, double zeta, double wb_radps, bool prewarp) noexcept;

// Resets the state to rest (x = 0) with the input at u0 (the input held so far).
// Note: at rest with u0 ≠ 0 the system is not in equilibrium unless c[0]·ξ = u0; use
// companion_settle() for that.
void companion_reset(CompanionState& s, double u0 = 0.0) noexcept;
// Puts the state in the equilibrium for a constant input u0: ξ = u0/c[0], derivatives 0.
void companion_settle(const CompanionModel& m, CompanionState& s, double u0) noexcept;

// Makes s.M, s.N for h_s (companion_step calls it when the step size changes).
void companion_discretise(const CompanionModel& m, CompanionState& s, double h_s) noexcept;

// One step of h_s seconds to the new input u (h_s > 0). Inline: the step itself is a 3×3
// product, smaller than a call.
inline void companion_step(const CompanionModel& m, CompanionState& s, double u,
                           double h_s) noexcept {
  if (m.order < 1 || m.order > 3 || !(h_s > 0.0)) return;
  if (h_s != s.h_s) companion_discretise(m, s, h_s);
  const Eigen::Vector3d next = s.M * s.x + s.N * (u + s.u_prev);
  s.x = next;
  s.u_prev = u;
}

// ξ⁽ᵏ⁾ after the last step (k = 0 … order); for k = order, u − c·x with the last input.
inline double companion_output(const CompanionModel& m, const CompanionState& s, int k) noexcept {
  if (k < 0 || k > m.order) return 0.0;
  if (k < m.order) return s.x[k];
  double y = s.u_prev;
  for (int j = 0; j < m.order; ++j) y -= m.c[static_cast<std::size_t>(j)] * s.x[j];
  return y;
}

// Soft limiter, C¹-continuous and odd: passes |x| ≤ knee unchanged, then approaches ±limit as
//   knee + (limit − knee)·tanh((|x| − knee)/(limit − knee)).
// Requires 0 ≤ knee < limit; knee = limit is a hard clamp.
inline double soft_limit(double x, double knee, double limit) noexcept {
  if (!(limit > knee)) return std::clamp(x, -limit, limit);
  const double ax = std::abs(x);
  if (ax <= knee) return x;
  const double span = limit - knee;
  return std::copysign(knee + span * std::tanh((ax - knee) / span), x);
}

// The "square-root controller": the velocity that brings an error e to zero while decelerating
// at most `accel`, linear (gain k) near zero and C¹-continuous: v = k·e for |e| ≤ accel/k²,
// otherwise sign(e)·sqrt(2·accel·(|e| − accel/(2k²))). Never more than |e|/h (no overshoot within
// one step of h seconds).
double sqrt_controller(double e, double k_per_s, double accel, double h_s) noexcept;

// The fastest velocity towards a limit `d` away (d ≥ 0) from which a discrete trajectory
//   v[k+1] = v[k] − a·h,   x[k+1] = x[k] + v[k+1]·h
// comes to rest without passing the limit: the exact discrete braking curve (≈ sqrt(2·a·d) for
// d ≫ a·h²). 0 at d = 0, so resting at a limit is allowed without chatter.
double braking_velocity(double d, double a, double h_s) noexcept;

// A position/velocity/acceleration-limited follower of a target (LinuxCNC limit3 in spirit),
// one axis. Semi-implicit Euler: v[k+1] = v[k] + a·h, x[k+1] = x[k] + v[k+1]·h. Guarantees every
// step: min ≤ x ≤ max, |v| ≤ vmax, |v[k+1] − v[k]| ≤ amax·h — no velocity jump, whatever the
// target does (steps, NaN, far outside the range).
struct Limit3Params {
  double min = -1.0, max = 1.0;  // position range [unit]
  double vmax = 1.0;             // |velocity| limit [unit/s], > 0
  double amax = 1.0;             // |acceleration| limit [unit/s²], > 0
  double braking_accel = 1.0;    // deceleration planned when approaching min/max, ≤ amax
  double track_gain_per_s = 5.0;  // linear gain of the error feedback [1/s]
  double track_accel = 1.0;       // deceleration assumed by the error feedback [unit/s²]
};

struct Limit3State {
  double x = 0.0;  // output position [unit]
  double v = 0.0;  // output velocity [unit/s]
  double a = 0.0;  // output acceleration over the last step [unit/s²]
  bool off_target = false;       // re-joining the target after a limit shaped the output
  double rate_prev = 0.0;        // target rate used in the last step [unit/s]
  bool rate_prev_valid = false;  // … and whether it was the target's own (not clamped/invalid)
};

// The constants limit3_step derives from Limit3Params for one step size. A caller that steps at
// a fixed size computes them once (limit3_constants) instead of every step: the same expressions,
// so the same results.
struct Limit3Constants {
  double h_s = 0.0;           // the step size they are for [s]; 0: not computed yet
  double braking = 0.0;       // min(braking_accel, amax) [unit/s²]
  double far = 0.0;           // beyond this from a range end the braking curve allows > vmax
  double dv = 0.0;            // amax·h [unit/s]
  double rejoin_dv = 0.0;     // min(track_accel, amax)·h [unit/s]
  double linear = 0.0;        // sqrt_controller's linear zone track_accel/track_gain² [unit]
  bool plain_feedback = true;  // track_accel or track_gain ≤ 0: linear feedback only
  double on_target_tol = 0.0;  // 1e-9 of the range [unit]
  // The braking curve's lower bound may stand in for the curve (see limit3_step): the limits
  // are positive and finite, dv ≤ vmax, and vmax/(braking·h) < 1e6.
  bool bound_ok = false;
};
Limit3Constants limit3_constants(const Limit3Params& p, double h_s) noexcept;

// Follows `target` moving at `target_rate` (feed-forward), with feedback through
// sqrt_controller(track_gain_per_s, track_accel). On the target's path the acceleration may reach
// amax, so a target that stays inside all limits is followed exactly; after a limit shaped the
// output, it follows the target's own acceleration and closes the gap with at most track_accel
// more (or the braking acceleration if a range end needs it). A non-finite target or rate brings the output to rest, also at track_accel. Returns true
// when a limit (range, braking curve, velocity or acceleration) shaped the step.
bool limit3_step(const Limit3Params& p, Limit3State& s, double target, double target_rate,
                 double h_s) noexcept;
namespace detail {
// True when braking_velocity(d, a, h_s) ≥ v is certain without evaluating it: for v ≤ 0 (the
// curve is never negative), and for d ≥ v²/(2a) + v·h + a·h². In exact arithmetic the curve
// reaches v within v²/(2a) + v·h/2 + a·h²/8; the larger margin (a relative 1/K in distance,
// K = v/(a·h)) covers the rounding of both sides for K < 1e6 (tested).
inline bool braking_velocity_at_least(double d, double v, double a, double h_s) noexcept {
  return v <= 0.0 || d >= v * v / (2.0 * a) + v * h_s + a * h_s * h_s;
}

// sqrt_controller with its linear zone (accel/k²) computed beforehand.
inline double sqrt_controller_with(double e, double k_per_s, double accel, double linear,
                                   bool plain, double h_s) noexcept {
  double v;
  if (plain) {
    v = k_per_s * e;
  } else if (e > linear) {
    v = std::sqrt(2.0 * accel * (e - 0.5 * linear));
  } else if (e < -linear) {
    v = -std::sqrt(2.0 * accel * (-e - 0.5 * linear));
  } else {
    v = k_per_s * e;
  }
  if (h_s > 0.0) {
    const double vmax = std::abs(e) / h_s;
    v = std::clamp(v, -vmax, vmax);
  }
  return v;
}
}  // namespace detail

// The same with the constants for c.h_s (> 0) computed beforehand. Always inline: the envelope
// steps six of these and the tilt two every substep, and the call (with its register saves)
// costs about as much as the common path's checks.
[[gnu::always_inline]] inline bool limit3_step(const Limit3Params& p, const Limit3Constants& c,
                                              Limit3State& s, double target,
                                              double target_rate) noexcept {
  const double h_s = c.h_s;
  if (!(h_s > 0.0)) return false;
  const double v0 = s.v;

  // What the plain follower wants: the target's rate as feed-forward plus feedback on the error
  // at the start of the step (the target one step back), so a follower that is on target stays
  // exactly on it. No valid target: come to rest.
  bool shaped = false;
  double vd = 0.0, e = 0.0, rate = 0.0;
  const bool valid = std::isfinite(target) && std::isfinite(target_rate);
  if (valid) {
    const double tgt = std::clamp(target, p.min, p.max);
    shaped = tgt != target;
    rate = shaped ? 0.0 : std::clamp(target_rate, -p.vmax, p.vmax);
    e = tgt - rate * h_s - s.x;
    vd = rate + detail::sqrt_controller_with(e, p.track_gain_per_s, p.track_accel, c.linear,
                                             c.plain_feedback, h_s);
  } else {
    shaped = true;
  }
  const bool rate_valid = valid && !shaped;

  // Position window: the braking curves to both ends of the range.
  // Farther than `far` from an end, the curve allows more than vmax (its stopping distance from
  // vmax is at most vmax²/(2a) + vmax·h/2 + a·h²/8): no constraint, and no need to evaluate it.
  // Nor where the curve certainly allows more than the acceleration window below can reach:
  // with |v0| ≤ vmax and dv ≤ vmax every upper bound `hi` of that window (both passes and the
  // lo > hi fallback) is ≤ min(v0 + dv, vmax), every lower one ≥ max(v0 − dv, −vmax), and a
  // curve beyond those only enters as min(hi, pv_hi) = hi, max(lo, pv_lo) = lo and
  // pv_hi < lo = false — exactly as with ±∞.
  const double ab = c.braking;
  const double inf = std::numeric_limits<double>::infinity();
  const bool bounded = c.bound_ok && std::abs(v0) <= p.vmax;
  const double d_hi = p.max - s.x, d_lo = s.x - p.min;
  double pv_hi = inf, pv_lo = -inf;
  if (!(d_hi > c.far) &&
      !(bounded && detail::braking_velocity_at_least(d_hi, std::min(v0 + c.dv, p.vmax), ab, h_s)))
    pv_hi = braking_velocity(d_hi, ab, h_s);
  if (!(d_lo > c.far) &&
      !(bounded && detail::braking_velocity_at_least(d_lo, -std::max(v0 - c.dv, -p.vmax), ab, h_s)))
    pv_lo = -braking_velocity(d_lo, ab, h_s);
  // Acceleration and velocity window: amax on the target's path. While re-joining it after a
  // limit (or coming to rest without a valid target) the output follows the target's own
  // acceleration, and its deviation from it changes by at most track_accel — so the return is no
  // second jolt — unless the braking curves need more.
  const double dv = c.dv;
  double lo = 0.0, hi = 0.0;
  for (int pass = 0; pass < 2; ++pass) {
    lo = v0 - dv;
    hi = v0 + dv;
    if (pass == 0 && (s.off_target || !valid)) {
      // The target's own change of rate — when it is one (a jump in the target, e.g. a step,
      // is not an acceleration to follow).
      const double dr = rate - s.rate_prev;
      const double ff = (rate_valid && s.rate_prev_valid && std::abs(dr) <= dv) ? dr : 0.0;
      const double cv = std::clamp(v0 + ff, lo, hi);
      const double w = c.rejoin_dv;
      lo = std::max(lo, cv - w);
      hi = std::min(hi, cv + w);
    }
    lo = std::max(lo, -p.vmax);
    hi = std::min(hi, p.vmax);
    if (lo > hi) {  // |v0| > vmax: only after a change of limits; come back at amax
      lo = hi = v0 > 0.0 ? std::max(v0 - dv, p.vmax) : std::min(v0 + dv, -p.vmax);
    }
    if (std::max(lo, pv_lo) <= std::min(hi, pv_hi)) break;
  }
  double wlo = std::max(lo, pv_lo);
  double whi = std::min(hi, pv_hi);
  if (wlo > whi) {
    // Empty only after a change of step size or limits: honour the acceleration limit and take
    // the point of its window nearest the position window (the clamp below keeps the range).
    wlo = whi = (pv_hi < lo) ? lo : hi;
  }
  const double v = std::clamp(vd, wlo, whi);
  shaped = shaped || v != vd;
  double x = s.x + v * h_s;
  if (x > p.max) x = p.max;  // last line of defence against rounding; never reached otherwise
  if (x < p.min) x = p.min;
  s.a = (v - v0) / h_s;
  s.v = v;
  s.x = x;
  s.rate_prev = rate;
  s.rate_prev_valid = rate_valid;
  // Off the target's path until the error has decayed (it does so exponentially once shaping
  // stops; 1e-9 of the range is well below anything a platform can resolve).
  s.off_target = shaped || std::abs(e) > c.on_target_tol;
  return shaped;
}


}  // namespace drivesim::motion
