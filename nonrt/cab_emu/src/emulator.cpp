#include "drivesim/cab_emu/emulator.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "drivesim/config/reader.hpp"

namespace drivesim::cab_emu {

EmulatorSettings read_emulator_settings(const config::Document& doc) {
  EmulatorSettings s;
  config::TableReader root(doc);
  auto emu = root.optional_table("emulator");
  if (!emu) return s;
  s.cycle_hz = emu->number("cycle_hz", {10.0, 10000.0}, "Hz", 1000.0);
  s.status_hz = emu->number("status_hz", {0.1, 1000.0}, "Hz", 10.0);
  s.host_timeout_ms = emu->number("host_timeout_ms", {1.0, 10000.0}, "ms", 50.0);
  s.timeout_ramp_nm_per_s = emu->number("timeout_ramp_nm_per_s", {0.1, 10000.0}, "N·m/s", 100.0);
  s.firmware_version =
      static_cast<std::uint16_t>(emu->integer("firmware_version", 0, 65535, "-", 1));
  if (auto w = emu->optional_table("wheel")) {
    WheelParams& p = s.model.wheel;
    p.inertia_kgm2 = w->number("inertia_kgm2", {1e-4, 10.0}, "kg·m²", p.inertia_kgm2);
    p.viscous_nms_per_rad =
        w->number("viscous_nms_per_rad", {0.0, 100.0}, "N·m·s/rad", p.viscous_nms_per_rad);
    p.coulomb_nm = w->number("coulomb_nm", {0.0, 50.0}, "N·m", p.coulomb_nm);
    p.breakaway_nm = w->number("breakaway_nm", {0.0, 50.0}, "N·m", p.breakaway_nm);
    if (p.breakaway_nm < p.coulomb_nm) w->fail("breakaway_nm", "must be at least coulomb_nm");
    p.lock_rad = w->number("lock_rad", {0.1, 50.0}, "rad", p.lock_rad);
    p.end_stop_nm_per_rad =
        w->number("end_stop_nm_per_rad", {1.0, 1e6}, "N·m/rad", p.end_stop_nm_per_rad);
    p.end_stop_damping_nms_per_rad = w->number("end_stop_damping_nms_per_rad", {0.0, 1e4},
                                               "N·m·s/rad", p.end_stop_damping_nms_per_rad);
    p.motor_max_nm = w->number("motor_max_nm", {0.0, 32.0}, "N·m", p.motor_max_nm);
    p.motor_time_constant_s =
        w->number("motor_time_constant_s", {0.0, 1.0}, "s", p.motor_time_constant_s);
    p.motor_nm_per_a = w->number("motor_nm_per_a", {1e-3, 10.0}, "N·m/A", p.motor_nm_per_a);
    w->finish();
  }
  if (auto h = emu->optional_table("hands")) {
    HandParams& p = s.model.hands;
    p.stiffness_nm_per_rad =
        h->number("stiffness_nm_per_rad", {0.0, 1e5}, "N·m/rad", p.stiffness_nm_per_rad);
    p.damping_nms_per_rad =
        h->number("damping_nms_per_rad", {0.0, 1e3}, "N·m·s/rad", p.damping_nms_per_rad);
    h->finish();
  }
  if (auto e = emu->optional_table("encoders")) {
    s.noise.steering_counts = e->number("steering_noise_counts", {0.0, 1000.0}, "counts", 0.0);
    s.noise.pedal_counts = e->number("pedal_noise_counts", {0.0, 1000.0}, "counts", 0.0);
    s.noise.seed = static_cast<std::uint64_t>(
        e->integer("seed", 0, std::numeric_limits<std::int64_t>::max(), "-", 1));
    e->finish();
  }
  emu->finish();
  return s;
}

EmulatorSettings load_emulator_settings(const std::filesystem::path& cab_file) {
  return read_emulator_settings(config::Document::load(cab_file));
}

Encoders::Encoders(const protocol::CabCalibration& cal, const EncoderNoise& noise) noexcept
    : cal_(cal), noise_(noise), rng_(noise.seed) {}

std::int64_t Encoders::noisy(std::int64_t raw, double sigma) noexcept {
  if (!(sigma > 0)) return raw;
  return raw + static_cast<std::int64_t>(std::llround(sigma * normal_(rng_)));
}

protocol::CabInputs Encoders::sample(double steering_rad, double accelerator, double brake,
                                     double clutch) noexcept {
  const auto pedal = [&](const protocol::CalibrationTable& t, double v) {
    return static_cast<std::uint16_t>(
        std::clamp<std::int64_t>(noisy(t.raw_for(v), noise_.pedal_counts), 0, 65535));
  };
  protocol::CabInputs in{};
  in.steering_counts = static_cast<std::int32_t>(std::clamp<std::int64_t>(
      noisy(cal_.steering.raw_for(steering_rad), noise_.steering_counts),
      std::numeric_limits<std::int32_t>::min(), std::numeric_limits<std::int32_t>::max()));
  in.accelerator_counts = pedal(cal_.accelerator, accelerator);
  in.brake_counts = pedal(cal_.brake, brake);
  in.clutch_counts = pedal(cal_.clutch, clutch);
  return in;
}

CabFirmware::CabFirmware(const EmulatorSettings& s, const protocol::CabCalibration& cal) noexcept
    : s_(s), enc_(cal, s.noise) {}

void CabFirmware::on_frame(const protocol::CabFrame& f, std::int64_t now_ns) noexcept {
  if (const auto* t = std::get_if<protocol::TorqueCommand>(&f.message)) {
    host_.last_torque_ns = now_ns;
    host_.have_torque = true;
    host_.enable = t->enable != 0;
    host_.torque_nm = host_.enable ? protocol::torque_from_wire(t->torque_nm_x1000) : 0.0;
    host_.echo_seq = t->echo_seq;
    host_.max_abs_torque_nm = std::max(host_.max_abs_torque_nm, std::abs(host_.torque_nm));
    ++host_.torque_frames;
  } else if (const auto* i = std::get_if<protocol::Instruments>(&f.message)) {
    host_.instruments = *i;
    host_.have_instruments = true;
    ++host_.instrument_frames;
  } else if (const auto* p = std::get_if<protocol::PedalFeel>(&f.message)) {
    host_.pedal_feel = *p;
    host_.have_pedal_feel = true;
  } else if (const auto* c = std::get_if<protocol::HostControl>(&f.message)) {
    ++host_.control_frames;
    if (c->command == protocol::kCabCommandClearFaults) faults_ = 0;
  }
}

protocol::CabInputs CabFirmware::cycle(const shm::DriverInput& driver, bool hands_on,
                                       std::int64_t now_ns, double dt_s) noexcept {
  if (!booted_) {
    booted_ = true;
    boot_ns_ = now_ns;
  }
  if (!(dt_s > 0)) dt_s = 0;
  // The host watchdog: without a torque command for host_timeout_ms the motor ramps to zero.
  host_timeout_ = !host_.have_torque || now_ns - host_.last_torque_ns >
                                            static_cast<std::int64_t>(s_.host_timeout_ms * 1e6);
  const double want = host_timeout_ ? 0.0 : host_.torque_nm;
  const double step = host_timeout_ ? s_.timeout_ramp_nm_per_s * dt_s : std::abs(want - motor_cmd_);
  motor_cmd_ += std::clamp(want - motor_cmd_, -step, step);

  WheelInput in;
  in.motor_command_nm = motor_cmd_;
  in.hands_on = hands_on;
  in.hand_target_rad =
      std::isfinite(driver.steering_wheel_angle_rad) ? driver.steering_wheel_angle_rad : 0.0;
  wheel_ = step_wheel(s_.model, wheel_, in, dt_s);

  protocol::CabInputs out =
      enc_.sample(wheel_.angle_rad, driver.throttle, driver.brake, driver.clutch);
  const auto us = static_cast<std::uint64_t>((now_ns - boot_ns_) / 1000);
  out.cab_time_us = static_cast<std::uint32_t>(us & 0xFFFFFFFFu);
  const auto g = static_cast<std::int32_t>(driver.gear);
  out.gear = static_cast<std::uint8_t>(std::clamp<std::int32_t>(g, 0, protocol::kCabGearMax));
  out.estop = (driver.flags & shm::kInputEstop) ? 1 : 0;
  out.buttons = 0;
  out.reserved = 0;
  return out;
}

protocol::CabStatus CabFirmware::status(std::int64_t now_ns,
                                        std::uint16_t rx_errors) const noexcept {
  protocol::CabStatus st{};
  st.uptime_ms = static_cast<std::uint32_t>(
      (static_cast<std::uint64_t>(std::max<std::int64_t>(now_ns - boot_ns_, 0)) / 1'000'000) &
      0xFFFFFFFFu);
  st.status = protocol::kCabStatusIndexFound;
  if (motor_cmd_ != 0.0 || (host_.enable && !host_timeout_))
    st.status |= protocol::kCabStatusMotorEnabled;
  if (host_timeout_) st.status |= protocol::kCabStatusHostTimeout;
  if (wheel_.motor_clipped) st.status |= protocol::kCabStatusTorqueLimited;
  st.faults = faults_;
  const double ma = wheel_.motor_nm / s_.model.wheel.motor_nm_per_a * 1000.0;
  st.motor_current_ma = static_cast<std::int16_t>(std::clamp(std::lround(ma), -32767L, 32767L));
  st.board_temp_c_x100 = 3500;
  st.supply_mv = 24000;
  st.rx_errors = rx_errors;
  st.firmware_version = s_.firmware_version;
  return st;
}

}  // namespace drivesim::cab_emu
