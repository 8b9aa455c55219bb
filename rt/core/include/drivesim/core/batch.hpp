#pragma once
// Building the core's model from the rig file, and batch runs: the pipeline in stepped
// (virtual) time with the scenario's driver feeding the same input ring the cab would, as fast as
// the CPU allows and deterministic. Used by `drivesim-core --stepped` and `drivesim offline`.
// Not rt-safe (configure time and batch harness); the pipeline's tick inside stays rt-safe.

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>

#include "drivesim/config/rig.hpp"
#include "drivesim/core/pipeline.hpp"
#include "drivesim/driver/scenario.hpp"

namespace drivesim::core {

struct ModelChoices {
  std::optional<std::filesystem::path> vehicle_file;  // instead of the rig's
  bool motion = true;                                 // run the motion chain if the rig has one
};

// The vehicle model on the scenario's road (flat ground without one) with the rig's control
// loading ([control_loading]), the motion chain from the rig's platform file, the rig's timing and
// safe-input settings. Throws config::ConfigError.
CoreModel build_core_model(const config::RigConfig& rig, const driver::Scenario* scenario,
                           const ModelChoices& choices = {});

struct BatchResult {
  std::uint64_t ticks = 0;
  double sim_s = 0;   // simulated time [s]
  double wall_s = 0;  // elapsed CPU-side wall time [s]
  double realtime_factor() const noexcept { return wall_s > 0 ? sim_s / wall_s : 0; }
};

// Where run_batch calls its sink.
enum class SinkThread {
  kCaller,      // on the calling thread, between ticks
  kBackground,  // on a thread of its own at background priority (nice 10), reading the
                // telemetry ring itself: the sink's work (formatting, files) takes what the
                // pipeline's threads leave of the cores, and the loop hands it no copies. The
                // loop waits when the sink falls 6144 samples behind (the ring holds 8192), so
                // nothing is lost however slow the sink is.
};

// Runs `duration_s` of the scenario on a pipeline bound to `seg` (the car is placed at the
// scenario's start first). `sink` gets every telemetry sample, in order, with the ticks lost
// before it (0 in a batch run unless the sink is on the caller's thread and the ring is lapped);
// `progress` (may be empty) is called about once per simulated second on the calling thread.
// An exception the sink throws stops the run and is rethrown (after the threads are joined).
//
// `overlap_motion`: run each tick's motion half (chain, DAQ side, rig) on a second thread while
// the calling thread goes on with the next ticks' vehicle halves (CorePipeline::vehicle_half).
// The samples are bit-identical to a run without it, in the same order; only the wall time
// changes (on two free cores, about the larger of the two halves instead of their sum).
BatchResult run_batch(CorePipeline& pipe, shm::CoreSegment& seg, const driver::Scenario& sc,
                      double duration_s, const std::atomic<bool>& stop,
                      const std::function<void(const shm::TelemetrySample&, std::uint64_t)>& sink,
                      const std::function<void(double sim_s)>& progress = {},
                      bool overlap_motion = false, SinkThread sink_thread = SinkThread::kCaller);

}  // namespace drivesim::core
