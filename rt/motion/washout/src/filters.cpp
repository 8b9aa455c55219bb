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

double sqrt_controller(double e, double k_per_s, double accel, double h_s) noexcept {
  const bool plain = accel <= 0.0 || k_per_s <= 0.0;
  const double linear = plain ? 0.0 : accel / (k_per_s * k_per_s);
  return detail::sqrt_controller_with(e, k_per_s, accel, linear, plain, h_s);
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

}  // namespace drivesim::motion
