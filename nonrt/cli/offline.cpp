// `drivesim offline`: the core's pipeline (vehicle → washout → IK → PID → simulated rig) in
// stepped time for a scenario, as fast as the machine allows and deterministically, writing the
// run's telemetry as CSV. No shared memory, no real-time set-up: a batch job for any machine.

#include <getopt.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "commands.hpp"
#include "drivesim/config/reader.hpp"
#include "drivesim/config/rig.hpp"
#include "drivesim/core/batch.hpp"
#include "drivesim/nonrt/core_attach.hpp"
#include "drivesim/recorder/offline_recording.hpp"
#include "drivesim/version.hpp"

namespace drivesim::cli {

namespace {

namespace fs = std::filesystem;

// What the run writes for each telemetry sample: the CSV takes every `decimate`th tick, the
// MCAP recording every tick. It runs on run_batch's sink thread (SinkThread::kBackground): the
// formatting (about a sixth of a tick's work) takes what the vehicle and motion threads leave of
// the cores, and the files are the same, row for row.
class SampleWriter {
 public:
  SampleWriter(nonrt::TelemetryCsv& csv, std::uint64_t decimate, recorder::TelemetryWriter* mcap)
      : csv_(csv), decimate_(decimate), mcap_(mcap) {}

  void write(const shm::TelemetrySample& sample, std::uint64_t gap) {
    if (mcap_) mcap_->write(sample, gap);
    pending_gap_ += gap;
    if (n_++ % decimate_ == 0) {
      csv_.write(sample, pending_gap_);
      pending_gap_ = 0;
    }
  }

 private:
  nonrt::TelemetryCsv& csv_;
  const std::uint64_t decimate_;
  recorder::TelemetryWriter* const mcap_;
  std::uint64_t n_ = 0, pending_gap_ = 0;
};

constexpr const char* kUsage = R"(usage: drivesim offline [options] --out DIR

Runs the core's pipeline for a scenario in stepped time: the scenario's driver (scripted or the
closed-loop virtual driver) → the vehicle model on the scenario's road → washout → inverse
kinematics → supervisor → PID → the simulated hydraulic rig, as fast as the machine allows and
deterministically (the same inputs give the same file, bit for bit). Writes DIR/telemetry.csv
(a header row, then one row per tick or per --decimate ticks; SI units, ISO 8855 axes; the
columns are listed in docs/telemetry.md) and DIR/run.json (what ran, and its summary), and
prints a summary line with the real-time factor.

options:
  -c, --config FILE     rig file (default: $DRIVESIM_CONFIG, else config/rig.toml in the working
                        directory, else the one beside the build): vehicle, platform, timing
  -s, --scenario FILE   scenario (default: the rig file's rig.scenario)
      --vehicle FILE    a vehicle file instead of the rig's (e.g. to compare chassis models)
  -d, --duration S      simulated seconds (default: the scenario's duration)
  -o, --out DIR         output folder, created if missing (required)
      --decimate N      write every Nth tick (default 1: every tick)
      --fault KIND@T    inject a fault at T seconds: nan (a non-finite value in the chain),
                        core-stall (the core's work stops; the DAQ's watchdog must park),
                        feedback-loss (0.5 s without actuator feedback), estop
      --no-motion       the vehicle only (no washout, platform or rig; plat_* columns are 0)
      --mcap            also write DIR/recording.mcap: every tick (whatever --decimate says),
                        the run's metadata and files (docs/recording.md)
      --threads N       1: every tick's work on one thread; 2: the motion half of each tick
                        (washout, PIDs, the simulated rig) on a second thread, overlapped with
                        the next ticks' vehicle. Same output bit for bit. (default: 2 when the
                        motion chain runs and the machine has two or more CPUs, else 1; the
                        CSV/MCAP writing has its own thread, at background priority,
                        either way)
  -q, --quiet           no progress, only the summary line and errors
  -h, --help            this text

exit status: 0 ok, 1 runtime failure, 2 bad usage or configuration
)";

struct Options {
  std::optional<fs::path> config, scenario, vehicle;
  std::optional<fs::path> out;
  double duration_s = 0;
  long decimate = 1;
  std::optional<core::FaultInjection> fault;
  bool motion = true;
  bool mcap = false;
  bool quiet = false;
  int threads = 0;  // 0: chosen (see --help)
};

std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) { g_stop.store(true); }

std::string json_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '"' || c == '\\') o += '\\';
    if (static_cast<unsigned char>(c) < 0x20) continue;
    o += c;
  }
  return o;
}

std::string num(double v) {
  if (!std::isfinite(v)) return "null";
  char b[40];
  std::snprintf(b, sizeof b, "%.6g", v);
  return b;
}

}  // namespace

