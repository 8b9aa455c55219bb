#include "drivesim/motion/washout.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace drivesim::motion {

// ---------------------------------------------------------------------------------------------
// Kinematic helpers.

namespace {

// R = Rz(yaw)·Ry(pitch)·Rx(roll) from the angles' cosines and sines.
Eigen::Matrix3d rotation_from(double cr, double sr, double cp, double sp, double cy,
                              double sy) noexcept {
  Eigen::Matrix3d R;
  R << cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr,  //
      sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr,   //
      -sp, cp * sr, cp * cr;
  return R;
}

// euler_rates from sin/cos of the roll, cos and tan of the pitch.
Eigen::Vector3d euler_rates(double sr, double cr, double cp, double tp,
                            const Eigen::Vector3d& w) noexcept {
  const double qr = w[1] * sr + w[2] * cr;
  return {w[0] + qr * tp, w[1] * cr - w[2] * sr, qr / cp};
}

}  // namespace

Eigen::Matrix3d rotation(double roll_rad, double pitch_rad, double yaw_rad) noexcept {
  return rotation_from(std::cos(roll_rad), std::sin(roll_rad), std::cos(pitch_rad),
                       std::sin(pitch_rad), std::cos(yaw_rad), std::sin(yaw_rad));
}

Eigen::Vector3d specific_force_at_point(const VehicleMotion& v, const Eigen::Vector3d& r_m,
                                        double g_mps2) noexcept {
  const Eigen::Vector3d& w = v.angular_rate_radps;
  const double cp = std::cos(v.pitch_rad);
  const Eigen::Vector3d gravity(-std::sin(v.pitch_rad), cp * std::sin(v.roll_rad),
                                cp * std::cos(v.roll_rad));
  return v.accel_cg_mps2 + v.angular_accel_radps2.cross(r_m) + w.cross(w.cross(r_m)) +
         g_mps2 * gravity;
}

Eigen::Vector3d platform_specific_force(const Pose6& pose, const Eigen::Vector3d& accel_mps2,
                                        double g_mps2) noexcept {
  const Eigen::Matrix3d R = rotation(pose[kPoseRoll], pose[kPosePitch], pose[kPoseYaw]);
  return R.transpose() * (accel_mps2 + Eigen::Vector3d(0.0, 0.0, g_mps2));
}

Tilt tilt_for_specific_force(double fx_mps2, double fy_mps2, double g_mps2,
                             double max_rad) noexcept {
  const double smax = std::sin(max_rad);
  const double pitch = -std::asin(std::clamp(fx_mps2 / g_mps2, -smax, smax));
  const double roll = std::asin(std::clamp(fy_mps2 / (g_mps2 * std::cos(pitch)), -smax, smax));
  return {roll, pitch};
}

Eigen::Vector3d euler_rates(double roll_rad, double pitch_rad, const Eigen::Vector3d& w) noexcept {
  return euler_rates(std::sin(roll_rad), std::cos(roll_rad), std::cos(pitch_rad),
                     std::tan(pitch_rad), w);
}

WashoutInput washout_input(const WashoutParams& p, const VehicleMotion& v) noexcept {
  WashoutInput in;
  in.specific_force_mps2 = specific_force_at_point(v, p.head_from_cg_m, p.gravity_mps2);
  in.angular_rate_radps = v.angular_rate_radps;
  return in;
}

// ---------------------------------------------------------------------------------------------
// Validation.

