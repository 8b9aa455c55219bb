#include "drivesim/core/batch.hpp"

#include <chrono>
#include <cmath>
#include <memory>

#include "drivesim/core/block_worker.hpp"
#include "drivesim/driver/virtual_driver.hpp"
#include "drivesim/rt/clock.hpp"
#include "drivesim/rt/loop.hpp"

namespace drivesim::core {

CoreModel build_core_model(const config::RigConfig& rig, const driver::Scenario* scenario,
                           const ModelChoices& choices) {
  CoreModel m;
  std::shared_ptr<const road::Road> road;
  if (scenario) road = std::make_shared<const road::Road>(scenario->road);
  m.vehicle = load_vehicle_sim(choices.vehicle_file ? *choices.vehicle_file : rig.vehicle_file,
                               std::move(road));
  m.vehicle.control_loading = make_control_loading_model(rig.control_loading);
  if (choices.motion && !rig.platform_file.empty()) {
    auto mc = std::make_shared<motion::MotionChainModel>(motion::load_motion_chain(rig.platform_file));
    m.vehicle.head_from_cg_m = mc->washout.head_from_cg_m;
    m.motion = std::move(mc);
  }
  m.rig_link = rig.rig_through_daq ? CoreModel::RigLink::kDaq : CoreModel::RigLink::kInProcess;
  m.feedback_timeout_ns = rig.feedback_timeout_ns;
  m.period_ns = rig.core_thread.period_ns;
  m.input_timeout_ns = rig.io.input_timeout_ns;
  m.safe_brake = rig.io.safe_brake;
  return m;
}

BatchResult run_batch(CorePipeline& pipe, shm::CoreSegment& seg, const driver::Scenario& sc,
                      double duration_s, const std::atomic<bool>& stop,
                      const std::function<void(const shm::TelemetrySample&, std::uint64_t)>& sink,
                      const std::function<void(double sim_s)>& progress, bool overlap_motion) {
  const std::int64_t period_ns = pipe.model().period_ns;
  const auto ticks = static_cast<std::uint64_t>(
      std::llround(duration_s * 1e9 / static_cast<double>(period_ns)));
  pipe.init_vehicle(sc.start.x_m, sc.start.y_m, sc.start.yaw_rad, sc.start.speed_mps,
                    sc.start.gear);
  pipe.begin(0);
  seg.status.run_state.store(static_cast<std::uint32_t>(shm::CoreRunState::kRunning));
  shm::RingProducer<shm::DriverInput, 256> drv_ring(seg.driver_input);
  shm::RingConsumer<shm::TelemetrySample, 8192> tel_ring(seg.telemetry);
  driver::ScenarioDriver drv(sc);  // scripted, or closed-loop on the state slot
  const auto driver_period_ns = static_cast<std::int64_t>(std::llround(1e9 / sc.driver_rate_hz));
  std::int64_t next_input_ns = 0, next_progress_ns = 1000000000;
  std::uint64_t seq = 0, last_lost = 0;
  rt::SteppedClock clock(0);
  rt::LoopSinks sinks{&seg.wake_latency, &seg.compute_time, &seg.status.ticks, &seg.status.overruns};
  // The motion halves on a second thread, in order, in blocks of 256 at most 1024 ticks behind
  // (fewer than the telemetry ring holds, so draining it below never loses a sample).
  std::unique_ptr<BlockWorker<TickHandoff>> worker;
  if (overlap_motion) {
    worker = std::make_unique<BlockWorker<TickHandoff>>(
        256, 4, [&pipe](const TickHandoff& h) { pipe.motion_half(h); });
  }
  const auto drain = [&] {
    shm::TelemetrySample s;
    while (tel_ring.pop(s)) {
      sink(s, tel_ring.lost() - last_lost);
      last_lost = tel_ring.lost();
    }
  };
  const auto t0 = std::chrono::steady_clock::now();
  const rt::LoopStats st = rt::run_loop(
      clock, period_ns, 0, ticks, stop, sinks, [&](const shm::TickTiming& t) noexcept {
        if (t.scheduled_ns >= next_input_ns) {
          shm::VehicleState vs{};
          seg.vehicle_state.load(vs);  // what a peer would see: the last tick's state
          shm::DriverInput in =
              drv.sample(static_cast<double>(t.scheduled_ns) * 1e-9, driver::observe(vs));
          in.seq = ++seq;
          in.source_time_ns = t.scheduled_ns;
          drv_ring.push(in);
          next_input_ns += driver_period_ns;
        }
        if (worker) {
          TickHandoff h;
          pipe.vehicle_half(t, h);
          worker->submit(h);
        } else {
          pipe.tick(t);
        }
        drain();
        if (progress && t.scheduled_ns >= next_progress_ns) {
          progress(static_cast<double>(t.scheduled_ns) * 1e-9);
          next_progress_ns += 1000000000;
        }
      });
  if (worker) {
    worker->finish();
    drain();
  }
  BatchResult r;
  r.ticks = st.ticks;
  r.sim_s = static_cast<double>(st.ticks) * static_cast<double>(period_ns) * 1e-9;
  r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

}  // namespace drivesim::core
