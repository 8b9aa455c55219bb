// drivesim-core: the real-time core process. Configure (parse, validate, allocate, lock, map),
// then run the 1 kHz loop on a SCHED_FIFO thread until stopped, then report.

#include <getopt.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <sstream>
#include <string>

#include "drivesim/config/reader.hpp"
#include "drivesim/config/rig.hpp"
#include "drivesim/core/batch.hpp"
#include "drivesim/core/pipeline.hpp"
#include "drivesim/driver/scenario.hpp"
#include "drivesim/driver/virtual_driver.hpp"
#include "drivesim/latency/report.hpp"
#include "drivesim/launch/notify.hpp"
#include "drivesim/nonrt/core_attach.hpp"
#include "drivesim/rt/clock.hpp"
#include "drivesim/rt/loop.hpp"
#include "drivesim/rt/rt_setup.hpp"
#include "drivesim/shm/core_segment.hpp"
#include "drivesim/shm/operator_link.hpp"
#include "drivesim/version.hpp"

namespace {

namespace fs = std::filesystem;
using namespace drivesim;

constexpr const char* kUsage = R"(usage: drivesim-core [options]

The drivesim real-time core: runs the driver-input → vehicle-model → state pipeline at the
thread table's period (1 kHz by default) on a SCHED_FIFO thread, publishing vehicle state and
telemetry in shared memory (/dev/shm/drivesim.<instance>.core). Stop it with SIGINT or SIGTERM.

options:
  -c, --config FILE        rig file (default: $DRIVESIM_CONFIG, else config/rig.toml in the
                           working directory, else the one beside the build)
      --instance NAME      instance name (default: rig.instance); peers attach by this name
  -d, --duration S         stop after S seconds (default: run until signalled)
      --require-rt         refuse to start unless every real-time step succeeds (the rig's
                           setting; also rt.require_rt in the rig file)
      --priority N         override the thread table's SCHED_FIFO priority (1-99)
      --cpu N              override the thread table's CPU (-1: not pinned)
      --period-us N        override the thread table's period [µs]
      --rig simulated|daq  override [motion] rig: the hydraulic rig simulated in this process,
                           or the actuators behind drivesim-daq (real or drivesim-rig-sim)
      --feedback-timeout-ms N  override [motion] feedback_timeout_ms (the DAQ link; 1-1000)
      --histogram-out FILE write the latency histograms at exit (cyclictest format; read it
                           with `drivesim latency-report FILE`)
      --stepped            batch run: virtual time (no sleeping, as fast as the CPU allows,
                           deterministic), the scenario's scripted driver in-process
      --scenario FILE      the scenario: its road and start state (and, with --stepped, its
                           driver) (default: rig.scenario)
      --telemetry-csv FILE with --stepped: write every tick's telemetry as CSV
      --fault KIND@T       with --stepped: inject a fault at T seconds: nan, core-stall,
                           feedback-loss or estop (the motion supervisor parks the platform)
      --check              load and validate the configuration, print it, and exit
  -q, --quiet              only errors
  -h, --help               this text
      --version            print the version

Under a service manager (systemd Type=notify, or `drivesim launch`; $NOTIFY_SOCKET set) it sends
READY=1 once the loop runs, STOPPING=1 when it stops, and, when the manager asks for a watchdog
($WATCHDOG_USEC), WATCHDOG=1 from a non-real-time thread at half the interval, only while the
segment's heartbeat advances: a wedged loop stops the pings and the manager kills the core.

exit status: 0 ok, 1 runtime failure, 2 bad usage or configuration, 3 real-time set-up refused
)";

struct Options {
  std::optional<fs::path> config;
  std::optional<std::string> instance;
  double duration_s = 0;
  bool require_rt = false;
  std::optional<int> priority, cpu;
  std::optional<long> period_us;
  std::optional<bool> rig_through_daq;
  std::optional<long> feedback_timeout_ms;
  std::optional<fs::path> histogram_out;
  bool stepped = false;
  std::optional<fs::path> scenario;
  std::optional<fs::path> telemetry_csv;
  std::optional<core::FaultInjection> fault;
  bool check = false;
  bool quiet = false;
};

