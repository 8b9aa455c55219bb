// The virtual driver closed around a kinematic bicycle written here (not the project's vehicle
// model, so the test stands alone): circle following, the ISO 3888-1 lane change through the
// shipped track, stops, speed holding. Physics and geometry only, never timing.

#include "drivesim/driver/virtual_driver.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "alloc_counter.hpp"
#include "drivesim/driver/scenario.hpp"

namespace fs = std::filesystem;
using namespace drivesim;
using driver::VehicleObservation;

namespace {

// Kinematic bicycle about the rear axle, with a simple longitudinal law. CG b ahead of it.
struct Bicycle {
  double wheelbase_m = 2.67, cg_to_rear_m = 1.629, steering_ratio = 14.8;
  double max_road_wheel_rad = 0.6;
  double xr = 0, yr = 0, yaw = 0, v = 0;  // rear axle position, heading, speed
  double delta = 0;                       // road-wheel angle last used

  void place_cg(double x, double y, double heading, double speed) {
    yaw = heading;
    xr = x - cg_to_rear_m * std::cos(yaw);
    yr = y - cg_to_rear_m * std::sin(yaw);
    v = speed;
  }
  double x_cg() const { return xr + cg_to_rear_m * std::cos(yaw); }
  double y_cg() const { return yr + cg_to_rear_m * std::sin(yaw); }
  VehicleObservation observe() const {
    return {x_cg(), y_cg(), yaw, v, v * std::tan(delta) / wheelbase_m};
  }
  void step(const shm::DriverInput& in, double dt) {
    delta = std::clamp(in.steering_wheel_angle_rad / steering_ratio, -max_road_wheel_rad,
                       max_road_wheel_rad);
    // 4 m/s² at full throttle, 9 m/s² at full brake, drag and rolling resistance.
    double a = 4.0 * in.throttle - 9.0 * in.brake - 4e-4 * v * v - 0.12;
    if (v <= 0 && a < 0) a = 0;
    v = std::max(0.0, v + a * dt);
    yaw += v * std::tan(delta) / wheelbase_m * dt;
    xr += v * std::cos(yaw) * dt;
    yr += v * std::sin(yaw) * dt;
  }
};

// The plant at 1 kHz, the driver at 500 Hz (as the core and drivesim-driver run).
template <class Each>
void run(driver::VirtualDriver& drv, Bicycle& car, double t_end, Each&& each) {
  shm::DriverInput in{};
  const double dt = 1e-3;
  double last_drv = -1;
  for (int k = 0; k * dt < t_end; ++k) {
    const double t = k * dt;
    if (k % 2 == 0) {
      in = drv.step(car.observe(), last_drv < 0 ? 0.0 : t - last_drv);
      last_drv = t;
    }
    car.step(in, dt);
    each(t + dt, in);
  }
}

road::Road circle_road(double radius, double length) {
  road::RoadSpec spec;
  spec.lanes = 1;
  spec.lane_width_m = 4;
  spec.segments.push_back({road::SegmentKind::kArc, length, 1.0 / radius, 1.0 / radius, 0, 0, 0});
  return road::Road::build(spec);
}

// The driver's knowledge of this test's car: no understeer, no yaw lag (kinematic).
driver::VirtualDriverParams kinematic_params() {
  driver::VirtualDriverParams p;
  p.understeer_gradient_radpmps2 = 0;
  p.yaw_response_s = 0;
  return p;
}

road::RoadHint hint_at(double s) {
  road::RoadHint h;
  h.segment = 0;
  h.s_m = s;
  return h;
}

TEST(VirtualDriver, Follows100mCircleAt15mpsWithinTwentyCentimetres) {
  driver::VirtualDriverParams p = kinematic_params();
  p.target_speed_mps = 15.0;
  driver::VirtualDriver drv(circle_road(100, 3000), p);
  Bicycle car;
  car.place_cg(0, 0, 0, 15.0);
  double worst = 0, worst_speed = 0;
  road::RoadHint h = hint_at(0);  // the circle overlaps itself: keep the hint from the start
  run(drv, car, 60.0, [&](double t, const shm::DriverInput&) {
    const auto q = drv.road().project(car.x_cg(), car.y_cg(), h);
    if (t < 15.0) return;  // settling
    worst = std::max(worst, std::abs(q.offset_m));
    worst_speed = std::max(worst_speed, std::abs(car.v - 15.0));
  });
  std::printf("circle R=100 m at 15 m/s: max |lateral error| of the CG after 15 s = %.4f m, "
              "max |speed error| = %.4f m/s\n", worst, worst_speed);
  EXPECT_LT(worst, 0.2);
  EXPECT_LT(worst_speed, 0.1);
  EXPECT_GT(drv.state().s_m, 800.0);  // it really went round
}

TEST(VirtualDriver, RecoversFromAnOffsetStartOnTheCircle) {
  driver::VirtualDriverParams p = kinematic_params();
  p.target_speed_mps = 15.0;
  driver::VirtualDriver drv(circle_road(100, 3000), p);
  Bicycle car;
  const auto start = drv.road().pose_at(0, 1.5);  // 1.5 m left of the path, 5° off
  car.place_cg(start.x_m, start.y_m, start.heading_rad + 5 * M_PI / 180, 15.0);
  double last = 0;
  road::RoadHint h = hint_at(0);
  run(drv, car, 30.0, [&](double, const shm::DriverInput&) {
    last = drv.road().project(car.x_cg(), car.y_cg(), h).offset_m;
  });
  EXPECT_LT(std::abs(last), 0.1);
}

// Corners of the car's footprint (CG frame: front 2.0 m, rear 2.7 m, half width 0.9 m).
struct Corner {
  double x, y;
};
constexpr Corner kCorners[4] = {{2.0, 0.9}, {2.0, -0.9}, {-2.7, 0.9}, {-2.7, -0.9}};

TEST(VirtualDriver, DrivesTheIso3888_1LaneChangeAt80kphInsideTheCones) {
  auto sc = driver::load_scenario(fs::path(DRIVESIM_SOURCE_DIR) /
                                  "config/scenarios/iso3888-1-double-lane-change.toml");
  ASSERT_TRUE(sc.closed_loop());
  // The shipped file describes the Acura (understeer, yaw lag); this test's car is kinematic.
  sc.virtual_driver.understeer_gradient_radpmps2 = 0;
  sc.virtual_driver.yaw_response_s = 0;
  const auto& gates = sc.road.gates();
  ASSERT_EQ(gates.size(), 3u);
  driver::VirtualDriver drv(sc);
  Bicycle car;
  car.place_cg(sc.start.x_m, sc.start.y_m, sc.start.yaw_rad, sc.start.speed_mps);
  const double v_target = 80.0 / 3.6;
  const double s_in = gates.front().s_start_m, s_out = gates.back().s_end_m;
  double worst_margin = 1e9, worst_lat = 0, worst_speed = 0, max_sw = 0;
  bool passed = false;
  road::RoadHint hc = hint_at(0), hk = hint_at(0);
  run(drv, car, sc.duration_s, [&](double, const shm::DriverInput& in) {
    const auto q = sc.road.project(car.x_cg(), car.y_cg(), hc);
    if (q.s_m > s_out + 5) passed = true;
    if (q.s_m < s_in - 5 || q.s_m > s_out + 5) return;
    worst_speed = std::max(worst_speed, std::abs(car.v - v_target));
    worst_lat = std::max(worst_lat, std::abs(driver::target_offset(drv.params(), q.s_m) - q.offset_m));
    max_sw = std::max(max_sw, std::abs(in.steering_wheel_angle_rad));
    const double c = std::cos(car.yaw), s = std::sin(car.yaw);
    for (const Corner& k : kCorners) {
      const double x = car.x_cg() + k.x * c - k.y * s, y = car.y_cg() + k.x * s + k.y * c;
      const auto p = sc.road.project(x, y, hk);
      if (const road::Gate* g = sc.road.gate_at(p.s_m)) {
        worst_margin = std::min({worst_margin, g->left_m - p.offset_m, p.offset_m - g->right_m});
      }
    }
  });
  std::printf("ISO 3888-1 at 80 km/h: max lateral error of the CG from the target path %.3f m, "
              "smallest footprint margin to the cones %.3f m, max |speed error| %.3f km/h, "
              "max |steering wheel| %.1f deg\n",
              worst_lat, worst_margin, worst_speed * 3.6, max_sw * 180 / M_PI);
  EXPECT_TRUE(passed) << "the car never got through gate C";
  EXPECT_GT(worst_margin, 0.0) << "the footprint touched the cones";
  EXPECT_LT(worst_speed * 3.6, 2.0);
  // Afterwards it stops and holds.
  EXPECT_LT(car.v, 0.05);
}

TEST(VirtualDriver, StopsAtAStopHoldsThenDrivesOn) {
  road::RoadSpec spec;
  spec.segments.push_back({road::SegmentKind::kStraight, 500, 0, 0, 0, 0, 0});
  driver::VirtualDriverParams p = kinematic_params();
  p.target_speed_mps = 12.0;
  p.stops = {{100.0, 5.0}, {300.0, 1000.0}};
  driver::VirtualDriver drv(road::Road::build(spec), p);
  Bicycle car;
  car.place_cg(0, 0, 0, 0);
  double first_stop_x = -1, t_stopped = -1, t_left = -1, min_brake_while_held = 1;
  run(drv, car, 60.0, [&](double t, const shm::DriverInput& in) {
    if (drv.state().holding && drv.state().next_stop == 0) {
      if (t_stopped < 0) {
        t_stopped = t;
        first_stop_x = car.x_cg();
      }
      min_brake_while_held = std::min(min_brake_while_held, in.brake);
    }
    if (t_stopped > 0 && t_left < 0 && drv.state().next_stop == 1) t_left = t;
  });
  ASSERT_GT(t_stopped, 0);
  EXPECT_NEAR(first_stop_x, 100.0, 0.6);
  EXPECT_NEAR(t_left - t_stopped, 5.0, 0.05);
  EXPECT_GE(min_brake_while_held, p.hold_brake);
  EXPECT_NEAR(car.x_cg(), 300.0, 0.6);  // the second stop, still held at the end
  EXPECT_LT(car.v, 0.01);
}

TEST(VirtualDriver, SpeedTableOverStationAndPedalSplit) {
  road::RoadSpec spec;
  spec.segments.push_back({road::SegmentKind::kStraight, 2000, 0, 0, 0, 0, 0});
  driver::VirtualDriverParams p = kinematic_params();
  p.speed_profile = {{0, 10.0}, {200, 10.0}, {300, 20.0}, {600, 20.0}, {700, 5.0}};
  driver::VirtualDriver drv(road::Road::build(spec), p);
  Bicycle car;
  car.place_cg(0, 0, 0, 10.0);
  bool both = false;
  double err_at_cruise = 0;
  run(drv, car, 90.0, [&](double, const shm::DriverInput& in) {
    if (in.throttle > 0 && in.brake > 0) both = true;
    const double s = car.x_cg();
    if ((s > 120 && s < 190) || (s > 420 && s < 590)) {
      err_at_cruise = std::max(err_at_cruise, std::abs(car.v - driver::target_speed(p, drv.state().s_m)));
    }
  });
  EXPECT_FALSE(both) << "throttle and brake together";
  EXPECT_LT(err_at_cruise, 0.3);
  EXPECT_NEAR(car.v, 5.0, 0.1);
  EXPECT_NEAR(driver::target_speed(p, 250), 15.0, 1e-12);
}

TEST(VirtualDriver, SteeringRespectsTheRateLimitAndTheLag) {
  // A 3 m offset step on a straight demands a steering jump; the output obeys the limits.
  road::RoadSpec spec;
  spec.segments.push_back({road::SegmentKind::kStraight, 1000, 0, 0, 0, 0, 0});
  driver::VirtualDriverParams p = kinematic_params();
  p.target_speed_mps = 10.0;
  p.offset_profile = {{50, 0.0}, {50.5, 3.0}};
  p.max_steering_rate_radps = 200 * M_PI / 180;
  driver::VirtualDriver drv(road::Road::build(spec), p);
  Bicycle car;
  car.place_cg(0, 0, 0, 10.0);
  double last = 0, worst_rate = 0;
  run(drv, car, 20.0, [&](double, const shm::DriverInput& in) {
    worst_rate = std::max(worst_rate, std::abs(in.steering_wheel_angle_rad - last) / 2e-3);
    last = in.steering_wheel_angle_rad;
  });
  EXPECT_LE(worst_rate, p.max_steering_rate_radps * 1.0001);
  EXPECT_GT(worst_rate, 0.5 * p.max_steering_rate_radps);  // it did have to steer hard
  EXPECT_NEAR(car.y_cg(), 3.0, 0.1);
}

TEST(VirtualDriver, TargetOffsetProfileIsSmooth) {
  driver::VirtualDriverParams p;
  p.offset_profile = {{10, 0.0}, {40, 3.5}, {65, 3.5}, {90, 0.0}};
  EXPECT_DOUBLE_EQ(driver::target_offset(p, 0), 0.0);
  EXPECT_DOUBLE_EQ(driver::target_offset(p, 25), 1.75);
  EXPECT_DOUBLE_EQ(driver::target_offset(p, 50), 3.5);
  EXPECT_DOUBLE_EQ(driver::target_offset(p, 200), 0.0);
  // First and second differences vanish at the knots (C² joins).
  const double e = 1e-3;
  const double d1 = (driver::target_offset(p, 40 + e) - driver::target_offset(p, 40 - e)) / (2 * e);
  const double d2 = (driver::target_offset(p, 10 + e) - 2 * driver::target_offset(p, 10) +
                     driver::target_offset(p, 10 - e)) / (e * e);
  EXPECT_NEAR(d1, 0, 1e-6);
  EXPECT_NEAR(d2, 0, 1e-3);
}

// The cursor overload the step uses is the binary search's twin, bit for bit: walking forwards
// in small steps, backwards, jumping, from a stale or out-of-range cursor, in the flat gates.
TEST(VirtualDriver, TargetOffsetWithACursorIsBitIdenticalToTheSearch) {
  driver::VirtualDriverParams p;
  p.offset_profile = {{10, 0.0}, {40, 3.5}, {65, 3.5}, {90, -0.25}, {91, -0.25}, {120, 1.0}};
  auto same = [&](double s, std::size_t& knot) {
    const double a = driver::target_offset(p, s), b = driver::target_offset(p, s, knot);
    EXPECT_EQ(std::signbit(a), std::signbit(b)) << s;
    EXPECT_TRUE(a == b || (std::isnan(a) && std::isnan(b)))
        << "s = " << s << ": " << a << " vs " << b;
  };
  std::size_t knot = 0;
  for (double s = -20; s <= 140; s += 0.0437) same(s, knot);    // forwards
  for (double s = 140; s >= -20; s -= 0.5) same(s, knot);       // backwards
  for (double s : {0.0, 135.0, 10.0, 40.0, 65.0, 90.0, 90.5, 91.0, 120.0, 64.999, -1e9, 1e9}) {
    same(s, knot);                                              // jumps and the knots exactly
  }
  for (std::size_t stale : {std::size_t{3}, std::size_t{6}, std::size_t{1000}}) {
    knot = stale;
    same(77.7, knot);
    knot = stale;
    same(-5.0, knot);
  }
  same(std::nan(""), knot);
  p.offset_profile.clear();
  p.offset_m = -0.0;
  knot = 4;
  same(12.0, knot);  // no profile: the constant, sign and all
}

// The step carries the course and the path heading as unit vectors (no atan2/sincos round
// trips) and the heading error as their cross and dot products: the angle it reports equals
// remainder(path heading − course, 2π) within 1e-9 rad for every course round the circle,
// forwards and reversing, and the course is the heading until the car has moved.
TEST(VirtualDriver, HeadingErrorFromUnitVectorsMatchesTheAngleDifference) {
  road::RoadSpec spec;
  spec.lanes = 1;
  spec.start.heading_rad = 0.3;  // the path heads 0.3 rad left of X
  spec.segments.push_back({road::SegmentKind::kStraight, 500, 0, 0, 0, 0, 0});
  driver::VirtualDriverParams p = kinematic_params();
  p.target_speed_mps = 10;
  p.start_s_m = 100;
  const road::Road road = road::Road::build(spec);
  const double path_heading = 0.3;
  const auto at = road.pose_at(100, 0.2);
  double worst = 0;
  for (double v : {10.0, -10.0}) {
    for (int k = -63; k <= 63; ++k) {  // all round the circle
      const double yaw = path_heading + 0.0497 * k;  // the nose
      const double motion = yaw + 0.03 * std::sin(1.0 * k);  // slip: the course is not the yaw
      driver::VirtualDriverState st;
      driver::VehicleObservation o{at.x_m, at.y_m, yaw, v, 0};
      driver::step(road, p, st, o, 0.0);
      EXPECT_NEAR(st.heading_error_rad(), std::remainder(path_heading - yaw, 2 * M_PI), 1e-12)
          << "before moving the course is the heading";
      const double d = 0.02 * (v < 0 ? -1.0 : 1.0);  // reversing moves against the nose
      o.x_m += d * std::cos(motion);
      o.y_m += d * std::sin(motion);
      driver::step(road, p, st, o, 2e-3);
      const double want = std::remainder(path_heading - motion, 2 * M_PI);
      const double err = std::abs(std::remainder(st.heading_error_rad() - want, 2 * M_PI));
      worst = std::max(worst, err);
      EXPECT_LT(err, 1e-9) << "v " << v << " yaw " << yaw << " course " << motion;
    }
  }
  std::printf("heading error from unit vectors: worst deviation from the angle difference "
              "%.2e rad\n", worst);
}

TEST(VirtualDriver, StepAndScenarioSamplingDoNotAllocate) {
  const auto sc = driver::load_scenario(fs::path(DRIVESIM_SOURCE_DIR) /
                                        "config/scenarios/city-stop-and-go.toml");
  driver::ScenarioDriver drv(sc);
  const driver::ScenarioDriver* keep = &drv;
  const auto script = driver::load_scenario(fs::path(DRIVESIM_SOURCE_DIR) /
                                            "config/scenarios/accel-brake.toml");
  const driver::ScriptedDriver player(script);
  Bicycle car;
  car.place_cg(sc.start.x_m, sc.start.y_m, sc.start.yaw_rad, 0);
  double sum = 0;
  test::alloc_counting(true);
  const std::uint64_t before = test::alloc_count();
  for (int k = 0; k < 30000; ++k) {  // 60 s at 500 Hz: stops, turns, the wet patch
    const shm::DriverInput in = drv.sample(k * 2e-3, car.observe());
    car.step(in, 1e-3);
    car.step(in, 1e-3);
    sum += player.sample(k * 2e-3).throttle;
  }
  const std::uint64_t allocs = test::alloc_count() - before;
  test::alloc_counting(false);
  EXPECT_EQ(allocs, 0u);
  EXPECT_GT(keep->virtual_driver()->state().s_m, 200.0);  // it really drove (and turned)
  EXPECT_GT(sum, 0.0);
}

}  // namespace
