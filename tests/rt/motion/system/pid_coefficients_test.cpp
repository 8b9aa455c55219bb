// The chain and the DAQ's watchdog step their six PIDs with the filter coefficients computed once
// per tick (pid_coefficients, and pid_step inline): against a verbatim copy of the pid_step that
// derived them every call, bit for bit, over random inputs in every anti-windup mode, enabled and
// tracking, primed and not, with non-finite inputs and odd step sizes.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>

#include "drivesim/motion/pid.hpp"

using namespace drivesim::motion;

namespace {

struct RefTerms {
  double p, d, ff, pf;
  double sum() const { return p + d + ff + pf; }
};

RefTerms ref_terms(const PidParams& p, PidState& s, const PidInput& in, double dt) {
  double rate = s.rate_filtered_mps;
  if (s.primed && dt > 0.0) {
    const double raw = (in.measured_m - s.prev_measured_m) / dt;
    const double a = dt / (p.derivative_filter_s + dt);
    rate += a * (raw - rate);
  }
  double hp = s.force_highpass_n;
  if (s.primed) {
    const double a = p.force_feedback_highpass_s / (p.force_feedback_highpass_s + dt);
    hp = a * (hp + in.measured_force_n - s.prev_force_n);
  } else {
    hp = 0.0;
  }
  s.force_highpass_n = hp;
  s.prev_force_n = in.measured_force_n;
  s.rate_filtered_mps = rate;
  s.prev_measured_m = in.measured_m;
  s.primed = true;
  const double e = in.setpoint_m - in.measured_m;
  const double kff = in.setpoint_rate_mps >= 0.0 ? p.ff_extend_s_per_m : p.ff_retract_s_per_m;
  return {p.kp_per_m * e, -p.kd_s_per_m * rate, kff * in.setpoint_rate_mps,
          -p.force_feedback_per_n * hp};
}

double ref_clamp_integral(const PidParams& p, double i) {
  if (p.anti_windup == AntiWindup::kNone) return i;
  return std::clamp(i, -p.integrator_limit, p.integrator_limit);
}

PidOutput ref_pid_step(const PidParams& p, PidState& s, const PidInput& in, double dt_s) {
  PidOutput o;
  const bool finite = std::isfinite(in.setpoint_m) && std::isfinite(in.setpoint_rate_mps) &&
                      std::isfinite(in.measured_m) && std::isfinite(in.measured_force_n);
  if (!finite || !std::isfinite(dt_s) || dt_s < 0.0) {
    o.valid = false;
    o.command = (!s.enabled && std::isfinite(in.track_output))
                    ? std::clamp(in.track_output, p.output_min, p.output_max)
                    : 0.0;
    return o;
  }
  const RefTerms t = ref_terms(p, s, in, dt_s);
  o.p = t.p;
  o.d = t.d;
  o.ff = t.ff;
  o.pf = t.pf;
  if (!s.enabled) {
    const double track = std::isfinite(in.track_output)
                             ? std::clamp(in.track_output, p.output_min, p.output_max)
                             : 0.0;
    s.integral = ref_clamp_integral(p, track - t.sum());
    s.output = track;
    o.i = s.integral;
    o.command = track;
    return o;
  }
  const double e = in.setpoint_m - in.measured_m;
  double integral = s.integral;
  switch (p.anti_windup) {
    case AntiWindup::kNone:
      integral += p.ki_per_m_s * e * dt_s;
      break;
    case AntiWindup::kConditional: {
      const double candidate = ref_clamp_integral(p, integral + p.ki_per_m_s * e * dt_s);
      const double raw = t.sum() + candidate;
      const bool high = raw > p.output_max && e > 0.0;
      const bool low = raw < p.output_min && e < 0.0;
      if (!high && !low) integral = candidate;
      break;
    }
    case AntiWindup::kBackCalculation: {
      const double raw = t.sum() + integral;
      const double sat = std::clamp(raw, p.output_min, p.output_max);
      integral = ref_clamp_integral(
          p, integral + (p.ki_per_m_s * e + (sat - raw) / p.tracking_time_s) * dt_s);
      break;
    }
  }
  s.integral = integral;
  const double raw = t.sum() + integral;
  o.command = std::clamp(raw, p.output_min, p.output_max);
  o.saturated = raw > p.output_max || raw < p.output_min;
  o.i = integral;
  s.output = o.command;
  return o;
}

bool same(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

bool same(const PidState& a, const PidState& b) {
  return same(a.integral, b.integral) && same(a.prev_measured_m, b.prev_measured_m) &&
         same(a.rate_filtered_mps, b.rate_filtered_mps) &&
         same(a.force_highpass_n, b.force_highpass_n) && same(a.prev_force_n, b.prev_force_n) &&
         same(a.output, b.output) && a.primed == b.primed && a.enabled == b.enabled;
}

bool same(const PidOutput& a, const PidOutput& b) {
  return same(a.command, b.command) && same(a.p, b.p) && same(a.i, b.i) && same(a.d, b.d) &&
         same(a.ff, b.ff) && same(a.pf, b.pf) && a.saturated == b.saturated && a.valid == b.valid;
}

}  // namespace

TEST(PidCoefficients, SharedCoefficientsGiveTheSameBits) {
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  long steps = 0;
  for (AntiWindup mode :
       {AntiWindup::kConditional, AntiWindup::kBackCalculation, AntiWindup::kNone}) {
    for (double dt : {1e-3, 2.5e-3, 0.0, 1e-4}) {
      PidParams p;
      p.anti_windup = mode;
      const PidCoefficients c = pid_coefficients(p, dt);
      PidState a, b;
      for (int k = 0; k < 20000; ++k) {
        if (k % 3000 == 1500) {  // disable / enable now and then (the chain's bumpless switch)
          a.enabled = b.enabled = !a.enabled;
        }
        if (k == 10000) pid_reset(a), pid_reset(b);
        PidInput in;
        in.setpoint_m = 0.8 + 0.3 * u(rng);
        in.setpoint_rate_mps = 0.5 * u(rng);
        in.measured_m = in.setpoint_m + 0.02 * u(rng) * (k % 500 < 50 ? 20.0 : 1.0);
        in.measured_force_n = 5000.0 * u(rng);
        in.track_output = 1.5 * u(rng);
        if (k % 997 == 0) in.measured_m = nan;
        if (k % 1499 == 0) in.track_output = nan;
        const PidOutput oa = ref_pid_step(p, a, in, dt);
        const PidOutput ob = pid_step(p, c, b, in);
        ASSERT_TRUE(same(oa, ob)) << "mode " << static_cast<int>(mode) << " dt " << dt << " k "
                                  << k;
        ASSERT_TRUE(same(a, b)) << "mode " << static_cast<int>(mode) << " dt " << dt << " k " << k;
        ++steps;
      }
      // And the four-argument pid_step (the coefficients made per call) matches too.
      PidState x = a, y = a;
      PidInput in;
      in.setpoint_m = 1.0;
      in.measured_m = 0.9;
      ASSERT_TRUE(same(ref_pid_step(p, x, in, dt), pid_step(p, y, in, dt)));
      ASSERT_TRUE(same(x, y));
    }
  }
  std::printf("pid: %ld steps bit-identical\n", steps);
}