namespace {

[[noreturn]] void bad(const std::string& what) {
  throw std::invalid_argument("washout: " + what);
}

void check_positive(double v, const std::string& name) {
  if (!(v > 0.0) || !std::isfinite(v)) bad(name + " must be > 0 and finite");
}

void check_soft(double gain, double knee, double limit, const std::string& name) {
  if (!(gain >= 0.0) || !std::isfinite(gain)) bad(name + ".gain must be ≥ 0");
  if (!(knee >= 0.0) || !std::isfinite(knee)) bad(name + ".soft_knee must be ≥ 0");
  if (!(limit > knee) || !std::isfinite(limit)) bad(name + ".soft_limit must exceed soft_knee");
}

void check_freq(double w, double max_w, const std::string& name) {
  check_positive(w, name);
  if (w > max_w) {
    bad(name + " = " + std::to_string(w) + " rad/s is above 0.3·Nyquist of max_substep_s (" +
        std::to_string(max_w) + " rad/s)");
  }
}

void check_damping(double z, const std::string& name) {
  if (!(z >= 0.3 && z <= 3.0)) bad(name + " must be in [0.3, 3]");
}

constexpr const char* kTransNames[3] = {"surge", "sway", "heave"};
constexpr const char* kRotNames[3] = {"roll", "pitch", "yaw"};

CompanionModel translational_model(const TranslationalChannelParams& c, bool prewarp) noexcept {
  return c.hp_order == 2
             ? second_order(c.hp_natural_freq_radps, c.hp_damping_ratio, prewarp)
             : third_order(c.hp_natural_freq_radps, c.hp_damping_ratio, c.hp_break_freq_radps,
                           prewarp);
}

CompanionModel rotational_model(const RotationalChannelParams& c, bool prewarp) noexcept {
  return second_order(c.hp_natural_freq_radps, c.hp_damping_ratio, prewarp);
}

CompanionModel tilt_model(const TiltCoordinationParams& t, bool prewarp) noexcept {
  return second_order(t.lp_natural_freq_radps, t.lp_damping_ratio, prewarp);
}

Limit3Params tilt_tracker(const TiltCoordinationParams& t) noexcept {
  Limit3Params q;
  q.min = -t.max_angle_rad;
  q.max = t.max_angle_rad;
  q.vmax = t.rate_limit_radps;
  q.amax = t.accel_limit_radps2;
  q.braking_accel = t.accel_limit_radps2;
  q.track_gain_per_s = t.tracking_gain_per_s;
  q.track_accel = t.accel_limit_radps2;
  return q;
}

}  // namespace

namespace detail {

void validate_channels(const WashoutParams& p) {
  if (!(p.gravity_mps2 > 9.7 && p.gravity_mps2 < 9.9)) bad("gravity_mps2 must be in (9.7, 9.9)");
  if (!p.head_from_cg_m.allFinite() || p.head_from_cg_m.norm() > 10.0) {
    bad("head_from_cg_m must be finite and within 10 m of the CG");
  }
  if (!(p.max_substep_s >= 1e-5 && p.max_substep_s <= 0.02)) {
    bad("max_substep_s must be in [1e-5, 0.02] s");
  }
  const double max_w = 0.3 * M_PI / p.max_substep_s;
  for (std::size_t i = 0; i < 3; ++i) {
    const TranslationalChannelParams& c = p.translational[i];
    const std::string n = kTransNames[i];
    check_soft(c.gain, c.soft_knee_mps2, c.soft_limit_mps2, n);
    if (c.soft_limit_mps2 > 50.0) bad(n + ".soft_limit_mps2 must be ≤ 50 m/s²");
    if (c.hp_order != 2 && c.hp_order != 3) bad(n + ".hp_order must be 2 or 3");
    check_freq(c.hp_natural_freq_radps, max_w, n + ".hp_natural_freq_radps");
    check_damping(c.hp_damping_ratio, n + ".hp_damping_ratio");
    if (c.hp_order == 3) check_freq(c.hp_break_freq_radps, max_w, n + ".hp_break_freq_radps");
  }
  for (std::size_t i = 0; i < 3; ++i) {
    const RotationalChannelParams& c = p.rotational[i];
    const std::string n = kRotNames[i];
    check_soft(c.gain, c.soft_knee_radps, c.soft_limit_radps, n);
    if (c.soft_limit_radps > 10.0) bad(n + ".soft_limit must be ≤ 10 rad/s");
    check_freq(c.hp_natural_freq_radps, max_w, n + ".hp_natural_freq_radps");
    check_damping(c.hp_damping_ratio, n + ".hp_damping_ratio");
  }
  const TiltCoordinationParams& t = p.tilt;
  check_soft(t.gain, t.soft_knee_mps2, t.soft_limit_mps2, "tilt");
  if (t.soft_limit_mps2 >= p.gravity_mps2) bad("tilt.soft_limit_mps2 must be below g");
  check_freq(t.lp_natural_freq_radps, max_w, "tilt.lp_natural_freq_radps");
  check_damping(t.lp_damping_ratio, "tilt.lp_damping_ratio");
  check_positive(t.max_angle_rad, "tilt.max_angle");
  check_positive(t.rate_limit_radps, "tilt.rate_limit");
  check_positive(t.accel_limit_radps2, "tilt.accel_limit");
  check_positive(t.tracking_gain_per_s, "tilt.tracking_gain_per_s");
  if (t.tracking_gain_per_s * p.max_substep_s > 0.5) {
    bad("tilt.tracking_gain_per_s · max_substep_s must be ≤ 0.5");
  }
}

}  // namespace detail

