// drivesim-console: the experiment console. Serves a web page on 127.0.0.1:8080 with the status
// of every process of the rig, live plots, the latency histograms and the run controls.
// (Non-real-time process.)

#include <getopt.h>
#include <pthread.h>
#include <signal.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <optional>
#include <string>

#include "drivesim/config/rig.hpp"
#include "drivesim/console/dds_source.hpp"
#include "drivesim/console/operator_mailbox.hpp"
#include "drivesim/console/protocol.hpp"
#include "drivesim/console/run_controller.hpp"
#include "drivesim/console/server.hpp"
#include "drivesim/console/shm_source.hpp"
#include "drivesim/dds/state_source.hpp"
#include "drivesim/version.hpp"

namespace {

namespace fs = std::filesystem;
using namespace drivesim;

constexpr const char* kUsage = R"(usage: drivesim-console [options]

The experiment console: a web page with the status of every process of the rig (alive,
heartbeat age, faults, counters), live plots of the vehicle and the platform, the core's latency
histograms, and the controls: choose a scenario, enter the participant and session notes, start
and stop a run, e-stop, safe home, resume. Open http://127.0.0.1:8080/ (see docs/console.md).

options:
      --listen ADDR:PORT  where to serve (default: 127.0.0.1:8080; port 0: any free port).
                          Beyond loopback a --token is required: it refuses to start without
      --token FILE|VALUE  the token the controls need (the first line of FILE, or VALUE; at
                          least 12 characters). Optional on loopback; when given, required there too
      --instance NAME     the rig's instance (default: default)
      --source shm|dds    where status, plots, histograms and events come from: shm (default)
                          reads the core's segment on this machine; dds subscribes to the topics
                          drivesim-bridge publishes (RigStatus, VehicleState, MotionState with
                          the platform's pose, LatencyStats, ExperimentEvent), from any machine
                          on the DDS network. Runs and the e-stop act on this machine either way
      --dds-config FILE   --source dds: Cyclone DDS configuration (default:
                          config/dds/loopback.xml, shared memory through iox-roudi;
                          loopback-noshm.xml: UDP only)
      --dds-domain N      --source dds: DDS domain id 0 … 230 (default: 0)
      --scenarios DIR     the scenarios to offer (default: the shipped config/scenarios)
      --runs DIR          where runs are written, RUNS/<yyyymmdd-HHMMSS>-<scenario>/ (default: runs)
      --rig FILE          the rig file a run's core uses (default: $DRIVESIM_CONFIG, else the
                          shipped config/rig.toml)
      --rig-set SET       the processes of a run: full (as scripts/demo: simulated hydraulic rig
                          on a simulated CAN bus behind drivesim-daq, the cab emulator and its
                          host link) or simple (the core's in-process platform and
                          drivesim-driver) (default: full when its programs are built)
      --web DIR           the page's files (default: the build tree's, with uPlot from npm)
  -q, --quiet             only errors
  -h, --help              this text
      --version           print the version

exit status: 0 ok (stopped by SIGINT/SIGTERM), 1 runtime failure, 2 bad usage
)";

[[noreturn]] void usage_error(const std::string& m) {
  std::cerr << "drivesim-console: " << m << "\n(see drivesim-console --help)\n";
  std::exit(2);
}

fs::path self_dir() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  return ec ? fs::current_path() : exe.parent_path();
}

}  // namespace

