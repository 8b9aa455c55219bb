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
#include "drivesim/daq/status_segment.hpp"
#include "drivesim/daq/takeover.hpp"
#include "drivesim/launch/notify.hpp"
#include "drivesim/motion/motion_chain.hpp"
#include "drivesim/nonrt/cli_number.hpp"
#include "drivesim/nonrt/core_attach.hpp"
#include "drivesim/rt/clock.hpp"
#include "drivesim/shm/operator_link.hpp"
#include "drivesim/version.hpp"

namespace {

namespace fs = std::filesystem;
using namespace drivesim;
namespace pd = protocol::daq;

constexpr const char* kUsage =
    R"(usage: drivesim-daq [--config FILE] [--instance NAME] [options]
       drivesim-daq --resume | --safe-home | --status [--instance NAME]

The host side of the servo-DAQ link (docs/daq.md): attaches to the running drivesim-core's
shared memory, opens the CAN bus of the DAQ file ([bus]: SocketCAN for the rig, or the
simulated bus to drivesim-rig-sim), and every 1 ms (absolute CLOCK_MONOTONIC sleep):
  * receives the DAQ's Position, Pressure, Status and Fault frames (counters checked, stale and
    refused frames counted);
  * runs its cycle --phase-us after each of the core's deadlines (the core's grid from its
    segment), so each of the core's ticks is read once, and the DAQ's answer is back in the
    slot before the core's next tick (one tick of delay, as with the in-process rig);
  * when the core wrote a new ActuatorCommand (its tick counter moved) sends the cycle's two
    ValveCommand frames with the next host counter;
  * watches the core: when its tick stops moving for heartbeat_timeout_ms (10 ms), it reports a
    fault in motion, it stops, or the operator asks (--safe-home), the bridge takes over
    bumplessly from the measured lengths and rates, runs the platform's homing profile with its
    own position loop on the feedback (motion::DaqFailsafe), parks at neutral and holds there
    until the operator's --resume, carried out once the core ticks again with its setpoints
    near the parked lengths and its valve commands near the bridge's (no jolt); a core that
    stopped: the bridge parks, then exits (with --stay it holds the park and waits for the
    next core, which it hands the platform back to on the operator's resume);
  * follows the console's operator mailbox (/drivesim.<instance>.operator) when a console runs:
    its RESUME is the same as --resume;
  * sends Control enable while the DAQ reports itself disabled (every 100 ms);
  * waits up to 0.7 ms for the DAQ's answer and publishes an ActuatorFeedback (seq + 1) for each
    complete fresh position sample (both Position frames of one DAQ counter): lengths, forces
    p_a*A_a - p_b*A_b from the newest chamber pressures and the cylinder areas of the platform
    file's [actuators], and the kDaq* status bits from the Status and Fault frames.
It stops on SIGINT/SIGTERM, after --duration, or when the core stops.

DAQ file (config/daq/*.toml):
  [daq]  platform = "../platform/seed_6dof.toml"   # areas, PID, homing (relative to the file)
         heartbeat_timeout_ms = 10                 # the core's tick unchanged this long (1 .. 1000)
         resume_tolerance_mm = 2                   # core setpoints vs parked lengths (0.1 .. 50)
         resume_valve_tolerance = 0.1              # core vs bridge valve commands (0.001 .. 2;
                                                   # 2: not checked)
         resume_wait_s = 30                        # a resume waits this long (0 .. 3600)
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
                          send Control clear faults (then enable): after the servo DAQ's own
                          watchdog closed its valves (a bridge that died)
      --stay              when the core stops (or dies), park and hold the platform and wait
                          for the next core (its restart under drivesim launch or systemd)
                          instead of exiting; the platform is handed to it only on the
                          operator's resume
      --trace FILE        write every cycle as CSV: t_s, state (0 waiting, 1 relay, 2 homing,
                          3 parked), len_1_m … len_6_m (the newest feedback), valve_1 … valve_6
                          and sent (1: a pair went out this cycle); buffered stdio from the
                          loop: for drills, not for the rig

one-shot commands to a running bridge (its segment /drivesim.<instance>.daq):
      --resume            ask it to hand a parked platform back to the core (it waits up to
                          resume_wait_s for the core's heartbeat and setpoints, see above)
      --safe-home         ask it to take over, home and park the platform now
      --status            print its status: state, take-over reason and times, counters,
                          end-to-end latency
  -q, --quiet             only state changes, the summary and errors
  -h, --help              this text
      --version           print the version

exit status: 0 ok, 1 runtime failure (no core, bus cannot be opened; one-shot: no bridge, or
it did not take the request within 2 s), 2 bad usage or DAQ file
)";

std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) { g_stop.store(true); }

[[noreturn]] void usage_error(const std::string& m) {
  std::cerr << "drivesim-daq: " << m << "\n(see drivesim-daq --help)\n";
  std::exit(2);
}

double number(const char* opt, const char* s, double lo, double hi) {
  if (const auto v = nonrt::parse_number(s, lo, hi)) return *v;
  usage_error(std::string(opt) + ": '" + s + "' is not a number in " + nonrt::range_text(lo, hi));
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

// --resume / --safe-home / --status: one request into a running bridge's mailbox, or its
// status printed. 0 taken (or printed), 1 no bridge / not taken within 2 s.
int one_shot(const std::string& instance, daq::DaqRequest req) {
  const std::string name = daq::daq_segment_name(instance);
  std::optional<shm::Segment> seg;
  try {
    seg.emplace(
        shm::Segment::open(name, daq::kDaqMagic, daq::kDaqLayoutVersion, sizeof(daq::DaqSegment)));
  } catch (const std::exception& e) {
    std::cerr << "drivesim-daq: no running drivesim-daq for instance '" << instance << "' ("
              << e.what() << ")\n";
    return 1;
  }
  daq::DaqSegment& d = seg->as<daq::DaqSegment>();
  if (req != daq::DaqRequest::kNone) {
    std::uint64_t old = d.mailbox.request.load(std::memory_order_acquire), want = 0;
    do {
      want = (((old >> 8) + 1) << 8) | static_cast<std::uint64_t>(req);
    } while (!d.mailbox.request.compare_exchange_weak(old, want, std::memory_order_acq_rel));
    const std::uint64_t seq = want >> 8;
    const std::int64_t until = rt::monotonic_ns() + 2'000'000'000;
    while (d.mailbox.ack_seq.load(std::memory_order_acquire) < seq) {
      if (rt::monotonic_ns() > until || !seg->writer_alive()) {
        std::cerr << "drivesim-daq: the bridge did not take the request within 2 s\n";
        return 1;
      }
      const timespec ts{0, 1'000'000};
      nanosleep(&ts, nullptr);
    }
    const std::uint32_t res = d.mailbox.ack_result.load(std::memory_order_acquire);
    if (req == daq::DaqRequest::kResume)
      std::printf("drivesim-daq: resume %s\n",
                  res == 0 ? "taken: the bridge hands back once the core is ready"
                           : "not needed: the bridge is not holding the platform");
    else
      std::printf("drivesim-daq: safe-home %s\n",
                  res == 0 ? "taken: the bridge takes over and parks"
                           : "not needed: the bridge already holds the platform");
  }
  const daq::DaqStatus& st = d.status;
  const auto t = [](const std::atomic<std::int64_t>& ns) {
    return 1e-9 * static_cast<double>(ns.load(std::memory_order_relaxed));
  };
  std::printf(
      "drivesim-daq status: %s (reason: %s), resume %s (%s); take-overs %llu, parks %llu, "
      "resumes %llu, refused %llu; last take-over %.3f s, park %.3f s, hand-back %.3f s "
      "(CLOCK_MONOTONIC); feedback %s; cycles %llu, pairs %llu, samples %llu; end-to-end "
      "p50 %lld us, p99 %lld us, max %lld us\n",
      daq::to_string(static_cast<daq::HostState>(st.state.load())),
      daq::to_string(static_cast<daq::TakeoverReason>(st.reason.load())),
      st.resume_pending.load() ? "pending" : "not pending",
      daq::to_string(static_cast<daq::ResumeBlock>(st.resume_block.load())),
      static_cast<unsigned long long>(st.takeovers.load()),
      static_cast<unsigned long long>(st.parks.load()),
      static_cast<unsigned long long>(st.resumes.load()),
      static_cast<unsigned long long>(st.resumes_refused.load()), t(st.took_over_ns),
      t(st.parked_ns), t(st.handed_back_ns), st.link_up.load() ? "up" : "lost",
      static_cast<unsigned long long>(st.cycles.load()),
      static_cast<unsigned long long>(st.command_pairs.load()),
      static_cast<unsigned long long>(st.samples.load()),
      static_cast<long long>(st.e2e_p50_us.load()), static_cast<long long>(st.e2e_p99_us.load()),
      static_cast<long long>(st.e2e_max_us.load()));
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  enum {
    kInstance = 256,
    kWait,
    kRtPriority,
    kClearFaults,
    kPhase,
    kVersionOpt,
    kResume,
    kSafeHome,
    kStatus,
    kTrace,
    kStay
  };
  static const option longopts[] = {{"config", required_argument, nullptr, 'c'},
                                    {"instance", required_argument, nullptr, kInstance},
                                    {"wait", required_argument, nullptr, kWait},
                                    {"duration", required_argument, nullptr, 'd'},
                                    {"rt-priority", required_argument, nullptr, kRtPriority},
                                    {"clear-faults", no_argument, nullptr, kClearFaults},
                                    {"phase-us", required_argument, nullptr, kPhase},
                                    {"resume", no_argument, nullptr, kResume},
                                    {"safe-home", no_argument, nullptr, kSafeHome},
                                    {"status", no_argument, nullptr, kStatus},
                                    {"trace", required_argument, nullptr, kTrace},
                                    {"stay", no_argument, nullptr, kStay},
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
  bool clear_faults = false, quiet = false, stay = false;
  std::optional<daq::DaqRequest> one_shot_request;  // kNone: --status
  std::optional<std::string> trace_path;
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
      case kResume:
      case kSafeHome:
      case kStatus: {
        const daq::DaqRequest r = c == kResume     ? daq::DaqRequest::kResume
                                  : c == kSafeHome ? daq::DaqRequest::kSafeHome
                                                   : daq::DaqRequest::kNone;
        if (one_shot_request && *one_shot_request != r)
          usage_error("--resume, --safe-home and --status exclude each other");
        one_shot_request = r;
        break;
      }
      case kStay:
        stay = true;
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
        std::cout << "drivesim-daq " << kVersion << "\n";
        return 0;
      case ':':
        usage_error(std::string("option '") + argv[optind - 1] + "' needs a value");
      default:
        usage_error(std::string("unknown option '") + argv[optind - 1] + "'");
    }
  }
  if (optind < argc) usage_error(std::string("unexpected argument '") + argv[optind] + "'");
  if (one_shot_request) return one_shot(instance, *one_shot_request);

  // ---- configure -------------------------------------------------------------------------------
  const fs::path file =
      config_file ? *config_file : config::find_shipped_file("config/daq/sim.toml");
  can::BusSettings bus_settings;
  daq::CylinderAreas areas;
  daq::TakeoverParams tp;
  std::unique_ptr<motion::MotionChainModel> model;
  fs::path platform;
  try {
    const config::Document doc = config::Document::load(file);
    config::TableReader root(doc);
    config::TableReader d = root.table("daq");
    platform = d.path("platform");
    tp.heartbeat_timeout_s = 1e-3 * d.number("heartbeat_timeout_ms", {1, 1000}, "ms", 10);
    tp.resume_tolerance_m = 1e-3 * d.number("resume_tolerance_mm", {0.1, 50}, "mm", 2);
    tp.resume_valve_tolerance = d.number("resume_valve_tolerance", {0.001, 2}, "", 0.1);
    tp.resume_wait_s = d.number("resume_wait_s", {0, 3600}, "s", 30);
    d.finish();
    config::TableReader b = root.table("bus");
    bus_settings = can::read_bus_settings(b);
    b.finish();
    root.finish();
    model = std::make_unique<motion::MotionChainModel>(motion::load_motion_chain(platform));
    areas.cap_m2 = motion::cap_area_m2(model->actuation.actuator);
    areas.rod_m2 = motion::rod_area_m2(model->actuation.actuator);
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
  shm::CoreSegment* core =
      &seg->as<shm::CoreSegment>();  // re-pointed when a new core comes (--stay)
  // Our own segment: status for the console, the operator's mailbox.
  std::optional<shm::Segment> own;
  try {
    own.emplace(shm::Segment::create(daq::daq_segment_name(instance), daq::kDaqMagic,
                                     daq::kDaqLayoutVersion, sizeof(daq::DaqSegment)));
  } catch (const std::exception& e) {
    std::cerr << "drivesim-daq: " << daq::daq_segment_name(instance) << ": " << e.what() << "\n";
    return 1;
  }
  daq::DaqSegment& ds = own->as<daq::DaqSegment>();
  ds.end_to_end.reset();
  ds.status.e2e_p50_us.store(-1);
  ds.status.e2e_p99_us.store(-1);
  ds.status.e2e_max_us.store(-1);
  own->mark_ready();
  std::FILE* trace = nullptr;
  if (trace_path) {
    trace = std::fopen(trace_path->c_str(), "w");
    if (!trace) {
      std::cerr << "drivesim-daq: --trace " << *trace_path << ": " << std::strerror(errno) << "\n";
      return 1;
    }
    std::fputs("t_s,state", trace);
    for (const char* k : {"len_%d_m", "valve_%d"})
      for (int i = 1; i <= 6; ++i) {
        char b[24];
        std::snprintf(b, sizeof b, k, i);
        std::fprintf(trace, ",%s", b);
      }
    std::fputs(",sent\n", trace);
  }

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
  daq::Takeover tk(*model, tp);
  if (!quiet)
    std::printf(
        "drivesim-daq: watching the core: heartbeat timeout %.0f ms; resume within %.1f mm "
        "and %.3f of the valve commands, waiting up to %.0f s\n",
        tp.heartbeat_timeout_s * 1e3, tp.resume_tolerance_m * 1e3, tp.resume_valve_tolerance,
        tp.resume_wait_s);
  constexpr std::int64_t kPeriod = pd::kCyclePeriodNs;
  constexpr std::int64_t kAnswerWait = 700'000;  // how long a cycle waits for the DAQ's answer
  constexpr std::int64_t kCoreGoneParkLimit = 20'000'000'000;  // core gone: give up parking [ns]
  const std::int64_t start = rt::monotonic_ns();
  const std::int64_t end =
      duration_s ? start + static_cast<std::int64_t>(*duration_s * 1e9) : INT64_MAX;
  std::int64_t next = start;
  std::uint64_t cycles = 0, overruns = 0, core_idle = 0, commands_sent = 0, send_failed = 0;
  std::uint64_t own_pairs = 0, fb_seq = 0, rx_closed = 0, no_answer = 0, late_cycles = 0;
  std::uint64_t late_samples = 0, requests = 0;
  std::int64_t max_late = 0, sent_ns = 0;
  LatencyBins tick_to_bus, round_trip, input_to_tick;
  std::int64_t last_enable_ns = INT64_MIN / 2;
  std::int64_t core_gone_ns = 0, last_input_stamp = 0;
  bool cleared = false, core_gone = false, aligned = false, was_late = false;
  std::optional<pd::DaqState> shown_state;
  std::uint16_t shown_faults = 0;
  bool shown_link = false;
  std::int64_t last_report = start;
  // The newest sample published, and the one the take-over last stepped on.
  shm::ActuatorFeedback last_fb{};
  std::uint64_t stepped_fb_seq = 0;
  std::uint8_t stepped_counter = 0;
  std::uint64_t handled_request = ds.mailbox.request.load() >> 8;
  shm::OperatorLink oplink(instance);
  oplink.refresh();
  shm::OperatorPoller oppoll(start);  // a console's commands from before this bridge: not ours
  // Figures of the drill: strut speed at the take-over, the fastest since, the hand-back step.
  daq::TakeoverReason last_reason = daq::TakeoverReason::kNone;
  double takeover_speed = 0, homing_peak_speed = 0, hand_back_step = -1;
  motion::ActuatorArray prev_len{};
  bool have_prev_len = false;
  std::uint8_t last_counter = 0;
  double sample_dt_s = 1e-3;  // between the last two samples, from the DAQ's counter [s]
  double strut_speed = 0;     // fastest |dL/dt| over the last two samples [m/s]
  const auto t_of = [&](std::int64_t ns) { return 1e-9 * static_cast<double>(ns - start); };
  // Publishes a complete sample if one is ready; its time, 0 if none.
  const auto publish = [&]() -> std::int64_t {
    shm::ActuatorFeedback fb{};
    if (!fba.take(fb, rt::monotonic_ns())) return 0;
    fb.seq = ++fb_seq;
    // The core's commands do not reach the valves while the bridge holds the platform; a resume
    // pending clears the bit (for a core that homes again once it clears).
    if ((tk.state() == daq::HostState::kHoming || tk.state() == daq::HostState::kParked) &&
        !tk.resume_pending())
      fb.status |= shm::kDaqWatchdogEngaged;
    core->actuator_feedback.store(fb);
    const std::uint8_t counter = fba.taken_counter();
    const auto steps = static_cast<std::uint8_t>(counter - last_counter);
    sample_dt_s = 1e-9 * static_cast<double>(kPeriod) * (steps == 0 ? 1 : steps);
    last_counter = counter;
    if (have_prev_len) {
      double v = 0;
      for (int i = 0; i < motion::kActuatorCount; ++i)
        v = std::max(v, std::abs(fb.length_m[i] - prev_len[i]));
      strut_speed = v / sample_dt_s;
    }
    for (int i = 0; i < motion::kActuatorCount; ++i) prev_len[i] = fb.length_m[i];
    have_prev_len = true;
    last_fb = fb;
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

  // Under a service manager: READY now, WATCHDOG=1 only while the loop's cycles advance.
  notify::WatchdogPinger pinger([&ds] { return ds.status.cycles.load(std::memory_order_relaxed); });
  notify::ready("instance " + instance);
  while (!g_stop.load()) {
    next += kPeriod;
    std::int64_t now = rt::monotonic_ns();
    if (now - next > 10 * kPeriod) {  // far behind (suspended, overloaded): restart the grid
      overruns += static_cast<std::uint64_t>((now - next) / kPeriod);
      next = now;
      aligned = false;
    }
    // Onto the core's grid (its first deadline and period, once it publishes them).
    const std::int64_t core_start = core->status.start_time_ns.load(std::memory_order_relaxed);
    const std::int64_t core_period = core->status.period_ns.load(std::memory_order_relaxed);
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
      std::printf("drivesim-daq: %.3f s: cycle woke %.3f ms late\n", t_of(now),
                  1e-6 * static_cast<double>(late));
    was_late = late > kPeriod;
    // What arrived since the last cycle; a sample completed by it is a late answer to the last
    // cycle's pair: published now, so that the wait below is for this cycle's answer.
    while (receive_into(0) == can::IoStatus::kOk) {
    }
    if (publish()) ++late_samples;
    // The core: stopped or gone (a syscall: every 100 cycles). A bridge that relays takes over
    // and parks first, then ends; one that never saw the core tick ends at once.
    if (!core_gone && cycles % 100 == 0 && !nonrt::core_running(*seg)) {
      core_gone = true;
      core_gone_ns = now;
      std::printf("drivesim-daq: %.3f s: the core stopped\n", t_of(now));
    }
    // (Without feedback for a second it cannot park: the DAQ's own watchdog closes the valves.)
    const bool no_feedback = last_fb.seq == 0 || now - last_fb.time_ns > 1'000'000'000;
    if (core_gone && !stay &&
        (tk.state() == daq::HostState::kWaiting || tk.state() == daq::HostState::kParked ||
         no_feedback || now - core_gone_ns > kCoreGoneParkLimit))
      break;
    // --stay: the next core (a restart), once it runs. Syscalls, every 100 cycles, only while
    // the core is gone and the bridge holds the platform itself.
    if (stay && core_gone && cycles % 100 == 50) {
      try {
        shm::Segment next_core = nonrt::attach_core(instance, 0.0, false);
        const shm::SegmentHeader& a = seg->header();
        const shm::SegmentHeader& b = next_core.header();
        if ((a.writer_pid != b.writer_pid || a.creation_time_ns != b.creation_time_ns) &&
            nonrt::core_running(next_core)) {
          seg = std::move(next_core);
          core = &seg->as<shm::CoreSegment>();
          core_gone = false;
          aligned = false;
          std::printf("drivesim-daq: %.3f s: a new core (pid %d) runs; %s\n", t_of(now),
                      static_cast<int>(b.writer_pid),
                      tk.state() == daq::HostState::kWaiting
                          ? "relaying it"
                          : "holding the platform until the operator's resume");
        }
      } catch (const std::exception&) {  // not there yet
      }
    }
    // The console's operator mailbox: followed when a console runs (a syscall every 200 cycles).
    if (cycles % 200 == 100 && oplink.refresh())
      std::printf("drivesim-daq: %.3f s: following the operator's mailbox %s\n", t_of(now),
                  oplink.name().c_str());

    // The operator's mailbox.
    bool resume_req = false, safe_home_req = false;
    if (shm::OperatorCommand oc;
        oppoll.poll(oplink, oc) && oc.kind == shm::OperatorCommandKind::kResume) {
      // The console's RESUME; its SAFE HOME and E-STOP are the core's to carry out (a core that
      // cannot is taken over by the watchdog anyway).
      const bool holding =
          tk.state() == daq::HostState::kHoming || tk.state() == daq::HostState::kParked;
      resume_req = holding;
      ++requests;
      std::printf("drivesim-daq: %.3f s: operator resume (console)%s\n", t_of(now),
                  holding ? "" : " (nothing to do)");
    }
    {
      const std::uint64_t r = ds.mailbox.request.load(std::memory_order_acquire);
      if ((r >> 8) != handled_request) {
        handled_request = r >> 8;
        ++requests;
        const auto what = static_cast<daq::DaqRequest>(r & 0xFF);
        const bool holding =
            tk.state() == daq::HostState::kHoming || tk.state() == daq::HostState::kParked;
        std::uint32_t result = 0;
        if (what == daq::DaqRequest::kResume) {
          resume_req = holding;
          result = holding ? 0 : 1;
        } else if (what == daq::DaqRequest::kSafeHome) {
          safe_home_req = !holding;
          result = holding ? 1 : 0;
        }
        std::printf("drivesim-daq: %.3f s: operator %s%s\n", t_of(now),
                    what == daq::DaqRequest::kResume ? "resume" : "safe-home",
                    result == 0 ? "" : " (nothing to do)");
        ds.mailbox.ack_result.store(result, std::memory_order_relaxed);
        ds.mailbox.ack_seq.store(handled_request, std::memory_order_release);
      }
    }

    // The core's newest command, the newest feedback, and the take-over's decision.
    daq::TakeoverInput in;
    in.time_s = 1e-9 * static_cast<double>(now);
    in.have_command =
        core->actuator_command.load(in.command, 8) == shm::ReadStatus::kOk && in.command.seq > 0;
    in.feedback_fresh = last_fb.seq > 0 && now - last_fb.time_ns <= pd::kFeedbackTimeoutNs;
    in.new_sample = last_fb.seq != stepped_fb_seq;
    // The time between the sample stepped on now and the last one, from the DAQ's counter.
    if (in.new_sample) {
      const auto steps = static_cast<std::uint8_t>(last_counter - stepped_counter);
      in.sample_dt_s = 1e-9 * static_cast<double>(kPeriod) * (steps == 0 ? 1 : steps);
      stepped_fb_seq = last_fb.seq;
      stepped_counter = last_counter;
    }
    for (int i = 0; i < motion::kActuatorCount; ++i) {
      in.length_m[i] = last_fb.length_m[i];
      in.force_n[i] = last_fb.force_n[i];
    }
    in.core_stopped = core_gone;
    in.safe_home = safe_home_req;
    in.resume = resume_req;
    daq::TakeoverOutput out;
    tk.step(in, out);
    const bool relaying =
        tk.state() == daq::HostState::kRelay || tk.state() == daq::HostState::kWaiting;
    if (out.send) {
      shm::ActuatorCommand pair{};
      for (int i = 0; i < motion::kActuatorCount; ++i) pair.valve[i] = out.valve[i];
      pair.enable = out.enable ? 1u : 0u;
      std::array<can::Frame, 2> frames;
      enc.encode(pair, true, frames);
      send(frames[0]);
      send(frames[1]);
      sent_ns = rt::monotonic_ns();
      if (relaying) {
        ++commands_sent;
        // From the core's deadline of that tick (its sim time is deadline − first deadline +
        // period) to the frames handed to the bus.
        const std::int64_t cs = core->status.start_time_ns.load(std::memory_order_relaxed);
        if (cs > 0) tick_to_bus.add(sent_ns - (cs + in.command.time_ns - kPeriod));
        // End to end: the first valve frames carrying a new input, from its arrival.
        const std::int64_t stamp = in.command.input_time_ns;
        if (stamp > 0 && stamp != last_input_stamp && stamp <= sent_ns) {
          ds.end_to_end.record(sent_ns - stamp);
          // Its first part: waiting for the core's next tick (the tick's deadline − arrival;
          // an input that came during the core's wake-up counts as 0).
          if (cs > 0) input_to_tick.add(cs + in.command.time_ns - kPeriod - stamp);
        }
        if (stamp > 0) last_input_stamp = stamp;
      } else {
        ++own_pairs;
      }
    } else {
      sent_ns = 0;
      ++core_idle;  // no new tick from the core: nothing sent
    }
    if (trace) {
      std::fprintf(trace, "%.6f,%d", t_of(now), static_cast<int>(tk.state()));
      for (int i = 0; i < motion::kActuatorCount; ++i)
        std::fprintf(trace, ",%.6f", last_fb.length_m[i]);
      for (int i = 0; i < motion::kActuatorCount; ++i)
        std::fprintf(trace, ",%.5f", out.send ? (out.enable ? out.valve[i] : 0.0) : NAN);
      std::fprintf(trace, ",%d\n", out.send ? 1 : 0);
    }
    // The take-over's events, at once.
    if (out.took_over) {
      last_reason = tk.reason();
      takeover_speed = strut_speed;
      homing_peak_speed = strut_speed;
      // The last tick's deadline: the core's sim time is deadline − first deadline + period.
      const double since_ms =
          in.have_command && core_start > 0
              ? 1e-6 * static_cast<double>(now - (core_start + in.command.time_ns - kPeriod))
              : 0.0;
      std::printf(
          "drivesim-daq: %.3f s: took over (%s; core tick %llu, %.1f ms after its "
          "deadline): homing, strut speed %.3f m/s\n",
          t_of(now), daq::to_string(tk.reason()), static_cast<unsigned long long>(in.command.seq),
          since_ms, strut_speed);
    }
    if (tk.state() == daq::HostState::kHoming)
      homing_peak_speed = std::max(homing_peak_speed, strut_speed);
    if (out.parked_now) {
      double park_err = 0;
      for (int i = 0; i < motion::kActuatorCount; ++i)
        park_err = std::max(park_err, std::abs(last_fb.length_m[i] - tk.parked_lengths_m()[i]));
      std::printf(
          "drivesim-daq: %.3f s: parked %.3f s after the take-over, %.3f mm from "
          "neutral, fastest strut while homing %.3f m/s; holding until told to resume\n",
          t_of(now), tk.parked_s() - tk.took_over_s(), park_err * 1e3, homing_peak_speed);
    }
    if (out.handed_back) {
      hand_back_step = out.hand_back_step;
      std::printf("drivesim-daq: %.3f s: handed back to the core (tick %llu), valve step %.4f\n",
                  t_of(now), static_cast<unsigned long long>(in.command.seq), out.hand_back_step);
    }
    if (out.resume_refused)
      std::printf("drivesim-daq: %.3f s: resume refused after %.0f s: %s\n", t_of(now),
                  tp.resume_wait_s, daq::to_string(tk.resume_block()));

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

    // ---- status segment (atomics: cheap), percentiles every 100 cycles ----
    const bool link = now - fba.last_position_ns() <= pd::kFeedbackTimeoutNs && fb_seq > 0;
    {
      daq::DaqStatus& o = ds.status;
      const daq::TakeoverCounters& tn = tk.counters();
      const auto to_ns = [](double s_) { return static_cast<std::int64_t>(s_ * 1e9); };
      o.state.store(static_cast<std::uint32_t>(tk.state()), std::memory_order_relaxed);
      o.reason.store(static_cast<std::uint32_t>(tk.reason()), std::memory_order_relaxed);
      o.resume_pending.store(tk.resume_pending() ? 1 : 0, std::memory_order_relaxed);
      o.resume_block.store(static_cast<std::uint32_t>(tk.resume_block()),
                           std::memory_order_relaxed);
      o.link_up.store(link ? 1 : 0, std::memory_order_relaxed);
      o.daq_state.store(have_status ? static_cast<std::uint32_t>(st.state) : 0,
                        std::memory_order_relaxed);
      o.took_over_ns.store(tn.takeovers ? to_ns(tk.took_over_s()) : 0, std::memory_order_relaxed);
      o.parked_ns.store(tn.parks ? to_ns(tk.parked_s()) : 0, std::memory_order_relaxed);
      o.handed_back_ns.store(tn.resumes ? to_ns(tk.handed_back_s()) : 0, std::memory_order_relaxed);
      o.takeovers.store(tn.takeovers, std::memory_order_relaxed);
      o.parks.store(tn.parks, std::memory_order_relaxed);
      o.resumes.store(tn.resumes, std::memory_order_relaxed);
      o.resumes_refused.store(tn.resumes_refused, std::memory_order_relaxed);
      o.cycles.store(cycles, std::memory_order_relaxed);
      o.command_pairs.store(commands_sent + own_pairs, std::memory_order_relaxed);
      o.samples.store(fb_seq, std::memory_order_relaxed);
      o.no_answer.store(no_answer, std::memory_order_relaxed);
      if (cycles % 100 == 0) {
        o.e2e_p50_us.store(daq::histogram_percentile_us(ds.end_to_end, 0.5),
                           std::memory_order_relaxed);
        o.e2e_p99_us.store(daq::histogram_percentile_us(ds.end_to_end, 0.99),
                           std::memory_order_relaxed);
        const std::int64_t mx = ds.end_to_end.max_ns.load(std::memory_order_relaxed);
        o.e2e_max_us.store(ds.end_to_end.count.load() ? mx / 1000 : -1, std::memory_order_relaxed);
      }
      own->bump_heartbeat();
    }

    // ---- reporting (state changes at once, counters every 5 s unless quiet) ----
    if (link != shown_link) {
      std::printf("drivesim-daq: %.3f s: DAQ feedback %s\n", t_of(now), link ? "up" : "lost");
      shown_link = link;
    }
    if (have_status && (!shown_state || *shown_state != st.state || shown_faults != st.faults)) {
      std::printf("drivesim-daq: %.3f s: DAQ %s, faults 0x%04x\n", t_of(now), state_name(st.state),
                  st.faults);
      shown_state = st.state;
      shown_faults = st.faults;
    }
    if (!quiet && now - last_report >= 5'000'000'000) {
      fba.update_counter_totals();
      const daq::FeedbackCounters& n = fba.counters();
      std::printf(
          "drivesim-daq: %.0f s: %s, sent %llu, samples %llu, stale %llu, refused %llu, "
          "gaps %llu\n",
          t_of(now), daq::to_string(tk.state()), static_cast<unsigned long long>(commands_sent),
          static_cast<unsigned long long>(n.samples), static_cast<unsigned long long>(n.stale),
          static_cast<unsigned long long>(n.refused), static_cast<unsigned long long>(n.gaps));
      last_report = now;
    }
    std::fflush(stdout);
  }
  if (trace) std::fclose(trace);
  notify::stopping();

  // ---- summary ---------------------------------------------------------------------------------
  fba.update_counter_totals();
  const daq::FeedbackCounters& n = fba.counters();
  const daq::TakeoverCounters& tn = tk.counters();
  const can::BusStatus bs = bus->status();
  const double run_s = t_of(rt::monotonic_ns());
  const shm::LatencyHistogram& e2e = ds.end_to_end;
  char e2e_line[160] = "none";
  if (e2e.count.load() > 0)
    std::snprintf(e2e_line, sizeof e2e_line, "p50 %lld µs, p99 %lld µs, max %.0f µs (%llu)",
                  static_cast<long long>(daq::histogram_percentile_us(e2e, 0.5)),
                  static_cast<long long>(daq::histogram_percentile_us(e2e, 0.99)),
                  1e-3 * static_cast<double>(e2e.max_ns.load()),
                  static_cast<unsigned long long>(e2e.count.load()));
  char takeover_line[320] = "", parked_part[64] = "not parked", back_part[64] = "";
  if (tn.parks > 0 && tk.parked_s() >= tk.took_over_s())  // the last take-over parked
    std::snprintf(parked_part, sizeof parked_part, "parked %.3f s later",
                  tk.parked_s() - tk.took_over_s());
  if (hand_back_step >= 0)
    std::snprintf(back_part, sizeof back_part, "; the last hand-back's valve step %.4f",
                  hand_back_step);
  if (tn.takeovers > 0)
    std::snprintf(takeover_line, sizeof takeover_line,
                  " (last: %s at %.3f s, strut speed %.3f m/s; %s%s)", daq::to_string(last_reason),
                  tk.took_over_s() - 1e-9 * static_cast<double>(start), takeover_speed, parked_part,
                  back_part);
  std::printf(
      "drivesim-daq: stopped (%s) after %.3f s, %llu cycles (%llu woke over 1 ms late, latest "
      "%.3f ms; %llu overruns)\n"
      "  take-over: %s; %llu take-overs, %llu parks, %llu resumes, %llu resumes refused, %llu "
      "operator requests, %llu own command pairs, %llu cycles without feedback while taken "
      "over%s\n"
      "  to the DAQ:   %llu command pairs (%llu cycles without a new core tick), %llu refused "
      "commands, %llu control frames, %llu frames not sent\n"
      "  from the DAQ: %llu samples published (%llu cycles without an answer in time, %llu late "
      "answers published at the next cycle), frames: %llu position, "
      "%llu pressure, %llu status, %llu fault; refused: %llu stale, %llu invalid, %llu unknown "
      "id; %llu position gaps (%llu lost), %llu incomplete\n"
      "  bus: tx %llu, rx %llu, tx dropped %llu, rx dropped %llu, rx invalid %llu, state %s\n"
      "  latency: core tick deadline -> valve frames on the bus %s; valve frames -> feedback "
      "published %s\n"
      "  end to end: cab frame arrival -> valve frames on the bus %s; of which arrival -> the "
      "deadline of the core's tick that used it %s\n",
      g_stop.load() ? "signal"
      : core_gone   ? "the core stopped"
                    : "duration",
      run_s, static_cast<unsigned long long>(cycles), static_cast<unsigned long long>(late_cycles),
      1e-6 * static_cast<double>(max_late), static_cast<unsigned long long>(overruns),
      daq::to_string(tk.state()), static_cast<unsigned long long>(tn.takeovers),
      static_cast<unsigned long long>(tn.parks), static_cast<unsigned long long>(tn.resumes),
      static_cast<unsigned long long>(tn.resumes_refused),
      static_cast<unsigned long long>(requests), static_cast<unsigned long long>(own_pairs),
      static_cast<unsigned long long>(tn.no_feedback_cycles), takeover_line,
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
      tick_to_bus.summary().c_str(), round_trip.summary().c_str(), e2e_line,
      input_to_tick.summary().c_str());
  (void)rx_closed;
  own->mark_closed();
  shm::Segment::unlink(daq::daq_segment_name(instance));
  return 0;
}
