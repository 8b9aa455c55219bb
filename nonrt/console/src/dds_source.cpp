#include "drivesim/console/dds_source.hpp"

#include <algorithm>
#include <cstring>

#include "drivesim/dds/state_source.hpp"
#include "drivesim/shm/messages.hpp"

namespace drivesim::console {

namespace {

const char* motion_state_name(int s) {
  static const char* const kNames[] = {"HOLD", "HOMING", "PARKED", "RESUMING", "RUN", "FAULT"};
  return s >= 0 && s < 6 ? kNames[s] : "?";
}

DdsSourceOptions with_default_config(DdsSourceOptions o) {
  if (o.participant.config.empty()) o.participant.config = dds::default_config_file();
  return o;
}

// Takes what arrived (timeout 0) and keeps the newest; returns how many.
template <class T>
std::size_t take_newest(dds::Reader<T>& r, std::optional<T>& newest) {
  std::vector<dds::Received<T>> buf;
  const std::size_t n = r.take(buf, 0);
  if (n > 0) newest = buf.back().value;
  return n;
}

std::string bounded(const char* s, std::size_t cap) { return std::string(s, strnlen(s, cap)); }

}  // namespace

DdsSource::DdsSource(DdsSourceOptions opt)
    : opt_(with_default_config(std::move(opt))),
      participant_(opt_.participant),
      status_(participant_),
      vehicle_(participant_),
      motion_(participant_),
      latency_(participant_),
      events_(participant_) {}

std::string DdsSource::describe() const {
  return "DDS domain " + std::to_string(participant_.domain()) + ", " +
         participant_.config().file.string() +
         (participant_.config().shared_memory ? " (shared memory through iox-roudi)" : " (UDP)");
}

void DdsSource::poll() {
  const double now = dds::monotonic_now_s();
  if (take_newest(status_, rig_) > 0) rig_rx_s_ = now;
  if (const std::size_t n = take_newest(vehicle_, vs_); n > 0) {
    vs_rx_s_ = now;
    vs_samples_ += n;
  }
  ms_samples_ += take_newest(motion_, ms_);
  take_newest(latency_, lat_);
  std::vector<dds::Received<drivesim_dds_ExperimentEvent>> ev;
  events_.take(ev, 0);
  for (const auto& r : ev) {
    const auto& e = r.value;
    ++events_seen_;
    SourceEvent se;
    switch (e.kind) {
      case drivesim_dds_EVENT_CORE_LOST:
      case drivesim_dds_EVENT_FAULT_LATCHED:
      case drivesim_dds_EVENT_ESTOP:
        se.level = "alarm";
        break;
      case drivesim_dds_EVENT_TELEMETRY_GAP:
        se.level = "warn";
        break;
      default:
        se.level = "info";
    }
    se.text = std::string("core (DDS): ") + bounded(e.text, sizeof e.text) + " [" +
              dds::event_kind_name(e.kind) + ", tick " + std::to_string(e.tick) + "]";
    pending_.push_back(std::move(se));
  }
  if (pending_.size() > 200) pending_.erase(pending_.begin(), pending_.end() - 200);
}

std::optional<double> DdsSource::age(const std::string& key, std::uint64_t value, double now_s) {
  auto [it, fresh] = seen_.try_emplace(key, Seen{value, now_s});
  if (fresh) {
    if (value == 0) return std::nullopt;
    return 0.0;
  }
  if (it->second.value != value) it->second = Seen{value, now_s};
  if (value == 0) return std::nullopt;  // never moved: no age to give
  return now_s - it->second.since_s;
}

std::vector<ProcessStatus> DdsSource::processes() {
  poll();
  const double now = dds::monotonic_now_s();
  std::vector<ProcessStatus> out;

  ProcessStatus core;
  core.name = "drivesim-core";
  if (!rig_) {
    core.state = "unknown";
    core.detail = "no RigStatus yet on " + describe() + " (is drivesim-bridge running?)";
  } else {
    const auto& r = *rig_;
    const bool fresh = now - rig_rx_s_ < opt_.alive_timeout_s;
    if (r.run_state == static_cast<std::uint8_t>(shm::CoreRunState::kStopped)) {
      core.state = "stopped";
    } else if (r.run_state == 3) {
      core.state = "dead";
      core.faults.push_back("process gone");
    } else {
      core.state = fresh ? "alive" : "unknown";
    }
    if (!fresh) core.faults.push_back("no RigStatus for " + std::to_string(now - rig_rx_s_) + " s");
    core.heartbeat = r.ticks;
    core.heartbeat_age_s = age("core", r.ticks, now);
    if (r.vehicle_status & shm::kStateInputTimeout) core.faults.push_back("input timeout");
    if (r.vehicle_status & shm::kStateModelFault) core.faults.push_back("model fault");
    if (r.vehicle_status & shm::kStateEstop) core.faults.push_back("e-stop latched");
    if (r.vehicle_status & shm::kStateStalled) core.faults.push_back("stalled");
    if (r.latched_fault) core.faults.push_back("motion fault latched");
    if (r.daq_engaged) core.faults.push_back("DAQ watchdog engaged");
    const auto d = [](auto v) { return static_cast<double>(v); };
    core.counters = {{"ticks", d(r.ticks)},
                     {"overruns", d(r.overruns)},
                     {"input_timeouts", d(r.input_timeouts)},
                     {"inputs_received", d(r.inputs_received)},
                     {"inputs_lost", d(r.inputs_lost)},
                     {"model_faults", d(r.model_faults)},
                     {"telemetry_dropped", d(r.telemetry_dropped)},
                     {"rt_priority", d(r.rt_priority)}};
    core.detail = "instance '" + bounded(r.instance, sizeof r.instance) + "' via DDS, " +
                  (r.rt_active ? "SCHED_FIFO" : "not real-time (degraded)") + ", period " +
                  std::to_string(r.period_ns / 1000) + " us, platform " +
                  motion_state_name(r.supervisor_state);
  }
  out.push_back(core);

  // The bridge is seen through its topics: RigStatus at 10 Hz, VehicleState every tick.
  ProcessStatus bridge;
  bridge.name = "drivesim-bridge (DDS)";
  const double newest = std::max(rig_rx_s_, vs_rx_s_);
  if (!rig_ && !vs_) {
    bridge.state = "unknown";
    bridge.detail = "nothing received yet on " + describe();
  } else {
    bridge.state = now - newest < opt_.alive_timeout_s ? "alive" : "stale";
    bridge.heartbeat = vs_samples_;
    bridge.heartbeat_age_s = now - newest;
    if (rig_ && rig_->bridge_gaps) bridge.faults.push_back("telemetry gaps");
    bridge.counters = {{"vehicle_samples", static_cast<double>(vs_samples_)},
                       {"motion_samples", static_cast<double>(ms_samples_)},
                       {"events", static_cast<double>(events_seen_)},
                       {"writers_matched",
                        static_cast<double>(status_.matched_writers() + vehicle_.matched_writers() +
                                            motion_.matched_writers() + latency_.matched_writers() +
                                            events_.matched_writers())}};
    if (rig_) {
      bridge.counters.emplace_back("bridge_gaps", static_cast<double>(rig_->bridge_gaps));
      bridge.counters.emplace_back("bridge_lost", static_cast<double>(rig_->bridge_lost));
    }
    bridge.detail = describe();
  }
  out.push_back(bridge);
  return out;
}

std::optional<PlotSample> DdsSource::sample() {
  poll();
  if (!vs_) return std::nullopt;
  const shm::VehicleState vs = dds::from_dds(*vs_);
  PlotSample s = plot_sample_of(vs);
  if (ms_) {
    const shm::MotionState ms = dds::from_dds(*ms_);
    s.motion_state = ms.supervisor_state;
    if (ms.present) {
      s.have_struts = true;
      std::copy(std::begin(ms.length_cmd_m), std::end(ms.length_cmd_m), s.strut_setpoint_m);
      s.have_measured = true;
      std::copy(std::begin(ms.length_meas_m), std::end(ms.length_meas_m), s.strut_measured_m);
      s.have_pose = true;
      std::copy(std::begin(ms.pose), std::end(ms.pose), s.platform_pose);
    }
  }
  return s;
}

std::vector<HistogramSnapshot> DdsSource::histograms() {
  poll();
  std::vector<HistogramSnapshot> out;
  if (!lat_) return out;
  const auto snap = [](const char* name, const drivesim_dds_LatencyFigures& f) {
    HistogramSnapshot s;
    s.name = name;
    s.count = f.count;
    s.overflow = f.overflow;
    if (f.count > 0) {
      const auto us = [](std::int64_t ns) { return 1e-3 * static_cast<double>(ns); };
      s.min_us = us(f.min_ns);
      s.max_us = us(f.max_ns);
      s.mean_us = us(f.mean_ns);
      s.p50_us = us(f.p50_ns);
      s.p99_us = us(f.p99_ns);
      s.p999_us = us(f.p999_ns);
    }
    return s;
  };
  out.push_back(snap("wake_latency", lat_->wake_latency));
  out.push_back(snap("compute_time", lat_->compute_time));
  return out;
}

std::vector<SourceEvent> DdsSource::events() {
  poll();
  std::vector<SourceEvent> out;
  out.swap(pending_);
  return out;
}

}  // namespace drivesim::console
