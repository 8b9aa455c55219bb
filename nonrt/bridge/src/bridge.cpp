#include "drivesim/bridge/bridge.hpp"

#include <cstdio>
#include <cstring>
#include <type_traits>

#include "drivesim/motion/supervisor.hpp"

namespace drivesim::bridge {

namespace {
template <class To, class From>
To mirror(const From& from) noexcept {
  static_assert(sizeof(To) == sizeof(From), "the IDL type no longer mirrors the shm message");
  static_assert(std::is_trivially_copyable_v<To> && std::is_trivially_copyable_v<From>);
  To to;
  std::memcpy(&to, &from, sizeof to);
  return to;
}
}  // namespace

drivesim_dds_VehicleState to_dds(const shm::VehicleState& s) noexcept {
  return mirror<drivesim_dds_VehicleState>(s);
}
drivesim_dds_MotionState to_dds(const shm::MotionState& s) noexcept {
  return mirror<drivesim_dds_MotionState>(s);
}
drivesim_dds_Telemetry to_dds(const shm::TelemetrySample& s) noexcept {
  return mirror<drivesim_dds_Telemetry>(s);
}

drivesim_dds_ActuatorState actuator_state(const shm::TelemetrySample& s,
                                          const shm::ActuatorFeedback& fb) noexcept {
  drivesim_dds_ActuatorState a{};
  a.tick = s.state.tick;
  for (int i = 0; i < 6; ++i) {
    a.length_cmd_m[i] = s.motion.length_cmd_m[i];
    a.length_meas_m[i] = s.motion.length_meas_m[i];
    a.valve_cmd[i] = s.motion.valve_cmd[i];
    a.feedback_length_m[i] = fb.length_m[i];
    a.feedback_force_n[i] = fb.force_n[i];
  }
  a.feedback_seq = fb.seq;
  a.feedback_time_ns = fb.time_ns;
  a.feedback_status = fb.status;
  return a;
}

std::uint64_t GapCounter::see(std::uint64_t tick) noexcept {
  std::uint64_t missed = 0;
  if (samples > 0 && tick > last_tick + 1) missed = tick - last_tick - 1;
  if (missed > 0) {
    ++gaps;
    lost += missed;
  }
  ++samples;
  last_tick = tick;
  return missed;
}

drivesim_dds_RigStatus rig_status(const std::string& instance, const shm::CoreStatus& st,
                                  const shm::TelemetrySample* newest, bool core_alive,
                                  const GapCounter& gaps) noexcept {
  drivesim_dds_RigStatus r{};
  std::snprintf(r.instance, sizeof r.instance, "%s", instance.c_str());
  r.run_state = core_alive ? static_cast<std::uint8_t>(st.run_state.load()) : 3;
  r.rt_active = static_cast<std::uint8_t>(st.rt_active.load());
  r.rt_priority = st.rt_priority.load();
  r.rt_cpu = st.rt_cpu.load();
  r.period_ns = st.period_ns.load();
  r.ticks = st.ticks.load();
  r.overruns = st.overruns.load();
  r.input_timeouts = st.input_timeouts.load();
  r.inputs_received = st.inputs_received.load();
  r.inputs_lost = st.inputs_lost.load();
  r.model_faults = st.model_faults.load();
  r.telemetry_dropped = st.telemetry_dropped.load();
  r.bridge_gaps = gaps.gaps;
  r.bridge_lost = gaps.lost;
  if (newest) {
    r.tick = newest->state.tick;
    r.supervisor_state = newest->motion.supervisor_state;
    r.latched_fault = newest->motion.latched_fault;
    r.daq_engaged = newest->motion.daq_engaged;
    r.active_faults = newest->motion.active_faults;
    r.vehicle_status = newest->state.status;
  }
  return r;
}

drivesim_dds_LatencyFigures latency_figures(const latency::HistogramSeries& s) {
  drivesim_dds_LatencyFigures f{};
  f.count = s.count;
  f.overflow = s.overflow;
  if (s.count == 0) return f;
  const latency::Percentiles p = latency::percentiles(s);
  f.min_ns = s.min_ns;
  f.max_ns = s.max_ns;
  f.mean_ns = static_cast<std::int64_t>(s.avg_ns);
  f.p50_ns = static_cast<std::int64_t>(p.p50_us * 1000.0);
  f.p99_ns = static_cast<std::int64_t>(p.p99_us * 1000.0);
  f.p999_ns = static_cast<std::int64_t>(p.p999_us * 1000.0);
  return f;
}

drivesim_dds_LatencyStats latency_stats(const latency::LatencySnapshot& snap, std::uint64_t tick) {
  drivesim_dds_LatencyStats l{};
  l.tick = tick;
  if (snap.series.size() > 0) l.wake_latency = latency_figures(snap.series[0]);
  if (snap.series.size() > 1) l.compute_time = latency_figures(snap.series[1]);
  return l;
}

drivesim_dds_ExperimentEvent make_event(drivesim_dds_EventKind kind, std::uint64_t tick,
                                        std::int64_t sim_time_ns, std::int64_t code,
                                        const std::string& text) noexcept {
  drivesim_dds_ExperimentEvent e{};
  e.tick = tick;
  e.sim_time_ns = sim_time_ns;
  e.kind = kind;
  e.code = code;
  std::snprintf(e.text, sizeof e.text, "%s", text.c_str());
  return e;
}

std::vector<drivesim_dds_ExperimentEvent> tick_events(const shm::TelemetrySample* prev,
                                                      const shm::TelemetrySample& cur) {
  std::vector<drivesim_dds_ExperimentEvent> out;
  const auto& m = cur.motion;
  const std::uint8_t prev_state = prev ? prev->motion.supervisor_state : 0xff;
  const std::uint8_t prev_fault = prev ? prev->motion.latched_fault : 0;
  const std::uint32_t prev_status = prev ? prev->state.status : 0;
  const auto tick = cur.state.tick;
  const auto t = cur.state.sim_time_ns;
  if (m.present && m.supervisor_state != prev_state) {
    out.push_back(
        make_event(drivesim_dds_EVENT_SUPERVISOR_STATE, tick, t, m.supervisor_state,
                   std::string("motion ") +
                       motion::to_string(static_cast<motion::MotionState>(m.supervisor_state))));
  }
  if (m.latched_fault != prev_fault) {
    if (m.latched_fault != 0) {
      out.push_back(
          make_event(drivesim_dds_EVENT_FAULT_LATCHED, tick, t, m.latched_fault,
                     std::string("fault latched: ") +
                         motion::to_string(static_cast<motion::FaultCause>(m.latched_fault))));
    } else {
      out.push_back(
          make_event(drivesim_dds_EVENT_FAULT_CLEARED, tick, t, prev_fault, "fault cleared"));
    }
  }
  if ((cur.state.status & shm::kStateEstop) && !(prev_status & shm::kStateEstop)) {
    out.push_back(make_event(drivesim_dds_EVENT_ESTOP, tick, t, 0, "e-stop latched"));
  }
  return out;
}

}  // namespace drivesim::bridge
