#include "drivesim/cab/host.hpp"

#include <algorithm>
#include <cmath>

namespace drivesim::cab {

shm::DriverInput to_driver_input(const protocol::CabInputs& in, const protocol::CabCalibration& cal,
                                 std::uint64_t seq, std::int64_t source_time_ns,
                                 std::uint8_t* clamped) noexcept {
  const protocol::CalibratedInputs si = protocol::calibrate(in, cal);
  if (clamped) *clamped = si.clamped;
  shm::DriverInput d{};
  d.seq = seq;
  d.source_time_ns = source_time_ns;  // the cab frame's arrival (DriverInput's definition)
  d.steering_wheel_angle_rad = si.steering_wheel_angle_rad;
  d.throttle = std::clamp(si.accelerator, 0.0, 1.0);
  d.brake = std::clamp(si.brake, 0.0, 1.0);
  d.clutch = std::clamp(si.clutch, 0.0, 1.0);
  // The decoder refuses gear > kCabGearMax; held at neutral should one get through anyway.
  d.gear = in.gear <= protocol::kCabGearMax ? static_cast<shm::GearSelector>(in.gear)
                                            : shm::GearSelector::kNeutral;
  d.flags = in.estop != 0 ? shm::kInputEstop : 0u;
  return d;
}

double TorqueLimiter::step(double core_torque_nm, bool core_live, double dt_s) noexcept {
  if (!(dt_s > 0)) dt_s = 0;  // also NaN
  dt_s = std::min(dt_s, 0.1);
  const bool live = core_live && std::isfinite(core_torque_nm);
  double goal = 0, rate = limits_.ramp_down_nm_per_s;
  limited_ = false;
  if (live) {
    goal = limits_.gain * core_torque_nm;
    if (std::abs(goal) > limits_.max_nm) {
      goal = std::copysign(limits_.max_nm, goal);
      limited_ = true;
    }
    rate = limits_.slew_nm_per_s;
    enabled_ = true;
  }
  const double max_step = rate * dt_s;
  const double delta = goal - out_;
  if (std::abs(delta) > max_step) {
    out_ += std::copysign(max_step, delta);
    if (live) limited_ = true;
  } else {
    out_ = goal;
  }
  ramping_ = !live && out_ != 0.0;
  if (!live && out_ == 0.0) enabled_ = false;
  return out_;
}

protocol::TorqueCommand torque_command(const TorqueLimiter& l, std::uint16_t echo_seq) noexcept {
  protocol::TorqueCommand c{};
  std::int16_t raw = 0;
  if (!protocol::torque_to_wire(l.command_nm(), raw)) raw = 0;  // cannot happen within the limits
  c.torque_nm_x1000 = l.enabled() ? raw : std::int16_t{0};
  c.enable = l.enabled() ? 1 : 0;
  c.echo_seq = echo_seq;
  return c;
}

bool StateWatch::update(bool ok, std::uint64_t tick, std::int64_t now_ns) noexcept {
  if (ok && (!seen_ || tick != tick_)) {
    seen_ = true;
    tick_ = tick;
    changed_ns_ = now_ns;
  }
  fresh_ = seen_ && now_ns - changed_ns_ <= stale_ns_;
  return fresh_;
}

bool instruments_from_state(const shm::VehicleState& vs, bool core_live, std::uint8_t selector,
                            std::uint16_t buttons, protocol::Instruments& out) noexcept {
  std::uint16_t lamps = 0;
  const bool hazard = (buttons & protocol::kCabButtonHazard) != 0;
  if (hazard || (buttons & protocol::kCabButtonIndicatorLeft))
    lamps |= protocol::kLampIndicatorLeft;
  if (hazard || (buttons & protocol::kCabButtonIndicatorRight))
    lamps |= protocol::kLampIndicatorRight;
  if (buttons & protocol::kCabButtonHighBeam) lamps |= protocol::kLampHighBeam;
  if (buttons & protocol::kCabButtonParkingBrake) lamps |= protocol::kLampParkingBrake;
  if (vs.status & shm::kStateInputTimeout) lamps |= protocol::kLampParkingBrake;
  if (vs.status & shm::kStateEstop) lamps |= protocol::kLampEstop;
  if ((vs.status & shm::kStateModelFault) || !core_live) lamps |= protocol::kLampCheckEngine;
  // Held at the panel's full scale rather than refused: the gauge pins, the panel stays on.
  const double speed = core_live ? std::min(std::hypot(vs.vx_mps, vs.vy_mps), 655.35) : 0.0;
  const double engine = core_live ? std::clamp(vs.engine_speed_radps, 0.0, 6553.5) : 0.0;
  const auto gear = static_cast<std::int8_t>(std::clamp<std::int32_t>(vs.gear, -1, 9));
  if (selector > protocol::kCabGearMax) selector = protocol::kCabGearNeutral;
  return protocol::instruments_from_si(speed, engine, selector, gear, lamps, out);
}

}  // namespace drivesim::cab
