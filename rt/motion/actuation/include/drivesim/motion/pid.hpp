#pragma once
// PID position controller for one actuator, on strut length; output the normalised spool
// command. Pure step, noexcept, no allocation (rt-safe). After LinuxCNC's pid.c:
//
//   e   = r − y
//   u   = kp·e + I + D + FF + PF, clamped to [output_min, output_max]
//   D   = −kd·ẏ_f: derivative on the measurement only (a setpoint step gives no kick), ẏ_f the
//         first-order filtered (time constant derivative_filter_s, backward Euler) difference
//         of y
//   FF  = kff·ṙ, the commanded length rate times a gain (one gain extending, one retracting:
//         a single-rod cylinder on a symmetric valve is slower retracting, ≈ 0.64 vs 0.82 m/s
//         at full spool here, so each direction has its own 1/v_max)
//   PF  = −kf·HP(F): dynamic force (pressure) feedback, the hydraulic force p_a·A_a − p_b·A_b
//         through a first-order high-pass (time constant force_feedback_highpass_s). It damps
//         the oil-column resonance (ζ_h ≈ 0.03 from the valve's null flow-pressure coefficient
//         and friction alone, which caps a pure position loop at K_v ≈ 2·ζ_h·ω_h, kp ≈ 20 1/m
//         here) without touching the static stiffness: the weight is still carried through I.
//         kf = 0 gives the plain PID.
//   I   += ki·e·dt, with anti-windup:
//         conditional: the integrator is held while the output is saturated and the error
//                      would drive it further into saturation (LinuxCNC pid.c),
//         back-calculation: I += (ki·e + (u_sat − u_raw)/tracking_time)·dt,
//         none: a naive integrator (for comparison in tests only)
//         and |I| ≤ integrator_limit in every mode but none.
//
// Enable / disable are bumpless: while disabled the controller keeps its derivative filter on the
// measurement and preloads its integrator so that its output equals the command actually being
// applied (PidInput::track_output); enabling therefore continues from that value. pid_enable()
// with an explicit current output does the same preload for a controller that was not tracking.

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace drivesim::config {
class TableReader;
}