void validate(const WashoutParams& p) {
  detail::validate_channels(p);
  validate(p.envelope);
  const TiltCoordinationParams& t = p.tilt;
  const AxisLimits& roll = p.envelope.axis[kPoseRoll];
  const AxisLimits& pitch = p.envelope.axis[kPosePitch];
  if (t.max_angle_rad >= std::min(roll.position, pitch.position)) {
    bad("tilt.max_angle must be below the envelope's roll and pitch limits");
  }
  if (t.rate_limit_radps >= std::min(roll.velocity, pitch.velocity)) {
    bad("tilt.rate_limit must be below the envelope's roll and pitch rate limits");
  }
  if (t.accel_limit_radps2 >= std::min(roll.acceleration, pitch.acceleration)) {
    bad("tilt.accel_limit must be below the envelope's roll and pitch acceleration limits");
  }
  if (p.envelope.tracking_gain_per_s * p.max_substep_s > 0.5) {
    bad("envelope.tracking_gain_per_s · max_substep_s must be ≤ 0.5");
  }
}

// ---------------------------------------------------------------------------------------------
// Reset and step.

void reset(const WashoutParams& p, WashoutState& s) noexcept { reset(p, s, WashoutInput{}); }

void reset(const WashoutParams& p, WashoutState& s, const WashoutInput& initial) noexcept {
  s = WashoutState{};
  WashoutInput in = initial;
  if (!in.specific_force_mps2.allFinite() || !in.angular_rate_radps.allFinite()) {
    in = WashoutInput{};
    in.specific_force_mps2.z() = p.gravity_mps2;
  }
  s.last_input = in;
  const Eigen::Vector3d df = in.specific_force_mps2 - Eigen::Vector3d(0.0, 0.0, p.gravity_mps2);
  for (std::size_t i = 0; i < 3; ++i) {
    const TranslationalChannelParams& c = p.translational[i];
    const double u = soft_limit(c.gain * df[static_cast<Eigen::Index>(i)], c.soft_knee_mps2,
                                c.soft_limit_mps2);
    companion_settle(translational_model(c, p.prewarp), s.translational[i], u);
    const RotationalChannelParams& r = p.rotational[i];
    const double w = soft_limit(r.gain * in.angular_rate_radps[static_cast<Eigen::Index>(i)],
                                r.soft_knee_radps, r.soft_limit_radps);
    companion_settle(rotational_model(r, p.prewarp), s.rotational[i], w);
  }
  for (std::size_t i = 0; i < 2; ++i) {
    const TiltCoordinationParams& t = p.tilt;
    const double u =
        t.enabled ? soft_limit(t.gain * df[static_cast<Eigen::Index>(i)], t.soft_knee_mps2,
                               t.soft_limit_mps2)
                  : 0.0;
    companion_settle(tilt_model(t, p.prewarp), s.tilt_lp[i], u);
  }
  reset(p.envelope, s.envelope);
}