[[noreturn]] void usage_error(const std::string& msg) {
  std::cerr << "drivesim-core: " << msg << "\n(see drivesim-core --help)\n";
  std::exit(2);
}

long parse_long(const char* s, const char* opt, long lo, long hi) {
  char* end = nullptr;
  errno = 0;
  const long v = std::strtol(s, &end, 10);
  if (errno || end == s || *end) usage_error(std::string(opt) + ": '" + s + "' is not an integer");
  if (v < lo || v > hi) {
    usage_error(std::string(opt) + ": " + s + " is outside " + std::to_string(lo) + "…" +
                std::to_string(hi));
  }
  return v;
}

Options parse_args(int argc, char** argv) {
  enum { kInstance = 256, kRequireRt, kPriority, kCpu, kPeriod, kHistOut, kStepped, kScenario,
         kCsv, kCheck, kVersionOpt, kFault, kRig, kFeedbackTimeout };
  static const option longopts[] = {
      {"config", required_argument, nullptr, 'c'},  {"instance", required_argument, nullptr, kInstance},
      {"duration", required_argument, nullptr, 'd'}, {"require-rt", no_argument, nullptr, kRequireRt},
      {"priority", required_argument, nullptr, kPriority}, {"cpu", required_argument, nullptr, kCpu},
      {"period-us", required_argument, nullptr, kPeriod},
      {"rig", required_argument, nullptr, kRig},
      {"feedback-timeout-ms", required_argument, nullptr, kFeedbackTimeout},
      {"histogram-out", required_argument, nullptr, kHistOut},
      {"stepped", no_argument, nullptr, kStepped}, {"scenario", required_argument, nullptr, kScenario},
      {"telemetry-csv", required_argument, nullptr, kCsv}, {"check", no_argument, nullptr, kCheck},
      {"fault", required_argument, nullptr, kFault},
      {"quiet", no_argument, nullptr, 'q'}, {"help", no_argument, nullptr, 'h'},
      {"version", no_argument, nullptr, kVersionOpt}, {nullptr, 0, nullptr, 0}};
  Options o;
  opterr = 0;
  int c;
  while ((c = getopt_long(argc, argv, ":c:d:qh", longopts, nullptr)) != -1) {
    switch (c) {
      case 'c': o.config = optarg; break;
      case kInstance:
        o.instance = optarg;
        if (!config::valid_instance_name(*o.instance)) {
          usage_error("--instance: '" + *o.instance + "' must be 1-32 characters of A-Z a-z 0-9 _ -");
        }
        break;
      case 'd': {
        char* end = nullptr;
        o.duration_s = std::strtod(optarg, &end);
        if (end == optarg || *end || !(o.duration_s > 0) || !std::isfinite(o.duration_s)) {
          usage_error(std::string("--duration: '") + optarg + "' is not a positive number of seconds");
        }
        break;
      }
      case kRequireRt: o.require_rt = true; break;
      case kPriority: o.priority = static_cast<int>(parse_long(optarg, "--priority", 1, 99)); break;
      case kCpu: o.cpu = static_cast<int>(parse_long(optarg, "--cpu", -1, 1023)); break;
      case kPeriod: o.period_us = parse_long(optarg, "--period-us", 100, 100000); break;
      case kRig:
        if (std::strcmp(optarg, "simulated") == 0)
          o.rig_through_daq = false;
        else if (std::strcmp(optarg, "daq") == 0)
          o.rig_through_daq = true;
        else
          usage_error(std::string("--rig: '") + optarg + "' is not simulated or daq");
        break;
      case kFeedbackTimeout:
        o.feedback_timeout_ms = parse_long(optarg, "--feedback-timeout-ms", 1, 1000);
        break;
      case kHistOut: o.histogram_out = optarg; break;
      case kStepped: o.stepped = true; break;
      case kScenario: o.scenario = optarg; break;
      case kCsv: o.telemetry_csv = optarg; break;
      case kCheck: o.check = true; break;
      case kFault:
        try {
          o.fault = core::parse_fault(optarg);
        } catch (const std::invalid_argument& e) {
          usage_error(std::string("--fault: ") + e.what());
        }
        break;
      case 'q': o.quiet = true; break;
      case 'h': std::cout << kUsage; std::exit(0);
      case kVersionOpt: std::cout << "drivesim-core " << drivesim::kVersion << "\n"; std::exit(0);
      case ':': usage_error(std::string("option ") + argv[optind - 1] + " needs a value");
      default: usage_error(std::string("unknown option ") + argv[optind - 1]);
    }
  }
  if (optind < argc) usage_error(std::string("unexpected argument '") + argv[optind] + "'");
  if (o.telemetry_csv && !o.stepped) {
    usage_error("--telemetry-csv needs --stepped (live runs are recorded by `drivesim record`)");
  }
  if (o.fault && !o.stepped) usage_error("--fault needs --stepped (it injects into batch runs)");
  return o;
}