namespace drivesim::motion {

enum class AntiWindup : std::uint8_t { kConditional = 0, kBackCalculation = 1, kNone = 2 };

struct PidParams {
  double kp_per_m = 50.0;                   // proportional [1/m] (normalised command per m)
  double ki_per_m_s = 300.0;                // integral [1/(m·s)]
  double kd_s_per_m = 0.05;                 // derivative on measurement [s/m]
  double derivative_filter_s = 0.002;       // first-order filter on ẏ [s]
  double force_feedback_per_n = 1.6e-5;     // kf, dynamic force feedback [1/N]
  double force_feedback_highpass_s = 0.05;  // its high-pass time constant [s]
  double ff_extend_s_per_m = 1.27;          // velocity feed-forward for ṙ > 0 [s/m]
  double ff_retract_s_per_m = 1.61;         // velocity feed-forward for ṙ < 0 [s/m]
  double output_min = -1.0;                 // [-]
  double output_max = 1.0;                  // [-]
  double integrator_limit = 0.3;            // |I| ≤ this [-]
  AntiWindup anti_windup = AntiWindup::kConditional;
  double tracking_time_s = 0.02;  // back-calculation time constant [s]
};

struct PidState {
  double integral = 0.0;         // I [-]
  double prev_measured_m = 0.0;  // y at the previous step [m]
  double rate_filtered_mps = 0;  // ẏ_f [m/s]
  double force_highpass_n = 0;   // HP(F) [N]
  double prev_force_n = 0;       // F at the previous step [N]
  double output = 0.0;           // last output [-]
  bool primed = false;           // prev_measured_m valid
  bool enabled = false;
};

struct PidInput {
  double setpoint_m = 0.0;         // r [m]
  double setpoint_rate_mps = 0.0;  // ṙ [m/s], for the feed-forward
  double measured_m = 0.0;         // y [m]
  double measured_force_n = 0.0;  // hydraulic force p_a·A_a − p_b·A_b [N] (pressure transducers)
  double track_output = 0.0;      // command being applied while disabled [-]
};

struct PidOutput {
  double command = 0.0;                        // [output_min … output_max]
  double p = 0, i = 0, d = 0, ff = 0, pf = 0;  // the terms [-]
  bool saturated = false;                      // the unclamped sum was outside the limits
  bool valid = true;  // false: a non-finite input; command 0 (or track_output), state kept
};

// One control step. Enabled: closed loop. Disabled: output = track_output, integrator preloaded.
PidOutput pid_step(const PidParams& p, PidState& s, const PidInput& in, double dt_s) noexcept;

// The two filter coefficients pid_step derives from the parameters and the step size. A caller
// stepping several controllers with the same parameters and step computes them once.
struct PidCoefficients {
  double dt_s = 0.0;
  double rate_alpha = 0.0;   // dt/(derivative_filter_s + dt)
  double force_alpha = 0.0;  // force_feedback_highpass_s/(force_feedback_highpass_s + dt)
};
inline PidCoefficients pid_coefficients(const PidParams& p, double dt_s) noexcept {
  return {dt_s, dt_s / (p.derivative_filter_s + dt_s),
          p.force_feedback_highpass_s / (p.force_feedback_highpass_s + dt_s)};
}

// pid_step with the coefficients for c.dt_s computed beforehand: the same arithmetic, the same
// results. Inline so that a caller's loop over the struts drops the terms it does not read.
inline PidOutput pid_step(const PidParams& p, const PidCoefficients& c, PidState& s,
                          const PidInput& in) noexcept {
  const double dt_s = c.dt_s;
  const auto clamp_integral = [&p](double i) noexcept {
    return p.anti_windup == AntiWindup::kNone ? i
                                              : std::clamp(i, -p.integrator_limit,
                                                           p.integrator_limit);
  };
  PidOutput o;
  if (!(std::isfinite(in.setpoint_m) && std::isfinite(in.setpoint_rate_mps) &&
        std::isfinite(in.measured_m) && std::isfinite(in.measured_force_n)) ||
      !std::isfinite(dt_s) || dt_s < 0.0) {
    // Keep the state; command null (or what is being applied while disabled).
    o.valid = false;
    o.command = (!s.enabled && std::isfinite(in.track_output))
                    ? std::clamp(in.track_output, p.output_min, p.output_max)
                    : 0.0;
    return o;
  }
  // P, D (on the measurement, filtered) and FF; the filters advance.
  double rate = s.rate_filtered_mps;
  if (s.primed && dt_s > 0.0) {
    const double raw = (in.measured_m - s.prev_measured_m) / dt_s;
    rate += c.rate_alpha * (raw - rate);  // backward Euler: stable for any dt
  }
  double hp = s.force_highpass_n;
  if (s.primed) {
    hp = c.force_alpha * (hp + in.measured_force_n - s.prev_force_n);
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
  o.p = p.kp_per_m * e;
  o.d = -p.kd_s_per_m * rate;
  o.ff = kff * in.setpoint_rate_mps;
  o.pf = -p.force_feedback_per_n * hp;
  const double sum = o.p + o.d + o.ff + o.pf;

  if (!s.enabled) {
    // Tracking: the integrator holds whatever makes the sum equal the applied command, so the
    // first enabled step continues from it.
    const double track = std::isfinite(in.track_output)
                             ? std::clamp(in.track_output, p.output_min, p.output_max)
                             : 0.0;
    s.integral = clamp_integral(track - sum);
    s.output = track;
    o.i = s.integral;
    o.command = track;
    return o;
  }

  double integral = s.integral;
  switch (p.anti_windup) {
    case AntiWindup::kNone:
      integral += p.ki_per_m_s * e * dt_s;
      break;
    case AntiWindup::kConditional: {
      // Integrate unless the output is (or would be) saturated and the error pushes further out.
      const double candidate = clamp_integral(integral + p.ki_per_m_s * e * dt_s);
      const double raw = sum + candidate;
      const bool high = raw > p.output_max && e > 0.0;
      const bool low = raw < p.output_min && e < 0.0;
      if (!high && !low) integral = candidate;
      break;
    }
    case AntiWindup::kBackCalculation: {
      const double raw = sum + integral;
      const double sat = std::clamp(raw, p.output_min, p.output_max);
      integral =
          clamp_integral(integral + (p.ki_per_m_s * e + (sat - raw) / p.tracking_time_s) * dt_s);
      break;
    }
  }
  s.integral = integral;
  const double raw = sum + integral;
  o.command = std::clamp(raw, p.output_min, p.output_max);
  o.saturated = raw > p.output_max || raw < p.output_min;
  o.i = integral;
  s.output = o.command;
  return o;
}

// Bumpless enable of a controller that was tracking (its integrator is already preloaded).
void pid_enable(PidState& s) noexcept;
// Bumpless enable with the output currently applied: the integrator is preloaded so that the
// next output equals current_output for the same input (up to the one-step integral ki·e·dt and
// the integrator limit).
void pid_enable(const PidParams& p, PidState& s, const PidInput& in,
                double current_output) noexcept;
void pid_disable(PidState& s) noexcept;
// Zero the integrator, the filter and the memory of the last measurement; keeps `enabled`.
void pid_reset(PidState& s) noexcept;

// ---- Configure time (not rt-safe) ---------------------------------------------------------
PidParams read_pid_params(config::TableReader& t);  // the [pid] table; throws ConfigError

}  // namespace drivesim::motion
