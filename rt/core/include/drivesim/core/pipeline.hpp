#pragma once
// The core's per-tick pipeline:
//   driver input ring → input supervision → vehicle model (on the scenario's road) → specific
//   force at the head → motion chain (washout → IK → supervisor → PID) → valve commands
//   → vehicle-state slot and telemetry ring.
// Until the servo-DAQ link lands (drivers/can), the DAQ's side runs in-process too: the DAQ's
// heartbeat watchdog and the simulated hydraulic rig, whose measured lengths and forces are the
// next tick's feedback.
//
// Constructed at configure time (not rt-safe). tick() is rt-safe: no allocation, no locks, no
// syscalls, no logging.

#include <cstdint>
#include <memory>

#include "drivesim/core/vehicle_sim.hpp"
#include "drivesim/motion/motion_chain.hpp"
#include "drivesim/shm/core_segment.hpp"
#include "drivesim/shm/operator.hpp"

namespace drivesim::core {

// A fault injected at a time in batch runs (--fault KIND@T).
struct FaultInjection {
  enum class Kind : std::uint8_t {
    kNone = 0,
    kNan = 1,           // one non-finite specific force in the chain at T
    kCoreStall = 2,     // the core's work stops at T (its heartbeat freezes); the DAQ must act
    kFeedbackLoss = 3,  // the actuator feedback is lost from T for feedback_loss_s
    kEstop = 4,         // the e-stop chain opens at T
  };
  Kind kind = Kind::kNone;
  double time_s = 0;             // [s] of simulated time
  double feedback_loss_s = 0.5;  // [s]
};
const char* to_string(FaultInjection::Kind k) noexcept;
// "nan@12.5", "core-stall@3", "feedback-loss@4", "estop@10"; throws std::invalid_argument.
FaultInjection parse_fault(const std::string& spec);

// Constant for the run.
struct CoreModel {
  VehicleSimModel vehicle;
  std::shared_ptr<const motion::MotionChainModel> motion;  // null: no motion platform
  std::int64_t period_ns = 1000000;                        // nominal tick [ns]
  std::int64_t input_timeout_ns = 50000000;                // stale input → safe inputs [ns]
  double safe_brake = 0.3;    // brake applied on lost input or e-stop [0 … 1]
  int max_step_periods = 10;  // longest single step after overruns [periods]
  // Motion: start parked at neutral (a rig already homed; batch runs) instead of resting on the
  // end stops (power-up), and RESUME automatically once parked (until the console's operator
  // RESUME exists, issue 7).
  bool motion_start_parked = false;
  bool motion_auto_resume = true;
  // Where the actuators are: the simulated rig in-process (with the DAQ's watchdog), or real
  // (or simulated) hardware behind the servo-DAQ bridge, through the segment's
  // actuator_command / actuator_feedback slots.
  enum class RigLink : std::uint8_t { kInProcess = 0, kDaq = 1 };
  RigLink rig_link = RigLink::kInProcess;
  std::int64_t feedback_timeout_ns = 5000000;  // DAQ link: no new feedback this long → lost [ns]
  FaultInjection fault;
};

// Mutable, owned by the RT thread.
struct CoreData {
  VehicleSimState vehicle;
  shm::DriverInput input{};       // the last fresh input
  std::int64_t input_sim_ns = 0;  // simulated time the last fresh input arrived [ns]
  bool have_input = false;
  bool estop_latched = false;
  // Operator commands (operator_command()): pending until the motion chain can act on them.
  bool park_pending = false;    // SAFE HOME: park the platform, no fault
  bool resume_pending = false;  // RESUME: hand the parked platform back once it is parked
  bool operator_hold = false;   // e-stop or safe home given: no automatic resume until RESUME
  std::uint64_t operator_commands = 0;
  std::int64_t start_ns = 0;  // first deadline [ns]
  std::int64_t sim_ns = 0;    // simulated time at the end of the last tick [ns]
  std::uint64_t tick = 0;
  std::uint64_t model_faults = 0;
  std::uint64_t input_timeouts = 0;
  std::uint64_t inputs_received = 0;
  std::uint64_t telemetry_dropped = 0;
  // Motion (when the model has a platform). The motion half's fields start and end on a cache
  // line of their own: a batch run steps the two halves on two threads at once.
  alignas(64) motion::MotionChainState motion;
  motion::MotionChainOutput motion_out;
  motion::RigPlantState rig;     // the simulated rig (DAQ side)
  motion::DaqFailsafeState daq;  // the DAQ's watchdog (DAQ side)
  motion::DaqFailsafeOutput daq_out;
  motion::ActuatorArray measured_length_m{};  // as the chain saw them: the rig's, or the DAQ's
  std::uint64_t heartbeat = 0;                // the core's own, seen by the DAQ
  bool motion_ran = false;  // the platform has followed the cue (RUN) at least once
  // DAQ link (rig_link kDaq): the newest feedback and when it arrived.
  shm::ActuatorFeedback feedback{};
  std::int64_t feedback_sim_ns = 0;
  std::uint64_t feedback_timeouts = 0;  // ticks run without fresh feedback
  alignas(64) bool stalled = false;     // fault injection: the core's work has stopped
  shm::VehicleState last_state{};       // published last tick
};

// What the vehicle half of a tick hands to its motion half (see CorePipeline::vehicle_half).
struct TickHandoff {
  shm::TickTiming timing{};
  std::int64_t sim_ns = 0;   // simulated time at the end of the tick [ns]
  double t_s = 0, dt_s = 0;  // the same [s], and the step [s]
  bool work = true;          // false: the core's work is stalled (fault injection)
  bool estop_latched = false;
  std::int64_t input_time_ns = 0;  // the used input's source stamp (0: none yet)
  shm::VehicleState state{};       // published this tick (the cue for the chain)
  shm::DriverInput input{};        // the input the tick used
};

class CorePipeline {
 public:
  // Binds to an initialised, ready segment and claims the consumer end of the input ring and
  // the producer end of the telemetry ring.
  CorePipeline(const CoreModel& model, shm::CoreSegment& segment);

