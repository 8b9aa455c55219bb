// drivesim-rig-sim: the servo DAQ and the hydraulic motion platform in software, on the far side
// of the CAN bus from drivesim-daq (docs/daq.md): the amplifiers' own watchdog (valves closed
// when the commands stop) and six actuator models carrying the payload (motion::RigPlant) at 1 kHz,
// behind the protocol of docs/protocols/daq.md.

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

#include "drivesim/can/open_bus.hpp"
#include "drivesim/config/reader.hpp"
#include "drivesim/config/rig.hpp"
#include "drivesim/motion/motion_chain.hpp"
#include "drivesim/nonrt/cli_number.hpp"
#include "drivesim/rig_sim/sim_daq.hpp"
#include "drivesim/rt/clock.hpp"
#include "drivesim/version.hpp"

namespace {

namespace fs = std::filesystem;
using namespace drivesim;
namespace pd = protocol::daq;

constexpr const char* kUsage =
    R"(usage: drivesim-rig-sim [--config FILE] [options]

The simulated servo DAQ and hydraulic motion platform (docs/daq.md), on the CAN bus of the
rig-sim file ([bus]; normally the simulated bus to drivesim-daq). Each cycle it
  * decodes the host's ValveCommand pairs and Control frames (stale counters refused, counted);
  * runs the amplifiers' watchdog: while the host's command counter advances the valve
    commands go to the valves (nulled until a Control enable, and while the host clears the
    enable flag); when it stops advancing for command_timeout_ms (50 ms) the valves close and
    the platform holds, settling slowly by leakage (state "watchdog hold", fault bit 2), until
    a Control clear faults (parking after a lost core is drivesim-daq's job, not this one's);
  * steps the six actuator models carrying the payload ([actuators], [payload]) and sends the
    Position frames (every cycle), Pressure frames (chamber a on even, b on odd counters),
    Status (every 10th cycle and on a fault) and Fault frames (on each new fault).
A cycle runs when the host's pair completes (so feedback follows a command within
microseconds), else on its own 1 kHz clock (an absolute CLOCK_MONOTONIC grid; the first own step
2 ms after the last pair); the plant steps the elapsed time. It prints a status line every second (unless
--quiet) and at once on a state change (enabled, watchdog hold), and a summary at exit
(SIGINT/SIGTERM or --duration).

