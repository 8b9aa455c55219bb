// drivesim-bridge: the core's telemetry ring → DDS topics (docs/dds.md); with --echo, a
// subscriber that prints one topic's samples. A non-real-time process: the core never calls DDS.

#include <getopt.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <iostream>
#include <optional>
#include <string>
#include <type_traits>
#include <vector>

#include "drivesim/bridge/bridge.hpp"
#include "drivesim/config/rig.hpp"
#include "drivesim/dds/dds.hpp"
#include "drivesim/latency/report.hpp"
#include "drivesim/nonrt/core_attach.hpp"

namespace {

namespace dds = drivesim::dds;
namespace shm = drivesim::shm;
namespace bridge = drivesim::bridge;

std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop.store(true); }

constexpr const char* kUsage = R"(usage: drivesim-bridge [options]
       drivesim-bridge --echo TOPIC [options]

Bridges a running drivesim-core to DDS: drains the core's telemetry ring (as its one consumer)
and publishes, for every tick, drivesim_Telemetry, drivesim_VehicleState, drivesim_MotionState
and drivesim_ActuatorState; drivesim_RigStatus at 10 Hz and at once on a change;
drivesim_LatencyStats (the core's histograms) at 1 Hz; drivesim_ExperimentEvent when the core
starts or stops, the motion supervisor changes state, a fault latches or clears, the e-stop
latches or ticks are lost. Gaps in the ring (ticks lost) are counted, published and printed.
Runs until the core stops or SIGINT/SIGTERM. Topics, units and QoS: docs/dds.md.

With --echo TOPIC it subscribes instead and prints one line per sample. TOPIC is one of
telemetry, vehicle, motion, actuator, status, latency, events. At the end it prints how many
samples arrived, the tick range, gaps and samples out of order, and with --latency the
write-to-take latency (p50/p99; for telemetry also from the core's wake-up for the tick).

options:
      --instance NAME    core instance (default: default)
      --wait S           bridge: wait up to S s for the core to appear (default: 10)
      --dds-config FILE  Cyclone DDS configuration (default: config/dds/loopback.xml, shared
                         memory through iox-roudi; config/dds/loopback-noshm.xml: UDP only)
      --dds-domain N     DDS domain id (default: 0)
      --dds-trace FILE   write Cyclone's configuration and discovery trace to FILE
      --dds-timeout S    give up (exit 3) when creating the participant takes longer than S s
                         (iox-roudi not answering; default: 15)
      --poll-us N        bridge: sleep N µs when the ring is empty (default: 500; shorter: less
                         latency from the core to the subscribers, more CPU)
      --wait-subscribers N  bridge: before draining the ring, wait (up to --wait S) until N
                         subscribers have matched (summed over the bridge's topics)
      --echo TOPIC       subscribe to TOPIC and print its samples
      --count N          echo: exit after N samples
      --duration S       echo: exit after S seconds
      --idle-exit S      echo: exit when nothing arrived for S s after the first sample
      --latency          echo: print the write-to-take latency summary at the end
      --quiet-samples    echo: do not print the samples, only the summary
  -q, --quiet            only errors (and the echo's samples)
  -h, --help             this text

exit status: 0 ok, 1 runtime failure (e.g. iox-roudi not running with a shared-memory
configuration), 2 bad usage, 3 creating the DDS participant did not return within --dds-timeout
(iox-roudi there but not answering)
)";

int usage_error(const std::string& msg) {
  std::cerr << "drivesim-bridge: " << msg << " (see --help)\n";
  return 2;
}

double monotonic_s() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

void sleep_ns(long ns) {
  timespec ts{0, ns};
  nanosleep(&ts, nullptr);
}

struct Options {
  std::string instance = "default";
  double wait_s = 10;
  std::filesystem::path dds_config;
  std::uint32_t domain = 0;
  std::filesystem::path trace;
  std::string echo;
  std::uint64_t count = 0;
  double duration_s = 0;
  double idle_exit_s = 0;
  bool latency = false;
  bool quiet_samples = false;
  bool quiet = false;
  std::uint32_t wait_subscribers = 0;
  double dds_timeout_s = 15;
  long poll_us = 500;
};

dds::ParticipantOptions participant_options(const Options& o) {
  dds::ParticipantOptions p;
  p.config = o.dds_config;
  p.domain = o.domain;
  p.trace_file = o.trace;
  p.create_timeout_s = o.dds_timeout_s;
  return p;
}

// ---------------------------------------------------------------------------------------------
// The bridge

int run_bridge(const Options& o) {
  // DDS first, so that subscribers can match while the core is still starting.
  dds::Participant part(participant_options(o));
  dds::Writer<drivesim_dds_Telemetry> w_tel(part);
  dds::Writer<drivesim_dds_VehicleState> w_veh(part);
  dds::Writer<drivesim_dds_MotionState> w_mot(part);
  dds::Writer<drivesim_dds_ActuatorState> w_act(part);
  dds::Writer<drivesim_dds_RigStatus> w_status(part);
  dds::Writer<drivesim_dds_LatencyStats> w_lat(part);
  dds::Writer<drivesim_dds_ExperimentEvent> w_ev(part);
  if (!o.quiet) {
    std::cerr << "drivesim-bridge: DDS domain " << o.domain << " with "
              << part.config().file.string() << " (shared memory "
              << (part.config().shared_memory
                      ? (w_veh.shared_memory() ? "on" : "asked for, NOT available")
                      : "off")
              << ")\n";
  }

  if (o.wait_subscribers > 0) {
    // Before the core's first tick is drained, so a test or a recording misses none.
    const double until = monotonic_s() + o.wait_s;
    auto matched_total = [&] {
      return w_tel.matched_readers() + w_veh.matched_readers() + w_mot.matched_readers() +
             w_act.matched_readers() + w_status.matched_readers() + w_lat.matched_readers() +
             w_ev.matched_readers();
    };
    while (matched_total() < o.wait_subscribers && monotonic_s() < until && !g_stop.load()) {
      sleep_ns(10000000);
    }
    const std::uint32_t m = matched_total();
    if (m < o.wait_subscribers) {
      std::cerr << "drivesim-bridge: only " << m << " of " << o.wait_subscribers
                << " subscribers matched within " << o.wait_s << " s\n";
      return 1;
    }
    std::cerr << "drivesim-bridge: " << m << " subscribers matched\n";
  }

  std::optional<shm::Segment> seg;
  try {
    seg.emplace(drivesim::nonrt::attach_core(o.instance, o.wait_s, !o.quiet));
  } catch (const shm::SegmentError& e) {
    std::cerr << "drivesim-bridge: " << e.what() << "\n";
    return 1;
  }
  auto& cs = seg->as<shm::CoreSegment>();
  const auto pid = static_cast<std::int32_t>(::getpid());
  if (!cs.telemetry.try_claim_consumer(pid)) {
    std::cerr << "drivesim-bridge: the core's telemetry ring already has a live reader (pid "
              << cs.telemetry.consumer_pid() << "; drivesim record?)\n";
    return 1;
  }

  int rc = 0;
  bridge::GapCounter gaps;
  std::uint64_t event_seq = 0, published = 0;
  auto publish_event = [&](drivesim_dds_ExperimentEvent e) {
    e.seq = ++event_seq;
    w_ev.write(e);
    if (!o.quiet) {
      std::cerr << "drivesim-bridge: event " << dds::event_kind_name(e.kind) << " at tick "
                << e.tick << ": " << e.text << "\n";
    }
  };
  try {
    shm::RingConsumer<shm::TelemetrySample, 8192> ring(cs.telemetry);
    shm::TelemetrySample s{}, prev{};
    shm::ActuatorFeedback feedback{};  // zero (seq 0) until the DAQ bridge writes one
    bool have_prev = false;
    std::uint64_t last_ring_lost = ring.lost();
    std::uint32_t last_run_state = 0xffffffffu;
    double next_status = 0, next_latency = monotonic_s() + 1.0;
    bool status_dirty = true;
    if (!o.quiet) std::cerr << "drivesim-bridge: bridging instance '" << o.instance << "'\n";

    auto publish_status = [&](bool alive) {
      w_status.write(
          bridge::rig_status(o.instance, cs.status, have_prev ? &prev : nullptr, alive, gaps));
      next_status = monotonic_s() + 0.1;
      status_dirty = false;
    };
    auto drain = [&]() {
      std::size_t n = 0;
      while (ring.pop(s)) {
        // The ring's own lost count covers a lapped reader; the tick numbers cover the rest.
        const std::uint64_t ring_lost = ring.lost() - last_ring_lost;
        last_ring_lost = ring.lost();
        const std::uint64_t missed = gaps.see(s.state.tick);
        const std::uint64_t lost = std::max(ring_lost, missed);
        if (lost > 0) {
          if (ring_lost > missed) {  // lost at the very start: the tick numbers cannot show it
            gaps.lost += ring_lost - missed;
            if (missed == 0) ++gaps.gaps;
          }
          publish_event(bridge::make_event(drivesim_dds_EVENT_TELEMETRY_GAP, s.state.tick,
                                           s.state.sim_time_ns, static_cast<std::int64_t>(lost),
                                           std::to_string(lost) + " ticks lost before this one"));
          status_dirty = true;
        }
        w_tel.write(bridge::to_dds(s));
        w_veh.write(bridge::to_dds(s.state));
        w_mot.write(bridge::to_dds(s.motion));
        // The servo-DAQ's newest feedback (kept from the last good read if the slot is busy).
        (void)cs.actuator_feedback.load(feedback);
        w_act.write(bridge::actuator_state(s, feedback));
        for (const auto& e : bridge::tick_events(have_prev ? &prev : nullptr, s)) {
          publish_event(e);
          status_dirty = true;
        }
        prev = s;
        have_prev = true;
        ++published;
        ++n;
      }
      return n;
    };

    for (;;) {
      const std::uint32_t run_state = cs.status.run_state.load(std::memory_order_acquire);
      if (run_state != last_run_state) {
        if (run_state == static_cast<std::uint32_t>(shm::CoreRunState::kRunning)) {
          publish_event(bridge::make_event(drivesim_dds_EVENT_CORE_STARTED, gaps.last_tick, 0, 0,
                                           "core '" + o.instance + "' running"));
        }
        last_run_state = run_state;
        status_dirty = true;
      }
      const std::size_t n = drain();
      const double now = monotonic_s();
      if (status_dirty || now >= next_status) publish_status(true);
      if (now >= next_latency) {
        w_lat.write(
            bridge::latency_stats(drivesim::latency::snapshot_from_core(cs), gaps.last_tick));
        next_latency = now + 1.0;
      }
      if (g_stop.load()) break;
      if (n == 0) {
        if (!drivesim::nonrt::core_running(*seg)) {
          drain();
          const bool clean =
              cs.status.run_state.load() == static_cast<std::uint32_t>(shm::CoreRunState::kStopped);
          w_lat.write(
              bridge::latency_stats(drivesim::latency::snapshot_from_core(cs), gaps.last_tick));
          publish_status(clean);
          publish_event(bridge::make_event(
              clean ? drivesim_dds_EVENT_CORE_STOPPED : drivesim_dds_EVENT_CORE_LOST,
              gaps.last_tick, have_prev ? prev.state.sim_time_ns : 0, 0,
              clean ? "core '" + o.instance + "' stopped" : "core '" + o.instance + "' died"));
          break;
        }
        sleep_ns(o.poll_us * 1000);  // 0.5 ms by default: a tick or two per pass at 1 kHz
      }
    }
    // Reliable writers: give the readers a moment to acknowledge the last samples.
    for (dds_entity_t w : {w_tel.handle(), w_veh.handle(), w_mot.handle(), w_act.handle(),
                           w_status.handle(), w_lat.handle(), w_ev.handle()}) {
      dds_wait_for_acks(w, DDS_MSECS(500));
    }
  } catch (const std::exception& e) {
    std::cerr << "drivesim-bridge: " << e.what() << "\n";
    rc = 1;
  }
  cs.telemetry.release_consumer(pid);
  if (!o.quiet || gaps.gaps > 0) {
    std::cerr << "drivesim-bridge: published " << published << " ticks, " << gaps.gaps << " gaps ("
              << gaps.lost << " ticks lost)\n";
  }
  return rc;
}

// ---------------------------------------------------------------------------------------------
// The echo subscriber

void print(const drivesim_dds_VehicleState& v) {
  std::printf("vehicle tick=%" PRIu64
              " t_s=%.3f x_m=%.4f y_m=%.4f yaw_rad=%.5f vx_mps=%.4f "
              "head_fx_mps2=%.4f status=%u gear=%d\n",
              v.tick, static_cast<double>(v.sim_time_ns) * 1e-9, v.x_m, v.y_m, v.yaw_rad, v.vx_mps,
              v.head_fx_mps2, v.status, v.gear);
}
void print(const drivesim_dds_MotionState& m) {
  std::printf("motion z_m=%.5f roll_rad=%.5f pitch_rad=%.5f state=%u fault=%u present=%u\n",
              m.pose[2], m.pose[3], m.pose[4], m.supervisor_state, m.latched_fault, m.present);
}
void print(const drivesim_dds_Telemetry& t) {
  std::printf("telemetry tick=%" PRIu64 " t_s=%.3f vx_mps=%.4f input_seq=%" PRIu64
              " wake_latency_us=%.1f compute_us=%.1f\n",
              t.state.tick, static_cast<double>(t.state.sim_time_ns) * 1e-9, t.state.vx_mps,
              t.input.seq, static_cast<double>(t.timing.wake_latency_ns) * 1e-3,
              static_cast<double>(t.timing.compute_ns) * 1e-3);
}
void print(const drivesim_dds_ActuatorState& a) {
  std::printf("actuator tick=%" PRIu64
              " len_cmd_1_m=%.5f len_meas_1_m=%.5f valve_1=%.4f "
              "feedback_seq=%" PRIu64 "\n",
              a.tick, a.length_cmd_m[0], a.length_meas_m[0], a.valve_cmd[0], a.feedback_seq);
}
void print(const drivesim_dds_RigStatus& r) {
  std::printf("status instance=%s run_state=%u tick=%" PRIu64 " ticks=%" PRIu64 " overruns=%" PRIu64
              " rt_active=%u motion=%u fault=%u active_faults=0x%x bridge_gaps=%" PRIu64
              " bridge_lost=%" PRIu64 "\n",
              r.instance, r.run_state, r.tick, r.ticks, r.overruns, r.rt_active, r.supervisor_state,
              r.latched_fault, r.active_faults, r.bridge_gaps, r.bridge_lost);
}
void print(const drivesim_dds_LatencyStats& l) {
  std::printf("latency tick=%" PRIu64 " wake_n=%" PRIu64
              " wake_p50_us=%.0f wake_p99_us=%.0f "
              "wake_max_us=%.1f compute_p50_us=%.0f compute_p99_us=%.0f\n",
              l.tick, l.wake_latency.count, static_cast<double>(l.wake_latency.p50_ns) * 1e-3,
              static_cast<double>(l.wake_latency.p99_ns) * 1e-3,
              static_cast<double>(l.wake_latency.max_ns) * 1e-3,
              static_cast<double>(l.compute_time.p50_ns) * 1e-3,
              static_cast<double>(l.compute_time.p99_ns) * 1e-3);
}
void print(const drivesim_dds_ExperimentEvent& e) {
  std::printf("event seq=%" PRIu64 " tick=%" PRIu64 " kind=%s code=%" PRId64 " text=\"%s\"\n",
              e.seq, e.tick, dds::event_kind_name(e.kind), e.code, e.text);
}

// The tick a sample carries, for the order and gap check (none for status/latency/events:
// those use their own counters).
template <class T>
std::optional<std::uint64_t> tick_of(const T&) {
  return std::nullopt;
}
std::optional<std::uint64_t> tick_of(const drivesim_dds_VehicleState& v) { return v.tick; }
std::optional<std::uint64_t> tick_of(const drivesim_dds_Telemetry& t) { return t.state.tick; }
std::optional<std::uint64_t> tick_of(const drivesim_dds_ActuatorState& a) { return a.tick; }
std::optional<std::uint64_t> tick_of(const drivesim_dds_ExperimentEvent& e) { return e.seq; }

template <class T>
int run_echo(const Options& o) {
  dds::Participant part(participant_options(o));
  dds::Reader<T> reader(part);
  std::fprintf(stderr, "drivesim-bridge: echo %s in DDS domain %u with %s (shared memory %s)\n",
               dds::Topic<T>::kName, o.domain, part.config().file.c_str(),
               part.config().shared_memory
                   ? (reader.shared_memory() ? "on" : "asked for, NOT available")
                   : "off");
  std::vector<dds::Received<T>> got;
  std::vector<double> latency_us, core_us;
  std::uint64_t n = 0, gaps = 0, lost = 0, out_of_order = 0;
  std::optional<std::uint64_t> first, last;
  const double start = monotonic_s();
  double last_rx = 0;
  for (;;) {
    got.clear();
    reader.take(got, DDS_MSECS(50));
    const double now = monotonic_s();
    const auto now_mono_ns = static_cast<std::int64_t>(now * 1e9);
    for (const auto& r : got) {
      ++n;
      last_rx = now;
      if (!o.quiet_samples) print(r.value);
      if (o.latency) {
        latency_us.push_back(static_cast<double>(r.reception_time_ns - r.source_time_ns) * 1e-3);
        if constexpr (std::is_same_v<T, drivesim_dds_Telemetry>) {
          // From the core's wake-up for the tick (CLOCK_MONOTONIC, this machine) to here: the
          // tick's work, the ring, the bridge's polling and DDS together. (Not from the end of
          // the work: compute_ns also covers what the loop does after pushing the sample.)
          const auto& tm = r.value.timing;
          const std::int64_t wake = tm.scheduled_ns + tm.wake_latency_ns;
          core_us.push_back(static_cast<double>(now_mono_ns - wake) * 1e-3);
        }
      }
      if (const auto t = tick_of(r.value)) {
        if (!first) first = *t;
        if (last && *t <= *last) {
          ++out_of_order;
        } else if (last && *t > *last + 1) {
          ++gaps;
          lost += *t - *last - 1;
        }
        if (!last || *t > *last) last = *t;
      }
      if (o.count && n >= o.count) break;
    }
    if (!o.quiet_samples) std::fflush(stdout);
    if (g_stop.load()) break;
    if (o.count && n >= o.count) break;
    if (o.duration_s > 0 && now - start >= o.duration_s) break;
    if (o.idle_exit_s > 0 && n > 0 && now - last_rx >= o.idle_exit_s) break;
  }
  std::fflush(stdout);
  std::fprintf(stderr, "drivesim-bridge: echo %s: %" PRIu64 " samples", dds::Topic<T>::kName, n);
  if (first) {
    std::fprintf(stderr,
                 ", ticks %" PRIu64 " … %" PRIu64 ", %" PRIu64 " gaps (%" PRIu64 " lost), %" PRIu64
                 " out of order",
                 *first, *last, gaps, lost, out_of_order);
  }
  std::fprintf(stderr, "\n");
  auto summary = [](const char* what, std::vector<double>& v) {
    if (v.empty()) return;
    std::sort(v.begin(), v.end());
    auto q = [&](double f) {
      const auto i = static_cast<std::size_t>(std::ceil(f * static_cast<double>(v.size())));
      return v[std::min(i == 0 ? 0 : i - 1, v.size() - 1)];
    };
    std::printf("%s n=%zu min=%.1f p50=%.1f p90=%.1f p99=%.1f p999=%.1f max=%.1f\n", what, v.size(),
                v.front(), q(0.5), q(0.9), q(0.99), q(0.999), v.back());
  };
  if (o.latency) {
    summary("write_to_take_us", latency_us);
    summary("tick_wake_to_take_us", core_us);
    std::fflush(stdout);
  }
  return 0;
}

int run_echo_topic(const Options& o) {
  if (o.echo == "telemetry") return run_echo<drivesim_dds_Telemetry>(o);
  if (o.echo == "vehicle") return run_echo<drivesim_dds_VehicleState>(o);
  if (o.echo == "motion") return run_echo<drivesim_dds_MotionState>(o);
  if (o.echo == "actuator") return run_echo<drivesim_dds_ActuatorState>(o);
  if (o.echo == "status") return run_echo<drivesim_dds_RigStatus>(o);
  if (o.echo == "latency") return run_echo<drivesim_dds_LatencyStats>(o);
  if (o.echo == "events") return run_echo<drivesim_dds_ExperimentEvent>(o);
  return usage_error("--echo: unknown topic '" + o.echo +
                     "' (telemetry, vehicle, motion, actuator, status, latency, events)");
}

bool parse_double(const char* s, double& out) {
  char* end = nullptr;
  out = std::strtod(s, &end);
  return end != s && *end == '\0' && std::isfinite(out) && out >= 0;
}
bool parse_u64(const char* s, std::uint64_t& out) {
  char* end = nullptr;
  errno = 0;
  out = std::strtoull(s, &end, 10);
  return end != s && *end == '\0' && errno == 0 && s[0] != '-';
}

}  // namespace

int main(int argc, char** argv) {
  enum {
    kInstance = 256,
    kWait,
    kConfig,
    kDomain,
    kTrace,
    kEcho,
    kCount,
    kDuration,
    kIdle,
    kLatency,
    kQuietSamples,
    kWaitSubs,
    kDdsTimeout,
    kPollUs
  };
  static const option longopts[] = {{"instance", required_argument, nullptr, kInstance},
                                    {"wait", required_argument, nullptr, kWait},
                                    {"dds-config", required_argument, nullptr, kConfig},
                                    {"dds-domain", required_argument, nullptr, kDomain},
                                    {"dds-trace", required_argument, nullptr, kTrace},
                                    {"echo", required_argument, nullptr, kEcho},
                                    {"count", required_argument, nullptr, kCount},
                                    {"duration", required_argument, nullptr, kDuration},
                                    {"idle-exit", required_argument, nullptr, kIdle},
                                    {"latency", no_argument, nullptr, kLatency},
                                    {"quiet-samples", no_argument, nullptr, kQuietSamples},
                                    {"wait-subscribers", required_argument, nullptr, kWaitSubs},
                                    {"dds-timeout", required_argument, nullptr, kDdsTimeout},
                                    {"poll-us", required_argument, nullptr, kPollUs},
                                    {"quiet", no_argument, nullptr, 'q'},
                                    {"help", no_argument, nullptr, 'h'},
                                    {nullptr, 0, nullptr, 0}};
  Options o;
  opterr = 0;
  int c;
  while ((c = getopt_long(argc, argv, ":qh", longopts, nullptr)) != -1) {
    std::uint64_t u = 0;
    switch (c) {
      case kInstance:
        o.instance = optarg;
        if (!drivesim::config::valid_instance_name(o.instance)) {
          return usage_error("--instance: '" + o.instance +
                             "' is not a valid name ([A-Za-z0-9_-]{1,32})");
        }
        break;
      case kWait:
        if (!parse_double(optarg, o.wait_s))
          return usage_error(std::string("--wait: '") + optarg + "' is not a number of seconds");
        break;
      case kConfig:
        o.dds_config = optarg;
        break;
      case kDomain:
        if (!parse_u64(optarg, u) || u > 230)
          return usage_error(std::string("--dds-domain: '") + optarg +
                             "' is not a domain id 0 … 230");
        o.domain = static_cast<std::uint32_t>(u);
        break;
      case kTrace:
        o.trace = optarg;
        break;
      case kEcho:
        o.echo = optarg;
        break;
      case kCount:
        if (!parse_u64(optarg, o.count))
          return usage_error(std::string("--count: '") + optarg + "' is not a count");
        break;
      case kDuration:
        if (!parse_double(optarg, o.duration_s))
          return usage_error(std::string("--duration: '") + optarg +
                             "' is not a number of seconds");
        break;
      case kIdle:
        if (!parse_double(optarg, o.idle_exit_s))
          return usage_error(std::string("--idle-exit: '") + optarg +
                             "' is not a number of seconds");
        break;
      case kLatency:
        o.latency = true;
        break;
      case kQuietSamples:
        o.quiet_samples = true;
        break;
      case kWaitSubs:
        if (!parse_u64(optarg, u) || u > 1000)
          return usage_error(std::string("--wait-subscribers: '") + optarg + "' is not a count");
        o.wait_subscribers = static_cast<std::uint32_t>(u);
        break;
      case kPollUs:
        if (!parse_u64(optarg, u) || u < 50 || u > 100000)
          return usage_error(std::string("--poll-us: '") + optarg +
                             "' is not a period of 50 … 100000 µs");
        o.poll_us = static_cast<long>(u);
        break;
      case kDdsTimeout:
        if (!parse_double(optarg, o.dds_timeout_s) || o.dds_timeout_s <= 0)
          return usage_error(std::string("--dds-timeout: '") + optarg +
                             "' is not a positive number of seconds");
        break;
      case 'q':
        o.quiet = true;
        break;
      case 'h':
        std::cout << kUsage;
        return 0;
      case ':':
        return usage_error(std::string("option ") + argv[optind - 1] + " needs a value");
      default:
        return usage_error(std::string("unknown option ") + argv[optind - 1]);
    }
  }
  if (optind != argc) return usage_error(std::string("unexpected argument '") + argv[optind] + "'");
  if (o.dds_config.empty()) o.dds_config = dds::default_config_file();

  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  try {
    return o.echo.empty() ? run_bridge(o) : run_echo_topic(o);
  } catch (const std::exception& e) {
    std::cerr << "drivesim-bridge: " << e.what() << "\n";
    return 1;
  }
}
