#include "drivesim/core/pipeline.hpp"
#include "drivesim/core/batch.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <cstring>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "alloc_counter.hpp"
#include "drivesim/driver/scenario.hpp"
#include "drivesim/rt/clock.hpp"
#include "drivesim/rt/loop.hpp"

using namespace drivesim;

namespace {

constexpr std::int64_t kPeriod = 1000000;

// A fresh core segment under a name unique to this test process.
struct TestCore {
  explicit TestCore(const std::string& tag)
      : name("/drivesim.t" + std::to_string(::getpid()) + tag + ".core"),
        seg(shm::Segment::create(name, shm::kCoreMagic, shm::kLayoutVersion,
                                 sizeof(shm::CoreSegment))),
        cs(seg.as<shm::CoreSegment>()) {
    core::init_core_segment(cs, kPeriod);
    seg.mark_ready();
  }
  ~TestCore() { shm::Segment::unlink(name); }
  std::string name;
  shm::Segment seg;
  shm::CoreSegment& cs;
};

driver::Scenario demo_scenario() {
  return driver::load_scenario(std::filesystem::path(DRIVESIM_SOURCE_DIR) /
                               "config/scenarios/demo.toml");
}

// Runs a stepped core with the scenario's driver for `ticks`, collecting telemetry.
std::vector<shm::TelemetrySample> run_stepped(TestCore& t, const core::CoreModel& model,
                                              const driver::Scenario& sc, std::uint64_t ticks) {
  core::CorePipeline pipe(model, t.cs);
  pipe.begin(0);
  shm::RingProducer<shm::DriverInput, 256> in(t.cs.driver_input);
  shm::RingConsumer<shm::TelemetrySample, 8192> out(t.cs.telemetry);
  const driver::ScriptedDriver drv(sc);
  std::vector<shm::TelemetrySample> got;
  got.reserve(ticks);
  rt::SteppedClock clock;
  std::atomic<bool> stop{false};
  std::uint64_t seq = 0;
  rt::run_loop(clock, kPeriod, 0, ticks, stop, {}, [&](const shm::TickTiming& tm) noexcept {
    shm::DriverInput d = drv.sample(static_cast<double>(tm.scheduled_ns) * 1e-9);
    d.seq = ++seq;
    in.push(d);
    pipe.tick(tm);
    shm::TelemetrySample s;
    while (out.pop(s)) got.push_back(s);
  });
  return got;
}

TEST(AllocCounter, SeesAnAllocation) {
  test::alloc_counting(true);
  const std::uint64_t before = test::alloc_count();
  auto p = std::make_unique<int>(3);
  test::alloc_counting(false);
  EXPECT_GT(test::alloc_count(), before);  // so a zero below means something
  EXPECT_EQ(*p, 3);
}

// The whole pipeline of the shipped rig — each full chassis model on the scenario's road, the
// motion chain, the simulated rig — never touches the heap once configured.
TEST(CorePipeline, FullModelsWithTheMotionChainDoNotAllocate) {
  const config::RigConfig rig =
      config::load_rig(std::filesystem::path(DRIVESIM_SOURCE_DIR) / "config/rig.toml");
  const driver::Scenario sc = driver::load_scenario(std::filesystem::path(DRIVESIM_SOURCE_DIR) /
                                                    "config/scenarios/hill-hold.toml");
  for (const char* vehicle : {"acura_tsx_lumped16.toml", "acura_tsx_multibody14.toml"}) {
    TestCore t(std::string("zf") + vehicle[10]);
    core::ModelChoices ch;
    ch.vehicle_file = std::filesystem::path(DRIVESIM_SOURCE_DIR) / "config/vehicles" / vehicle;
    const core::CoreModel model = core::build_core_model(rig, &sc, ch);
    ASSERT_TRUE(model.motion);
    core::CorePipeline pipe(model, t.cs);
    pipe.init_vehicle(sc.start.x_m, sc.start.y_m, sc.start.yaw_rad, 10.0, shm::GearSelector::kDrive);
    pipe.begin(0);
    shm::RingProducer<shm::DriverInput, 256> in(t.cs.driver_input);
    shm::RingConsumer<shm::TelemetrySample, 8192> out(t.cs.telemetry);
    std::uint64_t seq = 0;
    test::alloc_counting(true);
    const std::uint64_t before = test::alloc_count();
    for (std::int64_t k = 0; k < 5000; ++k) {
      shm::DriverInput d{};
      d.seq = ++seq;
      d.throttle = 0.3;
      d.steering_wheel_angle_rad = k > 2500 ? 0.5 : 0.0;
      d.gear = shm::GearSelector::kDrive;
      in.push(d);
      pipe.tick(shm::TickTiming{k * kPeriod, 0, 0, 0});
      shm::TelemetrySample s;
      while (out.pop(s)) {
      }
    }
    const std::uint64_t allocs = test::alloc_count() - before;
    test::alloc_counting(false);
    EXPECT_EQ(allocs, 0u) << vehicle;
    EXPECT_GT(pipe.data().last_state.distance_m, 10.0) << vehicle;
    EXPECT_EQ(pipe.data().model_faults, 0u) << vehicle;
  }
}

// A live core powers up with the rig resting on its end stops: it homes, parks and resumes to
// follow the cue on its own (the end stops' limit breach is the power-up, not a fault).
TEST(CorePipeline, PowerUpOnTheEndStopsHomesParksAndRuns) {
  const config::RigConfig rig =
      config::load_rig(std::filesystem::path(DRIVESIM_SOURCE_DIR) / "config/rig.toml");
  TestCore t("pu");
  core::CoreModel model = core::build_core_model(rig, nullptr);
  model.motion_start_parked = false;
  core::CorePipeline pipe(model, t.cs);
  pipe.begin(0);
  shm::RingConsumer<shm::TelemetrySample, 8192> out(t.cs.telemetry);
  bool homed = false, parked = false;
  for (std::int64_t k = 0; k < 15000; ++k) {
    pipe.tick(shm::TickTiming{k * kPeriod, 0, 0, 0});
    shm::TelemetrySample s;
    while (out.pop(s)) {
    }
    const motion::MotionState st = pipe.data().motion_out.supervisor.state;
    homed = homed || st == motion::MotionState::kHoming;
    parked = parked || st == motion::MotionState::kParked;
    if (st == motion::MotionState::kRun) break;
  }
  EXPECT_TRUE(homed);
  EXPECT_TRUE(parked);
  EXPECT_EQ(pipe.data().motion_out.supervisor.state, motion::MotionState::kRun);
  EXPECT_EQ(pipe.data().motion_out.supervisor.latched_cause, motion::FaultCause::kNone);
}

TEST(CorePipeline, ZeroHeapAllocationsAcrossThousandsOfSteppedTicks) {
  TestCore t("za");
  const driver::Scenario sc = demo_scenario();
  core::CoreModel model;
  core::CorePipeline pipe(model, t.cs);
  pipe.begin(0);
  shm::RingProducer<shm::DriverInput, 256> in(t.cs.driver_input);
  shm::RingConsumer<shm::TelemetrySample, 8192> out(t.cs.telemetry);
  const driver::ScriptedDriver drv(sc);
  rt::SteppedClock clock;
  std::atomic<bool> stop{false};
  rt::LoopSinks sinks{&t.cs.wake_latency, &t.cs.compute_time, &t.cs.status.ticks,
                      &t.cs.status.overruns};
  std::uint64_t popped = 0;
  test::alloc_counting(true);
  const std::uint64_t before = test::alloc_count();
  rt::run_loop(clock, kPeriod, 0, 20000, stop, sinks, [&](const shm::TickTiming& tm) noexcept {
    in.push(drv.sample(static_cast<double>(tm.scheduled_ns) * 1e-9));
    pipe.tick(tm);
    shm::TelemetrySample s;
    while (out.pop(s)) ++popped;
  });
  const std::uint64_t allocs = test::alloc_count() - before;
  test::alloc_counting(false);
  EXPECT_EQ(allocs, 0u);
  EXPECT_EQ(popped, 20000u);
  EXPECT_GT(pipe.data().vehicle.distance_m, 10.0);  // the car really drove
}

TEST(CorePipeline, ZeroHeapAllocationsOnTheRealClock) {
  TestCore t("zr");
  core::CoreModel model;
  core::CorePipeline pipe(model, t.cs);
  rt::RealtimeClock clock;
  std::atomic<bool> stop{false};
  rt::LoopSinks sinks{&t.cs.wake_latency, &t.cs.compute_time, &t.cs.status.ticks,
                      &t.cs.status.overruns};
  const std::int64_t start = (clock.now() / kPeriod + 1) * kPeriod;
  pipe.begin(start);
  test::alloc_counting(true);
  const std::uint64_t before = test::alloc_count();
  rt::run_loop(clock, kPeriod, start, 500, stop, sinks,
               [&](const shm::TickTiming& tm) noexcept { pipe.tick(tm); });
  const std::uint64_t allocs = test::alloc_count() - before;
  test::alloc_counting(false);
  EXPECT_EQ(allocs, 0u);
  EXPECT_EQ(t.cs.wake_latency.count.load(), 500u);
}

TEST(CorePipeline, SteppedRunsAreBitIdentical) {
  const driver::Scenario sc = demo_scenario();
  core::CoreModel model;
  TestCore a("da"), b("db");
  const auto ra = run_stepped(a, model, sc, 15000);
  const auto rb = run_stepped(b, model, sc, 15000);
  ASSERT_EQ(ra.size(), 15000u);
  ASSERT_EQ(ra.size(), rb.size());
  EXPECT_EQ(0, std::memcmp(ra.data(), rb.data(), ra.size() * sizeof(shm::TelemetrySample)));
  // Not trivially equal: the vehicle moved and turned.
  EXPECT_GT(ra.back().state.distance_m, 50.0);
  EXPECT_NE(ra.back().state.y_m, 0.0);
}

TEST(CorePipeline, NoInputMeansSafeInputs) {
  TestCore t("ni");
  core::CoreModel model;
  model.safe_brake = 0.3;
  core::CorePipeline pipe(model, t.cs);
  pipe.begin(0);
  pipe.tick({0, 0, 0, 0});
  shm::VehicleState v{};
  ASSERT_EQ(t.cs.vehicle_state.load(v), shm::ReadStatus::kOk);
  EXPECT_TRUE(v.status & shm::kStateInputTimeout);
  EXPECT_DOUBLE_EQ(v.throttle, 0.0);
  EXPECT_GE(v.brake, 0.3);  // with no input ever the selector reads park: full brake
}

TEST(CorePipeline, InputThatStopsArrivingTimesOutToSafeInputs) {
  TestCore t("to");
  core::CoreModel model;
  model.input_timeout_ns = 50 * kPeriod;
  core::CorePipeline pipe(model, t.cs);
  pipe.begin(0);
  shm::RingProducer<shm::DriverInput, 256> in(t.cs.driver_input);
  shm::DriverInput d{};
  d.throttle = 0.7;
  d.gear = shm::GearSelector::kDrive;
  in.push(d);
  shm::VehicleState v{};
  for (int k = 0; k < 200; ++k) {
    pipe.tick({k * kPeriod, 0, 0, 0});
    t.cs.vehicle_state.load(v);
    if (k <= 50) {
      EXPECT_FALSE(v.status & shm::kStateInputTimeout) << "tick " << k;
      EXPECT_DOUBLE_EQ(v.throttle, 0.7);
    }
  }
  EXPECT_TRUE(v.status & shm::kStateInputTimeout);
  EXPECT_DOUBLE_EQ(v.throttle, 0.0);
  EXPECT_GE(v.brake, model.safe_brake);
  EXPECT_EQ(pipe.data().input_timeouts, 200u - 51u);
}

TEST(CorePipeline, EstopLatchesSafeInputs) {
  TestCore t("es");
  core::CoreModel model;
  core::CorePipeline pipe(model, t.cs);
  pipe.begin(0);
  shm::RingProducer<shm::DriverInput, 256> in(t.cs.driver_input);
  shm::DriverInput d{};
  d.throttle = 1.0;
  d.gear = shm::GearSelector::kDrive;
  d.flags = shm::kInputEstop;
  in.push(d);
  pipe.tick({0, 0, 0, 0});
  d.flags = 0;  // released, but the latch holds for the run
  for (int k = 1; k < 10; ++k) {
    in.push(d);
    pipe.tick({k * kPeriod, 0, 0, 0});
  }
  shm::VehicleState v{};
  t.cs.vehicle_state.load(v);
  EXPECT_TRUE(v.status & shm::kStateEstop);
  EXPECT_DOUBLE_EQ(v.throttle, 0.0);
  EXPECT_GE(v.brake, model.safe_brake);
}

TEST(CorePipeline, DivergentModelIsCountedAndBroughtToRest) {
  TestCore t("mf");
  core::CoreModel model;
  model.vehicle.single_track.max_speed_mps = 2.0;  // a "divergence" the test can provoke
  core::CorePipeline pipe(model, t.cs);
  pipe.begin(0);
  shm::RingProducer<shm::DriverInput, 256> in(t.cs.driver_input);
  shm::DriverInput d{};
  d.throttle = 1.0;
  d.gear = shm::GearSelector::kDrive;
  bool faulted = false;
  for (int k = 0; k < 3000; ++k) {
    in.push(d);
    pipe.tick({k * kPeriod, 0, 0, 0});
    shm::VehicleState v{};
    t.cs.vehicle_state.load(v);
    if (v.status & shm::kStateModelFault) {
      faulted = true;
      EXPECT_DOUBLE_EQ(v.vx_mps, 0.0);
    }
  }
  EXPECT_TRUE(faulted);
  EXPECT_GT(pipe.data().model_faults, 0u);
  EXPECT_EQ(t.cs.status.model_faults.load(), pipe.data().model_faults);
}

TEST(CorePipeline, OverrunsLengthenTheStepSoSimTimeFollowsTheGrid) {
  TestCore t("ov");
  core::CoreModel model;
  core::CorePipeline pipe(model, t.cs);
  pipe.begin(0);
  pipe.tick({0, 0, 0, 0});
  pipe.tick({4 * kPeriod, 0, 0, 3});  // three deadlines skipped
  EXPECT_EQ(pipe.data().sim_ns, 5 * kPeriod);
}

}  // namespace
