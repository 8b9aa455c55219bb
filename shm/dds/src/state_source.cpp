// The peers' vehicle-state source: the core's seqlock or the VehicleState topic (state_source.hpp).

#include "drivesim/dds/state_source.hpp"

#include <time.h>

#include <cstring>
#include <type_traits>

#include "drivesim/nonrt/core_attach.hpp"

namespace drivesim::dds {

namespace {
template <class To, class From>
To mirror(const From& from) noexcept {
  static_assert(sizeof(To) == sizeof(From), "the IDL type no longer mirrors the shm message");
  static_assert(std::is_trivially_copyable_v<To> && std::is_trivially_copyable_v<From>);
  To to;
  std::memcpy(&to, &from, sizeof to);
  return to;
}

double clock_s(clockid_t id) noexcept {
  timespec ts{};
  clock_gettime(id, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}
}  // namespace

shm::VehicleState from_dds(const drivesim_dds_VehicleState& s) noexcept {
  return mirror<shm::VehicleState>(s);
}
shm::MotionState from_dds(const drivesim_dds_MotionState& s) noexcept {
  return mirror<shm::MotionState>(s);
}

double monotonic_now_s() noexcept { return clock_s(CLOCK_MONOTONIC); }

double realtime_to_monotonic_s(dds_time_t realtime_ns) noexcept {
  // Both clocks read back to back: the mapping's error is the gap between the two reads (µs).
  const double mono = clock_s(CLOCK_MONOTONIC);
  const double real = clock_s(CLOCK_REALTIME);
  return mono - (real - 1e-9 * static_cast<double>(realtime_ns));
}

// --- shared memory ---

ShmStateSource::ShmStateSource(const std::string& instance, double wait_s, bool verbose)
    : owned_(nonrt::attach_core(instance, wait_s, verbose)), seg_(&*owned_) {}

ShmStateSource::ShmStateSource(const shm::Segment& borrowed) : seg_(&borrowed) {}

shm::ReadStatus ShmStateSource::latest(StateSample& out) {
  const auto& cs = seg_->as<shm::CoreSegment>();
  shm::VehicleState vs{};
  const shm::ReadStatus rs = cs.vehicle_state.load(vs);
  if (rs != shm::ReadStatus::kOk) return rs;
  out.state = vs;
  out.stamp_s = 1e-9 * static_cast<double>(cs.status.start_time_ns.load(std::memory_order_relaxed) +
                                           vs.sim_time_ns);
  return rs;
}

bool ShmStateSource::alive() { return nonrt::core_running(*seg_); }

std::string ShmStateSource::describe() const {
  return "shared memory " + seg_->name() + " (the core's vehicle-state seqlock)";
}

// --- DDS ---

namespace {
DdsStateOptions with_default_config(DdsStateOptions o) {
  if (o.participant.config.empty()) o.participant.config = default_config_file();
  return o;
}
}  // namespace

DdsStateSource::DdsStateSource(DdsStateOptions opt)
    : opt_(with_default_config(std::move(opt))),
      participant_(opt_.participant),
      vehicle_(participant_),
      status_(participant_) {
  vbuf_.reserve(256);
  sbuf_.reserve(16);
}

void DdsStateSource::poll() {
  vbuf_.clear();
  if (vehicle_.take(vbuf_, 0) > 0) {
    const auto& r = vbuf_.back();  // oldest first: the last is the newest
    newest_.state = from_dds(r.value);
    newest_.stamp_s = realtime_to_monotonic_s(r.source_time_ns);
    last_rx_s_ = monotonic_now_s();
    samples_ += vbuf_.size();
    have_ = true;
  }
  sbuf_.clear();
  if (status_.take(sbuf_, 0) > 0) run_state_ = sbuf_.back().value.run_state;
}

shm::ReadStatus DdsStateSource::latest(StateSample& out) {
  poll();
  if (!have_) return shm::ReadStatus::kNeverWritten;
  out = newest_;
  return shm::ReadStatus::kOk;
}

bool DdsStateSource::alive() {
  poll();
  // RigStatus.run_state: 2 stopped, 3 the core's process is gone.
  if (run_state_ >= static_cast<int>(shm::CoreRunState::kStopped)) return false;
  if (!have_) return true;
  return monotonic_now_s() - last_rx_s_ < opt_.alive_timeout_s;
}

std::string DdsStateSource::describe() const {
  return "DDS topic drivesim_VehicleState, domain " + std::to_string(participant_.domain()) + ", " +
         participant_.config().file.string() +
         (participant_.config().shared_memory ? " (shared memory through iox-roudi)" : " (UDP)");
}

std::optional<StateSourceKind> parse_state_source_kind(const std::string& s) noexcept {
  if (s == "shm") return StateSourceKind::kShm;
  if (s == "dds") return StateSourceKind::kDds;
  return std::nullopt;
}

std::optional<std::uint32_t> parse_dds_domain(const std::string& s) noexcept {
  if (s.empty() || s.size() > 3) return std::nullopt;
  std::uint32_t v = 0;
  for (const char ch : s) {
    if (ch < '0' || ch > '9') return std::nullopt;
    v = v * 10 + static_cast<std::uint32_t>(ch - '0');
  }
  if (v > 230) return std::nullopt;
  return v;
}

std::unique_ptr<VehicleStateSource> make_state_source(const StateSourceChoice& c, bool verbose) {
  if (c.kind == StateSourceKind::kShm)
    return std::make_unique<ShmStateSource>(c.instance, c.wait_s, verbose);
  DdsStateOptions o;
  o.participant.config = c.dds_config;
  o.participant.domain = c.dds_domain;
  o.alive_timeout_s = c.alive_timeout_s;
  return std::make_unique<DdsStateSource>(o);
}

}  // namespace drivesim::dds
