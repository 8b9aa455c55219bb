#include "drivesim/recorder/export.hpp"

#include <getopt.h>

#include <cstdio>
#include <filesystem>
#include <iostream>
#include <optional>
#include <string>

#include "drivesim/nonrt/core_attach.hpp"
#include "drivesim/recorder/telemetry_mcap.hpp"

namespace drivesim::recorder {

namespace {

namespace fs = std::filesystem;

constexpr const char* kUsage = R"(usage: drivesim export PATH --csv [-o FILE]

Converts a recording (PATH/recording.mcap, or PATH itself when it is a file) to CSV: one row per
recorded tick with the columns of `drivesim record` and `drivesim offline` (docs/telemetry.md);
every gap the recording holds appears in the gap_before column of the tick after it, and the
gaps are listed. A recording that was not closed (the recorder was killed) or is damaged is
exported up to the damage, and the message says how far it got.

options:
      --csv          write CSV (the only format so far; required)
  -o, --out FILE     output file (default: telemetry.csv beside the recording)
  -q, --quiet        only errors and the damage report
  -h, --help         this text

exit status: 0 the whole recording exported, 1 runtime failure, 2 bad usage, 3 the recording is
truncated or damaged (the CSV holds every tick up to the damage)
)";

int usage(const std::string& msg) {
  std::cerr << "drivesim export: " << msg << "\n(see drivesim export --help)\n";
  return 2;
}

}  // namespace

int export_main(int argc, char** argv) {
  enum { kCsv = 256 };
  static const option longopts[] = {{"csv", no_argument, nullptr, kCsv},
                                    {"out", required_argument, nullptr, 'o'},
                                    {"quiet", no_argument, nullptr, 'q'},
                                    {"help", no_argument, nullptr, 'h'},
                                    {nullptr, 0, nullptr, 0}};
  bool csv_format = false, quiet = false;
  std::optional<fs::path> out;
  optind = 1;
  opterr = 0;
  int c;
  while ((c = getopt_long(argc, argv, ":o:qh", longopts, nullptr)) != -1) {
    switch (c) {
      case kCsv:
        csv_format = true;
        break;
      case 'o':
        out = optarg;
        break;
      case 'q':
        quiet = true;
        break;
      case 'h':
        std::cout << kUsage;
        return 0;
      case ':':
        return usage(std::string("option ") + argv[optind - 1] + " needs a value");
      default:
        return usage(std::string("unknown option ") + argv[optind - 1]);
    }
  }
  if (optind + 1 != argc) return usage(optind == argc ? "PATH is required" : "one PATH only");
  if (!csv_format) return usage("say the format: --csv");
  const fs::path in = argv[optind];
  std::error_code ec;
  if (!fs::exists(in, ec)) {
    std::cerr << "drivesim export: " << in.string() << ": no such file or directory\n";
    return 1;
  }
  const fs::path file = recording_file(in);
  const fs::path csv_path = out ? *out : file.parent_path() / "telemetry.csv";

  try {
    nonrt::TelemetryCsv csv(csv_path);
    const Recording rec =
        read_recording(file, [&](const Recording::Tick& t) { csv.write(t.sample, t.gap_before); });
    csv.flush();
    if (!quiet) {
      std::cerr << "drivesim export: " << csv.rows() << " ticks → " << csv_path.string() << "; "
                << rec.gap_records.size() << " gap record(s), " << csv.lost() << " ticks missing\n";
      for (const Gap& g : rec.gap_records) {
        std::cerr << "  gap: ticks " << g.first_missing_tick << " … "
                  << (g.count ? g.first_missing_tick + g.count - 1 : g.first_missing_tick) << " ("
                  << g.count << ", " << g.reason << ")\n";
      }
    }
    if (!rec.complete || !rec.error.empty()) {
      std::cerr << "drivesim export: " << file.string() << " is ";
      if (!rec.complete) std::cerr << "incomplete (" << rec.incomplete_reason << ")";
      if (!rec.error.empty()) {
        std::cerr << (rec.complete ? "" : " and ") << "damaged: " << rec.error;
      } else {
        std::cerr << "; every chunk up to the end read back";
      }
      std::cerr << "\n  read " << rec.progress.chunks << " chunk(s), " << rec.ticks
                << " tick(s), up to byte " << rec.progress.bytes_ok << " of " << fs::file_size(file)
                << "; last log time " << rec.progress.last_log_time << " ns";
      if (rec.partial_ticks)
        std::cerr << "; " << rec.partial_ticks << " incomplete tick(s) left out";
      std::cerr << "\n";
      return 3;
    }
  } catch (const std::exception& e) {
    std::cerr << "drivesim export: " << e.what() << "\n";
    return 1;
  }
  return 0;
}

}  // namespace drivesim::recorder
