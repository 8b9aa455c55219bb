// `drivesim record`: drain a live core's telemetry ring into a CSV file until the core stops.

#include <getopt.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cstring>
#include <ctime>
#include <iostream>
#include <optional>
#include <string>

#include "commands.hpp"
#include "drivesim/config/rig.hpp"
#include "drivesim/nonrt/core_attach.hpp"

namespace drivesim::cli {

namespace {
std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop.store(true); }

constexpr const char* kUsage = R"(usage: drivesim record [options] --csv FILE

Records a running drivesim-core's telemetry (one row per tick) to FILE until the core stops or
this is signalled. A reader that falls behind the ring loses the oldest samples; each row's
gap_before column says how many ticks were lost right before it, and the total is printed.

options:
      --csv FILE        output file (required)
      --instance NAME   core instance (default: default)
      --wait S          wait up to S seconds for the core to appear (default: 10)
  -q, --quiet           only errors
  -h, --help            this text
)";
}  // namespace

int record_main(int argc, char** argv) {
  enum { kCsv = 256, kInstance, kWait };
  static const option longopts[] = {{"csv", required_argument, nullptr, kCsv},
                                    {"instance", required_argument, nullptr, kInstance},
                                    {"wait", required_argument, nullptr, kWait},
                                    {"quiet", no_argument, nullptr, 'q'},
                                    {"help", no_argument, nullptr, 'h'},
                                    {nullptr, 0, nullptr, 0}};
  std::string instance = "default", csv_path;
  double wait_s = 10;
  bool quiet = false;
  optind = 1;
  opterr = 0;
  int c;
  while ((c = getopt_long(argc, argv, ":qh", longopts, nullptr)) != -1) {
    switch (c) {
      case kCsv: csv_path = optarg; break;
      case kInstance:
        instance = optarg;
        if (!config::valid_instance_name(instance)) return usage_error("record", "--instance: invalid name '" + instance + "'");
        break;
      case kWait: {
        char* end = nullptr;
        wait_s = std::strtod(optarg, &end);
        if (end == optarg || *end || wait_s < 0) return usage_error("record", std::string("--wait: '") + optarg + "' is not a number of seconds");
        break;
      }
      case 'q': quiet = true; break;
      case 'h': std::cout << kUsage; return 0;
      case ':': return usage_error("record", std::string("option ") + argv[optind - 1] + " needs a value");
      default: return usage_error("record", std::string("unknown option ") + argv[optind - 1]);
    }
  }
  if (optind != argc) return usage_error("record", std::string("unexpected argument '") + argv[optind] + "'");
  if (csv_path.empty()) return usage_error("record", "--csv FILE is required");

  std::optional<shm::Segment> seg;
  try {
    seg.emplace(nonrt::attach_core(instance, wait_s, !quiet));
  } catch (const shm::SegmentError& e) {
    std::cerr << "drivesim record: " << e.what() << "\n";
    return 1;
  }
  auto& cs = seg->as<shm::CoreSegment>();
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);

  int rc = 0;
  try {
    nonrt::TelemetryCsv csv(csv_path);
    // A tap, not the ring's consumer: the DDS bridge and the MCAP recorder read the same ring.
    shm::RingTap<shm::TelemetrySample, 8192> ring(cs.telemetry);
    shm::TelemetrySample s;
    std::uint64_t last_lost = ring.lost();
    if (!quiet) std::cerr << "drivesim record: recording instance '" << instance << "' to " << csv_path << "\n";
    std::uint64_t since_flush = 0;
    for (;;) {
      bool any = false;
      while (ring.read(s)) {
        csv.write(s, ring.lost() - last_lost);
        last_lost = ring.lost();
        any = true;
        ++since_flush;
      }
      if (since_flush >= 1000) {  // at most a second of ticks lost if this process dies
        csv.flush();
        since_flush = 0;
      }
      if (g_stop.load()) break;
      if (!any) {
        if (!nonrt::core_running(*seg)) {
          while (ring.read(s)) {
            csv.write(s, ring.lost() - last_lost);
            last_lost = ring.lost();
          }
          break;
        }
        timespec ts{0, 5000000};  // 5 ms: the ring holds 8 s at 1 kHz
        nanosleep(&ts, nullptr);
      }
    }
    csv.flush();
    if (!quiet) {
      std::cerr << "drivesim record: " << csv.rows() << " rows, " << csv.gaps() << " gaps ("
                << csv.lost() << " ticks lost)\n";
    }
  } catch (const std::exception& e) {
    std::cerr << "drivesim record: " << e.what() << "\n";
    rc = 1;
  }
  return rc;
}

}  // namespace drivesim::cli
