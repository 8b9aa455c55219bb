// drivesim-daq: the host side of the servo-DAQ link. Carries the core's valve commands
// (actuator_command slot) to the CAN bus and the DAQ's position/pressure/status/fault frames back
// into the core's actuator_feedback slot, at 1 kHz (docs/daq.md, docs/protocols/daq.md).

#include <getopt.h>
#include <sched.h>
#include <signal.h>
#include <sys/mman.h>
#include <time.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "drivesim/can/open_bus.hpp"
#include "drivesim/config/reader.hpp"
#include "drivesim/config/rig.hpp"
#include "drivesim/daq/bridge.hpp"
#include "drivesim/motion/motion_chain.hpp"
#include "drivesim/nonrt/core_attach.hpp"
#include "drivesim/rt/clock.hpp"
#include "drivesim/version.hpp"

namespace {

namespace fs = std::filesystem;
using namespace drivesim;
namespace pd = protocol::daq;

constexpr const char* kUsage =
    R"(usage: drivesim-daq [--config FILE] [--instance NAME] [options]

The host side of the servo-DAQ link (docs/daq.md): attaches to the running drivesim-core's
shared memory, opens the CAN bus of the DAQ file ([bus]: SocketCAN for the rig, or the
simulated bus to drivesim-rig-sim), and every 1 ms (absolute CLOCK_MONOTONIC sleep):
  * receives the DAQ's Position, Pressure, Status and Fault frames (counters checked, stale and
    refused frames counted);
  * runs its cycle --phase-us after each of the core's deadlines (the core's grid from its
    segment), so each of the core's ticks is read once, and the DAQ's answer is back in the
    slot before the core's next tick (one tick of delay, as with the in-process rig);
  * when the core wrote a new ActuatorCommand (its tick counter moved) sends the cycle's two
    ValveCommand frames with the next host counter; when it did not, sends nothing, so a stalled
    core stops the DAQ's heartbeat and the DAQ's own watchdog parks the platform;
  * sends Control enable while the DAQ reports itself disabled (every 100 ms);
  * waits up to 0.7 ms for the DAQ's answer and publishes an ActuatorFeedback (seq + 1) for each
    complete fresh position sample (both Position frames of one DAQ counter): lengths, forces
    p_a*A_a - p_b*A_b from the newest chamber pressures and the cylinder areas of the platform
    file's [actuators], and the kDaq* status bits from the Status and Fault frames.
It stops on SIGINT/SIGTERM, after --duration, or when the core stops.

