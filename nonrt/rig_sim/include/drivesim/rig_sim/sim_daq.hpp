#pragma once
// The servo DAQ and the hydraulic rig on the far side of the CAN bus (drivesim-rig-sim,
// docs/daq.md), as a pure object the process drives: received frames in (accept), one cycle
// (step) of the amplifiers' own watchdog and the six actuator models carrying the payload
// (motion::RigPlant), and the cycle's feedback frames out. noexcept, allocation-free and
// clock-free (time is passed in): rt-safe after construction.
//
// The DAQ's states (protocol::daq::DaqState):
//   disabled       valves nulled; a Control enable (with no latched fault) enables
//   enabled        the host's valve commands go to the valves (the enable flag of both frames
//                  set; cleared: valves nulled)
//   watchdog hold  the host's command counter stopped advancing for the command timeout (50 ms):
//                  like a real servo amplifier, the DAQ closes the valves and holds (fault bit 2
//                  latched); the platform then settles slowly by leakage under its payload. It
//                  ignores the host until a Control clear faults (then disabled, enable again).
//                  Parking after a lost core is the host's job (drivesim-daq), not the DAQ's.
//   fault          not entered by the simulation (no simulated sensor or amplifier faults)

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "drivesim/can/frame.hpp"
#include "drivesim/motion/motion_chain.hpp"
#include "drivesim/protocol/daq.hpp"

namespace drivesim::rig_sim {

namespace pd = protocol::daq;

struct SimDaqCounters {
  std::uint64_t command_pairs = 0;   // complete fresh valve-command pairs (the host's heartbeat)
  std::uint64_t valve_frames = 0;    // ValveCommand frames accepted
  std::uint64_t controls = 0;        // Control frames accepted
  std::uint64_t stale = 0;           // refused: counter repeated or went back
  std::uint64_t refused = 0;         // refused: wrong DLC or raw value out of range
  std::uint64_t unknown = 0;         // ids that are not host → DAQ frames
  std::uint64_t incomplete = 0;      // valve frames whose partner of the same counter never came
  std::uint64_t cycles = 0;          // steps run
  std::uint64_t frames_out = 0;      // frames produced by step()
  std::uint64_t encode_refused = 0;  // feedback values the encoder refused (never expected)
};

// Frames step() may produce in one cycle: 2 positions, 1 pressure pair, 1 status, faults.
inline constexpr std::size_t kMaxFramesPerCycle = 2 + 2 + 1 + 4;

class SimulatedDaq {
 public:
  // The rig at rest at `start_length_m` (motion::rest_on_end_stops, or the neutral lengths);
  // the watchdog closes the valves after `command_timeout_s` without a fresh command pair.
  SimulatedDaq(const motion::MotionChainModel& m, const motion::ActuatorArray& start_length_m,
               double command_timeout_s = 1e-9 * static_cast<double>(pd::kCommandTimeoutNs));

  // One received frame. True when it completed a fresh valve-command pair (both groups, the same
  // host counter): the host's cycle, time for step().
  bool accept(const can::Frame& f, double time_s) noexcept;

  // One cycle of dt_s at time_s: watchdog and plant, then the feedback frames into `out`
  // (at least kMaxFramesPerCycle); returns how many.
  std::size_t step(double time_s, double dt_s, std::span<can::Frame> out) noexcept;

  pd::DaqState state() const noexcept { return state_; }
  std::uint16_t faults() const noexcept { return faults_; }
  // The watchdog has closed the valves (watchdog hold) and since when [s].
  bool holding() const noexcept { return state_ == pd::DaqState::kWatchdogHold; }
  double hold_since_s() const noexcept { return hold_since_s_; }
  double command_timeout_s() const noexcept { return timeout_s_; }
  // Largest |length − neutral| over the struts [m].
  double neutral_error_m() const noexcept;
  const motion::RigPlantState& plant() const noexcept { return plant_; }
  const motion::ActuatorArray& valve_command() const noexcept { return valve_; }
  const SimDaqCounters& counters() const noexcept { return n_; }
  double command_age_s(double time_s) const noexcept;

 private:
  void raise(std::uint16_t bit, std::uint8_t code) noexcept;

  const motion::MotionChainModel& m_;
  motion::RigPlantState plant_;
  double timeout_s_;
  double enabled_s_ = 0;     // when the DAQ was last enabled: the watchdog counts from here too
  double hold_since_s_ = 0;  // when the watchdog closed the valves
  pd::DaqState state_ = pd::DaqState::kDisabled;
  std::uint16_t faults_ = 0;
  std::array<std::uint8_t, 4> new_fault_codes_{};
  std::size_t n_new_faults_ = 0;
  std::array<pd::CounterTracker, 2> valve_track_{};
  pd::CounterTracker control_track_{};
  std::array<pd::ValveCommandFrame, 2> valve_frame_{};
  std::array<bool, 2> valve_have_{};
  motion::ActuatorArray command_{};  // the host's last complete pair
  bool command_enable_ = false;
  double command_s_ = -1;          // time of the last complete pair (−1: none)
  motion::ActuatorArray valve_{};  // what the valves got in the last step
  std::uint8_t counter_ = 0;
  SimDaqCounters n_;
};

}  // namespace drivesim::rig_sim
