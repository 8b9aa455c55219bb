#pragma once
// The DDS data source (--source dds): the topics drivesim-bridge publishes (docs/dds.md), so the
// console can run on another machine than the core. Status from RigStatus (the core's counters,
// run state and faults, 10 Hz) and from whether the topics arrive at all (the bridge); plots
// from VehicleState and MotionState (which also carries the platform's pose, which the shm
// source does not have); figures of the latency histograms from LatencyStats (percentiles, no
// bins); the event log from ExperimentEvent. Not rt-safe (DDS allocates, locks, makes system
// calls). Polled by the console's publisher thread only.

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "drivesim/console/data_source.hpp"
#include "drivesim/dds/dds.hpp"

namespace drivesim::console {

struct DdsSourceOptions {
  dds::ParticipantOptions participant;  // config (default_config_file() when empty), domain
  double alive_timeout_s = 1.0;         // RigStatus comes at 10 Hz: older than this is stale
};

class DdsSource final : public DataSource {
 public:
  explicit DdsSource(DdsSourceOptions opt);  // throws dds::DdsError
  std::string kind() const override { return "dds"; }
  std::vector<ProcessStatus> processes() override;
  std::optional<PlotSample> sample() override;
  std::vector<HistogramSnapshot> histograms() override;
  std::vector<SourceEvent> events() override;

  std::string describe() const;  // domain and configuration file

 private:
  void poll();
  std::optional<double> age(const std::string& key, std::uint64_t value, double now_s);

  DdsSourceOptions opt_;
  dds::Participant participant_;
  dds::Reader<drivesim_dds_RigStatus> status_;
  dds::Reader<drivesim_dds_VehicleState> vehicle_;
  dds::Reader<drivesim_dds_MotionState> motion_;
  dds::Reader<drivesim_dds_LatencyStats> latency_;
  dds::Reader<drivesim_dds_ExperimentEvent> events_;

  std::optional<drivesim_dds_RigStatus> rig_;
  std::optional<drivesim_dds_VehicleState> vs_;
  std::optional<drivesim_dds_MotionState> ms_;
  std::optional<drivesim_dds_LatencyStats> lat_;
  std::vector<SourceEvent> pending_;
  double rig_rx_s_ = 0, vs_rx_s_ = 0;  // CLOCK_MONOTONIC of the newest reception [s]
  std::uint64_t vs_samples_ = 0, ms_samples_ = 0, events_seen_ = 0;
  struct Seen {
    std::uint64_t value = 0;
    double since_s = 0;
  };
  std::map<std::string, Seen> seen_;
};

}  // namespace drivesim::console
