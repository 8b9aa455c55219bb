// drivesim-recorder: records a running core's telemetry to DIR/recording.mcap (docs/recording.md)
// through a tap on the telemetry ring, so it reads beside the ring's consumer (the DDS bridge)
// without taking anything from it.

#include <getopt.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <iostream>
#include <optional>
#include <string>

#include "drivesim/config/rig.hpp"
#include "drivesim/nonrt/core_attach.hpp"
#include "drivesim/recorder/telemetry_mcap.hpp"
#include "drivesim/version.hpp"

namespace {

namespace fs = std::filesystem;
namespace rec = drivesim::recorder;
namespace shm = drivesim::shm;

std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) { g_stop.store(true); }

constexpr const char* kUsage = R"(usage: drivesim-recorder [options] --out DIR

Records a running drivesim-core's telemetry, every tick, to DIR/recording.mcap: one channel per
message kind (vehicle state, motion state, driver input, timing) as JSON with its JSON Schema
embedded (Foxglove and PlotJuggler open the file as it is), a gap record whenever the tick
sequence jumps, and the run's metadata (participant, notes, scenario, rig files with SHA-256,
software version, start time). Chunks are written and synced every 0.5 s of recording, so a
crash loses at most the last second. It reads the telemetry ring through a tap: it takes nothing
from the ring's consumer and cannot slow the core. Stops when the core stops (with --stay: waits
for the next core and goes on in the same file), or on SIGINT or SIGTERM, and closes the file
properly. `drivesim export DIR --csv` converts the recording.

options:
  -o, --out DIR          output folder, created if missing (required)
      --instance NAME    core instance (default: default)
      --participant ID   who drove (metadata)
      --notes TEXT       session notes (metadata)
      --scenario FILE    the scenario the core runs (its contents and SHA-256 go into the
                         metadata; default: the rig file's rig.scenario)
  -c, --config FILE      the rig file the core runs (default: $DRIVESIM_CONFIG, else
                         config/rig.toml as the core finds it)
      --from WHERE       oldest: begin with the oldest tick the ring still holds (default; the
                         ring holds 8 s); now: only ticks after the recorder attached
      --wait S           wait up to S seconds for the core to appear (default: 10)
      --stay             when the core stops, wait for the next core under the same instance
                         (its restart under drivesim launch or systemd) and record it into the
                         same file: a drivesim.core_restart metadata record and a core_restart
                         gap mark the change; ends on SIGINT or SIGTERM
  -q, --quiet            no progress line, only errors and the final line
  -h, --help             this text
      --version          print the version

exit status: 0 recorded and closed, 1 runtime failure, 2 bad usage
)";

int usage_error(const std::string& msg) {
  std::cerr << "drivesim-recorder: " << msg << "\n(see drivesim-recorder --help)\n";
  return 2;
}