DAQ file (config/daq/*.toml):
  [daq]  platform = "../platform/seed_6dof.toml"   # cylinder areas (relative to the file)
  [bus]  backend = "socketcan", interface = "can0"
         | backend = "sim", socket = "/abs/path", peer = "/abs/path" (+ injection keys)

options:
  -c, --config FILE       the DAQ file (default: config/daq/sim.toml in the working directory,
                          else beside the build, else PREFIX/share/drivesim/config/daq/sim.toml)
      --instance NAME     the core's instance (default: default)
      --wait S            wait up to S seconds for the core to appear (default: 10)
  -d, --duration S        stop after S seconds (default: when the core stops)
      --phase-us US       the cycle's offset after the core's deadline (default: 300, 0 .. 900)
      --rt-priority N     run the loop SCHED_FIFO at priority N (1 .. 99) with mlockall; if the
                          system refuses, say so and continue SCHED_OTHER (default: SCHED_OTHER)
      --clear-faults      at start, if the DAQ reports a latched fault or its watchdog hold,
                          send Control clear faults (then enable): the operator's "told to
                          resume" after the DAQ parked by itself
  -q, --quiet             only state changes, the summary and errors
  -h, --help              this text
      --version           print the version

exit status: 0 ok, 1 runtime failure (no core, bus cannot be opened), 2 bad usage or DAQ file
)";

std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) { g_stop.store(true); }

[[noreturn]] void usage_error(const std::string& m) {
  std::cerr << "drivesim-daq: " << m << "\n(see drivesim-daq --help)\n";
  std::exit(2);
}

double number(const char* opt, const char* s, double lo, double hi) {
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(s, &end);
  if (end == s || *end || errno || !std::isfinite(v) || v < lo || v > hi) {
    char b[64];
    std::snprintf(b, sizeof b, "%g .. %g", lo, hi);
    usage_error(std::string(opt) + ": '" + s + "' is not a number in " + b);
  }
  return v;
}

timespec to_ts(std::int64_t ns) {
  return timespec{static_cast<time_t>(ns / 1'000'000'000), static_cast<long>(ns % 1'000'000'000)};
}

const char* state_name(pd::DaqState s) {
  switch (s) {
    case pd::DaqState::kDisabled:
      return "disabled";
    case pd::DaqState::kEnabled:
      return "enabled";
    case pd::DaqState::kFault:
      return "fault";
    case pd::DaqState::kWatchdogHold:
      return "watchdog hold";
  }
  return "?";
}

// Latencies in 1 µs bins up to 20 ms (the last bin collects the rest); allocated once.
class LatencyBins {
 public:
  LatencyBins() : bins_(kBins, 0) {}
  void add(std::int64_t ns) noexcept {
    const std::int64_t us = std::clamp<std::int64_t>(ns / 1000, 0, kBins - 1);
    ++bins_[static_cast<std::size_t>(us)];
    ++n_;
    max_ = std::max(max_, ns);
  }
  // "p50 … µs, p99 … µs, max … µs (n)" or "none".
  std::string summary() const {
    if (n_ == 0) return "none";
    char b[128];
    std::snprintf(b, sizeof b, "p50 %lld µs, p99 %lld µs, max %.0f µs (%llu)", quantile(0.5),
                  quantile(0.99), 1e-3 * static_cast<double>(max_),
                  static_cast<unsigned long long>(n_));
    return b;
  }

 private:
  long long quantile(double q) const {
    const auto want = static_cast<std::uint64_t>(std::ceil(q * static_cast<double>(n_)));
    std::uint64_t acc = 0;
    for (std::size_t i = 0; i < bins_.size(); ++i) {
      acc += bins_[i];
      if (acc >= want) return static_cast<long long>(i);
    }
    return kBins - 1;
  }
  static constexpr std::int64_t kBins = 20'000;
  std::vector<std::uint32_t> bins_;
  std::uint64_t n_ = 0;
  std::int64_t max_ = 0;
};

}  // namespace

int main(int argc, char** argv) {
  enum { kInstance = 256, kWait, kRtPriority, kClearFaults, kPhase, kVersionOpt };
  static const option longopts[] = {{"config", required_argument, nullptr, 'c'},
                                    {"instance", required_argument, nullptr, kInstance},
                                    {"wait", required_argument, nullptr, kWait},
                                    {"duration", required_argument, nullptr, 'd'},
                                    {"rt-priority", required_argument, nullptr, kRtPriority},
                                    {"clear-faults", no_argument, nullptr, kClearFaults},
                                    {"phase-us", required_argument, nullptr, kPhase},
                                    {"quiet", no_argument, nullptr, 'q'},
                                    {"help", no_argument, nullptr, 'h'},
                                    {"version", no_argument, nullptr, kVersionOpt},
                                    {nullptr, 0, nullptr, 0}};
  std::optional<fs::path> config_file;
  std::string instance = "default";
  double wait_s = 10;
  std::optional<double> duration_s;
  int rt_priority = 0;
  std::int64_t phase_ns = 300'000;
  bool clear_faults = false, quiet = false;
  opterr = 0;
  int c;
  while ((c = getopt_long(argc, argv, ":c:d:qh", longopts, nullptr)) != -1) {
    switch (c) {
      case 'c':
        config_file = optarg;
        break;
      case kInstance:
        instance = optarg;
        if (!config::valid_instance_name(instance))
          usage_error("--instance: invalid name '" + instance + "'");
        break;
      case kWait:
        wait_s = number("--wait", optarg, 0, 3600);
        break;
      case 'd':
        duration_s = number("--duration", optarg, 0, 1e7);
        break;
      case kRtPriority:
        rt_priority = static_cast<int>(number("--rt-priority", optarg, 1, 99));
        break;
      case kClearFaults:
        clear_faults = true;
        break;
      case kPhase:
        phase_ns = static_cast<std::int64_t>(number("--phase-us", optarg, 0, 900) * 1e3);
        break;
      case 'q':
        quiet = true;
        break;
      case 'h':
        std::cout << kUsage;
        return 0;
      case kVersionOpt:
        std::cout << "drivesim-daq " << kVersion << "\n";
        return 0;
      case ':':
        usage_error(std::string("option '") + argv[optind - 1] + "' needs a value");
      default:
        usage_error(std::string("unknown option '") + argv[optind - 1] + "'");
    }
  }
  if (optind < argc) usage_error(std::string("unexpected argument '") + argv[optind] + "'");

  // ---- configure -------------------------------------------------------------------------------
  const fs::path file = config_file ? *config_file : config::find_shipped_file("config/daq/sim.toml");
  can::BusSettings bus_settings;
  daq::CylinderAreas areas;
  fs::path platform;
  try {
    const config::Document doc = config::Document::load(file);
    config::TableReader root(doc);
    config::TableReader d = root.table("daq");
    platform = d.path("platform");
    d.finish();
    config::TableReader b = root.table("bus");
    bus_settings = can::read_bus_settings(b);
    b.finish();
    root.finish();
    const motion::MotionChainModel m = motion::load_motion_chain(platform);
    areas.cap_m2 = motion::cap_area_m2(m.actuation.actuator);
    areas.rod_m2 = motion::rod_area_m2(m.actuation.actuator);
  } catch (const std::exception& e) {
    std::cerr << "drivesim-daq: " << e.what() << "\n";
    return 2;
  }
  std::string err;
  std::unique_ptr<can::Bus> bus = can::open_bus(bus_settings, &err);
  if (!bus) {
    std::cerr << "drivesim-daq: " << err << "\n";
    return 1;
  }
  static const can::Filter kFilters[] = {{pd::kFaultId, 0x7FF},
                                         {pd::kPositionId0, 0x7FE},
                                         {pd::kPressureAId0, 0x7FC},
                                         {pd::kStatusId, 0x7FF}};
  if (!bus->set_filters(kFilters)) std::cerr << "drivesim-daq: the bus refused the filters\n";

  std::optional<shm::Segment> seg;
  try {
    seg.emplace(nonrt::attach_core(instance, wait_s, !quiet));
  } catch (const std::exception& e) {
    std::cerr << "drivesim-daq: " << e.what() << "\n";
    return 1;
  }
  shm::CoreSegment& core = seg->as<shm::CoreSegment>();

  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);

  bool rt = false;
  if (rt_priority > 0) {
    sched_param sp{};
    sp.sched_priority = rt_priority;
    const int e = sched_setscheduler(0, SCHED_FIFO, &sp) == 0 ? 0 : errno;
    const int le = mlockall(MCL_CURRENT | MCL_FUTURE) == 0 ? 0 : errno;
    rt = e == 0;
    if (e != 0)
      std::cerr << "drivesim-daq: SCHED_FIFO priority " << rt_priority << " refused ("
                << std::strerror(e) << "): running SCHED_OTHER, timing not guaranteed\n";
    if (le != 0) std::cerr << "drivesim-daq: mlockall refused (" << std::strerror(le) << ")\n";
  }
  if (!quiet)
    std::cerr << "drivesim-daq: instance '" << instance << "', bus "
              << (bus_settings.backend == can::BusBackend::kSocketCan
                      ? "socketcan " + bus_settings.interface
                      : "sim " + bus_settings.socket_path + " -> " + bus_settings.peer_path)
              << ", platform " << platform.string() << ", " << (rt ? "SCHED_FIFO" : "SCHED_OTHER")
              << "\n";

  // ---- loop ------------------------------------------------------------------------------------
  daq::CommandEncoder enc;
  daq::FeedbackAssembler fba(areas);
  constexpr std::int64_t kPeriod = pd::kCyclePeriodNs;
  constexpr std::int64_t kAnswerWait = 700'000;  // how long a cycle waits for the DAQ's answer
  const std::int64_t start = rt::monotonic_ns();
  const std::int64_t end =
      duration_s ? start + static_cast<std::int64_t>(*duration_s * 1e9) : INT64_MAX;
  std::int64_t next = start;
  std::uint64_t cycles = 0, overruns = 0, core_idle = 0, commands_sent = 0, send_failed = 0;
  std::uint64_t fb_seq = 0, rx_closed = 0, no_answer = 0, late_cycles = 0, late_samples = 0;
  std::int64_t max_late = 0, sent_ns = 0;
  LatencyBins tick_to_bus, round_trip;
  std::uint64_t last_cmd_seq = 0;
  std::int64_t last_enable_ns = INT64_MIN / 2;
  bool cleared = false, core_gone = false, aligned = false, was_late = false;
  std::optional<pd::DaqState> shown_state;
  std::uint16_t shown_faults = 0;
  bool shown_link = false;
  std::int64_t last_report = start;
  // Publishes a complete sample if one is ready; its time, 0 if none.
  const auto publish = [&]() -> std::int64_t {
    shm::ActuatorFeedback fb{};
    if (!fba.take(fb, rt::monotonic_ns())) return 0;
    fb.seq = ++fb_seq;
    core.actuator_feedback.store(fb);
    return fb.time_ns;
  };
  const auto send = [&](const can::Frame& f) {
    if (bus->send(f) != can::IoStatus::kOk) ++send_failed;
  };
  const auto receive_into = [&](std::int64_t timeout_ns) {
    can::Frame f;
    const can::IoStatus s = bus->receive(f, timeout_ns);
    if (s == can::IoStatus::kOk) {
      fba.accept(f, rt::monotonic_ns());
    } else if (s == can::IoStatus::kClosed) {
      ++rx_closed;
    }
    return s;
  };

  while (!g_stop.load()) {
    next += kPeriod;
    std::int64_t now = rt::monotonic_ns();
    if (now - next > 10 * kPeriod) {  // far behind (suspended, overloaded): restart the grid
      overruns += static_cast<std::uint64_t>((now - next) / kPeriod);
      next = now;
      aligned = false;
    }
    // Onto the core's grid (its first deadline and period, once it publishes them).
    const std::int64_t core_start = core.status.start_time_ns.load(std::memory_order_relaxed);
    const std::int64_t core_period = core.status.period_ns.load(std::memory_order_relaxed);
    if (!aligned && core_start > 0 && core_period == kPeriod) {
      const std::int64_t k = (now - core_start - phase_ns) / kPeriod + 1;
      next = core_start + k * kPeriod + phase_ns;
      aligned = true;
    }
    const timespec ts = to_ts(next);
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR &&
           !g_stop.load()) {
    }
    if (g_stop.load()) break;
    now = rt::monotonic_ns();
    if (now >= end) break;
    ++cycles;
    const std::int64_t late = now - next;
    max_late = std::max(max_late, late);
    if (late > kPeriod) ++late_cycles;
    // A stall worth a line (the core's feedback timeout is of this order): once per run of
    // late cycles, at its start.
    if (late > pd::kFeedbackTimeoutNs && !was_late)
      std::printf("drivesim-daq: %.3f s: cycle woke %.3f ms late\n",
                  1e-9 * static_cast<double>(now - start), 1e-6 * static_cast<double>(late));
    was_late = late > kPeriod;
    // What arrived since the last cycle; a sample completed by it is a late answer to the last
    // cycle's pair: published now, so that the wait below is for this cycle's answer.
    while (receive_into(0) == can::IoStatus::kOk) {
    }
    if (publish()) ++late_samples;
    // The core: stopped or gone ends the bridge (a syscall: every 100 cycles).
    if (cycles % 100 == 0 && !nonrt::core_running(*seg)) {
      core_gone = true;
      break;
    }
    shm::ActuatorCommand cmd{};
    if (core.actuator_command.load(cmd, 8) == shm::ReadStatus::kOk && cmd.seq != last_cmd_seq) {
      last_cmd_seq = cmd.seq;
      std::array<can::Frame, 2> frames;
      enc.encode(cmd, true, frames);
      send(frames[0]);
      send(frames[1]);
      ++commands_sent;
      sent_ns = rt::monotonic_ns();
      // From the core's deadline of that tick (its sim time is deadline − first deadline +
      // period) to the frames handed to the bus.
      const std::int64_t core_start_ns = core.status.start_time_ns.load(std::memory_order_relaxed);
      if (core_start_ns > 0) tick_to_bus.add(sent_ns - (core_start_ns + cmd.time_ns - kPeriod));
    } else {
      sent_ns = 0;
      ++core_idle;  // no new tick from the core: nothing sent, the DAQ's heartbeat pauses
    }
    // Enabling, and clearing faults when told to.
    const bool have_status = fba.have_status();
    const pd::StatusFrame& st = fba.last_status();
    if (now - last_enable_ns >= 100'000'000) {
      if (have_status && clear_faults && !cleared &&
          (st.state == pd::DaqState::kFault || st.state == pd::DaqState::kWatchdogHold ||
           st.faults != 0)) {
        send(enc.control(pd::DaqCommand::kClearFaults));
        cleared = true;
        last_enable_ns = now;
      } else if (!have_status || st.state == pd::DaqState::kDisabled) {
        send(enc.control(pd::DaqCommand::kEnable));
        last_enable_ns = now;
      }
    }
    // The DAQ's answer to this cycle.
    // (from the cycle's deadline: a late cycle does not wait, it catches up)
    const std::int64_t answer_by = next + kAnswerWait;
    while (!fba.sample_ready()) {
      const std::int64_t left = answer_by - rt::monotonic_ns();
      if (left <= 0) break;
      const can::IoStatus s = receive_into(left);
      if (s != can::IoStatus::kOk && s != can::IoStatus::kTimeout) break;
    }
    if (const std::int64_t t = publish(); t > 0) {
      // The DAQ's answer to this cycle's pair: command frames sent → feedback in the slot.
      if (sent_ns > 0) round_trip.add(t - sent_ns);
    } else {
      ++no_answer;
    }

    // ---- reporting (state changes at once, counters every 5 s unless quiet) ----
    const bool link = now - fba.last_position_ns() <= pd::kFeedbackTimeoutNs && fb_seq > 0;
    if (link != shown_link) {
      std::printf("drivesim-daq: %.3f s: DAQ feedback %s\n",
                  1e-9 * static_cast<double>(now - start), link ? "up" : "lost");
      shown_link = link;
    }
    if (have_status && (!shown_state || *shown_state != st.state || shown_faults != st.faults)) {
      std::printf("drivesim-daq: %.3f s: DAQ %s, faults 0x%04x\n",
                  1e-9 * static_cast<double>(now - start), state_name(st.state), st.faults);
      shown_state = st.state;
      shown_faults = st.faults;
    }
    if (!quiet && now - last_report >= 5'000'000'000) {
      fba.update_counter_totals();
      const daq::FeedbackCounters& n = fba.counters();
      std::printf(
          "drivesim-daq: %.0f s: sent %llu, samples %llu, stale %llu, refused %llu, "
          "gaps %llu\n",
          1e-9 * static_cast<double>(now - start), static_cast<unsigned long long>(commands_sent),
          static_cast<unsigned long long>(n.samples), static_cast<unsigned long long>(n.stale),
          static_cast<unsigned long long>(n.refused), static_cast<unsigned long long>(n.gaps));
      last_report = now;
    }
    std::fflush(stdout);
  }

  // ---- summary ---------------------------------------------------------------------------------
  fba.update_counter_totals();
  const daq::FeedbackCounters& n = fba.counters();
  const can::BusStatus bs = bus->status();
  const double run_s = 1e-9 * static_cast<double>(rt::monotonic_ns() - start);
  std::printf(
      "drivesim-daq: stopped (%s) after %.3f s, %llu cycles (%llu woke over 1 ms late, latest "
      "%.3f ms; %llu overruns)\n"
      "  to the DAQ:   %llu command pairs (%llu cycles without a new core tick), %llu refused "
      "commands, %llu control frames, %llu frames not sent\n"
      "  from the DAQ: %llu samples published (%llu cycles without an answer in time, %llu late "
      "answers published at the next cycle), frames: %llu position, "
      "%llu pressure, %llu status, %llu fault; refused: %llu stale, %llu invalid, %llu unknown "
      "id; %llu position gaps (%llu lost), %llu incomplete\n"
      "  bus: tx %llu, rx %llu, tx dropped %llu, rx dropped %llu, rx invalid %llu, state %s\n"
      "  latency: core tick deadline -> valve frames on the bus %s; valve frames -> feedback "
      "published %s\n",
      g_stop.load() ? "signal"
      : core_gone   ? "the core stopped"
                    : "duration",
      run_s, static_cast<unsigned long long>(cycles), static_cast<unsigned long long>(late_cycles),
      1e-6 * static_cast<double>(max_late), static_cast<unsigned long long>(overruns),
      static_cast<unsigned long long>(commands_sent), static_cast<unsigned long long>(core_idle),
      static_cast<unsigned long long>(enc.counters().refused),
      static_cast<unsigned long long>(enc.counters().controls),
      static_cast<unsigned long long>(send_failed), static_cast<unsigned long long>(n.samples),
      static_cast<unsigned long long>(no_answer), static_cast<unsigned long long>(late_samples),
      static_cast<unsigned long long>(n.position), static_cast<unsigned long long>(n.pressure),
      static_cast<unsigned long long>(n.status), static_cast<unsigned long long>(n.fault),
      static_cast<unsigned long long>(n.stale), static_cast<unsigned long long>(n.refused),
      static_cast<unsigned long long>(n.unknown), static_cast<unsigned long long>(n.gaps),
      static_cast<unsigned long long>(n.lost), static_cast<unsigned long long>(n.incomplete),
      static_cast<unsigned long long>(bs.tx_frames), static_cast<unsigned long long>(bs.rx_frames),
      static_cast<unsigned long long>(bs.tx_dropped),
      static_cast<unsigned long long>(bs.rx_dropped),
      static_cast<unsigned long long>(bs.rx_invalid), can::to_string(bs.state),
      tick_to_bus.summary().c_str(), round_trip.summary().c_str());
  (void)rx_closed;
  return 0;
}
