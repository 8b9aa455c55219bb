#include "drivesim/driver/virtual_driver.hpp"

#include <algorithm>
#include <cmath>

#include "drivesim/driver/scenario.hpp"

namespace drivesim::driver {

namespace {

// Quintic smoothstep: 0 → 1 with zero first and second derivatives at both ends.
double smooth5(double t) noexcept {
  t = std::clamp(t, 0.0, 1.0);
  return t * t * t * (10.0 + t * (-15.0 + 6.0 * t));
}

}  // namespace

VehicleObservation observe(const shm::VehicleState& s) noexcept {
  return {s.x_m, s.y_m, s.yaw_rad, s.vx_mps, s.yaw_rate_radps};
}

namespace {

// Forced inline: the step calls it seven times, the call would cost as much as the walk.
[[gnu::always_inline]] inline double offset_at(const VirtualDriverParams& p, double s,
                                               std::size_t& knot) noexcept {
  const auto& k = p.offset_profile;
  if (k.empty()) return p.offset_m;
  // The cursor ends as std::upper_bound's index (the first knot with s < s_m), walked from where
  // it was: the driver's stations move a few centimetres per step, so this is one comparison
  // each way instead of a binary search (same interval, same arithmetic).
  const std::size_t n = k.size();
  std::size_t i = std::min(knot, n);
  while (i > 0 && s < k[i - 1].s_m) --i;
  while (i < n && !(s < k[i].s_m)) ++i;
  knot = i;
  if (i == 0) return k.front().offset_m;
  if (i == n) return k.back().offset_m;
  const OffsetKnot& a = k[i - 1];
  const OffsetKnot& b = k[i];
  // Inside a gate (equal offsets) the blend adds +0 exactly: skip the smoothstep.
  if (b.offset_m == a.offset_m) return a.offset_m + 0.0;
  return a.offset_m + (b.offset_m - a.offset_m) * smooth5((s - a.s_m) / (b.s_m - a.s_m));
}

}  // namespace

double target_offset(const VirtualDriverParams& p, double s) noexcept {
  std::size_t knot = 0;
  return offset_at(p, s, knot);
}

double target_offset(const VirtualDriverParams& p, double s, std::size_t& knot) noexcept {
  return offset_at(p, s, knot);
}

double target_speed(const VirtualDriverParams& p, double s) noexcept {
  const auto& k = p.speed_profile;
  if (k.empty()) return p.target_speed_mps;
  auto it = std::upper_bound(k.begin(), k.end(), s,
                             [](double v, const SpeedKnot& n) { return v < n.s_m; });
  if (it == k.begin()) return k.front().speed_mps;
  if (it == k.end()) return k.back().speed_mps;
  const SpeedKnot& a = *(it - 1);
  const SpeedKnot& b = *it;
  return a.speed_mps + (b.speed_mps - a.speed_mps) * (s - a.s_m) / (b.s_m - a.s_m);
}

namespace {

constexpr double kH = 0.5;  // half the chord for the path's heading and curvature [m]

// The target path is the reference line shifted by the target offset. Each of the three points
// the step looks at needs something else, so each gets only the road queries it needs (all of
// them positions only: Road::point_at, not the whole pose).
struct PathPoint {
  double x, y;
};

// The point at station s (the pursuit target).
PathPoint path_position(const road::Road& road, const VirtualDriverParams& p, double s,
                        road::RoadHint& hint, std::size_t& knot) noexcept {
  const road::RoadPoint b = road.point_at(s, offset_at(p, s, knot), hint);
  return {b.x_m, b.y_m};
}

struct PathPose {
  double x, y;
  double c, s;    // the path's unit tangent: cos and sin of its heading
  double offset;  // the target offset at s [m]
};

// The point at station s and the path's heading there: the chord through the points 0.5 m
// either side, as a unit vector (what the step uses; no atan2 and sincos round trip).
PathPose path_pose(const road::Road& road, const VirtualDriverParams& p, double s,
                   road::RoadHint& hint, std::size_t& knot) noexcept {
  const road::RoadPoint a = road.point_at(s - kH, offset_at(p, s - kH, knot), hint);
  const double offset = offset_at(p, s, knot);
  const road::RoadPoint b = road.point_at(s, offset, hint);
  const road::RoadPoint c = road.point_at(s + kH, offset_at(p, s + kH, knot), hint);
  const double dx = c.x_m - a.x_m, dy = c.y_m - a.y_m;
  const double len = std::sqrt(dx * dx + dy * dy);
  if (!(len > 0)) return {b.x_m, b.y_m, 1.0, 0.0, offset};  // as atan2(0, 0) = 0
  return {b.x_m, b.y_m, dx / len, dy / len, offset};
}

// The path's curvature at station s: the circle through the points at s and 0.5 m either side.
double path_curvature(const road::Road& road, const VirtualDriverParams& p, double s,
                      road::RoadHint& hint, std::size_t& knot) noexcept {
  const road::RoadPoint a = road.point_at(s - kH, offset_at(p, s - kH, knot), hint);
  const road::RoadPoint b = road.point_at(s, offset_at(p, s, knot), hint);
  const road::RoadPoint c = road.point_at(s + kH, offset_at(p, s + kH, knot), hint);
  const double ux = b.x_m - a.x_m, uy = b.y_m - a.y_m, wx = c.x_m - b.x_m, wy = c.y_m - b.y_m;
  const double cross = ux * wy - uy * wx;
  const double lx = c.x_m - a.x_m, ly = c.y_m - a.y_m;
  // The product of the three side lengths under one square root (the points are metres
  // apart: no overflow or underflow to guard against, as hypot would).
  const double denom = std::sqrt((ux * ux + uy * uy) * (wx * wx + wy * wy) * (lx * lx + ly * ly));
  return denom > 1e-12 ? 2.0 * cross / denom : 0.0;
}

}  // namespace

shm::DriverInput step(const road::Road& road, const VirtualDriverParams& p, VirtualDriverState& st,
                      const VehicleObservation& obs, double dt) noexcept {
  dt = std::isfinite(dt) ? std::clamp(dt, 0.0, 0.1) : 0.0;
  const double c = std::cos(obs.yaw_rad), sn = std::sin(obs.yaw_rad);
  const double v = std::isfinite(obs.speed_mps) ? obs.speed_mps : 0.0;
  const double vabs = std::abs(v);

  // ---- lateral ----
  // Reference point: the rear axle, moving along its course (the direction it actually travels,
  // from its motion since the last step; the heading until it has moved). For the kinematic
  // bicycle the course is the heading; with tyre slip the course keeps the law right.
  const double xr = obs.x_m - p.cg_to_rear_axle_m * c;
  const double yr = obs.y_m - p.cg_to_rear_axle_m * sn;
  if (!st.started && !st.hint.valid()) {
    // Seed the projection at the start station (roads that overlap themselves, e.g. laps).
    st.hint.segment = 0;
    st.hint.s_m = p.start_s_m - p.cg_to_rear_axle_m;
  }
  // The course as a unit vector (cc, sc): no angle is needed, only its cosine and sine.
  double cc = c, sc = sn;
  if (st.started) {
    const double mx = xr - st.last_x_m, my = yr - st.last_y_m;
    const double m2 = mx * mx + my * my;
    if (m2 > 1e-8 && vabs > 0.5) {
      // Reversing: the nose points the other way.
      const double inv = (v < 0 ? -1.0 : 1.0) / std::sqrt(m2);
      cc = mx * inv;
      sc = my * inv;
    }
  }
  st.last_x_m = xr;
  st.last_y_m = yr;
  const road::Projection pr = road.project(xr, yr, st.hint);
  const double s = pr.s_m;
  const PathPose here = path_pose(road, p, s, st.path_hint, st.path_knot);
  // Errors of the rear axle relative to the target path: lateral (path left of the car > 0)
  // and course (path heading more to the left > 0; a diagnostic, the pursuit below holds it).
  const double ch = here.c, sh = here.s;
  const double e_lat = (xr - here.x) * sh - (yr - here.y) * ch;

  // Feedback: pure pursuit of the target-path point one preview distance ahead, seen from the
  // rear axle along its course, minus what a car exactly on the path would see (the path's own
  // chord curvature, which the feed-forward already gives). For small errors this is
  // κ_fb = 2·(e + L_p·e_ψ)/L_p² (ζ ≈ 0.71, ω = √2·v/L_p); for large ones it stays bounded.
  const double preview = std::clamp(p.preview_time_s * vabs, p.preview_min_m, p.preview_max_m);
  const PathPoint target =
      path_position(road, p, s + preview, st.target_hint, st.target_knot);
  const double tx = target.x - xr, ty = target.y - yr;
  const double xl = tx * cc + ty * sc, yl = -tx * sc + ty * cc;
  const double dl2 = std::max(xl * xl + yl * yl, 1e-6);
  // Behind the car (turned round): full pursuit curvature towards the side the point is on.
  const double k_pp = xl > 0 ? 2.0 * yl / dl2 : (yl >= 0 ? 2.0 : -2.0) / std::sqrt(dl2);
  const double px = target.x - here.x, py = target.y - here.y;
  const double xi = px * ch + py * sh, yi = -px * sh + py * ch;
  const double k_chord = 2.0 * yi / std::max(xi * xi + yi * yi, 1e-6);
  // Feed-forward: the path's curvature as far ahead as the driver's lag and the car's yaw
  // response delay what the steering does now.
  const double lead_s = p.neuromuscular_lag_s + p.yaw_response_s;
  const double k_ahead =
      path_curvature(road, p, s + lead_s * vabs, st.preview_hint, st.preview_knot);
  // Both bounded by what the tyres can do at this speed (and the steering lock, ~0.5 1/m).
  const double k_max = std::min(0.5, p.max_lateral_accel_mps2 / std::max(v * v, 1e-6));
  const double k_ff = std::clamp(k_ahead, -k_max, k_max);
  const double kappa = std::clamp(k_ff + k_pp - k_chord, -k_max, k_max);

  if (st.started && vabs > 1.0 && std::abs(e_lat) < p.lateral_integral_band_m) {
    st.lateral_integral_rad = std::clamp(st.lateral_integral_rad + p.lateral_ki_radpms * e_lat * dt,
                                         -p.max_lateral_integral_rad, p.max_lateral_integral_rad);
  }
  const double delta = std::atan(p.wheelbase_m * kappa) +
                       p.understeer_gradient_radpmps2 * v * v * kappa + st.lateral_integral_rad;
  const double sw_cmd = std::clamp(p.steering_ratio * delta, -p.max_steering_wheel_rad,
                                   p.max_steering_wheel_rad);
  if (st.started) {
    // The lag's factor once per step length and time constant (the steps are all alike).
    if (dt != st.lag_dt_s || p.neuromuscular_lag_s != st.lag_time_s) {
      st.lag_dt_s = dt;
      st.lag_time_s = p.neuromuscular_lag_s;
      st.lag_alpha = p.neuromuscular_lag_s > 0 ? 1.0 - std::exp(-dt / p.neuromuscular_lag_s) : 1.0;
    }
    const double alpha = st.lag_alpha;
    st.steering_lagged_rad += alpha * (sw_cmd - st.steering_lagged_rad);
    const double max_step = p.max_steering_rate_radps * dt;
    st.steering_out_rad +=
        std::clamp(st.steering_lagged_rad - st.steering_out_rad, -max_step, max_step);
  }

  // ---- longitudinal ----
  // Speeds and stops refer to the CG's station.
  const double s_cg = s + p.cg_to_rear_axle_m;
  double v_target = target_speed(p, s_cg);
  bool hold = false;
  if (st.next_stop < p.stops.size()) {
    const StopPoint& stop = p.stops[st.next_stop];
    if (st.holding) {
      st.hold_time_s += dt;
      hold = true;
      if (st.hold_time_s >= stop.wait_s) {
        st.holding = false;
        hold = false;
        ++st.next_stop;
        st.speed_integral_m = 0;
        st.speed_ref_mps = vabs;
      }
    } else {
      const double dist = stop.s_m - s_cg;
      v_target = std::min(v_target, std::sqrt(2.0 * p.stop_decel_mps2 * std::max(dist, 0.0)));
      if (dist < 0.5 && vabs < 0.3) {
        st.holding = true;
        st.hold_time_s = 0;
        hold = true;
      }
    }
  }
  if (v_target < 0.05 && vabs < 0.3) hold = true;  // standing with nowhere to go

  double throttle = 0, brake = 0;
  const double ref_prev = st.started ? st.speed_ref_mps : vabs;
  if (hold) {
    st.speed_ref_mps = 0;
    st.speed_integral_m = 0;
    brake = p.hold_brake;
  } else {
    st.speed_ref_mps =
        ref_prev + std::clamp(v_target - ref_prev, -p.decel_mps2 * dt, p.accel_mps2 * dt);
    const double a_ref = dt > 0 ? (st.speed_ref_mps - ref_prev) / dt : 0.0;
    const double e_v = st.speed_ref_mps - v;
    const double u_max = 1.0 + p.dead_band;
    const double u_min = -(p.dead_band + 1.0 / p.brake_gain);
    const double u_p = p.speed_kp * e_v + p.speed_kff * a_ref;
    double u = u_p + p.speed_ki * st.speed_integral_m;
    // Conditional integration (anti-windup): not further into a saturated command.
    if (!((u >= u_max && e_v > 0) || (u <= u_min && e_v < 0))) {
      st.speed_integral_m += e_v * dt;
      if (p.speed_ki > 0) {
        const double lim = (u_max - u_min) / p.speed_ki;
        st.speed_integral_m = std::clamp(st.speed_integral_m, -lim, lim);
      }
      u = u_p + p.speed_ki * st.speed_integral_m;
    }
    if (u > p.dead_band) {
      throttle = std::min(1.0, u - p.dead_band);
    } else if (u < -p.dead_band) {
      brake = std::min(1.0, (-u - p.dead_band) * p.brake_gain);
    }
  }

  st.started = true;
  st.s_m = s_cg;
  st.lateral_error_m = e_lat;
  // Heading minus course: the two unit vectors' cross and dot products (its sine and cosine).
  st.heading_error_sin = cc * sh - sc * ch;
  st.heading_error_cos = cc * ch + sc * sh;
  st.target_offset_m = here.offset;
  st.target_speed_mps = v_target;
  st.preview_m = preview;

  shm::DriverInput in{};
  in.steering_wheel_angle_rad = st.steering_out_rad;
  in.throttle = throttle;
  in.brake = brake;
  in.clutch = 0;
  in.gear = p.gear;
  in.flags = 0;
  return in;
}

VirtualDriver::VirtualDriver(road::Road road, VirtualDriverParams params)
    : road_(std::move(road)), params_(std::move(params)) {}

VirtualDriver::VirtualDriver(const Scenario& s) : road_(s.road), params_(s.virtual_driver) {}

}  // namespace drivesim::driver