std::int64_t now_ns(clockid_t clk) {
  timespec ts{};
  clock_gettime(clk, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

}  // namespace

int main(int argc, char** argv) {
  enum { kInstance = 256, kParticipant, kNotes, kScenario, kFrom, kWait, kStay, kVersion };
  static const option longopts[] = {{"out", required_argument, nullptr, 'o'},
                                    {"instance", required_argument, nullptr, kInstance},
                                    {"participant", required_argument, nullptr, kParticipant},
                                    {"notes", required_argument, nullptr, kNotes},
                                    {"scenario", required_argument, nullptr, kScenario},
                                    {"config", required_argument, nullptr, 'c'},
                                    {"from", required_argument, nullptr, kFrom},
                                    {"wait", required_argument, nullptr, kWait},
                                    {"stay", no_argument, nullptr, kStay},
                                    {"quiet", no_argument, nullptr, 'q'},
                                    {"help", no_argument, nullptr, 'h'},
                                    {"version", no_argument, nullptr, kVersion},
                                    {nullptr, 0, nullptr, 0}};
  std::optional<fs::path> out, config_file;
  rec::RunInfo info;
  info.source = "live";
  info.instance = "default";
  bool quiet = false, from_oldest = true, stay = false;
  double wait_s = 10;
  opterr = 0;
  int c;
  while ((c = getopt_long(argc, argv, ":o:c:qh", longopts, nullptr)) != -1) {
    switch (c) {
      case 'o':
        out = optarg;
        break;
      case 'c':
        config_file = optarg;
        break;
      case kInstance:
        info.instance = optarg;
        if (!drivesim::config::valid_instance_name(info.instance)) {
          return usage_error("--instance: '" + info.instance + "' is not [A-Za-z0-9_-]{1,32}");
        }
        break;
      case kParticipant:
        info.participant = optarg;
        break;
      case kNotes:
        info.notes = optarg;
        break;
      case kScenario:
        info.scenario_file = fs::path(optarg);
        break;
      case kFrom:
        if (std::strcmp(optarg, "oldest") == 0) {
          from_oldest = true;
        } else if (std::strcmp(optarg, "now") == 0) {
          from_oldest = false;
        } else {
          return usage_error(std::string("--from: '") + optarg + "' is not oldest or now");
        }
        break;
      case kWait: {
        char* end = nullptr;
        wait_s = std::strtod(optarg, &end);
        if (end == optarg || *end || !(wait_s >= 0) || !std::isfinite(wait_s)) {
          return usage_error(std::string("--wait: '") + optarg + "' is not a number of seconds");
        }
        break;
      }
      case kStay:
        stay = true;
        break;
      case 'q':
        quiet = true;
        break;
      case 'h':
        std::cout << kUsage;
        return 0;
      case kVersion:
        std::cout << "drivesim-recorder " << drivesim::kVersion << "\n";
        return 0;
      case ':':
        return usage_error(std::string("option ") + argv[optind - 1] + " needs a value");
      default:
        return usage_error(std::string("unknown option ") + argv[optind - 1]);
    }
  }
  if (optind != argc) return usage_error(std::string("unexpected argument '") + argv[optind] + "'");
  if (!out) return usage_error("--out DIR is required");
  info.rig_file = config_file ? *config_file : drivesim::config::default_rig_path();
  for (const auto* f : {&*info.rig_file, info.scenario_file ? &*info.scenario_file : nullptr}) {
    std::error_code ec;
    if (f && !fs::is_regular_file(*f, ec)) {
      std::cerr << "drivesim-recorder: " << f->string() << ": no such file\n";
      return 2;
    }
  }

  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);

  std::optional<shm::Segment> seg;
  try {
    seg.emplace(drivesim::nonrt::attach_core(info.instance, wait_s, !quiet));
  } catch (const shm::SegmentError& e) {
    std::cerr << "drivesim-recorder: " << e.what() << "\n";
    return 1;
  }
  const auto& cs = seg->as<shm::CoreSegment>();
  using Tap = shm::RingTap<shm::TelemetrySample, 8192>;
  std::optional<Tap> tap;
  try {
    tap.emplace(cs.telemetry, from_oldest ? Tap::Start::kOldest : Tap::Start::kNewest);
  } catch (const shm::SegmentError& e) {
    std::cerr << "drivesim-recorder: the core's telemetry ring: " << e.what() << "\n";
    return 1;
  }

  std::error_code ec;
  fs::create_directories(*out, ec);
  if (ec) {
    std::cerr << "drivesim-recorder: cannot create " << out->string() << ": " << ec.message()
              << "\n";
    return 1;
  }
  const fs::path file = *out / "recording.mcap";
  info.start_unix_ns = now_ns(CLOCK_REALTIME);
  // The ticks' deadlines are CLOCK_MONOTONIC; this offset puts them on the wall clock.
  info.time_base_ns = info.start_unix_ns - now_ns(CLOCK_MONOTONIC);
  info.extra["core_pid"] = std::to_string(seg->header().writer_pid);
  info.extra["core_period_ns"] = std::to_string(cs.status.period_ns.load());
  info.extra["recorder_pid"] = std::to_string(::getpid());

  try {
    rec::TelemetryWriter w(file, info);
    if (!quiet) {
      std::cerr << "drivesim-recorder: recording instance '" << info.instance << "' to "
                << file.string() << "\n";
    }
    const bool tty = ::isatty(STDERR_FILENO) != 0;
    shm::TelemetrySample s;
    std::uint64_t last_lost = tap->lost();
    const std::int64_t t0 = now_ns(CLOCK_MONOTONIC);
    std::int64_t next_progress = t0 + 1000000000;
    std::int64_t chunk_began = t0;  // wall time of the oldest tick not yet on disk
    std::string ended = "core stopped";
    auto drain = [&] {
      bool any = false;
      while (tap->read(s)) {
        if (!w.pending()) chunk_began = now_ns(CLOCK_MONOTONIC);
        w.write(s, tap->lost() - last_lost);
        last_lost = tap->lost();
        any = true;
      }
      return any;
    };
    for (;;) {
      const bool any = drain();
      const std::int64_t now = now_ns(CLOCK_MONOTONIC);
      if (g_stop.load()) {
        drain();
        ended = "signalled";
        break;
      }
      if (!any) {
        if (!drivesim::nonrt::core_running(*seg)) {
          drain();
          if (!stay) break;
          // --stay: wait for the next core under this instance (another writer or a new
          // segment), then go on in the same file from its oldest tick.
          w.flush();
          if (!quiet) std::cerr << "\ndrivesim-recorder: the core stopped; waiting for the next\n";
          std::optional<shm::Segment> next;
          while (!g_stop.load()) {
            try {
              shm::Segment cand = drivesim::nonrt::attach_core(info.instance, 0.0, false);
              const shm::SegmentHeader& a = seg->header();
              const shm::SegmentHeader& b = cand.header();
              if ((a.writer_pid != b.writer_pid || a.creation_time_ns != b.creation_time_ns) &&
                  drivesim::nonrt::core_running(cand)) {
                next.emplace(std::move(cand));
                break;
              }
            } catch (const std::exception&) {  // not there yet
            }
            timespec ts{0, 100000000};  // 100 ms
            nanosleep(&ts, nullptr);
          }
          if (!next) continue;  // signalled: the loop's top closes the file
          tap.reset();
          seg = std::move(next);
          tap.emplace(seg->as<shm::CoreSegment>().telemetry, Tap::Start::kOldest);
          last_lost = tap->lost();
          w.core_restarted(seg->header().writer_pid);
          std::fprintf(stderr, "drivesim-recorder: a new core (pid %d) runs; recording on (%llu)\n",
                       static_cast<int>(seg->header().writer_pid),
                       static_cast<unsigned long long>(w.restarts()));
          continue;
        }
        timespec ts{0, 5000000};  // 5 ms: the ring holds 8 s at 1 kHz
        nanosleep(&ts, nullptr);
      }
      // The writer closes a chunk every 0.5 s of log time while ticks flow; this bounds it in
      // wall time too (a stalled core, a recorder catching up): nothing waits longer than 0.5 s.
      if (w.pending() && now - chunk_began >= 500000000) w.flush();
      if (!quiet && now >= next_progress) {
        char line[200];
        std::snprintf(
            line, sizeof line,
            "drivesim-recorder: %.0f s, %llu ticks, %llu gaps (%llu ticks lost), %.1f MB",
            1e-9 * static_cast<double>(now - t0), static_cast<unsigned long long>(w.ticks()),
            static_cast<unsigned long long>(w.gaps()), static_cast<unsigned long long>(w.lost()),
            1e-6 * static_cast<double>(w.bytes_written()));
        if (tty) {
          std::fprintf(stderr, "\r%s", line);
        } else if ((now - t0) / 1000000000 % 10 == 0) {
          std::fprintf(stderr, "%s\n", line);
        }
        next_progress += 1000000000;
      }
    }
    if (!quiet && tty) std::fputc('\n', stderr);
    w.close(ended);
    std::fprintf(stderr,
                 "drivesim-recorder: %s: %llu ticks, %llu gaps (%llu ticks lost), %llu core "
                 "restarts, %.1f MB (%s)\n",
                 file.c_str(), static_cast<unsigned long long>(w.ticks()),
                 static_cast<unsigned long long>(w.gaps()),
                 static_cast<unsigned long long>(w.lost()),
                 static_cast<unsigned long long>(w.restarts()),
                 1e-6 * static_cast<double>(w.bytes_written()), ended.c_str());
  } catch (const std::exception& e) {
    std::cerr << "drivesim-recorder: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