namespace {

void derive(const WashoutParams& p, double h, WashoutState::Derived& d) noexcept {
  for (std::size_t i = 0; i < 3; ++i) {
    d.translational[i] = translational_model(p.translational[i], p.prewarp);
    d.rotational[i] = rotational_model(p.rotational[i], p.prewarp);
  }
  d.tilt_lp = tilt_model(p.tilt, p.prewarp);
  d.tilt = tilt_tracker(p.tilt);
  d.tilt_constants = limit3_constants(d.tilt, h);
  d.sin_max_tilt = std::sin(p.tilt.max_angle_rad);
  d.h_s = h;
}

void substep(const WashoutParams& p, WashoutState& s, const WashoutInput& in, double h,
             WashoutOutput& out) noexcept {
  if (s.derived.h_s != h) derive(p, h, s.derived);
  const WashoutState::Derived& dm = s.derived;
  const double g = p.gravity_mps2;
  const Eigen::Vector3d df = in.specific_force_mps2 - Eigen::Vector3d(0.0, 0.0, g);
  const Pose6 pose_prev{s.envelope.axis[0].x, s.envelope.axis[1].x, s.envelope.axis[2].x,
                        s.envelope.axis[3].x, s.envelope.axis[4].x, s.envelope.axis[5].x};

  // Translational channel: the scaled deviation, rotated into the neutral frame with the
  // platform's attitude, high-passed and integrated twice (read off the companion state).
  Eigen::Vector3d fhf;
  for (Eigen::Index i = 0; i < 3; ++i) {
    const TranslationalChannelParams& c = p.translational[static_cast<std::size_t>(i)];
    fhf[i] = soft_limit(c.gain * df[i], c.soft_knee_mps2, c.soft_limit_mps2);
  }
  const Eigen::Vector3d demand = s.platform_rotation * fhf;  // R of the pose so far
  Pose6& cmd = out.command;
  for (std::size_t i = 0; i < 3; ++i) {
    const CompanionModel& m = dm.translational[i];
    companion_step(m, s.translational[i], demand[static_cast<Eigen::Index>(i)], h);
    cmd[i] = companion_output(m, s.translational[i], m.order - 2);
  }

  // Tilt coordination.
  const TiltCoordinationParams& t = p.tilt;
  const CompanionModel& lp = dm.tilt_lp;
  double lf[2], lf_rate[2];
  for (std::size_t i = 0; i < 2; ++i) {
    const double u = t.enabled ? soft_limit(t.gain * df[static_cast<Eigen::Index>(i)],
                                            t.soft_knee_mps2, t.soft_limit_mps2)
                               : 0.0;
    companion_step(lp, s.tilt_lp[i], u, h);
    lf[i] = lp.c[0] * s.tilt_lp[i].x[0];       // low-passed specific force [m/s²]
    lf_rate[i] = lp.c[0] * s.tilt_lp[i].x[1];  // its rate [m/s³]
  }
  const double smax = dm.sin_max_tilt;
  // pitch = −asin(f_x/g): nose up for forward acceleration (see the header).
  const double sp = lf[0] / g;
  const double pitch_target = -std::asin(std::clamp(sp, -smax, smax));
  const double cpt = std::cos(pitch_target);
  const double pitch_rate = std::abs(sp) < smax ? -lf_rate[0] / (g * cpt) : 0.0;
  // roll = asin(f_y/(g cos pitch)): left side up for a left turn.
  const double sr = lf[1] / (g * cpt);
  const double roll_target = std::asin(std::clamp(sr, -smax, smax));
  const double roll_rate =
      std::abs(sr) < smax ? lf_rate[1] / (g * cpt * std::cos(roll_target)) : 0.0;
  limit3_step(dm.tilt, dm.tilt_constants, s.tilt[0], roll_target, roll_rate);
  limit3_step(dm.tilt, dm.tilt_constants, s.tilt[1], pitch_target, pitch_rate);

  // Rotational channel: scaled body rates → Euler-angle rates at the platform's attitude,
  // high-passed and integrated once.
  Eigen::Vector3d w;
  for (Eigen::Index i = 0; i < 3; ++i) {
    const RotationalChannelParams& c = p.rotational[static_cast<std::size_t>(i)];
    w[i] = soft_limit(c.gain * in.angular_rate_radps[i], c.soft_knee_radps, c.soft_limit_radps);
  }
  // euler_rates(pose_prev roll, pitch, w) with the sines and cosines of the last rotation.
  const double roll_prev = pose_prev[kPoseRoll], pitch_prev = pose_prev[kPosePitch];
  if (!(s.trig_roll_rad == roll_prev && s.trig_pitch_rad == pitch_prev)) {
    s.trig_roll_rad = roll_prev;
    s.trig_pitch_rad = pitch_prev;
    s.sin_roll = std::sin(roll_prev);
    s.cos_roll = std::cos(roll_prev);
    s.cos_pitch = std::cos(pitch_prev);
  }
  const Eigen::Vector3d er =
      euler_rates(s.sin_roll, s.cos_roll, s.cos_pitch, std::tan(pitch_prev), w);
  double angle[3];
  for (std::size_t i = 0; i < 3; ++i) {
    const CompanionModel& m = dm.rotational[i];
    companion_step(m, s.rotational[i], er[static_cast<Eigen::Index>(i)], h);
    angle[i] = companion_output(m, s.rotational[i], 1);
  }
  cmd[kPoseRoll] = s.tilt[0].x + angle[0];
  cmd[kPosePitch] = s.tilt[1].x + angle[1];
  cmd[kPoseYaw] = angle[2];

  // Envelope, then the specific force the platform actually produces.
  EnvelopeOutput env;
  step(p.envelope, s.envelope, cmd, h, env);
  out.pose = env.pose;
  out.velocity = env.velocity;
  out.accel = env.accel;
  out.limited_mask = static_cast<std::uint8_t>(out.limited_mask | env.limited_mask);
  {
    // rotation(roll, pitch, yaw), keeping the roll and pitch terms for the next Euler rates.
    const double roll = env.pose[kPoseRoll], pitch = env.pose[kPosePitch];
    const double c_roll = std::cos(roll), s_roll = std::sin(roll);
    const double c_pitch = std::cos(pitch), s_pitch = std::sin(pitch);
    const double c_yaw = std::cos(env.pose[kPoseYaw]), s_yaw = std::sin(env.pose[kPoseYaw]);
    s.platform_rotation = rotation_from(c_roll, s_roll, c_pitch, s_pitch, c_yaw, s_yaw);
    s.trig_roll_rad = roll;
    s.trig_pitch_rad = pitch;
    s.sin_roll = s_roll;
    s.cos_roll = c_roll;
    s.cos_pitch = c_pitch;
  }
  out.platform_specific_force_mps2 =
      s.platform_rotation.transpose() *
      Eigen::Vector3d(env.accel[0], env.accel[1], env.accel[2] + g);  // platform_specific_force
  out.tilt_roll_rad = s.tilt[0].x;
  out.tilt_pitch_rad = s.tilt[1].x;
  out.tilt_roll_rate_radps = s.tilt[0].v;
  out.tilt_pitch_rate_radps = s.tilt[1].v;
}

}  // namespace