int main(int argc, char** argv) {
  enum {
    kListen = 256,
    kToken,
    kInstance,
    kScenarios,
    kRuns,
    kRig,
    kRigSet,
    kWeb,
    kSource,
    kDdsConfig,
    kDdsDomain,
    kVersionOpt
  };
  static const option longopts[] = {{"listen", required_argument, nullptr, kListen},
                                    {"token", required_argument, nullptr, kToken},
                                    {"instance", required_argument, nullptr, kInstance},
                                    {"scenarios", required_argument, nullptr, kScenarios},
                                    {"runs", required_argument, nullptr, kRuns},
                                    {"rig", required_argument, nullptr, kRig},
                                    {"web", required_argument, nullptr, kWeb},
                                    {"rig-set", required_argument, nullptr, kRigSet},
                                    {"source", required_argument, nullptr, kSource},
                                    {"dds-config", required_argument, nullptr, kDdsConfig},
                                    {"dds-domain", required_argument, nullptr, kDdsDomain},
                                    {"quiet", no_argument, nullptr, 'q'},
                                    {"help", no_argument, nullptr, 'h'},
                                    {"version", no_argument, nullptr, kVersionOpt},
                                    {nullptr, 0, nullptr, 0}};
  std::string listen_spec = "127.0.0.1:8080";
  std::optional<std::string> token_arg;
  std::string instance = "default";
  std::optional<fs::path> scenarios, rig;
  fs::path runs = "runs";
  fs::path web = DRIVESIM_CONSOLE_WEB_DIR;
  bool quiet = false;
  std::string rig_set;
  bool web_given = false;
  bool use_dds = false, dds_option = false;
  console::DdsSourceOptions dds_opt;
  opterr = 0;
  int c;
  while ((c = getopt_long(argc, argv, ":qh", longopts, nullptr)) != -1) {
    switch (c) {
      case kListen:
        listen_spec = optarg;
        break;
      case kToken:
        token_arg = optarg;
        break;
      case kInstance:
        instance = optarg;
        if (!config::valid_instance_name(instance))
          usage_error("--instance: '" + instance + "' must be 1-32 characters of A-Z a-z 0-9 _ -");
        break;
      case kScenarios:
        scenarios = optarg;
        break;
      case kRuns:
        runs = optarg;
        break;
      case kRig:
        rig = optarg;
        break;
      case kWeb:
        web = optarg;
        break;
      case kRigSet:
        rig_set = optarg;
        if (rig_set != "full" && rig_set != "simple")
          usage_error("--rig-set: '" + rig_set + "' is not full or simple");
        break;
      case kSource: {
        const auto k = dds::parse_state_source_kind(optarg);
        if (!k) usage_error(std::string("--source: '") + optarg + "' is not shm or dds");
        use_dds = *k == dds::StateSourceKind::kDds;
        break;
      }
      case kDdsConfig:
        dds_opt.participant.config = optarg;
        dds_option = true;
        break;
      case kDdsDomain: {
        const auto d = dds::parse_dds_domain(optarg);
        if (!d)
          usage_error(std::string("--dds-domain: '") + optarg + "' is not a domain id 0 … 230");
        dds_opt.participant.domain = *d;
        dds_option = true;
        break;
      }
      case 'q':
        quiet = true;
        break;
      case 'h':
        std::cout << kUsage;
        return 0;
      case kVersionOpt:
        std::cout << "drivesim-console " << kVersion << "\n";
        return 0;
      case ':':
        usage_error(std::string("option ") + argv[optind - 1] + " needs a value");
      default:
        usage_error(std::string("unknown option ") + argv[optind - 1]);
    }
  }
  if (optind < argc) usage_error(std::string("unexpected argument '") + argv[optind] + "'");
  if (dds_option && !use_dds) usage_error("--dds-config and --dds-domain are for --source dds");

  console::ConsoleConfig cfg;
  std::error_code ec;
  try {
    cfg.listen = console::parse_listen(listen_spec);
    if (token_arg) cfg.token = console::resolve_token(*token_arg);
    console::check_token_rule(cfg.listen, cfg.token);
  } catch (const std::invalid_argument& e) {
    usage_error(e.what());
  }
  cfg.instance = instance;
  cfg.scenarios_dir = scenarios ? *scenarios : config::find_shipped_file("config/scenarios");
  if (!web_given && !fs::is_regular_file(web / "index.html", ec)) {
    // Installed: PREFIX/bin/drivesim-console → PREFIX/share/drivesim/console/web.
    web = self_dir().parent_path() / "share/drivesim/console/web";
  }
  cfg.web_root = web;
  cfg.quiet = quiet;
  if (!fs::is_directory(cfg.scenarios_dir, ec))
    usage_error("--scenarios: no folder '" + cfg.scenarios_dir.string() + "'");
  if (!fs::is_regular_file(cfg.web_root / "index.html", ec))
    usage_error("--web: no index.html in '" + cfg.web_root.string() + "'");
  const fs::path rig_file = rig ? *rig : config::default_rig_path();
  if (!fs::is_regular_file(rig_file, ec)) usage_error("--rig: no file '" + rig_file.string() + "'");
  const fs::path bin_dir = self_dir();
  if (rig_set.empty()) {
    rig_set = "full";
    for (const auto& p : console::ProcessRunController::programs(console::RigSet::kFull))
      if (access((bin_dir / p).c_str(), X_OK) != 0) rig_set = "simple";
  }
  const fs::path config_dir =
      config::find_shipped_file("config/daq/sim.toml").parent_path().parent_path();
  fs::create_directories(runs, ec);
  if (ec) usage_error("--runs: cannot create '" + runs.string() + "': " + ec.message());

  // SIGINT/SIGTERM are taken by sigwait() in this thread only: blocked before any thread starts,
  // so civetweb's and the publisher's threads never see them (the run's processes get an empty
  // mask from posix_spawn).
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGINT);
  sigaddset(&stop_signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);
  signal(SIGPIPE, SIG_IGN);

  try {
    console::OperatorMailbox mailbox(instance);
    console::ShmSource source(instance);
    std::unique_ptr<console::DdsSource> dds_source;
    if (use_dds) dds_source = std::make_unique<console::DdsSource>(dds_opt);
    console::DataSource& data = dds_source ? static_cast<console::DataSource&>(*dds_source)
                                           : static_cast<console::DataSource&>(source);
    console::ProcessRunController runner(
        {bin_dir, fs::absolute(rig_file),
         rig_set == "full" ? console::RigSet::kFull : console::RigSet::kSimple,
         fs::absolute(config_dir), fs::absolute(runs), instance, 3.0});
    console::Console server(cfg, data, source, runner, mailbox);
    if (dds_source && !quiet)
      std::printf("drivesim-console: data from %s\n", dds_source->describe().c_str());
    std::printf(
        "drivesim-console: listening on http://%s:%d/ (instance '%s', operator mailbox %s, %s rig "
        "set, runs in %s)\n",
        cfg.listen.host.find(':') != std::string::npos ? ("[" + cfg.listen.host + "]").c_str()
                                                       : cfg.listen.host.c_str(),
        server.port(), instance.c_str(), mailbox.name().c_str(), rig_set.c_str(),
        fs::absolute(runs).c_str());
    if (!server.plots_available())
      std::printf("drivesim-console: uPlot is not in %s: the page says the plots are unavailable\n",
                  (cfg.web_root / "node_modules").c_str());
    std::fflush(stdout);
    int sig = 0;
    sigwait(&stop_signals, &sig);
    if (const auto r = runner.current(); r && r->state == "running") {
      server.log_event("info", "console stopping: stopping run " + r->id);
      runner.stop();
    }
  } catch (const std::exception& e) {
    std::cerr << "drivesim-console: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
