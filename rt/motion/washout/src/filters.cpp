#include "drivesim/motion/filters.hpp"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>

namespace drivesim::motion {

CompanionModel first_order(double w_radps, bool prewarp) noexcept {
  CompanionModel m;
  m.order = 1;
  m.c = {w_radps, 0.0, 0.0};
  m.prewarp_radps = prewarp ? w_radps : 0.0;
  return m;
}

CompanionModel second_order(double wn_radps, double zeta, bool prewarp) noexcept {
  CompanionModel m;
  m.order = 2;
  m.c = {wn_radps * wn_radps, 2.0 * zeta * wn_radps, 0.0};
  m.prewarp_radps = prewarp ? wn_radps : 0.0;
  return m;
}

CompanionModel third_order(double wn_radps, double zeta, double wb_radps, bool prewarp) noexcept {
  // (s² + 2ζω s + ω²)(s + ω_b) = s³ + (2ζω + ω_b)s² + (ω² + 2ζω ω_b)s + ω² ω_b
  CompanionModel m;
  m.order = 3;
  const double w2 = wn_radps * wn_radps;
  m.c = {w2 * wb_radps, w2 + 2.0 * zeta * wn_radps * wb_radps, 2.0 * zeta * wn_radps + wb_radps};
  m.prewarp_radps = prewarp ? wn_radps : 0.0;
  return m;
}

void companion_reset(CompanionState& s, double u0) noexcept {
  s.x.setZero();
  s.u_prev = u0;
}

void companion_settle(const CompanionModel& m, CompanionState& s, double u0) noexcept {
  s.x.setZero();
  if (m.order >= 1 && m.c[0] != 0.0) s.x[0] = u0 / m.c[0];
  s.u_prev = u0;
}

void companion_discretise(const CompanionModel& m, CompanionState& s, double h_s) noexcept {
  double h = h_s;
  if (m.prewarp_radps > 0.0) {
    const double half = 0.5 * m.prewarp_radps * h_s;
    // Beyond ~0.45 π the tangent explodes; validation keeps ω_p well below Nyquist, this only
    // guards a wild step size.
    if (half < 1.4) h = 2.0 / m.prewarp_radps * std::tan(half);
  }
  const int n = m.order;
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  for (int i = 0; i + 1 < n; ++i) A(i, i + 1) = 1.0;
  for (int j = 0; j < n; ++j) A(n - 1, j) = -m.c[static_cast<std::size_t>(j)];
  Eigen::Vector3d B = Eigen::Vector3d::Zero();
  B[n - 1] = 1.0;
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  const Eigen::Matrix3d Pinv = (I - 0.5 * h * A).inverse();  // fixed size: cofactors, no heap
  s.M = Pinv * (I + 0.5 * h * A);
  s.N = Pinv * B * (0.5 * h);
  s.h_s = h_s;
}

double soft_limit(double x, double knee, double limit) noexcept {
  if (!(limit > knee)) return std::clamp(x, -limit, limit);
  const double ax = std::abs(x);
  if (ax <= knee) return x;
  const double span = limit - knee;
  return std::copysign(knee + span * std::tanh((ax - knee) / span), x);
}

namespace {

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

}  // namespace

double sqrt_controller(double e, double k_per_s, double accel, double h_s) noexcept {
  const bool plain = accel <= 0.0 || k_per_s <= 0.0;
  const double linear = plain ? 0.0 : accel / (k_per_s * k_per_s);
  return sqrt_controller_with(e, k_per_s, accel, linear, plain, h_s);
}

double braking_velocity(double d, double a, double h_s) noexcept {
  if (!(d > 0.0) || !(a > 0.0) || !(h_s > 0.0)) return 0.0;
  // Braking from v[k+1] = (m + f)·a·h (m integer, 0 ≤ f < 1) covers
  //   h·Σ_{j=0..m} (v − j·a·h) = a·h²·(m(m+1)/2 + (m+1)·f)
  // before it rests; invert that for the largest v whose distance is ≤ d.
  const double q = d / (a * h_s * h_s);
  double m = std::floor(0.5 * (std::sqrt(1.0 + 8.0 * q) - 1.0));
  while (m > 0.0 && 0.5 * m * (m + 1.0) > q) m -= 1.0;           // rounding guards
  while (0.5 * (m + 1.0) * (m + 2.0) <= q) m += 1.0;
  const double f = std::min(1.0, (q - 0.5 * m * (m + 1.0)) / (m + 1.0));
  return (m + f) * a * h_s;
}

Limit3Constants limit3_constants(const Limit3Params& p, double h_s) noexcept {
  Limit3Constants c;
  c.h_s = h_s;
  c.braking = std::min(p.braking_accel, p.amax);
  c.far = p.vmax * p.vmax / (2.0 * c.braking) + p.vmax * h_s + c.braking * h_s * h_s;
  c.dv = p.amax * h_s;
  c.rejoin_dv = std::min(p.track_accel, p.amax) * h_s;
  c.plain_feedback = p.track_accel <= 0.0 || p.track_gain_per_s <= 0.0;
  c.linear = c.plain_feedback ? 0.0 : p.track_accel / (p.track_gain_per_s * p.track_gain_per_s);
  c.on_target_tol = 1e-9 * (p.max - p.min);
  c.bound_ok = h_s > 0.0 && std::isfinite(h_s) && p.vmax > 0.0 && std::isfinite(p.vmax) &&
               p.amax > 0.0 && std::isfinite(p.amax) && c.braking > 0.0 &&
               p.track_accel >= 0.0 && std::isfinite(p.track_accel) && c.dv <= p.vmax &&
               p.vmax < 1e6 * c.braking * h_s;
  return c;
}

bool limit3_step(const Limit3Params& p, Limit3State& s, double target, double target_rate,
                 double h_s) noexcept {
  if (!(h_s > 0.0)) return false;
  return limit3_step(p, limit3_constants(p, h_s), s, target, target_rate);
}

bool limit3_step(const Limit3Params& p, const Limit3Constants& c, Limit3State& s, double target,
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
    vd = rate + sqrt_controller_with(e, p.track_gain_per_s, p.track_accel, c.linear,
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
