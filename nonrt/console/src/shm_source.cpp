#include "drivesim/console/shm_source.hpp"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>

#include "drivesim/nonrt/core_attach.hpp"

namespace drivesim::console {

namespace {

std::int64_t now_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

// The program's name for a pid: argv[0]'s base name ("" when it is gone or hidden). Not
// /proc/PID/comm, which the kernel cuts at 15 characters.
std::string comm_of(std::int32_t pid) {
  if (pid <= 0) return "";
  std::ifstream f("/proc/" + std::to_string(pid) + "/cmdline");
  std::string s;
  std::getline(f, s, '\0');
  return std::filesystem::path(s).filename().string();
}

const char* motion_state_name(int s) {
  static const char* const kNames[] = {"HOLD", "HOMING", "PARKED", "RESUMING", "RUN", "FAULT"};
  return s >= 0 && s < 6 ? kNames[s] : "?";
}

}  // namespace

std::optional<SegmentProbe> probe_segment(const std::string& name) {
  const std::string path = "/dev/shm" + name;
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return std::nullopt;
  SegmentProbe p;
  p.name = name;
  struct stat st {};
  if (fstat(fd, &st) == 0 && st.st_size >= static_cast<off_t>(sizeof(shm::SegmentHeader))) {
    void* m = mmap(nullptr, sizeof(shm::SegmentHeader), PROT_READ, MAP_SHARED, fd, 0);
    if (m != MAP_FAILED) {
      const auto* h = static_cast<const shm::SegmentHeader*>(m);
      p.valid = h->magic.load(std::memory_order_acquire) != 0 &&
                h->header_size == sizeof(shm::SegmentHeader);
      if (p.valid) {
        p.writer_pid = h->writer_pid;
        p.state = h->state.load(std::memory_order_acquire);
        p.heartbeat = h->heartbeat.load(std::memory_order_acquire);
        p.layout_version = h->layout_version;
      }
      munmap(m, sizeof(shm::SegmentHeader));
    }
  }
  ::close(fd);
  return p;
}

ShmSource::ShmSource(std::string instance) : instance_(std::move(instance)) {}

shm::CoreSegment* ShmSource::core() noexcept {
  return core_ ? &core_->as<shm::CoreSegment>() : nullptr;
}

void ShmSource::refresh_core() {
  // A core that stopped or died may be followed by the next run's core under the same name.
  if (core_ && nonrt::core_running(*core_)) return;
  try {
    shm::Segment s = nonrt::attach_core(instance_, 0, false);
    const std::int64_t created = s.header().creation_time_ns;
    if (!core_ || created != core_created_ns_) {
      core_ = std::move(s);
      core_created_ns_ = created;
      seen_.clear();
    }
  } catch (const shm::SegmentError&) {
    // None yet, or not ready: keep showing the last one (stopped or dead).
  }
}

std::optional<double> ShmSource::age(const std::string& key, std::uint64_t value) {
  const std::int64_t t = now_ns();
  auto [it, fresh] = seen_.try_emplace(key, Seen{value, t});
  if (fresh) {
    if (value == 0) return std::nullopt;
    return 0.0;
  }
  if (it->second.value != value) it->second = Seen{value, t};
  if (value == 0) return std::nullopt;  // never moved: no age to give
  return 1e-9 * static_cast<double>(t - it->second.since_ns);
}

std::vector<ProcessStatus> ShmSource::processes() {
  refresh_core();
  std::vector<ProcessStatus> out;
  const std::string core_name = shm::core_segment_name(instance_);

  ProcessStatus core;
  core.name = "drivesim-core";
  if (!core_) {
    core.state = "unknown";
    core.detail = "no segment " + core_name;
    out.push_back(core);
  } else {
    auto& seg = core_->as<shm::CoreSegment>();
    const auto& st = seg.status;
    const auto run_state = st.run_state.load(std::memory_order_acquire);
    core.pid = core_->header().writer_pid;
    const bool alive = core_->writer_alive();
    if (run_state == static_cast<std::uint32_t>(shm::CoreRunState::kStopped)) {
      core.state = "stopped";
    } else {
      core.state = alive ? "alive" : "dead";
    }
    core.heartbeat = core_->header().heartbeat.load(std::memory_order_acquire);
    core.heartbeat_age_s = age("core", core.heartbeat);
    shm::VehicleState vs{};
    if (seg.vehicle_state.load(vs) == shm::ReadStatus::kOk) {
      if (vs.status & shm::kStateInputTimeout) core.faults.push_back("input timeout");
      if (vs.status & shm::kStateModelFault) core.faults.push_back("model fault");
      if (vs.status & shm::kStateEstop) core.faults.push_back("e-stop latched");
      if (vs.status & shm::kStateStalled) core.faults.push_back("stalled");
    }
    shm::ActuatorCommand cmd{};
    if (seg.actuator_command.load(cmd) == shm::ReadStatus::kOk &&
        (cmd.flags & shm::kCommandCoreFault))
      core.faults.push_back("motion fault latched");
    if (core.state == "dead") core.faults.push_back("process gone");
    const auto d = [](auto v) { return static_cast<double>(v); };
    core.counters = {{"ticks", d(st.ticks.load())},
                     {"overruns", d(st.overruns.load())},
                     {"input_timeouts", d(st.input_timeouts.load())},
                     {"inputs_received", d(st.inputs_received.load())},
                     {"inputs_lost", d(st.inputs_lost.load())},
                     {"model_faults", d(st.model_faults.load())},
                     {"telemetry_dropped", d(st.telemetry_dropped.load())},
                     {"rt_priority", d(st.rt_priority.load())}};
    core.detail = std::string(st.rt_active.load() ? "SCHED_FIFO" : "not real-time (degraded)") +
                  ", period " + std::to_string(st.period_ns.load() / 1000) + " us";
    if (seg.actuator_command.version() > 0) {
      core.detail += std::string(", platform ") + motion_state_name(cmd.motion_state);
    }
    out.push_back(core);

    // The ring ends, by the pids that claimed them.
    const auto ring_end = [&](const char* what, std::int32_t pid, std::uint64_t count,
                              const char* counter) {
      ProcessStatus p;
      p.pid = pid;
      const std::string comm = comm_of(pid);
      p.name = std::string(what) + (comm.empty() ? "" : " (" + comm + ")");
      if (pid <= 0) {
        p.state = "unknown";
        p.detail = "no process has claimed it (a tap, as the recorder's, reads without a claim)";
      } else {
        p.state = shm::process_alive(pid) ? "alive" : "dead";
      }
      p.heartbeat = count;
      p.heartbeat_age_s = age(what, count);
      p.counters = {{counter, static_cast<double>(count)}};
      out.push_back(p);
    };
    const auto in = seg.driver_input.stats();
    ring_end("driver input", seg.driver_input.producer_pid(), in.pushed, "pushed");
    const auto tm = seg.telemetry.stats();
    ring_end("telemetry consumer", seg.telemetry.consumer_pid(), tm.popped, "popped");

    // The servo-DAQ link is seen through the feedback it writes.
    ProcessStatus daq;
    daq.name = "servo-DAQ feedback";
    shm::ActuatorFeedback fb{};
    if (seg.actuator_feedback.load(fb) == shm::ReadStatus::kOk && fb.seq > 0) {
      daq.heartbeat = fb.seq;
      daq.heartbeat_age_s = age("feedback", fb.seq);
      daq.state = *daq.heartbeat_age_s < 1.0 ? "alive" : "stale";
      if (fb.status & shm::kDaqWatchdogEngaged) daq.faults.push_back("DAQ watchdog engaged");
      if (fb.status & shm::kDaqFault) daq.faults.push_back("DAQ fault");
      daq.counters = {{"samples", static_cast<double>(fb.seq)}};
    } else {
      daq.state = "unknown";
      daq.detail = "no actuator feedback (the core's in-process rig, or no drivesim-daq)";
    }
    out.push_back(daq);
  }

  // Every other segment of this instance, by its header.
  const std::string prefix = "drivesim." + instance_ + ".";
  std::vector<std::string> names;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator("/dev/shm", ec)) {
    const std::string f = e.path().filename().string();
    if (f.rfind(prefix, 0) == 0) names.push_back("/" + f);
  }
  std::sort(names.begin(), names.end());
  const std::string daq_name = "/" + prefix + "daq";
  if (std::find(names.begin(), names.end(), daq_name) == names.end()) {
    ProcessStatus p;
    p.name = "drivesim-daq";
    p.state = "unknown";
    p.detail = "no segment " + daq_name;
    out.push_back(p);
  }
  for (const auto& n : names) {
    if (n == core_name || n == shm::operator_segment_name(instance_)) continue;
    const auto probe = probe_segment(n);
    if (!probe) continue;
    ProcessStatus p;
    p.name = "segment " + n;
    if (!probe->valid) {
      p.state = "unknown";
      p.detail = "header incomplete";
    } else {
      p.pid = probe->writer_pid;
      const std::string comm = comm_of(p.pid);
      if (!comm.empty()) p.name = comm + " (" + n + ")";
      const bool closed = probe->state == static_cast<std::uint32_t>(shm::SegmentState::kClosed);
      p.state = closed ? "stopped" : shm::process_alive(p.pid) ? "alive" : "dead";
      p.heartbeat = probe->heartbeat;
      p.heartbeat_age_s = age(n, probe->heartbeat);
      p.detail = "layout version " + std::to_string(probe->layout_version);
    }
    out.push_back(p);
  }
  return out;
}

