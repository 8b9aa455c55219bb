#include "drivesim/core/batch.hpp"

#include <sys/resource.h>
#include <time.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <memory>
#include <optional>
#include <thread>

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
    auto mc =
        std::make_shared<motion::MotionChainModel>(motion::load_motion_chain(rig.platform_file));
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

namespace {

// The sink on a thread of its own (SinkThread::kBackground): it pops the telemetry ring itself
// and publishes how many samples it has taken, which the loop reads to stay within the ring.
class SinkWorker {
 public:
  static constexpr std::uint64_t kMaxLag = 6144;  // samples; the ring holds 8192
  static constexpr std::uint64_t kResumeLag = 4096;
  static constexpr std::uint64_t kPublishEvery = 64;
  // Background, not idle: with other work on every core it still gets a share (a tenth of a
  // nice-0 thread's), and the loop's waits hand it the cores the pipeline leaves.
  static constexpr int kNice = 10;

  SinkWorker(shm::CoreSegment& seg,
             const std::function<void(const shm::TelemetrySample&, std::uint64_t)>& sink)
      : ring_(seg.telemetry), sink_(sink), thread_([this] { run(); }) {}
  ~SinkWorker() { finish(); }
  SinkWorker(const SinkWorker&) = delete;
  SinkWorker& operator=(const SinkWorker&) = delete;

  // Before the loop's tick `tick` (0-based): waits while the sink is kMaxLag behind. False once
  // the sink has failed (the run stops).
  bool admit(std::uint64_t tick) noexcept {
    std::uint64_t taken = taken_.load(std::memory_order_acquire);
    if (tick < taken + kMaxLag) return true;
    // Then it waits until the sink is kResumeLag behind: one long wait rather than one per
    // published batch.
    while (tick >= taken + kResumeLag && !failed_.load(std::memory_order_acquire)) {
      taken_.wait(taken, std::memory_order_acquire);
      taken = taken_.load(std::memory_order_acquire);
    }
    return !failed_.load(std::memory_order_acquire);
  }
  // Every sample has been pushed: take the rest, join, rethrow the sink's error if any.
  void finish() {
    if (!thread_.joinable()) return;
    done_.store(true, std::memory_order_release);
    thread_.join();
    if (error_) std::rethrow_exception(error_);
  }

 private:
  void run() noexcept {
    // Linux keeps the nice value per thread: this lowers only the sink's. Best effort: refused,
    // the sink runs at normal priority.
    (void)::setpriority(PRIO_PROCESS, static_cast<id_t>(::gettid()), kNice);
    shm::TelemetrySample s;
    std::uint64_t n = 0, last_lost = 0;
    try {
      for (;;) {
        // `done_` first: every push happened before it was set, so a pass that starts after
        // seeing it takes the last samples.
        const bool done = done_.load(std::memory_order_acquire);
        bool got = false;
        while (ring_.pop(s)) {
          got = true;
          sink_(s, ring_.lost() - last_lost);
          last_lost = ring_.lost();
          if (++n % kPublishEvery == 0) publish(n);
        }
        if (done) break;
        if (!got) {
          const timespec nap{0, 100000};  // 0.1 ms: a few dozen ticks at batch speed
          nanosleep(&nap, nullptr);
        }
      }
    } catch (...) {
      error_ = std::current_exception();
      failed_.store(true, std::memory_order_release);
    }
    publish(n);
  }
  void publish(std::uint64_t n) noexcept {
    taken_.store(n, std::memory_order_release);
    taken_.notify_all();
  }

  shm::RingConsumer<shm::TelemetrySample, 8192> ring_;  // used by the worker thread only
  const std::function<void(const shm::TelemetrySample&, std::uint64_t)>& sink_;
  std::exception_ptr error_;  // set by the worker, read after join
  // Written by the worker, read by the loop: on a cache line of their own.
  alignas(64) std::atomic<std::uint64_t> taken_{0};
  std::atomic<bool> failed_{false};
  alignas(64) std::atomic<bool> done_{false};  // written by the loop
  std::thread thread_;                         // last: starts after the members above
};

}  // namespace

