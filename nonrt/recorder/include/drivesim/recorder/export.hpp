#pragma once
// `drivesim export PATH --csv`: a recording (PATH/recording.mcap, or a .mcap file) to CSV with
// the columns of nonrt::TelemetryCsv (docs/telemetry.md), gaps in gap_before. Not rt-safe.

namespace drivesim::recorder {

// argv[0] is "export". Exit status: 0 the whole recording exported; 1 runtime failure (cannot
// open, not MCAP, cannot write); 2 bad usage; 3 the recording is truncated or damaged: the CSV
// holds every tick up to the damage, and the message says where it stopped.
int export_main(int argc, char** argv);

}  // namespace drivesim::recorder
