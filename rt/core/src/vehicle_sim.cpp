#include "drivesim/core/vehicle_sim.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "drivesim/config/reader.hpp"
#include "drivesim/config/rig.hpp"
#include "drivesim/motion/washout.hpp"

namespace drivesim::core {

namespace {

vehicle::Selector selector_of(shm::GearSelector g) noexcept {
  switch (g) {
    case shm::GearSelector::kPark: return vehicle::Selector::P;
    case shm::GearSelector::kReverse: return vehicle::Selector::R;
    case shm::GearSelector::kNeutral: return vehicle::Selector::N;
    case shm::GearSelector::kDrive: break;
  }
  return vehicle::Selector::D;
}

const road::Road& road_of(const VehicleSimModel& m) noexcept { return *m.road; }

// The full models share their API shape (state vector indices 0–11, tyre outputs, driveline).
template <class Model, class State>
vehicle::StepStatus step_full(const Model& fm, State& l, const VehicleSimModel& m,
                              VehicleSimState& s, const VehicleSimInput& in, double dt_s) noexcept {
  vehicle::Lumped16Inputs u;
  u.steering_wheel_angle_rad = in.steering_wheel_angle_rad;
  u.throttle = in.throttle;
  u.brake = in.brake;
  u.selector = selector_of(in.gear);
  const vehicle::StepStatus st = vehicle::step(fm, l, u, road_of(m), dt_s);
  if (st != vehicle::StepStatus::kOk) return st;
  const double speed = std::hypot(l.x[vehicle::kLVx], l.x[vehicle::kLVy]);
  s.distance_m += speed * dt_s;
  s.road_wheel_angle_rad =
      0.5 * (l.road_wheel_angle_rad[vehicle::kFl] + l.road_wheel_angle_rad[vehicle::kFr]);
  // The tyres' torque on the steering wheel through the rack and the assist, as the cab renders
  // it (+ left). At zero steering rate: friction and damping are the control loading's feel
  // tables, not the vehicle file's column parameters (so they are not counted twice).
  vehicle::SteeringInputs si;
  si.steering_wheel_angle_rad = in.steering_wheel_angle_rad;
  si.steering_wheel_rate_radps = 0.0;
  const auto& fl = l.tyre[vehicle::kFl];
  const auto& fr = l.tyre[vehicle::kFr];
  si.left = {fl.mz_nm, fl.fy_n, fl.fx_n};
  si.right = {fr.mz_nm, fr.fy_n, fr.fx_n};
  s.rack_torque_nm =
      -vehicle::steering_wheel_torque(fm.powertrain.steering, si).torsion_bar_torque_nm;
  s.speed_mps = speed;
  return st;
}

template <class State>
void fill_full(const VehicleSimModel& m, const State& l, shm::VehicleState& out) noexcept {
  out.x_m = l.x[vehicle::kLX];
  out.y_m = l.x[vehicle::kLY];
  out.z_m = l.x[vehicle::kLZ];
  out.roll_rad = l.x[vehicle::kLRoll];
  out.pitch_rad = l.x[vehicle::kLPitch];
  out.yaw_rad = l.x[vehicle::kLYaw];
  out.vx_mps = l.x[vehicle::kLVx];
  out.vy_mps = l.x[vehicle::kLVy];
  out.vz_mps = l.x[vehicle::kLVz];
  out.roll_rate_radps = l.x[vehicle::kLP];
  out.pitch_rate_radps = l.x[vehicle::kLQ];
  out.yaw_rate_radps = l.x[vehicle::kLR];
  out.ax_mps2 = l.accel_body_mps2.x();
  out.ay_mps2 = l.accel_body_mps2.y();
  out.az_mps2 = l.accel_body_mps2.z();
  const Eigen::Vector3d f = vehicle::specific_force_at(l, m.head_from_cg_m);
  out.head_fx_mps2 = f.x();
  out.head_fy_mps2 = f.y();
  out.head_fz_mps2 = f.z();
  out.engine_speed_radps = l.engine_speed_radps;
  out.gear = l.gear;
  double kappa = 0, alpha = 0;
  for (const auto& t : l.tyre) {
    kappa = std::max(kappa, std::abs(t.kappa));
    alpha = std::max(alpha, std::abs(t.alpha_rad));
  }
  out.slip_ratio_max = kappa;
  out.slip_angle_max_rad = alpha;
}

}  // namespace

const char* to_string(ChassisModel m) noexcept {
  switch (m) {
    case ChassisModel::kSingleTrack: return "single_track";
    case ChassisModel::kLumped16: return "lumped16";
    case ChassisModel::kMultibody14: return "multibody14";
  }
  return "?";
}

VehicleSimModel load_vehicle_sim(const std::filesystem::path& vehicle_file,
                                 std::shared_ptr<const road::Road> road) {
  VehicleSimModel m;
  m.road = road ? std::move(road) : std::make_shared<const road::Road>();  // flat: Road()
  const std::string kind = config::vehicle_model_of(vehicle_file, &m.name);
  if (kind == "lumped16") {
    m.kind = ChassisModel::kLumped16;
    auto l = std::make_shared<vehicle::Lumped16Model>(vehicle::load_lumped16(vehicle_file));
    m.single_track = vehicle::equivalent_single_track(*l);
    m.lumped16 = std::move(l);
  } else if (kind == "multibody14") {
    m.kind = ChassisModel::kMultibody14;
    auto mb = std::make_shared<vehicle::Multibody14Model>(vehicle::load_multibody14(vehicle_file));
    m.single_track = vehicle::equivalent_single_track(*mb);
    m.multibody14 = std::move(mb);
  } else if (kind == "single_track") {
    m.kind = ChassisModel::kSingleTrack;
    m.single_track = config::load_vehicle(vehicle_file, &m.name);
  } else {
    throw config::ConfigError(vehicle_file.string() + ": key 'vehicle.model': '" + kind +
                              "' is not a chassis model the core runs (single_track, lumped16, "
                              "multibody14)");
  }
  return m;
}

void init(const VehicleSimModel& m, VehicleSimState& s, double x_m, double y_m, double yaw_rad,
          double speed_mps, shm::GearSelector gear) {
  s = VehicleSimState{};
  s.speed_mps = speed_mps;
  s.single_track.x_m = x_m;
  s.single_track.y_m = y_m;
  s.single_track.yaw_rad = yaw_rad;
  s.single_track.vx_mps = gear == shm::GearSelector::kReverse ? -speed_mps : speed_mps;
  if (m.kind == ChassisModel::kLumped16) {
    s.lumped16 = vehicle::initial_lumped16_state(*m.lumped16, road_of(m), x_m, y_m, yaw_rad,
                                                 speed_mps, selector_of(gear));
  } else if (m.kind == ChassisModel::kMultibody14) {
    s.multibody14 = vehicle::initial_multibody14_state(*m.multibody14, road_of(m), x_m, y_m,
                                                       yaw_rad, speed_mps, selector_of(gear));
  }
}

namespace {

vehicle::StepStatus step_chassis(const VehicleSimModel& m, VehicleSimState& s,
                                 const VehicleSimInput& in, double dt_s) noexcept {
  if (m.kind == ChassisModel::kSingleTrack) {
    vehicle::SingleTrackControls u;
    u.road_wheel_angle_rad = vehicle::road_wheel_angle(m.single_track, in.steering_wheel_angle_rad);
    u.throttle = in.throttle;
    u.brake = in.brake;
    switch (in.gear) {
      case shm::GearSelector::kPark: u.throttle = 0.0; u.brake = 1.0; break;
      case shm::GearSelector::kNeutral: u.throttle = 0.0; break;
      case shm::GearSelector::kReverse: u.reverse = true; break;
      case shm::GearSelector::kDrive: break;
    }
    const vehicle::StepStatus st = vehicle::step(m.single_track, s.single_track, u, dt_s);
    if (st == vehicle::StepStatus::kOk) {
      s.distance_m = s.single_track.distance_m;
      s.road_wheel_angle_rad = u.road_wheel_angle_rad;
      // The linear model has no tyre moments: its feel is the control loading's tables alone.
      s.rack_torque_nm = 0.0;
      s.speed_mps = std::hypot(s.single_track.vx_mps, s.single_track.vy_mps);
    }
    return st;
  }
  return m.kind == ChassisModel::kLumped16
             ? step_full(*m.lumped16, s.lumped16, m, s, in, dt_s)
             : step_full(*m.multibody14, s.multibody14, m, s, in, dt_s);
}

}  // namespace

vehicle::StepStatus step(const VehicleSimModel& m, VehicleSimState& s, const VehicleSimInput& in,
                         double dt_s) noexcept {
  // The steering-wheel rate drives the feel's friction and damping. A raw per-tick difference of
  // encoder-quantised angles would flip that friction at 1 kHz, so it is low-passed (20 ms: well
  // above the cab's encoder step, well below a driver's input).
  const double raw_rate = (in.steering_wheel_angle_rad - s.steering_wheel_angle_rad) / dt_s;
  if (std::isfinite(raw_rate)) {
    const double alpha = dt_s / (0.02 + dt_s);
    s.steering_rate_radps += alpha * (raw_rate - s.steering_rate_radps);
  }
  s.steering_wheel_angle_rad = in.steering_wheel_angle_rad;
  const vehicle::StepStatus st = step_chassis(m, s, in, dt_s);
  ControlLoadingInput cl;
  // A refused step leaves no valid tyre torque: the control loading ramps to zero (counted).
  cl.rack_torque_nm =
      st == vehicle::StepStatus::kOk ? s.rack_torque_nm : std::numeric_limits<double>::quiet_NaN();
  cl.steering_wheel_angle_rad = in.steering_wheel_angle_rad;
  cl.steering_wheel_rate_radps = s.steering_rate_radps;
  cl.speed_mps = s.speed_mps;
  s.steering_torque_nm = step(m.control_loading, s.control_loading, cl, dt_s);
  return st;
}

void fill_state(const VehicleSimModel& m, const VehicleSimState& s,
                shm::VehicleState& out) noexcept {
  out.distance_m = s.distance_m;
  out.road_wheel_angle_rad = s.road_wheel_angle_rad;
  out.steering_torque_nm = s.steering_torque_nm;
  if (m.kind == ChassisModel::kSingleTrack) {
    const vehicle::SingleTrackState& v = s.single_track;
    out.x_m = v.x_m;
    out.y_m = v.y_m;
    out.z_m = m.single_track.cg_height_m;
    out.roll_rad = out.pitch_rad = 0.0;
    out.yaw_rad = v.yaw_rad;
    out.vx_mps = v.vx_mps;
    out.vy_mps = v.vy_mps;
    out.vz_mps = 0.0;
    out.roll_rate_radps = out.pitch_rate_radps = 0.0;
    out.yaw_rate_radps = v.yaw_rate_radps;
    out.ax_mps2 = v.ax_mps2;
    out.ay_mps2 = v.ay_mps2;
    out.az_mps2 = 0.0;
    motion::VehicleMotion vm;
    vm.accel_cg_mps2 = Eigen::Vector3d(v.ax_mps2, v.ay_mps2, 0.0);
    vm.angular_rate_radps = Eigen::Vector3d(0.0, 0.0, v.yaw_rate_radps);
    const Eigen::Vector3d f = motion::specific_force_at_point(vm, m.head_from_cg_m);
    out.head_fx_mps2 = f.x();
    out.head_fy_mps2 = f.y();
    out.head_fz_mps2 = f.z();
    out.engine_speed_radps = 0.0;
    out.slip_ratio_max = 0.0;
    out.slip_angle_max_rad = 0.0;
    out.gear = v.vx_mps < 0 ? -1 : 1;
    return;
  }
  if (m.kind == ChassisModel::kLumped16) {
    fill_full(m, s.lumped16, out);
  } else {
    fill_full(m, s.multibody14, out);
  }
}

void make_safe(const VehicleSimModel& m, VehicleSimState& s) noexcept {
  if (m.kind == ChassisModel::kSingleTrack) {
    auto& v = s.single_track;
    v.vx_mps = v.vy_mps = v.yaw_rate_radps = 0.0;
    v.ax_mps2 = v.ay_mps2 = 0.0;
    vehicle::reset_integrator(v);  // multistep history is stale after the reset
    return;
  }
  // The full models refuse the step and keep their last valid state; the caller's safe inputs
  // (brake applied, no throttle) bring it to rest from there.
}

}  // namespace drivesim::core
