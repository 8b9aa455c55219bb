#include "drivesim/visual/pose.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace drivesim::visual {

Pose pose_of(const shm::VehicleState& s) noexcept {
  return {s.x_m, s.y_m, s.z_m, s.roll_rad, s.pitch_rad, s.yaw_rad};
}

Motion motion_of(const shm::VehicleState& s) noexcept {
  return {s.vx_mps,         s.vy_mps,  s.vz_mps,  s.roll_rate_radps, s.pitch_rate_radps,
          s.yaw_rate_radps, s.ax_mps2, s.ay_mps2, s.az_mps2};
}

namespace {

struct Deriv {
  double dx, dy, dz, droll, dpitch, dyaw, dvx, dvy, dvz;
};

// d/dt of the pose and the body velocity for constant body rates and acceleration.
Deriv deriv(const Pose& p, double vx, double vy, double vz, const Motion& m) noexcept {
  const double cr = std::cos(p.roll_rad), sr = std::sin(p.roll_rad);
  const double cp = std::cos(p.pitch_rad), sp = std::sin(p.pitch_rad);
  const double cy = std::cos(p.yaw_rad), sy = std::sin(p.yaw_rad);
  // Earth velocity = Rz(yaw)·Ry(pitch)·Rx(roll)·v.
  const double bx = vx, by = cr * vy - sr * vz, bz = sr * vy + cr * vz;  // Rx
  const double ax = cp * bx + sp * bz, az = -sp * bx + cp * bz;          // Ry
  Deriv d{};
  d.dx = cy * ax - sy * by;
  d.dy = sy * ax + cy * by;
  d.dz = az;
  // Z-Y-X Euler rates from body rates p, q, r.
  const double p_ = m.roll_rate_radps, q = m.pitch_rate_radps, r = m.yaw_rate_radps;
  const double cpc = std::max(std::abs(cp), 1e-6);
  const double tp = sp / (cp >= 0 ? cpc : -cpc);
  d.droll = p_ + (q * sr + r * cr) * tp;
  d.dpitch = q * cr - r * sr;
  d.dyaw = (q * sr + r * cr) / (cp >= 0 ? cpc : -cpc);
  // dv/dt = a − ω × v (vehicle frame).
  d.dvx = m.ax_mps2 - (q * vz - r * vy);
  d.dvy = m.ay_mps2 - (r * vx - p_ * vz);
  d.dvz = m.az_mps2 - (p_ * vy - q * vx);
  return d;
}

}  // namespace

Pose predict(const Pose& p0, const Motion& m, double dt_s) noexcept {
  if (!(dt_s > 0) || !std::isfinite(dt_s)) return p0;
  const int n = std::clamp(static_cast<int>(std::ceil(dt_s / 1e-3)), 1, 100000);
  const double h = dt_s / n;
  Pose p = p0;
  double vx = m.vx_mps, vy = m.vy_mps, vz = m.vz_mps;
  for (int i = 0; i < n; ++i) {
    const Deriv k1 = deriv(p, vx, vy, vz, m);
    Pose mid = p;
    mid.x_m += 0.5 * h * k1.dx;
    mid.y_m += 0.5 * h * k1.dy;
    mid.z_m += 0.5 * h * k1.dz;
    mid.roll_rad += 0.5 * h * k1.droll;
    mid.pitch_rad += 0.5 * h * k1.dpitch;
    mid.yaw_rad += 0.5 * h * k1.dyaw;
    const Deriv k2 =
        deriv(mid, vx + 0.5 * h * k1.dvx, vy + 0.5 * h * k1.dvy, vz + 0.5 * h * k1.dvz, m);
    p.x_m += h * k2.dx;
    p.y_m += h * k2.dy;
    p.z_m += h * k2.dz;
    p.roll_rad += h * k2.droll;
    p.pitch_rad += h * k2.dpitch;
    p.yaw_rad += h * k2.dyaw;
    vx += h * k2.dvx;
    vy += h * k2.dvy;
    vz += h * k2.dvz;
  }
  return p;
}

double position_error_m(const Pose& a, const Pose& b) noexcept {
  return std::sqrt((a.x_m - b.x_m) * (a.x_m - b.x_m) + (a.y_m - b.y_m) * (a.y_m - b.y_m) +
                   (a.z_m - b.z_m) * (a.z_m - b.z_m));
}

double heading_error_rad(const Pose& a, const Pose& b) noexcept {
  return std::abs(std::remainder(a.yaw_rad - b.yaw_rad, 2 * std::numbers::pi));
}

void DelayEstimator::add_render_time(double render_s) noexcept {
  if (!std::isfinite(render_s) || render_s < 0) return;
  render_s_ = first_ ? render_s : render_s_ + alpha_ * (render_s - render_s_);
  first_ = false;
}

}  // namespace drivesim::visual
