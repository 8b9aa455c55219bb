#pragma once
// drivesim-daq's safe homing (docs/daq.md): the bridge is the last software between the core and
// the hydraulics, so it watches the core and parks the platform itself when the core cannot.
//
//   waiting  not armed yet: the core has not ticked, or no feedback has come; relays the core
//   relay    passes the core's valve commands through, sending a pair whenever the core's tick
//            moved, while motion::DaqFailsafe tracks them (its PIDs preloaded: bumpless);
//   homing   taken over: the core's heartbeat (ActuatorCommand.seq) did not move for
//            heartbeat_timeout_s, the core reported a fault in motion (kCommandCoreFault rising),
//            the core stopped, or the operator asked (safe-home). motion::DaqFailsafe runs the
//            platform's homing profile from the measured lengths and rates with its own PIDs on
//            the feedback; a pair goes out every cycle (the bridge's own heartbeat);
//   parked   the homing plan is done: the PIDs hold the neutral lengths. It stays so, whatever
//            the core sends, until the operator's resume, which is carried out only when the
//            core's heartbeat moves again, the core drives its valves, its setpoints are within
//            resume_tolerance_m of the parked lengths and its valve commands within
//            resume_valve_tolerance of the bridge's own (no jolt). A resume that cannot be
//            carried out within resume_wait_s is refused.
// Without fresh feedback the bridge cannot close a loop: taken over (a stalled heartbeat is then
// judged by the time since the core's tick moved), it sends its pairs with the valves closed and
// plans the homing from where the platform is once feedback returns.
//
// The model copies are made at construction (not rt-safe); step() is rt-safe: noexcept, no
// allocation, no clock, no I/O.

#include <cstdint>

#include "drivesim/motion/motion_chain.hpp"
#include "drivesim/shm/messages.hpp"

namespace drivesim::daq {

enum class HostState : std::uint8_t { kWaiting = 0, kRelay = 1, kHoming = 2, kParked = 3 };
enum class TakeoverReason : std::uint8_t {
  kNone = 0,
  kHeartbeat = 1,    // the core's tick stopped moving
  kCoreFault = 2,    // the core reported a fault in motion
  kCoreStopped = 3,  // the core's loop ended or its process is gone
  kOperator = 4,     // safe-home asked
};
// Why the last resume was not (yet) carried out.
enum class ResumeBlock : std::uint8_t {
  kNone = 0,
  kNotParked = 1,     // still homing
  kCoreStalled = 2,   // the core's heartbeat has not moved within the timeout
  kValvesClosed = 3,  // the core does not drive its valves (HOLD)
  kSetpointFar = 4,   // the core's setpoints are not near the parked lengths
  kValveFar = 5,      // the core's valve commands are not near the bridge's
  kNoFeedback = 6,    // no fresh feedback
  kNotTakenOver = 7,  // nothing to resume from
};
const char* to_string(HostState s) noexcept;
const char* to_string(TakeoverReason r) noexcept;
const char* to_string(ResumeBlock b) noexcept;

struct TakeoverParams {
  double heartbeat_timeout_s = 0.010;   // the core's tick unchanged this long → take over [s]
  double resume_tolerance_m = 0.002;    // core setpoints vs the parked lengths, each strut [m]
  double resume_valve_tolerance = 0.1;  // core valve commands vs the bridge's, each strut [-]
  double resume_wait_s = 30;            // a resume waits this long for the conditions [s]
  // The bridge's own valve commands (taken over) move at most this much per step [-]: after a
  // short feedback gap, when the valves were closed, the loop opens them again without a step.
  double valve_step_max = 0.05;
};

struct TakeoverInput {
  double time_s = 0;                 // CLOCK_MONOTONIC [s]
  bool have_command = false;         // `command` holds one of the core's (seq ≥ 1)
  shm::ActuatorCommand command{};    // the newest read from the core's slot
  bool feedback_fresh = false;       // `length_m`/`force_n` are a recent sample
  bool new_sample = false;           // …that arrived since the last step
  double sample_dt_s = 0.001;        // time between this sample and the last [s]
  motion::ActuatorArray length_m{};  // measured [m]
  motion::ActuatorArray force_n{};   // hydraulic force [N]
  bool core_stopped = false;         // the core's loop ended / process gone
  bool safe_home = false;            // operator: take over and park (one cycle)
  bool resume = false;               // operator: hand back (one cycle; then it waits)
};

struct TakeoverOutput {
  bool send = false;              // a valve-command pair goes out this cycle
  motion::ActuatorArray valve{};  // [−1 … 1]
  bool enable = false;            // the pair's enable flag
  bool took_over = false;         // this cycle
  bool parked_now = false;        // this cycle
  bool handed_back = false;       // this cycle
  bool resume_refused = false;    // this cycle: the wait ran out
  double hand_back_step = 0;      // max |core valve − bridge valve| at the hand-back [-]
};

struct TakeoverCounters {
  std::uint64_t takeovers = 0, parks = 0, resumes = 0, resumes_refused = 0;
  std::uint64_t no_feedback_cycles = 0;  // taken over without fresh feedback: valves closed
};

class Takeover {
 public:
  Takeover(const motion::MotionChainModel& m, const TakeoverParams& p);

  void step(const TakeoverInput& in, TakeoverOutput& out) noexcept;

  HostState state() const noexcept { return state_; }
  TakeoverReason reason() const noexcept { return reason_; }
  bool resume_pending() const noexcept { return resume_pending_; }
  ResumeBlock resume_block() const noexcept { return block_; }
  double took_over_s() const noexcept { return took_over_s_; }
  double parked_s() const noexcept { return parked_s_; }
  double handed_back_s() const noexcept { return handed_back_s_; }
  const TakeoverCounters& counters() const noexcept { return n_; }
  const TakeoverParams& params() const noexcept { return p_; }
  const motion::ActuatorArray& parked_lengths_m() const noexcept {
    return watch_.neutral_lengths_m;
  }

 private:
  void relay(const TakeoverInput& in, bool beat, TakeoverOutput& out) noexcept;
  ResumeBlock resume_check(const TakeoverInput& in) const noexcept;

  TakeoverParams p_;
  motion::MotionChainModel watch_;  // heartbeat_timeout_s = p_.heartbeat_timeout_s
  motion::MotionChainModel force_;  // heartbeat_timeout_s < 0: engages on its first step
  motion::DaqFailsafeState fs_;
  motion::ActuatorArray last_valve_{};
  HostState state_ = HostState::kWaiting;
  TakeoverReason reason_ = TakeoverReason::kNone;
  ResumeBlock block_ = ResumeBlock::kNone;
  std::uint64_t last_seq_ = 0, seq_at_takeover_ = 0;
  double last_beat_s_ = 0, sample_s_ = 0;
  double took_over_s_ = 0, parked_s_ = 0, handed_back_s_ = 0, resume_asked_s_ = 0;
  bool prev_fault_ = false, resume_pending_ = false, replan_ = false, parked_once_ = false;
  TakeoverCounters n_;
};

}  // namespace drivesim::daq
