// The core with its actuators behind the servo-DAQ link (rig = "daq"): valve commands out
// through the actuator_command slot, feedback in through actuator_feedback, with a stand-in for
// the bridge and the DAQ (the DAQ's watchdog and the simulated rig) on the far side.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "drivesim/core/batch.hpp"

using namespace drivesim;

namespace {

struct LinkedRig {
  core::CoreModel model;
  std::unique_ptr<shm::CoreSegment> seg = std::make_unique<shm::CoreSegment>();
  std::unique_ptr<core::CorePipeline> pipe;
  motion::RigPlantState plant;
  motion::DaqFailsafeState daq;
  motion::DaqFailsafeOutput daq_out;
  std::uint64_t fb_seq = 0, k = 0;

  LinkedRig() {
    const config::RigConfig rig = config::load_rig(DRIVESIM_SOURCE_DIR "/config/rig.toml");
    model = core::build_core_model(rig, nullptr);
    model.rig_link = core::CoreModel::RigLink::kDaq;
    core::init_core_segment(*seg, model.period_ns);
    pipe = std::make_unique<core::CorePipeline>(model, *seg);
    pipe->begin(0);
    motion::reset(*model.motion, plant, motion::rest_on_end_stops(*model.motion));
    motion::reset(daq);
  }
  // One tick: the core (unless stalled), then the far side (unless the link is cut).
  void tick(bool core_alive = true, bool feedback = true) {
    const std::int64_t t_ns = static_cast<std::int64_t>(k) * model.period_ns;
    ++k;
    if (core_alive) pipe->tick(shm::TickTiming{t_ns, 0, 0, 0});
    shm::ActuatorCommand cmd{};
    seg->actuator_command.load(cmd);
    motion::ActuatorArray u{}, len{}, force{};
    for (int i = 0; i < 6; ++i) {
      u[i] = cmd.enable ? cmd.valve[i] : 0.0;
      len[i] = plant.out[i].length_m;
      force[i] = plant.out[i].force_n;
    }
    const double t = static_cast<double>(t_ns) * 1e-9;
    daq_out = motion::step(*model.motion, daq, t, cmd.seq, u, len, force, 1e-3);
    motion::step(*model.motion, plant, daq_out.valve_command, 1e-3);
    if (feedback) {
      shm::ActuatorFeedback fb{};
      fb.seq = ++fb_seq;
      fb.time_ns = t_ns;
      for (int i = 0; i < 6; ++i) {
        fb.length_m[i] = plant.out[i].length_m;
        fb.force_n[i] = plant.out[i].force_n;
      }
      fb.status = shm::kDaqEnabled | (daq_out.engaged ? shm::kDaqWatchdogEngaged : 0u);
      seg->actuator_feedback.store(fb);
    }
  }
  motion::MotionState state() const { return pipe->data().motion_out.supervisor.state; }
  double park_error() const {
    double e = 0;
    for (int i = 0; i < 6; ++i)
      e = std::max(e, std::abs(plant.out[i].length_m - model.motion->neutral_lengths_m[i]));
    return e;
  }
};

TEST(DaqLink, HomesFromTheEndStopsParksAndResumesThroughTheLink) {
  LinkedRig r;
  bool parked = false, running = false;
  for (int n = 0; n < 15000 && !running; ++n) {
    r.tick();
    parked = parked || r.state() == motion::MotionState::kParked;
    running = r.state() == motion::MotionState::kRun;
  }
  EXPECT_TRUE(parked);
  EXPECT_TRUE(running);
  EXPECT_LT(r.park_error(), 1e-3);
  EXPECT_FALSE(r.daq_out.engaged);
  EXPECT_LE(r.pipe->data().feedback_timeouts, 1u);  // the first tick: no sample yet
}

TEST(DaqLink, LostFeedbackClosesTheValvesThenHomesWhenItReturns) {
  LinkedRig r;
  for (int n = 0; n < 15000 && r.state() != motion::MotionState::kRun; ++n) r.tick();
  ASSERT_EQ(r.state(), motion::MotionState::kRun);
  int ticks_to_hold = -1;
  for (int n = 0; n < 300; ++n) {
    r.tick(true, false);
    if (ticks_to_hold < 0 && r.state() == motion::MotionState::kHold) ticks_to_hold = n + 1;
  }
  ASSERT_GT(ticks_to_hold, 0);
  // feedback_timeout_ms (5 ticks), the tick that finds it stale, FAULT for one tick, then HOLD.
  EXPECT_LE(ticks_to_hold, 8);
  shm::ActuatorCommand cmd{};
  r.seg->actuator_command.load(cmd);
  EXPECT_EQ(cmd.enable, 0u);
  EXPECT_EQ(r.pipe->data().motion_out.supervisor.latched_cause, motion::FaultCause::kFeedbackLost);
  bool parked = false;
  for (int n = 0; n < 15000 && !parked; ++n) {
    r.tick();
    parked = r.state() == motion::MotionState::kParked;
  }
  EXPECT_TRUE(parked);
  EXPECT_LT(r.park_error(), 1e-3);
}

TEST(DaqLink, StalledCoreTheDaqParksOnItsOwn) {
  LinkedRig r;
  for (int n = 0; n < 15000 && r.state() != motion::MotionState::kRun; ++n) r.tick();
  ASSERT_EQ(r.state(), motion::MotionState::kRun);
  for (int n = 0; n < 2000; ++n) r.tick();
  bool parked = false;
  for (int n = 0; n < 15000 && !parked; ++n) {
    r.tick(false);
    parked = r.daq_out.parked;
  }
  for (int n = 0; n < 500; ++n) r.tick(false);
  EXPECT_TRUE(parked);
  EXPECT_TRUE(r.daq_out.engaged);
  EXPECT_LT(r.park_error(), 1e-3);
}

}  // namespace