int offline_main(int argc, char** argv) {
  enum { kVehicle = 256, kDecimate, kFault, kNoMotion, kMcap, kThreads };
  static const option longopts[] = {{"config", required_argument, nullptr, 'c'},
                                    {"scenario", required_argument, nullptr, 's'},
                                    {"vehicle", required_argument, nullptr, kVehicle},
                                    {"duration", required_argument, nullptr, 'd'},
                                    {"out", required_argument, nullptr, 'o'},
                                    {"decimate", required_argument, nullptr, kDecimate},
                                    {"fault", required_argument, nullptr, kFault},
                                    {"no-motion", no_argument, nullptr, kNoMotion},
                                    {"mcap", no_argument, nullptr, kMcap},
                                    {"threads", required_argument, nullptr, kThreads},
                                    {"quiet", no_argument, nullptr, 'q'},
                                    {"help", no_argument, nullptr, 'h'},
                                    {nullptr, 0, nullptr, 0}};
  Options o;
  optind = 1;
  opterr = 0;
  int c;
  while ((c = getopt_long(argc, argv, ":c:s:d:o:qh", longopts, nullptr)) != -1) {
    switch (c) {
      case 'c':
        o.config = optarg;
        break;
      case 's':
        o.scenario = optarg;
        break;
      case kVehicle:
        o.vehicle = optarg;
        break;
      case 'd': {
        char* end = nullptr;
        o.duration_s = std::strtod(optarg, &end);
        if (end == optarg || *end || !(o.duration_s > 0) || !std::isfinite(o.duration_s))
          return usage_error("offline", std::string("--duration: '") + optarg +
                                            "' is not a positive number of seconds");
        break;
      }
      case 'o':
        o.out = optarg;
        break;
      case kDecimate: {
        char* end = nullptr;
        errno = 0;
        o.decimate = std::strtol(optarg, &end, 10);
        if (errno || end == optarg || *end || o.decimate < 1 || o.decimate > 1000000)
          return usage_error(
              "offline", std::string("--decimate: '") + optarg + "' is not an integer 1 … 1000000");
        break;
      }
      case kFault:
        try {
          o.fault = core::parse_fault(optarg);
        } catch (const std::invalid_argument& e) {
          return usage_error("offline", std::string("--fault: ") + e.what());
        }
        break;
      case kNoMotion:
        o.motion = false;
        break;
      case kMcap:
        o.mcap = true;
        break;
      case kThreads:
        if (std::strcmp(optarg, "1") == 0) {
          o.threads = 1;
        } else if (std::strcmp(optarg, "2") == 0) {
          o.threads = 2;
        } else {
          return usage_error("offline", std::string("--threads: '") + optarg + "' is not 1 or 2");
        }
        break;
      case 'q':
        o.quiet = true;
        break;
      case 'h':
        std::cout << kUsage;
        return 0;
      case ':':
        return usage_error("offline", std::string("option ") + argv[optind - 1] + " needs a value");
      default:
        return usage_error("offline", std::string("unknown option ") + argv[optind - 1]);
    }
  }
  if (optind != argc)
    return usage_error("offline", std::string("unexpected argument '") + argv[optind] + "'");
  if (!o.out) return usage_error("offline", "--out DIR is required");

  // Configuration: the rig, the scenario, the models. Nothing is written before all of it is
  // valid, so a bad file costs nothing.
  const fs::path rig_path = o.config ? *o.config : config::default_rig_path();
  config::RigConfig rig;
  driver::Scenario scenario;
  core::CoreModel model;
  try {
    rig = config::load_rig(rig_path);
    const fs::path sc = o.scenario ? *o.scenario : rig.scenario_file;
    if (sc.empty()) {
      std::cerr << "drivesim offline: no scenario (--scenario FILE, or rig.scenario in "
                << rig_path.string() << ")\n";
      return 2;
    }
    scenario = driver::load_scenario(sc);
    core::ModelChoices choices;
    choices.vehicle_file = o.vehicle;
    choices.motion = o.motion;
    model = core::build_core_model(rig, &scenario, choices);
  } catch (const config::ConfigError& e) {
    std::cerr << "drivesim offline: configuration refused: " << e.what() << "\n";
    return 2;
  }
  if (o.fault) {
    if (!model.motion) {
      std::cerr << "drivesim offline: --fault acts on the motion platform, and this run has "
                   "none (--no-motion, or no [motion] platform in the rig file)\n";
      return 2;
    }
    model.fault = *o.fault;
  }
  model.motion_start_parked = true;  // a rig already homed, parked at neutral
  const double duration = o.duration_s > 0 ? o.duration_s : scenario.duration_s;

  std::error_code ec;
  fs::create_directories(*o.out, ec);
  if (ec) {
    std::cerr << "drivesim offline: cannot create " << o.out->string() << ": " << ec.message()
              << "\n";
    return 1;
  }
  const fs::path csv_path = *o.out / "telemetry.csv";

  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);

  try {
    // The core's segment layout in private memory: the same rings and slot as a live run.
    auto seg = std::make_unique<shm::CoreSegment>();
    core::init_core_segment(*seg, model.period_ns);
    core::CorePipeline pipe(model, *seg);
    nonrt::TelemetryCsv csv(csv_path);
    std::unique_ptr<recorder::TelemetryWriter> mcap;
    if (o.mcap) {
      recorder::RunInfo info = recorder::offline_run_info(rig_path, scenario.file, o.vehicle);
      if (o.fault)
        info.extra["fault_injected"] =
            std::string(core::to_string(o.fault->kind)) + "@" + num(o.fault->time_s);
      mcap = recorder::open_offline_recording(*o.out, info);
    }
    SampleWriter writer(csv, static_cast<std::uint64_t>(o.decimate), mcap.get());
    // Overlapping the motion half pays only with a core for it (and nothing to overlap without).
    const int threads = !model.motion ? 1
                        : o.threads   ? o.threads
                                      : (std::thread::hardware_concurrency() >= 2 ? 2 : 1);
    double last_t = -1;
    const bool show_progress = !o.quiet && ::isatty(STDERR_FILENO);
    const auto wall0 = std::chrono::steady_clock::now();
    core::BatchResult r = core::run_batch(
        pipe, *seg, scenario, duration, g_stop,
        [&](const shm::TelemetrySample& s, std::uint64_t gap) { writer.write(s, gap); },
        [&](double t) {
          last_t = t;
          if (show_progress && std::fmod(t, 10.0) < 0.5) {
            std::fprintf(stderr, "\rdrivesim offline: %.0f / %.0f s", t, duration);
          }
        },
        threads == 2, core::SinkThread::kBackground);
    if (show_progress && last_t >= 0) std::fputc('\n', stderr);
    csv.flush();
    if (mcap) mcap->close(g_stop.load() ? "interrupted" : "completed");
    // The real-time factor covers the whole job, the last rows written included.
    r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();

    const core::CoreData& d = pipe.data();
    const motion::SupervisorOutput& so = d.motion_out.supervisor;
    const std::string motion_state =
        model.motion ? motion::to_string(so.state) : std::string("none");
    const std::string fault_name = motion::to_string(so.latched_cause);
    std::ofstream js(*o.out / "run.json");
    js << "{\n  \"software\": \"drivesim " << kVersion << "\",\n"
       << "  \"rig\": \"" << json_escape(rig_path.string()) << "\",\n"
       << "  \"scenario\": \"" << json_escape(scenario.file.string()) << "\",\n"
       << "  \"scenario_name\": \"" << json_escape(scenario.name) << "\",\n"
       << "  \"vehicle\": \"" << json_escape(model.vehicle.name) << "\",\n"
       << "  \"chassis_model\": \"" << core::to_string(model.vehicle.kind) << "\",\n"
       << "  \"motion\": " << (model.motion ? "true" : "false") << ",\n"
       << "  \"fault_injected\": \""
       << (o.fault ? std::string(core::to_string(o.fault->kind)) + "@" + num(o.fault->time_s)
                   : std::string("none"))
       << "\",\n"
       << "  \"duration_s\": " << num(r.sim_s) << ",\n"
       << "  \"ticks\": " << r.ticks << ",\n"
       << "  \"rows\": " << csv.rows() << ",\n"
       << "  \"decimate\": " << o.decimate << ",\n"
       << "  \"threads\": " << threads << ",\n"
       << "  \"wall_s\": " << num(r.wall_s) << ",\n"
       << "  \"realtime_factor\": " << num(r.realtime_factor()) << ",\n"
       << "  \"vehicle_model_faults\": " << d.model_faults << ",\n"
       << "  \"input_timeouts\": " << d.input_timeouts << ",\n"
       << "  \"final_motion_state\": \"" << motion_state << "\",\n"
       << "  \"motion_fault\": \"" << fault_name << "\",\n"
       << "  \"motion_fault_time_s\": " << num(so.latched_time_s) << ",\n"
       << "  \"daq_took_over\": " << (d.daq_out.engaged ? "true" : "false") << ",\n"
       << "  \"distance_m\": " << num(d.last_state.distance_m) << "\n}\n";
    js.close();
    if (!js) {
      std::cerr << "drivesim offline: cannot write " << (*o.out / "run.json").string() << "\n";
      return 1;
    }
    std::printf(
        "drivesim offline: %s on %s (%s%s): %.1f s simulated in %.2f s, %.0f× real time%s; "
        "%llu rows → %s; motion %s%s%s\n",
        scenario.name.c_str(), model.vehicle.name.c_str(), core::to_string(model.vehicle.kind),
        model.motion ? " + motion" : "", r.sim_s, r.wall_s, r.realtime_factor(),
        threads == 2 ? " (motion on a second thread)" : "",
        static_cast<unsigned long long>(csv.rows()), csv_path.c_str(), motion_state.c_str(),
        so.latched_cause != motion::FaultCause::kNone ? (", fault " + fault_name).c_str() : "",
        d.daq_out.engaged ? ", parked by the DAQ's watchdog" : "");
    if (g_stop.load()) {
      std::cerr << "drivesim offline: interrupted; the files hold the run up to then\n";
      return 1;
    }
  } catch (const std::exception& e) {
    std::cerr << "drivesim offline: " << e.what() << "\n";
    return 1;
  }
  return 0;
}

}  // namespace drivesim::cli
