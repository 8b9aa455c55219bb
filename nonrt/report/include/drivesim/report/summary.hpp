#pragma once
// `drivesim summary DIR`: a one-page, self-contained HTML summary of a run folder (docs/report.md):
// what ran, the result, key figures and inline SVG plots, built from whatever the folder holds
// (telemetry.csv or recording.mcap, run.json, latency.hist, a DAQ homing trace, frames, audio).
// Not rt-safe: a tool run after the run.

#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace drivesim::report {

struct SummaryOptions {
  std::filesystem::path dir;                          // the run folder
  std::optional<std::filesystem::path> out;           // default DIR/summary.html
  std::optional<std::filesystem::path> scenario;      // overrides run.json / the recording's
  std::optional<std::filesystem::path> homing_trace;  // default: found in DIR
  std::optional<std::filesystem::path> rig;           // for the vehicle; default DIR/rig.toml
  std::string title;                                  // default: "Run summary: <scenario>"
  std::string participant, notes;                     // override the recording's
};

// The key figures, by name (units in the name: "max_speed_mps"); only those the data gives.
using Figures = std::map<std::string, double>;

struct Summary {
  std::string html;
  Figures figures;
  std::vector<std::string> sections;           // ids of the sections on the page, in order
  std::map<std::string, std::string> omitted;  // section id → what was missing
  std::string telemetry_source;                // the file the telemetry came from
  std::size_t rows = 0;                        // telemetry rows read
};

// Builds the page (does not write it). Throws std::runtime_error naming the file (and line and
// column for malformed CSV) on bad input.
Summary build_summary(const SummaryOptions& o);

// argv[0] is "summary". Exit status: 0 written, 1 bad or unreadable input / cannot write,
// 2 bad usage.
int summary_main(int argc, char** argv);

}  // namespace drivesim::report
