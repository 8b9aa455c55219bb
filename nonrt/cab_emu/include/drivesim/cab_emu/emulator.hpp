#pragma once
// The cab's microcontroller in software (drivesim-cab-emu, docs/cab.md): its settings (the cab
// file's [emulator] table), the encoders (the calibration inverted: resolution one count, seeded
// Gaussian noise), and the firmware's cycle — host frames in (torque with the 50 ms host
// watchdog, instruments, pedal feel, control), the wheel model stepped under the commanded
// torque and the driver's hands, the sampled CabInputs and the CabStatus out.
//
// Reading the settings is configure time (throws config::ConfigError); everything else is
// noexcept and allocation-free (rt-safe). Time is passed in.

#include <cstdint>
#include <filesystem>
#include <random>

#include "drivesim/cab_emu/wheel.hpp"
#include "drivesim/protocol/cab.hpp"
#include "drivesim/protocol/calibration.hpp"
#include "drivesim/shm/messages.hpp"

namespace drivesim::config {
class Document;
}

namespace drivesim::cab_emu {

struct EncoderNoise {
  double steering_counts = 0;  // σ of the steering encoder's noise [counts]
  double pedal_counts = 0;     // σ of each pedal sensor's noise [counts]
  std::uint64_t seed = 1;
};

struct EmulatorSettings {
  double cycle_hz = 1000;              // CabInputs rate [Hz]
  double status_hz = 10;               // CabStatus rate [Hz]
  double host_timeout_ms = 50;         // no TorqueCommand this long: motor ramped to zero [ms]
  double timeout_ramp_nm_per_s = 100;  // that ramp [N·m/s]
  std::uint16_t firmware_version = 1;
  WheelModel model;
  EncoderNoise noise;
};

// The cab file's [emulator] table (all of it optional: defaults above). Other tables are the
// host's and not checked here.
EmulatorSettings read_emulator_settings(const config::Document& doc);
EmulatorSettings load_emulator_settings(const std::filesystem::path& cab_file);

// The sensors: physical value → raw counts through the calibration's inverse (raw_for), plus
// noise, clamped to the field's range. Deterministic for a seed.
class Encoders {
 public:
  Encoders(const protocol::CabCalibration& cal, const EncoderNoise& noise) noexcept;
  protocol::CabInputs sample(double steering_rad, double accelerator, double brake,
                             double clutch) noexcept;

 private:
  std::int64_t noisy(std::int64_t raw, double sigma) noexcept;
  protocol::CabCalibration cal_;
  EncoderNoise noise_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
};

// What the host last told the cab.
struct HostView {
  std::int64_t last_torque_ns = 0;
  bool have_torque = false;
  double torque_nm = 0;  // commanded (0 when disabled)
  bool enable = false;
  std::uint16_t echo_seq = 0;
  protocol::Instruments instruments{};
  bool have_instruments = false;
  protocol::PedalFeel pedal_feel{};
  bool have_pedal_feel = false;
  std::uint64_t torque_frames = 0, instrument_frames = 0, control_frames = 0;
  double max_abs_torque_nm = 0;  // the largest |torque| commanded with the motor enabled [N·m]
};

class CabFirmware {
 public:
  CabFirmware(const EmulatorSettings& s, const protocol::CabCalibration& cal) noexcept;

  // A good frame from the host.
  void on_frame(const protocol::CabFrame& f, std::int64_t now_ns) noexcept;
  // One MCU cycle at now_ns, dt_s after the previous: steps the wheel under the motor (after the
  // host watchdog) and the driver's hands (`driver`: the steering-wheel angle the driver wants,
  // the pedals, selector and e-stop), and samples the controls.
  protocol::CabInputs cycle(const shm::DriverInput& driver, bool hands_on, std::int64_t now_ns,
                            double dt_s) noexcept;
  protocol::CabStatus status(std::int64_t now_ns, std::uint16_t rx_errors) const noexcept;

  bool host_timeout() const noexcept { return host_timeout_; }
  double motor_command_nm() const noexcept { return motor_cmd_; }
  const WheelState& wheel() const noexcept { return wheel_; }
  const HostView& host() const noexcept { return host_; }

 private:
  EmulatorSettings s_;
  Encoders enc_;
  WheelState wheel_;
  HostView host_;
  std::int64_t boot_ns_ = 0;
  bool booted_ = false;
  bool host_timeout_ = true;
  double motor_cmd_ = 0;  // after the watchdog ramp [N·m]
  std::uint16_t faults_ = 0;
};

}  // namespace drivesim::cab_emu
