// Transport-delay compensation: predicting the pose at display time from the latest state's
// velocities and accelerations lowers the error against the true pose at display time.

#include "drivesim/visual/pose.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace drivesim::visual {
namespace {

// A known manoeuvre: speed u(t) = 15 + 1.5·t m/s, yaw rate r(t) = 0.25·sin(1.2·t) rad/s, no
// side slip; the true pose integrated finely (RK4, 0.1 ms). The state the renderer sees carries
// the vehicle-frame acceleration a = v̇ + ω × v = (u̇, u·r, 0).
struct Truth {
  static double u(double t) { return 15 + 1.5 * t; }
  static double r(double t) { return 0.25 * std::sin(1.2 * t); }
  std::vector<Pose> poses;  // every 0.1 ms
  double dt = 1e-4;
  Truth(double t_end) {
    Pose p;
    poses.push_back(p);
    auto f = [](double t, const Pose& q, double out[3]) {
      out[0] = u(t) * std::cos(q.yaw_rad);
      out[1] = u(t) * std::sin(q.yaw_rad);
      out[2] = r(t);
    };
    for (double t = 0; t < t_end; t += dt) {
      double k1[3], k2[3], k3[3], k4[3];
      Pose a = p;
      f(t, a, k1);
      a.x_m = p.x_m + 0.5 * dt * k1[0];
      a.y_m = p.y_m + 0.5 * dt * k1[1];
      a.yaw_rad = p.yaw_rad + 0.5 * dt * k1[2];
      f(t + 0.5 * dt, a, k2);
      a.x_m = p.x_m + 0.5 * dt * k2[0];
      a.y_m = p.y_m + 0.5 * dt * k2[1];
      a.yaw_rad = p.yaw_rad + 0.5 * dt * k2[2];
      f(t + 0.5 * dt, a, k3);
      a.x_m = p.x_m + dt * k3[0];
      a.y_m = p.y_m + dt * k3[1];
      a.yaw_rad = p.yaw_rad + dt * k3[2];
      f(t + dt, a, k4);
      p.x_m += dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]);
      p.y_m += dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1]);
      p.yaw_rad += dt / 6 * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2]);
      poses.push_back(p);
    }
  }
  const Pose& at(double t) const { return poses[static_cast<std::size_t>(std::lround(t / dt))]; }
  Motion motion(double t) const {
    Motion m;
    m.vx_mps = u(t);
    m.yaw_rate_radps = r(t);
    m.ax_mps2 = 1.5;
    m.ay_mps2 = u(t) * r(t);
    return m;
  }
};

TEST(Predict, ZeroDelayIsTheState) {
  Pose p{1, 2, 0.5, 0.01, -0.02, 0.3};
  Motion m;
  m.vx_mps = 20;
  const Pose q = predict(p, m, 0.0);
  EXPECT_EQ(q.x_m, p.x_m);
  EXPECT_EQ(q.yaw_rad, p.yaw_rad);
}

TEST(Predict, StraightLineAtConstantAccelerationIsExact) {
  Pose p;
  p.yaw_rad = 0.5;
  Motion m;
  m.vx_mps = 10;
  m.ax_mps2 = 2;
  const Pose q = predict(p, m, 0.1);
  const double s = 10 * 0.1 + 0.5 * 2 * 0.01;
  EXPECT_NEAR(q.x_m, s * std::cos(0.5), 1e-9);
  EXPECT_NEAR(q.y_m, s * std::sin(0.5), 1e-9);
}

TEST(Predict, SteadyTurnStaysOnTheCircle) {
  // 20 m/s on a 50 m radius: r = 0.4 rad/s, a_y = u·r = 8 m/s² (centripetal).
  Motion m;
  m.vx_mps = 20;
  m.yaw_rate_radps = 0.4;
  m.ay_mps2 = 8;
  const Pose q = predict(Pose{}, m, 0.2);
  const double psi = 0.4 * 0.2;
  EXPECT_NEAR(q.yaw_rad, psi, 1e-9);
  EXPECT_NEAR(q.x_m, 50 * std::sin(psi), 1e-6);
  EXPECT_NEAR(q.y_m, 50 * (1 - std::cos(psi)), 1e-6);
}

TEST(Predict, LowersThePoseErrorAtDisplayTime) {
  const Truth truth(12.0);
  for (double delay : {0.040, 0.080, 0.120}) {
    double held_pos = 0, pred_pos = 0, held_yaw = 0, pred_yaw = 0;
    int n = 0;
    for (double t = 0.5; t < 11.5; t += 0.1, ++n) {
      const Pose& now = truth.at(t);
      const Pose& at_display = truth.at(t + delay);
      const Pose pred = predict(now, truth.motion(t), delay);
      held_pos += position_error_m(now, at_display);
      pred_pos += position_error_m(pred, at_display);
      held_yaw += heading_error_rad(now, at_display);
      pred_yaw += heading_error_rad(pred, at_display);
    }
    held_pos /= n;
    pred_pos /= n;
    held_yaw /= n;
    pred_yaw /= n;
    std::printf(
        "delay %3.0f ms: position error held %.3f m, predicted %.5f m; heading error "
        "held %.4f, predicted %.6f rad\n",
        delay * 1e3, held_pos, pred_pos, held_yaw, pred_yaw);
    EXPECT_LT(pred_pos, 0.02 * held_pos) << "delay " << delay;
    EXPECT_LT(pred_yaw, 0.1 * held_yaw) << "delay " << delay;
  }
}

TEST(DelayEstimator, AddsStateAgeSmoothedRenderTimeAndDisplayLatency) {
  DelayEstimator d(1.0 / 60.0, 0.5);
  d.add_render_time(0.010);
  EXPECT_DOUBLE_EQ(d.render_s(), 0.010);
  d.add_render_time(0.020);
  EXPECT_DOUBLE_EQ(d.render_s(), 0.015);
  d.add_render_time(std::nan(""));
  EXPECT_DOUBLE_EQ(d.render_s(), 0.015);
  EXPECT_DOUBLE_EQ(d.delay_s(0.004), 0.004 + 0.015 + 1.0 / 60.0);
}

}  // namespace
}  // namespace drivesim::visual