BatchResult run_batch(CorePipeline& pipe, shm::CoreSegment& seg, const driver::Scenario& sc,
                      double duration_s, const std::atomic<bool>& stop,
                      const std::function<void(const shm::TelemetrySample&, std::uint64_t)>& sink,
                      const std::function<void(double sim_s)>& progress, bool overlap_motion,
                      SinkThread sink_thread) {
  const std::int64_t period_ns = pipe.model().period_ns;
  const auto ticks =
      static_cast<std::uint64_t>(std::llround(duration_s * 1e9 / static_cast<double>(period_ns)));
  pipe.init_vehicle(sc.start.x_m, sc.start.y_m, sc.start.yaw_rad, sc.start.speed_mps,
                    sc.start.gear);
  pipe.begin(0);
  seg.status.run_state.store(static_cast<std::uint32_t>(shm::CoreRunState::kRunning));
  shm::RingProducer<shm::DriverInput, 256> drv_ring(seg.driver_input);
  driver::ScenarioDriver drv(sc);  // scripted, or closed-loop on the state slot
  const auto driver_period_ns = static_cast<std::int64_t>(std::llround(1e9 / sc.driver_rate_hz));
  std::int64_t next_input_ns = 0, next_progress_ns = 1000000000;
  std::uint64_t seq = 0, last_lost = 0, tick = 0;
  rt::SteppedClock clock(0);
  rt::LoopSinks sinks{&seg.wake_latency, &seg.compute_time, &seg.status.ticks,
                      &seg.status.overruns};
  // The loop's own stop: the caller's, or the sink's failure.
  std::atomic<bool> halt{false};
  std::exception_ptr sink_error;  // from a sink on this thread
  // The sink: on this thread (draining the ring after each tick), or on its own.
  std::optional<shm::RingConsumer<shm::TelemetrySample, 8192>> tel_ring;
  std::unique_ptr<SinkWorker> sink_worker;
  if (sink_thread == SinkThread::kBackground) {
    sink_worker = std::make_unique<SinkWorker>(seg, sink);
  } else {
    tel_ring.emplace(seg.telemetry);
  }
  // The motion halves on a second thread, in order, in blocks of 256 at most 1024 ticks behind
  // (fewer than the telemetry ring holds, so draining it below never loses a sample).
  std::unique_ptr<BlockWorker<TickHandoff>> worker;
  if (overlap_motion) {
    worker = std::make_unique<BlockWorker<TickHandoff>>(
        256, 4, [&pipe](const TickHandoff& h) { pipe.motion_half(h); });
  }
  const auto drain = [&]() noexcept {
    if (!tel_ring || sink_error) return;
    shm::TelemetrySample s;
    try {
      while (tel_ring->pop(s)) {
        sink(s, tel_ring->lost() - last_lost);
        last_lost = tel_ring->lost();
      }
    } catch (...) {
      sink_error = std::current_exception();
      halt.store(true, std::memory_order_relaxed);
    }
  };
  const auto t0 = std::chrono::steady_clock::now();
  const rt::LoopStats st =
      rt::run_loop(clock, period_ns, 0, ticks, halt, sinks, [&](const shm::TickTiming& t) noexcept {
        if (stop.load(std::memory_order_relaxed) || (sink_worker && !sink_worker->admit(tick))) {
          halt.store(true, std::memory_order_relaxed);  // this tick still runs; none after it
        }
        ++tick;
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
  if (sink_worker) sink_worker->finish();  // rethrows the sink's error
  if (sink_error) std::rethrow_exception(sink_error);
  BatchResult r;
  r.ticks = st.ticks;
  r.sim_s = static_cast<double>(st.ticks) * static_cast<double>(period_ns) * 1e-9;
  r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

}  // namespace drivesim::core
