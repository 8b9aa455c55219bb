#include "drivesim/visual/live.hpp"

#include <time.h>

#include <algorithm>
#include <cerrno>
#include <cmath>

#include "drivesim/nonrt/core_attach.hpp"
#include "drivesim/shm/core_segment.hpp"

namespace drivesim::visual {

namespace {

bool stopped(const std::atomic<bool>* s) noexcept {
  return s && s->load(std::memory_order_relaxed);
}

void sleep_until(double t, const std::atomic<bool>* stop) noexcept {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(std::floor(t));
  ts.tv_nsec = static_cast<long>((t - std::floor(t)) * 1e9);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
    if (stopped(stop)) return;
  }
}

}  // namespace

double monotonic_s() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

double state_stamp_s(const shm::Segment& core, const shm::VehicleState& s) noexcept {
  const auto& cs = core.as<shm::CoreSegment>();
  return 1e-9 * static_cast<double>(cs.status.start_time_ns.load(std::memory_order_relaxed) +
                                    s.sim_time_ns);
}

const char* live_end_name(LiveEnd e) noexcept {
  switch (e) {
    case LiveEnd::kCoreStopped:
      return "the core stopped (or its state stopped arriving)";
    case LiveEnd::kDuration:
      return "duration reached";
    case LiveEnd::kSignalled:
      return "signalled";
    case LiveEnd::kNoState:
      return "the core published no state";
  }
  return "?";
}

LiveSummary render_live(Renderer& r, const shm::Segment& core, const LiveOptions& o) {
  dds::ShmStateSource src(core);
  return render_live(r, src, o);
}

LiveSummary render_live(Renderer& r, dds::VehicleStateSource& src, const LiveOptions& o) {
  const double period = 1.0 / std::clamp(o.fps, 1.0, 1000.0);
  const double display_latency = o.display_latency_s >= 0 ? o.display_latency_s : period;
  DelayEstimator delay(display_latency);
  LiveSummary sum;

  dds::StateSample ss;
  const double wait_until = monotonic_s() + std::max(0.0, o.first_state_wait_s);
  shm::ReadStatus rs = src.latest(ss);
  while (rs != shm::ReadStatus::kOk && src.alive() && !stopped(o.stop) &&
         monotonic_s() < wait_until) {
    sleep_until(monotonic_s() + 0.002, o.stop);
    rs = src.latest(ss);
  }
  if (rs != shm::ReadStatus::kOk) {
    sum.end = stopped(o.stop) ? LiveEnd::kSignalled : LiveEnd::kNoState;
    return sum;
  }

  const double start = monotonic_s();
  double next = start;
  std::uint64_t last_tick = UINT64_MAX;
  double lead_sum = 0;
  for (;;) {
    if (stopped(o.stop)) {
      sum.end = LiveEnd::kSignalled;
      break;
    }
    if (o.duration_s > 0 && monotonic_s() - start >= o.duration_s) {
      sum.end = LiveEnd::kDuration;
      break;
    }
    if (!src.alive()) {
      sum.end = LiveEnd::kCoreStopped;
      break;
    }
    sleep_until(next, o.stop);
    next += period;
    if (monotonic_s() > next) {  // more than a period late: skip ahead, do not catch up
      ++sum.late_frames;
      next = monotonic_s() + period;
    }
    switch (src.latest(ss)) {
      case shm::ReadStatus::kOk:
        break;
      case shm::ReadStatus::kBusy:
        ++sum.busy_reads;  // keep the previous state
        break;
      case shm::ReadStatus::kNeverWritten:
        continue;
    }
    const shm::VehicleState& vs = ss.state;
    if (vs.tick == last_tick) ++sum.repeated_states;
    last_tick = vs.tick;
    LiveFrame f;
    f.state = vs;
    const double t0 = monotonic_s();
    f.state_age_s = std::max(0.0, t0 - ss.stamp_s);
    f.lead_s = o.predict ? delay.delay_s(f.state_age_s) : 0.0;
    f.drawn = o.predict ? predict(pose_of(vs), motion_of(vs), f.lead_s) : pose_of(vs);
    const Image& img = r.render(f.drawn, 1e-9 * static_cast<double>(vs.sim_time_ns));
    const double t1 = monotonic_s();
    f.render_s = t1 - t0;
    f.display_time_s = t1 + display_latency;
    delay.add_render_time(f.render_s);
    sum.render_ms.add(1e3 * f.render_s);
    sum.age_at_display_ms.add(1e3 * (f.display_time_s - ss.stamp_s));
    lead_sum += f.lead_s;
    ++sum.frames;
    if (o.on_frame) o.on_frame(f, img);
  }
  sum.wall_s = monotonic_s() - start;
  sum.mean_lead_ms = sum.frames ? 1e3 * lead_sum / static_cast<double>(sum.frames) : 0;
  return sum;
}

}  // namespace drivesim::visual
