// drivesim-driver: the scripted virtual driver. Plays a scenario's driver script into a running
// core's driver-input ring at the scenario's rate, in real time. (Non-real-time process.)

#include <getopt.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstring>
#include <iostream>
#include <optional>
#include <string>

#include "drivesim/config/reader.hpp"
#include "drivesim/config/rig.hpp"
#include "drivesim/driver/scenario.hpp"
#include "drivesim/driver/virtual_driver.hpp"
#include "drivesim/nonrt/core_attach.hpp"
#include "drivesim/rt/clock.hpp"
#include "drivesim/version.hpp"

namespace {

using namespace drivesim;

constexpr const char* kUsage = R"(usage: drivesim-driver [options] SCENARIO

The virtual driver: plays the [driver] of SCENARIO (a scenario TOML file, see
docs/scenarios.md) into a running drivesim-core's driver-input ring, in real time, then exits:
a script (kind = "script"), or the closed-loop driver (kind = "virtual") that follows the
scenario's road and speed profile from the core's published vehicle state.
When it stops sending, the core notices the timeout and applies safe inputs (no throttle,
brake applied).

options:
      --instance NAME   core instance to drive (default: default)
      --wait S          wait up to S seconds for the core to appear (default: 10)
      --loop            start the script again when it ends, until signalled
  -q, --quiet           only errors
  -h, --help            this text
      --version         print the version
)";

[[noreturn]] void usage_error(const std::string& m) {
  std::cerr << "drivesim-driver: " << m << "\n(see drivesim-driver --help)\n";
  std::exit(2);
}

std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop.store(true); }

}  // namespace

int main(int argc, char** argv) {
  enum { kInstance = 256, kWait, kLoop, kVersionOpt };
  static const option longopts[] = {{"instance", required_argument, nullptr, kInstance},
                                    {"wait", required_argument, nullptr, kWait},
                                    {"loop", no_argument, nullptr, kLoop},
                                    {"quiet", no_argument, nullptr, 'q'},
                                    {"help", no_argument, nullptr, 'h'},
                                    {"version", no_argument, nullptr, kVersionOpt},
                                    {nullptr, 0, nullptr, 0}};
  std::string instance = "default";
  double wait_s = 10;
  bool loop = false, quiet = false;
  opterr = 0;
  int c;
  while ((c = getopt_long(argc, argv, ":qh", longopts, nullptr)) != -1) {
    switch (c) {
      case kInstance:
        instance = optarg;
        if (!config::valid_instance_name(instance)) usage_error("--instance: invalid name '" + instance + "'");
        break;
      case kWait: {
        char* end = nullptr;
        wait_s = std::strtod(optarg, &end);
        if (end == optarg || *end || wait_s < 0) usage_error(std::string("--wait: '") + optarg + "' is not a number of seconds");
        break;
      }
      case kLoop: loop = true; break;
      case 'q': quiet = true; break;
      case 'h': std::cout << kUsage; return 0;
      case kVersionOpt: std::cout << "drivesim-driver " << drivesim::kVersion << "\n"; return 0;
      case ':': usage_error(std::string("option ") + argv[optind - 1] + " needs a value");
      default: usage_error(std::string("unknown option ") + argv[optind - 1]);
    }
  }
  if (optind != argc - 1) usage_error("expected exactly one SCENARIO file");

  driver::Scenario sc;
  try {
    sc = driver::load_scenario(argv[optind]);
  } catch (const config::ConfigError& e) {
    std::cerr << "drivesim-driver: scenario refused: " << e.what() << "\n";
    return 2;
  }

  std::optional<shm::Segment> seg;
  try {
    seg.emplace(nonrt::attach_core(instance, wait_s, !quiet));
  } catch (const shm::SegmentError& e) {
    std::cerr << "drivesim-driver: " << e.what() << "\n";
    return 1;
  }
  auto& cs = seg->as<shm::CoreSegment>();
  const auto pid = static_cast<std::int32_t>(::getpid());
  if (!cs.driver_input.try_claim_producer(pid)) {
    std::cerr << "drivesim-driver: the core's driver-input ring already has a live producer "
                 "(another drivesim-driver or drivesim-cab is connected)\n";
    return 1;
  }
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);

  shm::RingProducer<shm::DriverInput, 256> ring(cs.driver_input);
  driver::ScenarioDriver drv(sc);  // scripted, or closed-loop on the core's state slot
  const auto period_ns = static_cast<std::int64_t>(std::llround(1e9 / sc.driver_rate_hz));
  const auto duration_ns = static_cast<std::int64_t>(sc.duration_s * 1e9);
  rt::RealtimeClock clock;
  if (!quiet) {
    std::cerr << "drivesim-driver: playing '" << sc.name << "' (" << sc.duration_s << " s at "
              << sc.driver_rate_hz << " Hz) into instance '" << instance << "'\n";
  }
  std::uint64_t seq = 0;
  std::int64_t start = clock.now();
  std::int64_t next = start;
  int last_report_s = -1;
  int rc = 0;
  while (!g_stop.load()) {
    std::int64_t t = next - start;
    if (t >= duration_ns) {
      if (!loop) break;
      start = next;
      t = 0;
    }
    shm::VehicleState vs{};
    cs.vehicle_state.load(vs);
    shm::DriverInput in = drv.sample(static_cast<double>(t) * 1e-9, driver::observe(vs));
    in.seq = ++seq;
    in.source_time_ns = clock.now();
    ring.push(in);
    if (!quiet && static_cast<int>(t / 1000000000) != last_report_s) {
      last_report_s = static_cast<int>(t / 1000000000);
      if (last_report_s % 5 == 0) {
        const auto& st = cs.status;
        std::cerr << "drivesim-driver: t=" << last_report_s << " s, sent " << seq
                  << ", core tick " << st.ticks.load() << "\n";
      }
    }
    // Check the core once per 100 inputs (a syscall, fine here: this is not the RT process).
    if (seq % 100 == 0 && !nonrt::core_running(*seg)) {
      std::cerr << "drivesim-driver: the core stopped; exiting\n";
      rc = 1;
      break;
    }
    next += period_ns;
    clock.sleep_until(next);
  }
  cs.driver_input.release_producer(pid);
  if (!quiet) std::cerr << "drivesim-driver: done, " << seq << " inputs sent\n";
  return rc;
}
