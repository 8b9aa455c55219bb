#pragma once
// The host's side of the cab link, as pure pieces the drivesim-cab loop strings together (and
// tests drive directly): CabInputs → shm::DriverInput through the calibration, the reaction-torque
// limiter (clamp, slew, safe ramp to zero), the freshness watch on the core's vehicle state, and
// the instrument panel from the vehicle state. All noexcept, allocation-free, no I/O (rt-safe).

#include <cstdint>

#include "drivesim/cab/cab_file.hpp"
#include "drivesim/protocol/cab.hpp"
#include "drivesim/protocol/calibration.hpp"
#include "drivesim/shm/messages.hpp"

namespace drivesim::cab {

// Calibrated counts → the core's input: steering-wheel angle [rad], pedal travel clamped to
// [0, 1], the selector (as shm::GearSelector), kInputEstop when the e-stop is pressed.
// `seq` and `source_time_ns` are the caller's (the ring's sequence, the host's receive time).
// `clamped` (if given) receives the protocol::kClamped* bits of sensors outside their tables (a
// sensor fault or a calibration that does not cover the sensor's range).
shm::DriverInput to_driver_input(const protocol::CabInputs& in, const protocol::CabCalibration& cal,
                                 std::uint64_t seq, std::int64_t source_time_ns,
                                 std::uint8_t* clamped = nullptr) noexcept;

// The reaction-torque limiter. While the core is live the command follows gain · the core's
// torque, clamped to ±max_nm and rate-limited to slew_nm_per_s. When the core is not live (stopped,
// dead, state stale, or a non-finite torque), the command ramps to zero at ramp_down_nm_per_s and
// stays there; the motor is disabled once it is at zero. Re-enabling starts from zero, slewed.
class TorqueLimiter {
 public:
  explicit TorqueLimiter(const TorqueLimits& limits) noexcept : limits_(limits) {}
  // One step of dt_s [s] (clamped to 0 … 0.1 s: a late loop never makes a jump). Returns the
  // command [N·m].
  double step(double core_torque_nm, bool core_live, double dt_s) noexcept;
  double command_nm() const noexcept { return out_; }
  bool enabled() const noexcept { return enabled_; }  // motor drive on
  bool limited() const noexcept { return limited_; }  // the last step clamped or slewed
  bool ramping_down() const noexcept { return ramping_; }
  const TorqueLimits& limits() const noexcept { return limits_; }

 private:
  TorqueLimits limits_;
  double out_ = 0;
  bool enabled_ = false, limited_ = false, ramping_ = false;
};

// The torque message for the limiter's command (range-checked by torque_to_wire; the limits keep
// it well inside ±32.767 N·m). echo_seq: the seq of the newest CabInputs used.
protocol::TorqueCommand torque_command(const TorqueLimiter& l, std::uint16_t echo_seq) noexcept;

// Is the core's vehicle state fresh? Fresh while its tick advanced within the last stale_ns.
class StateWatch {
 public:
  explicit StateWatch(std::int64_t stale_ns) noexcept : stale_ns_(stale_ns) {}
  // Feed every read (ok = the seqlock gave a state); returns freshness at now_ns.
  bool update(bool ok, std::uint64_t tick, std::int64_t now_ns) noexcept;
  bool fresh() const noexcept { return fresh_; }

 private:
  std::int64_t stale_ns_;
  bool seen_ = false, fresh_ = false;
  std::uint64_t tick_ = 0;
  std::int64_t changed_ns_ = 0;
};

// The instrument panel: speed over ground |(vx, vy)|, engine speed, the selector the driver set,
// the engaged gear (clamped to −1 … 9), and lamps: the driver's indicator / high-beam / parking-
// brake switches echoed (from CabInputs.buttons, hazard lighting both indicators), the rig e-stop
// lamp for a latched e-stop (kStateEstop), check-engine for a model fault (kStateModelFault) or
// while the core is not live, and the parking-brake lamp while the core applies safe inputs
// (kStateInputTimeout: the brake is applied). False (and `out` untouched) if a value is not finite.
bool instruments_from_state(const shm::VehicleState& vs, bool core_live, std::uint8_t selector,
                            std::uint16_t buttons, protocol::Instruments& out) noexcept;

}  // namespace drivesim::cab