std::optional<PlotSample> ShmSource::sample() {
  if (!core_) return std::nullopt;
  auto& seg = core_->as<shm::CoreSegment>();
  shm::VehicleState vs{};
  if (seg.vehicle_state.load(vs) != shm::ReadStatus::kOk) return std::nullopt;
  PlotSample s = plot_sample_of(vs);
  shm::ActuatorCommand cmd{};
  if (seg.actuator_command.load(cmd) == shm::ReadStatus::kOk) {
    s.have_struts = true;
    std::copy(std::begin(cmd.setpoint_m), std::end(cmd.setpoint_m), s.strut_setpoint_m);
    s.motion_state = cmd.motion_state;
  }
  shm::ActuatorFeedback fb{};
  if (seg.actuator_feedback.load(fb) == shm::ReadStatus::kOk && fb.seq > 0) {
    s.have_measured = true;
    std::copy(std::begin(fb.length_m), std::end(fb.length_m), s.strut_measured_m);
  }
  return s;
}

std::vector<HistogramSnapshot> ShmSource::histograms() {
  std::vector<HistogramSnapshot> out;
  if (!core_) return out;
  auto& seg = core_->as<shm::CoreSegment>();
  const auto snap = [](const char* name, const shm::LatencyHistogram& h) {
    HistogramSnapshot s;
    s.name = name;
    s.count = h.count.load(std::memory_order_acquire);  // first: the bins hold at least this
    s.overflow = h.overflow.load(std::memory_order_relaxed);
    if (s.count > 0) {
      s.min_us = 1e-3 * static_cast<double>(h.min_ns.load(std::memory_order_relaxed));
      s.max_us = 1e-3 * static_cast<double>(h.max_ns.load(std::memory_order_relaxed));
      s.mean_us = 1e-3 * static_cast<double>(h.sum_ns.load(std::memory_order_relaxed)) /
                  static_cast<double>(s.count);
    }
    for (std::size_t i = 0; i < shm::LatencyHistogram::kBins; ++i) {
      const std::uint64_t c = h.bins[i].load(std::memory_order_relaxed);
      if (c) s.bins.emplace_back(static_cast<std::uint32_t>(i), c);
    }
    return s;
  };
  out.push_back(snap("wake_latency", seg.wake_latency));
  out.push_back(snap("compute_time", seg.compute_time));
  return out;
}

}  // namespace drivesim::console