std::atomic<bool> g_stop{false};

std::string format_seconds(double s) {
  std::ostringstream os;
  os << s;
  return os.str();
}

void write_histograms(const shm::CoreSegment& seg, const std::string& seg_name,
                      const fs::path& file, bool quiet) {
  latency::LatencySnapshot snap = latency::snapshot_from_core(seg);
  snap.source = "drivesim-core " + seg_name;
  std::ofstream out(file);
  out << latency::format_cyclictest(snap);
  out.close();
  if (!out) {
    std::cerr << "drivesim-core: cannot write " << file.string() << ": " << std::strerror(errno) << "\n";
    return;
  }
  if (!quiet) std::cerr << "drivesim-core: latency histograms written to " << file.string() << "\n";
}

void print_summary(const shm::CoreSegment& seg, const core::CoreData& d, bool stepped) {
  const auto& st = seg.status;
  const shm::VehicleState& v = d.last_state;
  std::cerr << "drivesim-core: " << st.ticks.load() << " ticks, " << st.overruns.load()
            << " overruns, " << d.inputs_received << " inputs (" << st.inputs_lost.load()
            << " lost), " << d.input_timeouts << " ticks on safe inputs, " << d.model_faults
            << " model faults; vehicle at x=" << v.x_m << " m y=" << v.y_m << " m, " << v.vx_mps
            << " m/s after " << v.distance_m << " m\n";
  if (d.motion_out.supervisor.latched_cause != motion::FaultCause::kNone || d.daq_out.engaged) {
    std::cerr << "drivesim-core: motion " << motion::to_string(d.motion_out.supervisor.state)
              << ", fault " << motion::to_string(d.motion_out.supervisor.latched_cause) << " at "
              << d.motion_out.supervisor.latched_time_s << " s"
              << (d.daq_out.engaged ? ", the DAQ's watchdog took over" : "") << "\n";
  }
  if (!stepped) std::cerr << latency::format_summary(latency::snapshot_from_core(seg));
}

