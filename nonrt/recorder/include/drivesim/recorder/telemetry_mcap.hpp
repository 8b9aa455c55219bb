#pragma once
// The run's telemetry as MCAP (docs/recording.md): one channel per message kind of
// shm::TelemetrySample, JSON Schema + JSON-encoded messages (Foxglove and PlotJuggler open
// them without generated code), log time = the tick's time, a gap channel that records every
// jump in the tick sequence with its size, and the run's metadata as an MCAP Metadata record.
// Not rt-safe: this runs in the recorder process, never on the core's loop.

#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "drivesim/recorder/mcap.hpp"
#include "drivesim/shm/messages.hpp"

namespace drivesim::recorder {

// Topics, in the order a tick's messages are written.
inline constexpr const char* kTopicVehicle = "/drivesim/vehicle_state";
inline constexpr const char* kTopicMotion = "/drivesim/motion_state";
inline constexpr const char* kTopicInput = "/drivesim/driver_input";
inline constexpr const char* kTopicTiming = "/drivesim/timing";
inline constexpr const char* kTopicGap = "/drivesim/gap";
inline constexpr const char* kRunMetadataName = "drivesim.run";
inline constexpr const char* kEndMetadataName = "drivesim.recording_end";
inline constexpr const char* kCoreRestartMetadataName = "drivesim.core_restart";
inline constexpr const char* kProfile = "x-drivesim";

// What the run was; becomes the "drivesim.run" metadata record.
struct RunInfo {
  std::string source = "live";  // "live" (drivesim-recorder) or "offline" (drivesim offline)
  std::string instance;         // core instance (live runs)
  std::string participant;
  std::string notes;
  std::optional<std::filesystem::path> rig_file;  // with its vehicle/platform/threads files
  std::optional<std::filesystem::path> scenario_file;
  std::optional<std::filesystem::path> vehicle_file;  // when it overrides the rig's
  std::int64_t start_unix_ns = 0;  // wall clock (CLOCK_REALTIME) when the recording began [ns]
  // log_time = time_base_ns + TickTiming::scheduled_ns. Live: CLOCK_REALTIME − CLOCK_MONOTONIC,
  // so log times are the ticks' deadlines on the wall clock. Offline (virtual time from 0): the
  // run's start on the wall clock, or 0 for a file that is the same bit for bit every run.
  std::int64_t time_base_ns = 0;
  std::map<std::string, std::string> extra;  // more keys, written as given
};

// The metadata map: the RunInfo fields, the software version, and for every file its path,
// SHA-256 and contents (so the recording explains itself after the files changed). Throws
// std::runtime_error naming a file that cannot be read.
mcap::StringMap run_metadata(const RunInfo& info);

// One gap: ticks [first_missing_tick, first_missing_tick + count) are not in the recording.
struct Gap {
  std::uint64_t first_missing_tick = 0;
  std::uint64_t count = 0;
  std::string reason;               // "lapped", "before_start", "source", "core_restart"
  std::uint64_t lost_reported = 0;  // what the ring reader itself counted as lost for this gap
};

// Writes a recording. write() takes every sample the reader got, in order, with the number of
// samples the ring reader reported lost right before it; a jump in the tick sequence becomes a
// gap record (log time: the tick after the gap) whether or not the reader noticed it.
class TelemetryWriter {
 public:
  TelemetryWriter(const std::filesystem::path& file, const RunInfo& info,
                  mcap::Writer::Options options = {});
  // Closes the file if close() was not called (an exception, an early return), saying so in the
  // end metadata; errors are swallowed here.
  ~TelemetryWriter();
  TelemetryWriter(const TelemetryWriter&) = delete;
  TelemetryWriter& operator=(const TelemetryWriter&) = delete;
  void write(const shm::TelemetrySample& s, std::uint64_t lost_before);
  // A new core took over under the same instance (a restart): the next sample begins that core's
  // ticks. Writes a "drivesim.core_restart" metadata record (the new core's pid, the last tick of
  // the old one, the restarts so far); the next write() puts a "core_restart" gap before it,
  // counting the new core's ticks that are not in the file (0 when the recorder saw its first).
  void core_restarted(std::int64_t new_core_pid);
  std::uint64_t restarts() const noexcept { return restarts_; }
  void flush() { w_.close_chunk(); }
  bool pending() const noexcept { return !w_.chunk_empty(); }  // ticks not yet on disk
  // Adds the "drivesim.recording_end" metadata (counts, how it ended) and closes the file.
  void close(const std::string& how_it_ended = "closed");

  std::uint64_t ticks() const noexcept { return ticks_; }
  std::uint64_t gaps() const noexcept { return gaps_; }
  std::uint64_t lost() const noexcept { return lost_; }
  std::uint64_t bytes_written() const noexcept { return w_.bytes_written(); }
  std::optional<std::uint64_t> last_tick() const noexcept { return last_tick_; }

 private:
  void write_gap(const Gap& g, std::uint64_t log_time);

  mcap::Writer w_;
  std::int64_t time_base_ns_;
  std::uint16_t ch_vehicle_ = 0, ch_motion_ = 0, ch_input_ = 0, ch_timing_ = 0, ch_gap_ = 0;
  std::optional<std::uint64_t> last_tick_;
  bool restart_pending_ = false;
  std::uint64_t ticks_ = 0, gaps_ = 0, lost_ = 0, restarts_ = 0;
  std::string buf_;
};

// The JSON encodings (exposed for tests and tools).
std::string encode_vehicle(const shm::VehicleState& v);
std::string encode_motion(std::uint64_t tick, const shm::MotionState& m);
std::string encode_input(std::uint64_t tick, const shm::DriverInput& in);
std::string encode_timing(std::uint64_t tick, const shm::TickTiming& t);
std::string encode_gap(const Gap& g);
// The JSON Schema of each topic.
std::string schema_for(const std::string& topic);

// A recording read back: every complete tick in order (each with the gap that precedes it, 0
// if none), the gaps, the metadata, and how far the file read.
struct Recording {
  struct Tick {
    shm::TelemetrySample sample;
    std::uint64_t log_time_ns;
    std::uint64_t gap_before;  // ticks missing right before this one (from the gap records)
  };
  std::vector<Gap> gap_records;
  std::vector<mcap::Metadata> metadata;
  bool complete = false;          // closed properly (summary present and valid)
  std::string incomplete_reason;  // when not complete
  std::string error;              // "" when everything up to the end read back
  mcap::Reader::Progress progress;
  std::uint64_t ticks = 0;
  std::uint64_t partial_ticks = 0;  // ticks with some but not all of their four messages
};

// Reads `file` (a recording, or a directory holding recording.mcap), calling on_tick for every
// complete tick in file order. Throws mcap::Error when the file cannot be opened or is not MCAP;
// damage after the header is reported in Recording::error with the byte offset and progress.
Recording read_recording(const std::filesystem::path& file,
                         const std::function<void(const Recording::Tick&)>& on_tick);

// The recording's file for a path that may be a directory.
std::filesystem::path recording_file(const std::filesystem::path& path_or_dir);

}  // namespace drivesim::recorder
