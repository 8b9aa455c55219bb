#include "drivesim/driver/scenario.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "drivesim/config/reader.hpp"
#include "drivesim/road/road_config.hpp"

namespace drivesim::driver {

namespace {

using config::TableReader;

constexpr double kDeg = M_PI / 180.0;
constexpr double kKph = 1.0 / 3.6;
constexpr double kG = 9.80665;
constexpr double kMaxSteeringWheelRad = 1080.0 * kDeg;

shm::GearSelector read_gear(TableReader& t, const std::string& fallback) {
  const std::string gear = t.choice("gear", {"park", "reverse", "neutral", "drive"}, fallback);
  return gear == "park"      ? shm::GearSelector::kPark
         : gear == "reverse" ? shm::GearSelector::kReverse
         : gear == "neutral" ? shm::GearSelector::kNeutral
                             : shm::GearSelector::kDrive;
}

// A speed given as `<stem>_mps` or `<stem>_kph`; false when neither is present.
bool read_speed(TableReader& t, const std::string& stem, double& v_mps) {
  const std::string mps = stem + "_mps", kph = stem + "_kph";
  const bool a = t.has(mps), b = t.has(kph);
  if (a && b) t.fail(kph, "give either '" + mps + "' or '" + kph + "', not both");
  if (a) {
    v_mps = t.number(mps, {0, 90}, "m/s");
    return true;
  }
  if (b) {
    v_mps = t.number(kph, {0, 324}, "km/h") * kKph;
    return true;
  }
  t.number(mps, {0, 90}, "m/s", 0.0);  // mark both as known keys
  t.number(kph, {0, 324}, "km/h", 0.0);
  return false;
}

// An offset given as offset_m or lane (1 = the rightmost); false when neither is present.
bool read_offset(TableReader& t, const road::Road& road, double s_m, double& offset_m) {
  const bool a = t.has("offset_m"), b = t.has("lane");
  if (a && b) t.fail("lane", "give either 'offset_m' or 'lane', not both");
  if (a) {
    offset_m = t.number("offset_m", {-1000, 1000}, "m");
    return true;
  }
  if (b) {
    if (road.flat_plane()) t.fail("lane", "lanes need a [road]");
    road::RoadHint h;
    const int n = road.lanes_at(s_m, h);
    const auto lane = t.integer("lane", 1, 16, "lane");
    if (lane > n) {
      t.fail("lane", "the road has " + std::to_string(n) + " lane(s) at s = " +
                         std::to_string(s_m) + " m (lane 1 is the rightmost)");
    }
    offset_m = road.lane_centre_offset(s_m, static_cast<int>(lane), h);
    return true;
  }
  t.number("offset_m", {-1000, 1000}, "m", 0.0);
  t.integer("lane", 1, 16, "lane", 1);
  return false;
}

void read_script(TableReader& drv, Scenario& s) {
  double last_t = -1;
  for (TableReader& p : drv.array_of_tables("point")) {
    DriverPoint pt;
    pt.t_s = p.number("t_s", {0, 86400}, "s");
    if (last_t < 0 && pt.t_s != 0) p.fail("t_s", "the first point must be at t_s = 0");
    if (pt.t_s <= last_t) {
      p.fail("t_s", "points must be in strictly increasing time (previous t_s = " +
                        std::to_string(last_t) + " s)");
    }
    last_t = pt.t_s;
    pt.steering_wheel_angle_rad =
        p.number("steering_wheel_deg", {-1080, 1080}, "deg", 0.0) * M_PI / 180.0;
    pt.throttle = p.number("throttle", {0, 1}, "pedal fraction", 0.0);
    pt.brake = p.number("brake", {0, 1}, "pedal fraction", 0.0);
    pt.gear = read_gear(p, "drive");
    pt.estop = p.boolean("estop", false);
    p.finish();
    s.points.push_back(pt);
  }
  for (TableReader& g : drv.array_of_tables("signal")) {
    DriverSignal sg;
    const std::string ch = g.choice("channel", {"steering_wheel_deg", "throttle", "brake"});
    const std::string kind = g.choice("kind", {"step", "ramp", "sine"});
    sg.channel = ch == "throttle" ? SignalChannel::kThrottle
                 : ch == "brake"  ? SignalChannel::kBrake
                                  : SignalChannel::kSteeringWheel;
    sg.kind = kind == "ramp" ? SignalKind::kRamp : kind == "sine" ? SignalKind::kSine : SignalKind::kStep;
    sg.start_s = g.number("start_s", {0, 86400}, "s", 0.0);
    if (sg.channel == SignalChannel::kSteeringWheel) {
      sg.amplitude = g.number("amplitude", {-1080, 1080}, "deg") * kDeg;
    } else {
      sg.amplitude = g.number("amplitude", {-1, 1}, "pedal fraction");
    }
    if (sg.kind == SignalKind::kStep) {
      sg.rise_s = g.number("rise_s", {0, 600}, "s", 0.0);
    } else if (sg.kind == SignalKind::kRamp) {
      sg.end_s = g.number("end_s", {0, 86400}, "s");
      if (sg.end_s <= sg.start_s) g.fail("end_s", "a ramp must end after it starts (start_s)");
    } else {
      sg.frequency_hz = g.number("frequency_hz", {0.001, 100}, "Hz");
      sg.cycles = g.number("cycles", {0, 1e6}, "periods", 0.0);
    }
    g.finish();
    s.signals.push_back(sg);
  }
  if (s.points.empty() && s.signals.empty()) {
    drv.fail("", "a script needs [[driver.point]] tables, [[driver.signal]] tables or both");
  }
}

void read_virtual(TableReader& drv, Scenario& s) {
  VirtualDriverParams& p = s.virtual_driver;
  p.steering_ratio = drv.number("steering_ratio", {1, 50}, "-", 14.8);
  p.wheelbase_m = drv.number("wheelbase_m", {0.5, 10}, "m", 2.67);
  p.cg_to_rear_axle_m = drv.number("cg_to_rear_axle_m", {0, 10}, "m", 1.629);
  if (p.cg_to_rear_axle_m >= p.wheelbase_m) {
    drv.fail("cg_to_rear_axle_m", "must be less than wheelbase_m");
  }
  p.understeer_gradient_radpmps2 =
      drv.number("understeer_gradient_deg_per_g", {-10, 20}, "deg/g", 0.0) * kDeg / kG;
  p.max_steering_wheel_rad = drv.number("max_steering_wheel_deg", {10, 1080}, "deg", 540) * kDeg;
  p.max_steering_rate_radps = drv.number("max_steering_rate_dps", {10, 5000}, "deg/s", 720) * kDeg;
  p.yaw_response_s = drv.number("yaw_response_s", {0, 1}, "s", p.yaw_response_s);
  p.neuromuscular_lag_s = drv.number("neuromuscular_lag_s", {0, 1}, "s", 0.1);
  p.max_lateral_accel_mps2 =
      drv.number("max_lateral_accel_mps2", {0.5, 30}, "m/s²", p.max_lateral_accel_mps2);
  p.gear = read_gear(drv, "drive");

  // Lateral: the target path.
  p.start_s_m = s.start.s_m;
  p.offset_m = s.start.offset_m;
  if (auto path = drv.optional_table("path")) {
    p.preview_time_s = path->number("preview_time_s", {0.05, 5}, "s", p.preview_time_s);
    p.preview_min_m = path->number("preview_min_m", {0.5, 200}, "m", p.preview_min_m);
    p.preview_max_m = path->number("preview_max_m", {1, 500}, "m", p.preview_max_m);
    if (p.preview_max_m < p.preview_min_m) path->fail("preview_max_m", "must be ≥ preview_min_m");
    p.lateral_ki_radpms = path->number("lateral_ki_rad_per_m_s", {0, 1}, "rad/(m·s)",
                                       p.lateral_ki_radpms);
    const bool iso = path->has("follow");
    const bool pts = path->has("point");
    const bool fixed = path->has("offset_m") || path->has("lane");
    if (int(iso) + int(pts) + int(fixed) > 1) {
      path->fail(iso ? "follow" : "point",
                 "give one of 'follow', [[driver.path.point]], 'offset_m'/'lane'");
    }
    if (iso) {
      path->choice("follow", {"iso3888"});
      if (s.road.gates().empty()) path->fail("follow", "needs a road with iso3888 gates");
      for (const road::Gate& g : s.road.gates()) {
        p.offset_profile.push_back({g.s_start_m, g.centre_m()});
        p.offset_profile.push_back({g.s_end_m, g.centre_m()});
      }
    }
    double last = -std::numeric_limits<double>::infinity();
    for (TableReader& k : path->array_of_tables("point")) {
      OffsetKnot kn{};
      kn.s_m = k.number("s_m", {-1e6, 1e6}, "m");
      if (kn.s_m <= last) k.fail("s_m", "path points must be in strictly increasing station");
      last = kn.s_m;
      if (!read_offset(k, s.road, kn.s_m, kn.offset_m)) {
        k.fail("", "a path point needs 'offset_m' or 'lane'");
      }
      k.finish();
      p.offset_profile.push_back(kn);
    }
    read_offset(*path, s.road, s.start.s_m, p.offset_m);
    path->finish();
  }

  // Longitudinal: the target speed.
  TableReader sp = drv.table("speed");
  const bool constant = read_speed(sp, "target", p.target_speed_mps);
  double last = -std::numeric_limits<double>::infinity();
  for (TableReader& k : sp.array_of_tables("point")) {
    SpeedKnot kn{};
    kn.s_m = k.number("s_m", {-1e6, 1e6}, "m");
    if (kn.s_m <= last) k.fail("s_m", "speed points must be in strictly increasing station");
    last = kn.s_m;
    if (!read_speed(k, "speed", kn.speed_mps)) k.fail("", "a speed point needs 'speed_mps' or 'speed_kph'");
    k.finish();
    p.speed_profile.push_back(kn);
  }
  if (constant && !p.speed_profile.empty()) {
    sp.fail("point", "give either a constant target speed or [[driver.speed.point]], not both");
  }
  if (!constant && p.speed_profile.empty()) {
    sp.fail("", "needs 'target_mps', 'target_kph' or [[driver.speed.point]] tables");
  }
  last = -std::numeric_limits<double>::infinity();
  for (TableReader& k : sp.array_of_tables("stop")) {
    StopPoint st{};
    st.s_m = k.number("s_m", {-1e6, 1e6}, "m");
    if (st.s_m <= last) k.fail("s_m", "stops must be in strictly increasing station");
    last = st.s_m;
    st.wait_s = k.number("wait_s", {0, 86400}, "s");
    k.finish();
    p.stops.push_back(st);
  }
  p.accel_mps2 = sp.number("accel_mps2", {0.05, 15}, "m/s²", p.accel_mps2);
  p.decel_mps2 = sp.number("decel_mps2", {0.05, 15}, "m/s²", p.decel_mps2);
  p.stop_decel_mps2 = sp.number("stop_decel_mps2", {0.1, 10}, "m/s²", p.stop_decel_mps2);
  p.speed_kp = sp.number("kp", {0, 10}, "1/(m/s)", p.speed_kp);
  p.speed_ki = sp.number("ki", {0, 10}, "1/m", p.speed_ki);
  p.speed_kff = sp.number("kff", {0, 2}, "1/(m/s²)", p.speed_kff);
  p.dead_band = sp.number("dead_band", {0, 0.5}, "-", p.dead_band);
  p.brake_gain = sp.number("brake_gain", {0.01, 5}, "-", p.brake_gain);
  p.hold_brake = sp.number("hold_brake", {0, 1}, "pedal fraction", p.hold_brake);
  sp.finish();
}

Scenario read(const config::Document& doc) {
  TableReader root(doc);
  Scenario s;
  s.file = doc.path();
  TableReader sc = root.table("scenario");
  s.name = sc.string("name");
  s.description = sc.string("description", "");
  s.duration_s = sc.number("duration_s", {0.01, 86400}, "s");
  sc.finish();

  if (auto rd = root.optional_table("road")) s.road = road::load_road(*rd);

  if (auto st = root.optional_table("start")) {
    s.start.s_m = st->number("s_m", {-1e6, 1e6}, "m", 0.0);
    read_offset(*st, s.road, s.start.s_m, s.start.offset_m);
    s.start.heading_rad = st->number("heading_deg", {-180, 180}, "deg", 0.0) * kDeg;
    read_speed(*st, "speed", s.start.speed_mps);
    s.start.gear = read_gear(*st, "drive");
    st->finish();
  }
  {
    road::RoadHint h;
    const road::RoadPose p = s.road.pose_at(s.start.s_m, s.start.offset_m, h);
    s.start.x_m = p.x_m;
    s.start.y_m = p.y_m;
    s.start.z_m = p.z_m;
    s.start.yaw_rad = std::remainder(p.heading_rad + s.start.heading_rad, 2 * M_PI);
  }

  if (auto env = root.optional_table("environment")) {
    if (env->has("fog_visibility_m")) {
      s.environment.fog_visibility_m = env->number("fog_visibility_m", {1, 100000}, "m");
    } else {
      env->number("fog_visibility_m", {1, 100000}, "m", 0.0);
    }
    s.environment.time_of_day =
        env->choice("time_of_day", {"day", "night"}, std::string("day")) == "night"
            ? Environment::TimeOfDay::kNight
            : Environment::TimeOfDay::kDay;
    if (env->has("ambience_level")) {
      s.environment.ambience_level = env->number("ambience_level", {0, 1}, "level");
    }
    env->finish();
  }

  TableReader drv = root.table("driver");
  const std::string kind = drv.choice("kind", {"script", "virtual"}, std::string("script"));
  s.driver_rate_hz = drv.number("rate_hz", {1, 10000}, "Hz", 500);
  if (kind == "script") {
    s.driver_kind = DriverKind::kScript;
    read_script(drv, s);
  } else {
    s.driver_kind = DriverKind::kVirtual;
    read_virtual(drv, s);
  }
  drv.finish();
  root.finish();
  return s;
}

}  // namespace

Scenario load_scenario(const std::filesystem::path& file) {
  const config::Document doc = config::Document::load(file);
  Scenario s = read(doc);
  s.file = file;
  return s;
}

Scenario parse_scenario(std::string_view text, const std::string& name) {
  const config::Document doc = config::Document::parse(text, name);
  return read(doc);
}

double signal_value(const DriverSignal& s, double t) noexcept {
  if (t < s.start_s) return 0.0;
  const double u = t - s.start_s;
  switch (s.kind) {
    case SignalKind::kStep:
      return s.rise_s > 0 ? s.amplitude * std::min(u / s.rise_s, 1.0) : s.amplitude;
    case SignalKind::kRamp:
      return s.amplitude * std::min(u / (s.end_s - s.start_s), 1.0);
    case SignalKind::kSine:
      if (s.cycles > 0 && u * s.frequency_hz >= s.cycles) return 0.0;
      return s.amplitude * std::sin(2.0 * M_PI * s.frequency_hz * u);
  }
  return 0.0;
}

shm::DriverInput ScriptedDriver::sample(double t_s) const noexcept {
  shm::DriverInput in{};
  if (points_.empty() && signals_.empty()) return in;
  if (!points_.empty()) {
    // First point strictly after t.
    auto it = std::upper_bound(points_.begin(), points_.end(), t_s,
                               [](double t, const DriverPoint& p) { return t < p.t_s; });
    const DriverPoint& a = it == points_.begin() ? *it : *(it - 1);
    const DriverPoint& b = it == points_.end() ? a : *it;
    double w = 0;
    if (&a != &b && b.t_s > a.t_s) w = std::clamp((t_s - a.t_s) / (b.t_s - a.t_s), 0.0, 1.0);
    in.steering_wheel_angle_rad =
        a.steering_wheel_angle_rad + w * (b.steering_wheel_angle_rad - a.steering_wheel_angle_rad);
    in.throttle = a.throttle + w * (b.throttle - a.throttle);
    in.brake = a.brake + w * (b.brake - a.brake);
    in.gear = a.gear;
    in.flags = a.estop ? shm::kInputEstop : 0u;
  } else {
    in.gear = gear_;
  }
  in.clutch = 0;
  if (!signals_.empty()) {
    for (const DriverSignal& s : signals_) {
      const double v = signal_value(s, t_s);
      switch (s.channel) {
        case SignalChannel::kSteeringWheel: in.steering_wheel_angle_rad += v; break;
        case SignalChannel::kThrottle: in.throttle += v; break;
        case SignalChannel::kBrake: in.brake += v; break;
      }
    }
    in.steering_wheel_angle_rad =
        std::clamp(in.steering_wheel_angle_rad, -kMaxSteeringWheelRad, kMaxSteeringWheelRad);
    in.throttle = std::clamp(in.throttle, 0.0, 1.0);
    in.brake = std::clamp(in.brake, 0.0, 1.0);
  }
  return in;
}

ScenarioDriver::ScenarioDriver(const Scenario& s) : script_(s) {
  if (s.closed_loop()) virtual_.emplace(s);
}

shm::DriverInput ScenarioDriver::sample(double t_s, const VehicleObservation& obs) noexcept {
  if (!virtual_) return script_.sample(t_s);
  const double dt = started_ ? std::max(t_s - last_t_s_, 0.0) : 0.0;
  started_ = true;
  last_t_s_ = t_s;
  return virtual_->step(obs, dt);
}

}  // namespace drivesim::driver
