#pragma once
// Where a non-real-time peer (drivesim-visual, drivesim-audio, drivesim-cab-emu) gets the
// vehicle's state from: the core's vehicle-state seqlock in shared memory (same machine), or the
// drivesim_VehicleState DDS topic that drivesim-bridge publishes (any machine on the DDS network;
// docs/dds.md). Both give the newest state, its time stamp on this host's CLOCK_MONOTONIC, and
// whether the producer is alive. Not rt-safe (DDS allocates, locks and makes system calls; the
// core's loop thread never uses this).
//
// Time stamps: shm: the core's first deadline plus the state's simulated time (the tick's end).
// DDS: the bridge's write time (the sample's source time stamp, CLOCK_REALTIME) mapped onto this
// host's CLOCK_MONOTONIC at reception; it is later than the tick by the bridge's ring poll
// (--poll-us), and across machines it is only as good as their clock synchronisation.

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "drivesim/dds/dds.hpp"
#include "drivesim/shm/core_segment.hpp"

namespace drivesim::dds {

// The DDS → shm mirrors (the bridge's drivesim::bridge::to_dds go the other way; both are a
// byte copy between types of the same layout, checked by tests/shm/dds/idl_mirror_test.cpp).
shm::VehicleState from_dds(const drivesim_dds_VehicleState& s) noexcept;
shm::MotionState from_dds(const drivesim_dds_MotionState& s) noexcept;

// CLOCK_MONOTONIC now [s].
double monotonic_now_s() noexcept;
// A DDS time stamp (CLOCK_REALTIME [ns], e.g. a sample's source time) on CLOCK_MONOTONIC [s].
double realtime_to_monotonic_s(dds_time_t realtime_ns) noexcept;

struct StateSample {
  shm::VehicleState state{};
  double stamp_s = 0;  // CLOCK_MONOTONIC time the state belongs to (see above) [s]
};

class VehicleStateSource {
 public:
  virtual ~VehicleStateSource() = default;
  // The newest state: kOk (out set), kBusy (seqlock writer mid-store: out unchanged, try again
  // at the next read), kNeverWritten (nothing yet: out unchanged).
  virtual shm::ReadStatus latest(StateSample& out) = 0;
  // shm: the core's writer is alive and its run state is not stopped. DDS: the bridge's
  // RigStatus does not say the core stopped or is gone, and a VehicleState sample arrived within
  // the timeout (before the first sample: true; the caller bounds its first wait itself).
  virtual bool alive() = 0;
  // One line for people: which segment, or which DDS domain and configuration file.
  virtual std::string describe() const = 0;
};

// The core's segment: attached by name (retrying up to wait_s; throws shm::SegmentError), or
// borrowed from an attached one (which must outlive the source).
class ShmStateSource final : public VehicleStateSource {
 public:
  ShmStateSource(const std::string& instance, double wait_s, bool verbose);
  explicit ShmStateSource(const shm::Segment& borrowed);
  shm::ReadStatus latest(StateSample& out) override;
  bool alive() override;
  std::string describe() const override;
  const shm::Segment& segment() const noexcept { return *seg_; }

 private:
  std::optional<shm::Segment> owned_;
  const shm::Segment* seg_ = nullptr;
};

struct DdsStateOptions {
  ParticipantOptions participant;  // config (default_config_file() when empty), domain, …
  double alive_timeout_s = 1.0;    // no VehicleState sample for this long: not alive
};

// Subscribes to drivesim_VehicleState and drivesim_RigStatus. Polled: every latest()/alive()
// takes what arrived since the call before (the reader keeps the newest 256 samples, so a
// reader that polls rarely loses nothing it would use). Throws DdsError when the participant or
// a reader cannot be made (a clear message: missing iox-roudi, bad configuration file).
class DdsStateSource final : public VehicleStateSource {
 public:
  explicit DdsStateSource(DdsStateOptions opt);
  shm::ReadStatus latest(StateSample& out) override;
  bool alive() override;
  std::string describe() const override;

  std::uint64_t samples() const noexcept { return samples_; }  // VehicleState samples taken
  std::uint32_t matched_writers() const { return vehicle_.matched_writers(); }
  // The newest RigStatus run state (shm::CoreRunState, 3: core gone), -1 before the first.
  int run_state() const noexcept { return run_state_; }

 private:
  void poll();

  DdsStateOptions opt_;
  Participant participant_;
  Reader<drivesim_dds_VehicleState> vehicle_;
  Reader<drivesim_dds_RigStatus> status_;
  std::vector<Received<drivesim_dds_VehicleState>> vbuf_;
  std::vector<Received<drivesim_dds_RigStatus>> sbuf_;
  bool have_ = false;
  StateSample newest_;
  double last_rx_s_ = 0;  // CLOCK_MONOTONIC of the newest sample's reception [s]
  std::uint64_t samples_ = 0;
  int run_state_ = -1;
};

enum class StateSourceKind { kShm, kDds };
// "shm" / "dds"; none for anything else.
std::optional<StateSourceKind> parse_state_source_kind(const std::string& s) noexcept;
// A DDS domain id 0 … 230 (the default port mapping's range); none for anything else.
std::optional<std::uint32_t> parse_dds_domain(const std::string& s) noexcept;

// The peers' common command-line choice (--source, --instance, --wait, --dds-config,
// --dds-domain) made into a source. Throws shm::SegmentError or DdsError with the reason.
struct StateSourceChoice {
  StateSourceKind kind = StateSourceKind::kShm;
  std::string instance = "default";  // shm
  double wait_s = 5;                 // shm: wait this long for the core's segment
  std::filesystem::path dds_config;  // dds: empty = default_config_file()
  std::uint32_t dds_domain = 0;      // dds
  double alive_timeout_s = 1.0;      // dds
};
std::unique_ptr<VehicleStateSource> make_state_source(const StateSourceChoice& c, bool verbose);

}  // namespace drivesim::dds