int run(const Options& opt) {
  const fs::path cfg_path = opt.config ? *opt.config : config::default_rig_path();
  config::RigConfig cfg;
  try {
    cfg = config::load_rig(cfg_path);
  } catch (const config::ConfigError& e) {
    std::cerr << "drivesim-core: configuration refused: " << e.what() << "\n";
    return 2;
  }
  if (opt.instance) cfg.instance = *opt.instance;
  if (opt.priority) cfg.core_thread.priority = *opt.priority;
  if (opt.cpu) cfg.core_thread.cpu = *opt.cpu;
  if (opt.period_us) cfg.core_thread.period_ns = *opt.period_us * 1000;
  if (opt.rig_through_daq) cfg.rig_through_daq = *opt.rig_through_daq;
  if (opt.feedback_timeout_ms) cfg.feedback_timeout_ns = *opt.feedback_timeout_ms * 1000000;
  if (opt.require_rt) cfg.rt.require_rt = true;

  // The scenario gives the road and the start state (and the driver in batch runs).
  std::optional<driver::Scenario> scenario;
  const fs::path sc_file = opt.scenario ? *opt.scenario : cfg.scenario_file;
  if (opt.stepped && sc_file.empty()) {
    std::cerr << "drivesim-core: --stepped needs a scenario (--scenario FILE or rig.scenario)\n";
    return 2;
  }
  if (!sc_file.empty()) {
    try {
      scenario = driver::load_scenario(sc_file);
    } catch (const config::ConfigError& e) {
      std::cerr << "drivesim-core: scenario refused: " << e.what() << "\n";
      return 2;
    }
  }
  core::CoreModel model;
  try {
    model = core::build_core_model(cfg, scenario ? &*scenario : nullptr);
  } catch (const config::ConfigError& e) {
    std::cerr << "drivesim-core: configuration refused: " << e.what() << "\n";
    return 2;
  }

  if (opt.check) {
    std::cout << "rig " << cfg.name << " (" << cfg.file.string() << "), instance " << cfg.instance
              << "\n  core thread: priority " << cfg.core_thread.priority << ", period "
              << cfg.core_thread.period_ns / 1000 << " µs, cpu " << cfg.core_thread.cpu
              << ", stack " << cfg.core_thread.stack_bytes / 1024 << " KiB\n  vehicle: "
              << cfg.vehicle_name << " (" << cfg.vehicle_file.string() << "), model "
              << core::to_string(model.vehicle.kind) << ", predicted understeer gradient "
              << vehicle::understeer_gradient(model.vehicle.single_track) * 9.80665 * 180.0 / M_PI
              << " deg/g\n  motion platform: "
              << (model.motion ? cfg.platform_file.string() : std::string("none"))
              << (model.motion ? (cfg.rig_through_daq
                                      ? ", actuators behind drivesim-daq (feedback timeout " +
                                            std::to_string(cfg.feedback_timeout_ns / 1000000) +
                                            " ms)"
                                      : std::string(", rig simulated in this process"))
                               : std::string())
              << "\n  control loading: ±" << model.vehicle.control_loading.max_torque_nm
              << " N·m, " << model.vehicle.control_loading.slew_nm_per_s << " N·m/s\n"
              << "  scenario: " << (scenario ? scenario->name : std::string("none"))
              << "\n  configuration ok\n";
    return 0;
  }

  if (opt.fault) model.fault = *opt.fault;
  model.motion_start_parked = opt.stepped;  // batch: a rig already homed; live: power-up

  // Real-time process set-up, before any thread or large mapping exists.
  rt::RtReport report;
  std::optional<rt::RtProcess> rtproc;
  if (!opt.stepped) {
    rtproc.emplace(cfg.rt, report);
  }

  const std::string seg_name = shm::core_segment_name(cfg.instance);
  std::optional<shm::Segment> seg;
  try {
    seg.emplace(shm::Segment::create(seg_name, shm::kCoreMagic, shm::kLayoutVersion,
                                     sizeof(shm::CoreSegment)));
  } catch (const shm::SegmentError& e) {
    std::cerr << "drivesim-core: " << e.what() << "\n";
    return 1;
  }
  auto& cs = seg->as<shm::CoreSegment>();
  core::init_core_segment(cs, model.period_ns);
  seg->prefault();
  seg->mark_ready();

  // Signals go to the main thread only (blocked here, inherited by the RT thread).
  sigset_t sigs;
  sigemptyset(&sigs);
  sigaddset(&sigs, SIGINT);
  sigaddset(&sigs, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &sigs, nullptr);

  int rc = 0;
  std::optional<core::CorePipeline> pipe;
  try {
    if (opt.stepped) {
      // Batch run: the scenario's driver pushes into the same input ring the cab would.
      const double duration = opt.duration_s > 0 ? opt.duration_s : scenario->duration_s;
      pipe.emplace(model, cs);
      std::optional<nonrt::TelemetryCsv> csv;
      if (opt.telemetry_csv) csv.emplace(*opt.telemetry_csv);
      // The watchdog follows the pipeline's heartbeat as in live runs (a --fault core-stall
      // freezes it while the batch goes on: the manager then kills the core).
      notify::WatchdogPinger pinger(
          [&cs] { return cs.header.heartbeat.load(std::memory_order_acquire); });
      notify::ready("stepped run of " + scenario->name);
      const core::BatchResult br = core::run_batch(
          *pipe, cs, *scenario, duration, g_stop,
          [&](const shm::TelemetrySample& s, std::uint64_t gap) {
            if (csv) csv->write(s, gap);
          });
      notify::stopping("batch run done");
      if (csv) {
        csv->flush();
        if (!opt.quiet) {
          std::cerr << "drivesim-core: " << csv->rows() << " telemetry rows written to "
                    << opt.telemetry_csv->string() << "\n";
        }
      }
      if (!opt.quiet) {
        std::cerr << "drivesim-core: " << br.sim_s << " s simulated in " << br.wall_s << " s ("
                  << br.realtime_factor() << "× real time)\n";
      }
    } else {
      rt::RtThread thread;
      std::atomic<bool> loop_done{false};
      const std::int64_t period = model.period_ns;
      std::int64_t start_ns = 0;
      rt::LoopStats stats;
      // The console's operator mailbox (optional): mapped by this thread, polled by the loop.
      // Commands from before this core started belong to an earlier run and are ignored.
      shm::OperatorLink operator_link(cfg.instance);
      if (operator_link.refresh() && !opt.quiet)
        std::cerr << "drivesim-core: following the operator's mailbox " << operator_link.name()
                  << "\n";
      shm::OperatorPoller operator_poller(rt::monotonic_ns());
      pipe.emplace(model, cs);
      if (scenario) {
        pipe->init_vehicle(scenario->start.x_m, scenario->start.y_m, scenario->start.yaw_rad,
                           scenario->start.speed_mps, scenario->start.gear);
      }
      const rt::RtReport trep = thread.start(cfg.core_thread, cfg.rt.stack_prefault_bytes, [&] {
        rt::RealtimeClock clock;
        // First deadline on a period boundary a little ahead, after everything is in place.
        start_ns = (clock.now() / period + 2) * period;
        pipe->begin(start_ns);
        cs.status.start_time_ns.store(start_ns);
        cs.status.run_state.store(static_cast<std::uint32_t>(shm::CoreRunState::kRunning),
                                  std::memory_order_release);
        rt::LoopSinks sinks{&cs.wake_latency, &cs.compute_time, &cs.status.ticks,
                            &cs.status.overruns};
        core::CorePipeline& p = *pipe;
        stats = rt::run_loop(clock, period, start_ns, 0, g_stop, sinks,
                             [&](const shm::TickTiming& t) noexcept {
                               shm::OperatorCommand c;
                               if (operator_poller.poll(operator_link, c)) p.operator_command(c.kind);
                               p.tick(t);
                             });
        loop_done.store(true, std::memory_order_release);
      });
      for (const auto& s : trep.steps) report.steps.push_back(s);
      const bool rt_ok = report.all_ok();
      if (!opt.quiet || !rt_ok) {
        std::cerr << "drivesim-core " << kVersion << ": instance '" << cfg.instance << "', period "
                  << period / 1000 << " µs, real-time set-up:\n" << report.format();
      }
      if (!rt_ok && cfg.rt.require_rt) {
        std::cerr << "drivesim-core: refusing to start: real-time set-up incomplete and "
                     "require_rt is set (run as root, or drop --require-rt on a workstation)\n";
        thread.abort();
        thread.join();
        seg->mark_closed();
        shm::Segment::unlink(seg_name);
        return 3;
      }
      if (!rt_ok && !opt.quiet) {
        std::cerr << "drivesim-core: degraded: running without full real-time guarantees\n";
      }
      cs.status.rt_active.store(thread.realtime() && rtproc->memory_locked() ? 1 : 0);
      cs.status.rt_priority.store(thread.realtime() ? cfg.core_thread.priority : 0);
      cs.status.rt_cpu.store(cfg.core_thread.cpu);
      thread.run();
      if (!opt.quiet) {
        std::cerr << "drivesim-core: running; segment " << seg_name
                  << (opt.duration_s > 0 ? ", for " + format_seconds(opt.duration_s) + " s" : "")
                  << " (SIGINT/SIGTERM stops)\n";
      }

      // Tell the manager once the loop has ticked (bounded: a loop that never ticks gets no
      // READY=1 and the manager's start timeout handles it). The watchdog pings come from a
      // non-RT thread and only while the segment's heartbeat advances: the pipeline bumps it
      // each tick it works, so a wedged loop and a stalled pipeline both stop the pings.
      for (int i = 0; i < 2000 && cs.status.ticks.load(std::memory_order_relaxed) == 0 &&
                      !loop_done.load(std::memory_order_acquire);
           ++i) {
        ::usleep(1000);
      }
      notify::WatchdogPinger pinger(
          [&cs] { return cs.header.heartbeat.load(std::memory_order_acquire); });
      if (cs.status.ticks.load(std::memory_order_relaxed) > 0) {
        notify::ready("running instance " + cfg.instance +
                      (rt_ok ? "" : " (degraded: not real-time)"));
      }

      // Main thread: wait for a signal or the duration, then stop the loop at a tick boundary.
      const std::int64_t until =
          opt.duration_s > 0 ? rt::monotonic_ns() + static_cast<std::int64_t>(opt.duration_s * 1e9)
                             : INT64_MAX;
      while (!loop_done.load(std::memory_order_acquire)) {
        const std::int64_t now = rt::monotonic_ns();
        if (now >= until) break;
        const std::int64_t wait_ns = std::min<std::int64_t>(until - now, 200000000);
        timespec ts{static_cast<time_t>(wait_ns / 1000000000), static_cast<long>(wait_ns % 1000000000)};
        const int sig = sigtimedwait(&sigs, nullptr, &ts);
        if (operator_link.refresh() && !opt.quiet)
          std::cerr << "drivesim-core: following the operator's mailbox " << operator_link.name()
                    << "\n";
        if (sig == SIGINT || sig == SIGTERM) {
          if (!opt.quiet) std::cerr << "drivesim-core: " << strsignal(sig) << ", stopping\n";
          break;
        }
      }
      notify::stopping("stopping instance " + cfg.instance);
      g_stop.store(true);
      thread.join();
    }
  } catch (const std::exception& e) {
    std::cerr << "drivesim-core: " << e.what() << "\n";
    rc = 1;
  }

  cs.status.run_state.store(static_cast<std::uint32_t>(shm::CoreRunState::kStopped),
                            std::memory_order_release);
  if (pipe) {
    if (!opt.quiet) print_summary(cs, pipe->data(), opt.stepped);
  }
  if (opt.histogram_out) write_histograms(cs, seg_name, *opt.histogram_out, opt.quiet);
  seg->mark_closed();
  shm::Segment::unlink(seg_name);
  return rc;
}

}  // namespace

int main(int argc, char** argv) {
  const Options opt = parse_args(argc, argv);
  try {
    return run(opt);
  } catch (const std::exception& e) {
    std::cerr << "drivesim-core: " << e.what() << "\n";
    return 1;
  }
}
