#pragma once
// Recording a batch run (`drivesim offline`) to DIR/recording.mcap, the same format as a live
// recording (docs/recording.md). Not rt-safe.

#include <filesystem>
#include <memory>
#include <optional>

#include "drivesim/recorder/telemetry_mcap.hpp"

namespace drivesim::recorder {

// RunInfo for a batch run: source "offline", the files named (their contents and SHA-256 go
// into the metadata), start = now on the wall clock and log times = start + the tick's virtual
// deadline. Set participant/notes/extra on the result as wanted.
RunInfo offline_run_info(const std::filesystem::path& rig_file,
                         const std::filesystem::path& scenario_file,
                         const std::optional<std::filesystem::path>& vehicle_file = {});

// Creates out_dir/recording.mcap. Feed it every tick from core::run_batch's sink,
// `rec->write(sample, gap)` (before any decimation), then `rec->close("completed")` (or
// "interrupted"). Throws std::runtime_error / mcap::Error naming the file.
std::unique_ptr<TelemetryWriter> open_offline_recording(const std::filesystem::path& out_dir,
                                                        const RunInfo& info);

}  // namespace drivesim::recorder
