#include "drivesim/motion/envelope.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace drivesim::motion {

const char* pose_axis_name(std::size_t axis) noexcept {
  static constexpr const char* kNames[kPoseAxes] = {"x", "y", "z", "roll", "pitch", "yaw"};
  return axis < kPoseAxes ? kNames[axis] : "?";
}

namespace {

constexpr double kOnCommandTolerance = 1e-6;  // [m] or [rad]

Limit3Params axis_params(const EnvelopeParams& p, std::size_t i) noexcept {
  const AxisLimits& l = p.axis[i];
  Limit3Params q;
  q.min = -l.position;
  q.max = l.position;
  q.vmax = l.velocity;
  q.amax = l.acceleration;
  q.braking_accel = p.braking_accel_fraction * l.acceleration;
  q.track_gain_per_s = p.tracking_gain_per_s;
  q.track_accel = p.tracking_accel_fraction * l.acceleration;
  return q;
}

}  // namespace

void validate(const EnvelopeParams& p) {
  auto bad = [](const std::string& what) { throw std::invalid_argument("envelope: " + what); };
  for (std::size_t i = 0; i < kPoseAxes; ++i) {
    const AxisLimits& l = p.axis[i];
    const std::string n = pose_axis_name(i);
    if (!(l.position > 0.0) || !std::isfinite(l.position)) bad(n + " position limit must be > 0");
    if (!(l.velocity > 0.0) || !std::isfinite(l.velocity)) bad(n + " velocity limit must be > 0");
    if (!(l.acceleration > 0.0) || !std::isfinite(l.acceleration)) {
      bad(n + " acceleration limit must be > 0");
    }
  }
  for (std::size_t i = kPoseRoll; i < kPoseAxes; ++i) {
    if (p.axis[i].position >= 0.5 * M_PI) {
      bad(std::string(pose_axis_name(i)) + " angle limit must be below 90° (Euler singularity)");
    }
  }
  if (!(p.braking_accel_fraction > 0.0 && p.braking_accel_fraction <= 1.0)) {
    bad("braking_accel_fraction must be in (0, 1]");
  }
  if (!(p.tracking_gain_per_s > 0.0 && p.tracking_gain_per_s < 1000.0)) {
    bad("tracking_gain_per_s must be in (0, 1000)");
  }
  if (!(p.tracking_accel_fraction > 0.0 && p.tracking_accel_fraction <= 1.0)) {
    bad("tracking_accel_fraction must be in (0, 1]");
  }
}

void reset(const EnvelopeParams& p, EnvelopeState& s, const Pose6& pose) noexcept {
  s = EnvelopeState{};
  for (std::size_t i = 0; i < kPoseAxes; ++i) {
    const double lim = p.axis[i].position;
    const double x = std::isfinite(pose[i]) ? std::clamp(pose[i], -lim, lim) : 0.0;
    s.axis[i].x = x;
    s.command_prev[i] = x;
  }
}

void step(const EnvelopeParams& p, EnvelopeState& s, const Pose6& command, double dt_s,
          EnvelopeOutput& out) noexcept {
  out.limited_mask = 0;
  if (!(dt_s > 0.0) || !std::isfinite(dt_s)) {
    for (std::size_t i = 0; i < kPoseAxes; ++i) {
      out.pose[i] = s.axis[i].x;
      out.velocity[i] = s.axis[i].v;
      out.accel[i] = 0.0;
    }
    return;
  }
  if (s.axis_constants[0].h_s != dt_s) {  // a new step size (or the first step)
    for (std::size_t i = 0; i < kPoseAxes; ++i) {
      s.axis_params[i] = axis_params(p, i);
      s.axis_constants[i] = limit3_constants(s.axis_params[i], dt_s);
    }
  }
  bool invalid = false;
  for (std::size_t i = 0; i < kPoseAxes; ++i) {
    const Limit3Params& q = s.axis_params[i];
    const double c = command[i];
    const bool finite = std::isfinite(c);
    invalid = invalid || !finite;
    // Feed-forward: the command's own velocity (from the reset pose on the first step; 0 after an
    // invalid command).
    const double rate = (finite && std::isfinite(s.command_prev[i]))
                            ? (c - s.command_prev[i]) / dt_s
                            : 0.0;
    bool shaped = limit3_step(q, s.axis_constants[i], s.axis[i], c, rate);
    // Still re-joining the command after a limit (more than 1 µm or 1 µrad off) counts too.
    if (!shaped && finite) shaped = std::abs(c - s.axis[i].x) > kOnCommandTolerance;
    if (shaped) {
      out.limited_mask = static_cast<std::uint8_t>(out.limited_mask | (1u << i));
      ++s.limited_ticks[i];
    }
    s.command_prev[i] = c;
    out.pose[i] = s.axis[i].x;
    out.velocity[i] = s.axis[i].v;
    out.accel[i] = s.axis[i].a;
  }
  if (invalid) ++s.invalid_commands;
}

EnvelopeLimiter::EnvelopeLimiter(const EnvelopeParams& p) : params_(p) {
  validate(params_);
  motion::reset(params_, state_);
}

}  // namespace drivesim::motion