rig-sim file (config/daq/*.toml):
  [rig_sim]  platform = "../platform/seed_6dof.toml"  # relative to the file
             start = "end_stops"                       # or "neutral"
             command_timeout_ms = 50                   # the watchdog (1 .. 1000)
  [bus]      backend = "sim", socket = "/abs/path", peer = "/abs/path" (+ injection keys)
             | backend = "socketcan", interface = "vcan0"

options:
  -c, --config FILE      the rig-sim file (default: config/daq/rig_sim.toml in the working
                         directory, else beside the build, else PREFIX/share/drivesim/...)
      --start WHERE      end-stops (resting on the lower end stops, powered down) or neutral
                         (default: the file's start)
  -d, --duration S       stop after S seconds (default: until SIGINT/SIGTERM)
      --rt-priority N    SCHED_FIFO priority N (1 .. 99) with mlockall; if refused, say so and
                         continue SCHED_OTHER (default: SCHED_OTHER)
      --trace FILE       write every cycle as CSV: t_s, state (0 disabled, 1 enabled, 3 watchdog
                         hold), len_1_m … len_6_m, vel_1_mps … vel_6_mps, valve_1 … valve_6
                         (what the valves got; the trace of a watchdog drill)
  -q, --quiet            no per-second status lines (state changes and the summary remain)
  -h, --help             this text
      --version          print the version

exit status: 0 ok, 1 runtime failure (bus cannot be opened), 2 bad usage or rig-sim file
)";

std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) { g_stop.store(true); }

[[noreturn]] void usage_error(const std::string& m) {
  std::cerr << "drivesim-rig-sim: " << m << "\n(see drivesim-rig-sim --help)\n";
  std::exit(2);
}

double number(const char* opt, const char* s, double lo, double hi) {
  if (const auto v = nonrt::parse_number(s, lo, hi)) return *v;
  usage_error(std::string(opt) + ": '" + s + "' is not a number in " + nonrt::range_text(lo, hi));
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

}  // namespace

int main(int argc, char** argv) {
  enum { kStart = 256, kRtPriority, kTrace, kVersionOpt };
  static const option longopts[] = {{"config", required_argument, nullptr, 'c'},
                                    {"start", required_argument, nullptr, kStart},
                                    {"duration", required_argument, nullptr, 'd'},
                                    {"rt-priority", required_argument, nullptr, kRtPriority},
                                    {"trace", required_argument, nullptr, kTrace},
                                    {"quiet", no_argument, nullptr, 'q'},
                                    {"help", no_argument, nullptr, 'h'},
                                    {"version", no_argument, nullptr, kVersionOpt},
                                    {nullptr, 0, nullptr, 0}};
  std::optional<fs::path> config_file;
  std::optional<std::string> start_opt;
  std::optional<double> duration_s;
  std::optional<std::string> trace_path;
  int rt_priority = 0;
  bool quiet = false;
  opterr = 0;
  int c;
  while ((c = getopt_long(argc, argv, ":c:d:qh", longopts, nullptr)) != -1) {
    switch (c) {
      case 'c':
        config_file = optarg;
        break;
      case kStart:
        start_opt = optarg;
        if (*start_opt != "end-stops" && *start_opt != "neutral")
          usage_error("--start: '" + *start_opt + "' is not end-stops or neutral");
        break;
      case 'd':
        duration_s = number("--duration", optarg, 0, 1e7);
        break;
      case kRtPriority:
        rt_priority = static_cast<int>(number("--rt-priority", optarg, 1, 99));
        break;
      case kTrace:
        trace_path = optarg;
        break;
      case 'q':
        quiet = true;
        break;
      case 'h':
        std::cout << kUsage;
        return 0;
      case kVersionOpt:
        std::cout << "drivesim-rig-sim " << kVersion << "\n";
        return 0;
      case ':':
        usage_error(std::string("option '") + argv[optind - 1] + "' needs a value");
      default:
        usage_error(std::string("unknown option '") + argv[optind - 1] + "'");
    }
  }
  if (optind < argc) usage_error(std::string("unexpected argument '") + argv[optind] + "'");

  const fs::path file =
      config_file ? *config_file : config::find_shipped_file("config/daq/rig_sim.toml");
  can::BusSettings bus_settings;
  fs::path platform;
  bool at_neutral = false;
  double command_timeout_s = 0.05;
  std::unique_ptr<motion::MotionChainModel> model;
  try {
    const config::Document doc = config::Document::load(file);
    config::TableReader root(doc);
    config::TableReader r = root.table("rig_sim");
    platform = r.path("platform");
    at_neutral = r.choice("start", {"end_stops", "neutral"}, "end_stops") == "neutral";
    command_timeout_s = 1e-3 * r.number("command_timeout_ms", {1, 1000}, "ms", 50);
    r.finish();
    config::TableReader b = root.table("bus");
    bus_settings = can::read_bus_settings(b);
    b.finish();
    root.finish();
    model = std::make_unique<motion::MotionChainModel>(motion::load_motion_chain(platform));
  } catch (const std::exception& e) {
    std::cerr << "drivesim-rig-sim: " << e.what() << "\n";
    return 2;
  }
  if (start_opt) at_neutral = *start_opt == "neutral";
  std::string err;
  std::unique_ptr<can::Bus> bus = can::open_bus(bus_settings, &err);
  if (!bus) {
    std::cerr << "drivesim-rig-sim: " << err << "\n";
    return 1;
  }
  std::FILE* trace = nullptr;
  if (trace_path) {
    trace = std::fopen(trace_path->c_str(), "w");
    if (!trace) {
      std::cerr << "drivesim-rig-sim: --trace " << *trace_path << ": " << std::strerror(errno)
                << "\n";
      return 1;
    }
    std::fputs("t_s,state", trace);
    for (const char* k : {"len_%d_m", "vel_%d_mps", "valve_%d"})
      for (int i = 1; i <= 6; ++i) {
        char b[24];
        std::snprintf(b, sizeof b, k, i);
        std::fprintf(trace, ",%s", b);
      }
    std::fputc('\n', trace);
  }
  static const can::Filter kFilters[] = {{pd::kControlId, 0x7FF}, {pd::kValveCommandId0, 0x7FE}};
  if (!bus->set_filters(kFilters)) std::cerr << "drivesim-rig-sim: the bus refused the filters\n";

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
      std::cerr << "drivesim-rig-sim: SCHED_FIFO priority " << rt_priority << " refused ("
                << std::strerror(e) << "): running SCHED_OTHER, timing not guaranteed\n";
    if (le != 0) std::cerr << "drivesim-rig-sim: mlockall refused (" << std::strerror(le) << ")\n";
  }

  const motion::MotionChainModel& m = *model;
  rig_sim::SimulatedDaq daq(m, at_neutral ? m.neutral_lengths_m : motion::rest_on_end_stops(m),
                            command_timeout_s);
  std::printf("drivesim-rig-sim: platform %s, starting %s, watchdog %.0f ms, bus %s, %s\n",
              platform.string().c_str(),
              at_neutral ? "parked at neutral" : "resting on the lower end stops",
              command_timeout_s * 1e3,
              (bus_settings.backend == can::BusBackend::kSocketCan
                   ? "socketcan " + bus_settings.interface
                   : "sim " + bus_settings.socket_path + " -> " + bus_settings.peer_path)
                  .c_str(),
              rt ? "SCHED_FIFO" : "SCHED_OTHER");
  std::fflush(stdout);

  const std::int64_t start = rt::monotonic_ns();
  const std::int64_t end =
      duration_s ? start + static_cast<std::int64_t>(*duration_s * 1e9) : INT64_MAX;
  std::int64_t last_step = start;
  std::uint64_t send_failed = 0, self_paced = 0, rx_closed = 0;
  std::array<can::Frame, rig_sim::kMaxFramesPerCycle> out{};
  pd::DaqState shown_state = daq.state();
  std::int64_t last_line = start;
  double max_speed = 0;
  // While the watchdog holds: the lengths when it closed the valves, the largest drift since and
  // the fastest strut (the closed valves' settling).
  motion::ActuatorArray hold_start{};
  double hold_drift = 0, hold_speed = 0;
  const auto t_of = [&](std::int64_t ns) { return 1e-9 * static_cast<double>(ns - start); };
  const auto line = [&](const char* what, std::int64_t now) {
    double mean = 0;
    for (int i = 0; i < motion::kActuatorCount; ++i) mean += daq.plant().out[i].length_m;
    mean /= motion::kActuatorCount;
    std::printf(
        "drivesim-rig-sim: %8.3f s %s: %s, mean strut %.4f m, %.1f mm from neutral, "
        "%llu command pairs (%llu stale)\n",
        t_of(now), what, state_name(daq.state()), mean, daq.neutral_error_m() * 1e3,
        static_cast<unsigned long long>(daq.counters().command_pairs),
        static_cast<unsigned long long>(daq.counters().stale));
    std::fflush(stdout);
  };
  const auto do_step = [&](std::int64_t now) {
    const double dt = std::clamp(1e-9 * static_cast<double>(now - last_step), 2e-4, 5e-3);
    last_step = now;
    const std::size_t n = daq.step(t_of(now), dt, out);
    for (std::size_t i = 0; i < n; ++i)
      if (bus->send(out[i]) != can::IoStatus::kOk) ++send_failed;
    for (int i = 0; i < motion::kActuatorCount; ++i)
      max_speed = std::max(max_speed, std::abs(daq.plant().out[i].velocity_mps));
    if (trace) {
      std::fprintf(trace, "%.6f,%d", t_of(now), static_cast<int>(daq.state()));
      for (int i = 0; i < motion::kActuatorCount; ++i)
        std::fprintf(trace, ",%.6f", daq.plant().out[i].length_m);
      for (int i = 0; i < motion::kActuatorCount; ++i)
        std::fprintf(trace, ",%.5f", daq.plant().out[i].velocity_mps);
      for (int i = 0; i < motion::kActuatorCount; ++i)
        std::fprintf(trace, ",%.5f", daq.valve_command()[i]);
      std::fputc('\n', trace);
    }
    if (daq.state() != shown_state) {
      if (daq.holding())
        for (int i = 0; i < motion::kActuatorCount; ++i)
          hold_start[i] = daq.plant().out[i].length_m;
      line(daq.holding() ? "watchdog: commands stopped, valves closed, holding" : "state", now);
      shown_state = daq.state();
    }
    if (daq.holding())
      for (int i = 0; i < motion::kActuatorCount; ++i) {
        hold_drift = std::max(hold_drift, std::abs(daq.plant().out[i].length_m - hold_start[i]));
        hold_speed = std::max(hold_speed, std::abs(daq.plant().out[i].velocity_mps));
      }
    if (!quiet && now - last_line >= 1'000'000'000) {
      line("status", now);
      last_line = now;
    }
  };

  // The own clock: an absolute 1 ms grid while commands are absent; a step on a command pair
  // puts the next own step 2 ms after it (the host's next pair normally comes first).
  std::int64_t due = start + pd::kCyclePeriodNs;
  while (!g_stop.load()) {
    std::int64_t now = rt::monotonic_ns();
    if (now >= end) break;
    if (now >= due) {
      ++self_paced;
      do_step(now);
      due += pd::kCyclePeriodNs;
      if (now - due > 10 * pd::kCyclePeriodNs) due = now + pd::kCyclePeriodNs;  // far behind
      continue;
    }
    can::Frame f;
    const can::IoStatus s = bus->receive(f, due - now);
    if (s == can::IoStatus::kOk) {
      now = rt::monotonic_ns();
      if (daq.accept(f, t_of(now))) {
        do_step(now);
        due = now + 2 * pd::kCyclePeriodNs;
      }
    } else if (s != can::IoStatus::kTimeout) {
      ++rx_closed;
      const timespec ts{0, 1'000'000};
      nanosleep(&ts, nullptr);
    }
  }

  if (trace) std::fclose(trace);
  const rig_sim::SimDaqCounters& n = daq.counters();
  const can::BusStatus bs = bus->status();
  const std::int64_t now = rt::monotonic_ns();
  std::string hold_line;
  if (daq.holding()) {
    char b[200];
    std::snprintf(b, sizeof b,
                  "  watchdog hold for %.3f s: valves closed, struts moved up to %.3f mm since "
                  "(fastest %.3f mm/s)\n",
                  t_of(now) - daq.hold_since_s(), hold_drift * 1e3, hold_speed * 1e3);
    hold_line = b;
  }
  std::printf(
      "drivesim-rig-sim: stopped (%s) after %.3f s: %s, %.2f mm from neutral, fastest strut "
      "%.3f m/s\n"
      "%s"
      "  cycles %llu (%llu on its own clock), command pairs %llu, valve frames %llu, control %llu;"
      " refused: %llu stale, %llu invalid, %llu unknown id, %llu incomplete pairs\n"
      "  frames sent %llu (%llu not sent), bus rx %llu, rx invalid %llu, receive errors %llu\n",
      g_stop.load() ? "signal" : "duration", t_of(now), state_name(daq.state()),
      daq.neutral_error_m() * 1e3, max_speed, hold_line.c_str(),
      static_cast<unsigned long long>(n.cycles), static_cast<unsigned long long>(self_paced),
      static_cast<unsigned long long>(n.command_pairs),
      static_cast<unsigned long long>(n.valve_frames), static_cast<unsigned long long>(n.controls),
      static_cast<unsigned long long>(n.stale), static_cast<unsigned long long>(n.refused),
      static_cast<unsigned long long>(n.unknown), static_cast<unsigned long long>(n.incomplete),
      static_cast<unsigned long long>(n.frames_out - send_failed),
      static_cast<unsigned long long>(send_failed), static_cast<unsigned long long>(bs.rx_frames),
      static_cast<unsigned long long>(bs.rx_invalid), static_cast<unsigned long long>(rx_closed));
  return 0;
}