  // Position the car (configure time, not rt-safe).
  void init_vehicle(double x_m, double y_m, double yaw_rad, double speed_mps,
                    shm::GearSelector gear);
  // The loop's first deadline, from which simulated time counts (rt-safe).
  void begin(std::int64_t start_ns) noexcept { data_.start_ns = start_ns; }
  void tick(const shm::TickTiming& timing) noexcept;  // rt-safe: the two halves below in turn

  // One tick in two halves, so a batch run can overlap them on two threads (rt-safe both). The
  // vehicle half drains the input ring, supervises it, steps the vehicle and publishes its state;
  // the motion half runs the chain, the DAQ's side and the rig on that state and pushes the
  // telemetry sample. Nothing of the motion half feeds back into the vehicle half, so motion
  // halves may run behind on another thread (in order, each once) and the run stays bit-identical
  // to tick(). The halves touch disjoint parts of data(); while they overlap, operator_command()
  // (which touches both) must not be called.
  void vehicle_half(const shm::TickTiming& timing, TickHandoff& out) noexcept;
  void motion_half(const TickHandoff& h) noexcept;
  // A command from the console's mailbox, acted on from the next tick (rt-safe): ESTOP latches
  // the e-stop (safe vehicle inputs, the platform parks); SAFE HOME parks the platform without a
  // fault; RESUME clears the e-stop latch and hands the parked platform back to the washout
  // (once it is parked; an input e-stop still held re-latches); CLEAR clears the latch only.
  void operator_command(shm::OperatorCommandKind kind) noexcept;

  const CoreData& data() const noexcept { return data_; }
  const CoreModel& model() const noexcept { return model_; }

 private:
  void motion_tick(const TickHandoff& h) noexcept;

  CoreModel model_;
  CoreData data_;
  shm::CoreSegment& seg_;
  shm::RingConsumer<shm::DriverInput, 256> input_;
  shm::RingProducer<shm::TelemetrySample, 8192> telemetry_;
};

// Creator-side initialisation of a fresh segment (rings' policies, histograms, status) before
// Segment::mark_ready(). Not rt-safe.
void init_core_segment(shm::CoreSegment& seg, std::int64_t period_ns);

}  // namespace drivesim::core
