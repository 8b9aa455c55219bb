#include "drivesim/recorder/offline_recording.hpp"

#include <ctime>

namespace drivesim::recorder {

RunInfo offline_run_info(const std::filesystem::path& rig_file,
                         const std::filesystem::path& scenario_file,
                         const std::optional<std::filesystem::path>& vehicle_file) {
  RunInfo info;
  info.source = "offline";
  info.rig_file = rig_file;
  if (!scenario_file.empty()) info.scenario_file = scenario_file;
  info.vehicle_file = vehicle_file;
  timespec now{};
  clock_gettime(CLOCK_REALTIME, &now);
  info.start_unix_ns = static_cast<std::int64_t>(now.tv_sec) * 1000000000 + now.tv_nsec;
  info.time_base_ns = info.start_unix_ns;
  return info;
}

std::unique_ptr<TelemetryWriter> open_offline_recording(const std::filesystem::path& out_dir,
                                                        const RunInfo& info) {
  std::filesystem::create_directories(out_dir);
  mcap::Writer::Options opt;
  opt.sync = false;  // a batch run is repeatable: no need to pay fdatasync per chunk
  return std::make_unique<TelemetryWriter>(out_dir / "recording.mcap", info, opt);
}

}  // namespace drivesim::recorder