void step(const WashoutParams& p, WashoutState& s, const WashoutInput& in_raw, double dt_s,
          WashoutOutput& out) noexcept {
  out.limited_mask = 0;
  out.input_rejected = false;
  WashoutInput in = in_raw;
  if (!in.specific_force_mps2.allFinite() || !in.angular_rate_radps.allFinite()) {
    in = s.last_input;
    out.input_rejected = true;
    ++s.rejected_inputs;
  }
  if (!(dt_s > 0.0) || !std::isfinite(dt_s)) {
    for (std::size_t i = 0; i < kPoseAxes; ++i) {
      out.pose[i] = s.envelope.axis[i].x;
      out.velocity[i] = s.envelope.axis[i].v;
      out.accel[i] = 0.0;
    }
    return;
  }
  const double ratio = dt_s / p.max_substep_s;
  const int n = ratio <= 1.0 + 1e-9 ? 1 : std::min(1000, static_cast<int>(std::ceil(ratio - 1e-9)));
  const double h = dt_s / n;
  if (n == 1) {
    substep(p, s, in, h, out);
  } else {
    for (int k = 1; k <= n; ++k) {
      const double a = static_cast<double>(k) / n;
      WashoutInput u;
      u.specific_force_mps2 = (1.0 - a) * s.last_input.specific_force_mps2 + a * in.specific_force_mps2;
      u.angular_rate_radps = (1.0 - a) * s.last_input.angular_rate_radps + a * in.angular_rate_radps;
      substep(p, s, u, h, out);
    }
  }
  s.last_input = in;
  ++s.steps;
}

}  // namespace drivesim::motion
