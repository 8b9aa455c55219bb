#include "drivesim/nonrt/core_attach.hpp"

#include <charconv>
#include <cmath>
#include <vector>

#include <cerrno>
#include <cstring>
#include <ctime>
#include <iostream>
#include <stdexcept>

namespace drivesim::nonrt {

shm::Segment attach_core(const std::string& instance, double wait_s, bool verbose) {
  const std::string name = shm::core_segment_name(instance);
  timespec start{};
  clock_gettime(CLOCK_MONOTONIC, &start);
  bool said = false;
  for (;;) {
    try {
      return shm::Segment::open(name, shm::kCoreMagic, shm::kLayoutVersion,
                                sizeof(shm::CoreSegment));
    } catch (const shm::SegmentError& e) {
      const bool retryable = e.code() == shm::SegmentError::Code::kNotFound ||
                             e.code() == shm::SegmentError::Code::kNotReady;
      timespec now{};
      clock_gettime(CLOCK_MONOTONIC, &now);
      const double elapsed = static_cast<double>(now.tv_sec - start.tv_sec) +
                             1e-9 * static_cast<double>(now.tv_nsec - start.tv_nsec);
      if (!retryable || elapsed >= wait_s) {
        if (e.code() == shm::SegmentError::Code::kNotFound) {
          throw shm::SegmentError(e.code(), "no running drivesim-core for instance '" + instance +
                                                "' (" + e.what() + ")");
        }
        throw;
      }
      if (verbose && !said) {
        std::cerr << "waiting up to " << wait_s << " s for drivesim-core (instance '" << instance
                  << "') ...\n";
        said = true;
      }
      timespec ts{0, 20000000};
      nanosleep(&ts, nullptr);
    }
  }
}

bool core_running(const shm::Segment& seg) {
  const auto state = seg.as<shm::CoreSegment>().status.run_state.load(std::memory_order_acquire);
  return state != static_cast<std::uint32_t>(shm::CoreRunState::kStopped) && seg.writer_alive();
}

namespace {

// Every column once: its name and how it is read from a sample (and the gap before it). The
// first columns are the batch-run contract (docs/telemetry.md); the rest are diagnostics.
struct Column {
  const char* name;
  double (*get)(const shm::TelemetrySample&, std::uint64_t gap);
  bool integer;
};

#define COL(name, expr) {name, [](const shm::TelemetrySample& s, std::uint64_t g) -> double { (void)s; (void)g; return static_cast<double>(expr); }, false}
#define ICOL(name, expr) {name, [](const shm::TelemetrySample& s, std::uint64_t g) -> double { (void)s; (void)g; return static_cast<double>(expr); }, true}

constexpr double kRadpsToRpm = 60.0 / (2.0 * 3.14159265358979323846);

const Column kColumns[] = {
    COL("t_s", static_cast<double>(s.state.sim_time_ns) * 1e-9),
    COL("x_m", s.state.x_m),
    COL("y_m", s.state.y_m),
    COL("z_m", s.state.z_m),
    COL("roll_rad", s.state.roll_rad),
    COL("pitch_rad", s.state.pitch_rad),
    COL("yaw_rad", s.state.yaw_rad),
    COL("vx_mps", s.state.vx_mps),
    COL("vy_mps", s.state.vy_mps),
    COL("vz_mps", s.state.vz_mps),
    COL("roll_rate_radps", s.state.roll_rate_radps),
    COL("pitch_rate_radps", s.state.pitch_rate_radps),
    COL("yaw_rate_radps", s.state.yaw_rate_radps),
    COL("ax_mps2", s.state.head_fx_mps2),
    COL("ay_mps2", s.state.head_fy_mps2),
    COL("az_mps2", s.state.head_fz_mps2),
    COL("speed_mps", std::hypot(s.state.vx_mps, s.state.vy_mps)),
    COL("steer_wheel_rad", s.state.steering_wheel_angle_rad),
    COL("throttle", s.state.throttle),
    COL("brake", s.state.brake),
    ICOL("gear", s.state.gear),
    COL("engine_rpm", s.state.engine_speed_radps * kRadpsToRpm),
    ICOL("fault", s.state.status | (static_cast<std::uint32_t>(s.motion.latched_fault) << 8)),
    COL("plat_x_m", s.motion.pose[0]),
    COL("plat_y_m", s.motion.pose[1]),
    COL("plat_z_m", s.motion.pose[2]),
    COL("plat_roll_rad", s.motion.pose[3]),
    COL("plat_pitch_rad", s.motion.pose[4]),
    COL("plat_yaw_rad", s.motion.pose[5]),
    COL("plat_fx_mps2", s.motion.specific_force_mps2[0]),
    COL("plat_fy_mps2", s.motion.specific_force_mps2[1]),
    COL("plat_fz_mps2", s.motion.specific_force_mps2[2]),
    COL("len_cmd_1_m", s.motion.length_cmd_m[0]),
    COL("len_cmd_2_m", s.motion.length_cmd_m[1]),
    COL("len_cmd_3_m", s.motion.length_cmd_m[2]),
    COL("len_cmd_4_m", s.motion.length_cmd_m[3]),
    COL("len_cmd_5_m", s.motion.length_cmd_m[4]),
    COL("len_cmd_6_m", s.motion.length_cmd_m[5]),
    COL("len_meas_1_m", s.motion.length_meas_m[0]),
    COL("len_meas_2_m", s.motion.length_meas_m[1]),
    COL("len_meas_3_m", s.motion.length_meas_m[2]),
    COL("len_meas_4_m", s.motion.length_meas_m[3]),
    COL("len_meas_5_m", s.motion.length_meas_m[4]),
    COL("len_meas_6_m", s.motion.length_meas_m[5]),
    COL("valve_1", s.motion.valve_cmd[0]),
    COL("valve_2", s.motion.valve_cmd[1]),
    COL("valve_3", s.motion.valve_cmd[2]),
    COL("valve_4", s.motion.valve_cmd[3]),
    COL("valve_5", s.motion.valve_cmd[4]),
    COL("valve_6", s.motion.valve_cmd[5]),
    ICOL("homing", s.motion.homing),
    // Diagnostics.
    ICOL("tick", s.state.tick),
    ICOL("gap_before", g),
    COL("cg_ax_mps2", s.state.ax_mps2),
    COL("cg_ay_mps2", s.state.ay_mps2),
    COL("cg_az_mps2", s.state.az_mps2),
    COL("road_wheel_angle_rad", s.state.road_wheel_angle_rad),
    COL("steering_torque_nm", s.state.steering_torque_nm),
    COL("slip_ratio_max", s.state.slip_ratio_max),
    COL("slip_angle_max_rad", s.state.slip_angle_max_rad),
    COL("distance_m", s.state.distance_m),
    ICOL("motion_state", s.motion.supervisor_state),
    ICOL("daq_engaged", s.motion.daq_engaged),
    ICOL("envelope_limited", s.motion.envelope_limited),
    ICOL("strut_limited", s.motion.strut_limited),
    ICOL("input_seq", s.input.seq),
    COL("wake_latency_us", static_cast<double>(s.timing.wake_latency_ns) * 1e-3),
    COL("compute_us", static_cast<double>(s.timing.compute_ns) * 1e-3),
    ICOL("overruns", s.timing.overruns),
};
#undef COL
#undef ICOL

}  // namespace

std::vector<std::string> telemetry_columns() {
  std::vector<std::string> names;
  for (const Column& c : kColumns) names.emplace_back(c.name);
  return names;
}

TelemetryCsv::TelemetryCsv(const std::filesystem::path& file) : path_(file) {
  f_ = std::fopen(file.c_str(), "w");
  if (!f_) {
    throw std::runtime_error(file.string() + ": cannot write telemetry: " + std::strerror(errno));
  }
  std::string header;
  for (const Column& c : kColumns) {
    if (!header.empty()) header += ',';
    header += c.name;
  }
  header += '\n';
  std::fputs(header.c_str(), f_);
}

TelemetryCsv::~TelemetryCsv() {
  if (f_) std::fclose(f_);
}

void TelemetryCsv::write(const shm::TelemetrySample& s, std::uint64_t gap_before) {
  char line[4096];
  char* p = line;
  char* const end = line + sizeof line;
  bool first = true;
  for (const Column& c : kColumns) {
    if (!first) *p++ = ',';
    first = false;
    const double v = c.get(s, gap_before);
    const auto r = c.integer ? std::to_chars(p, end, static_cast<long long>(v))
                             : std::to_chars(p, end, v, std::chars_format::general, 9);
    p = r.ptr;
  }
  *p++ = '\n';
  std::fwrite(line, 1, static_cast<std::size_t>(p - line), f_);
  ++rows_;
  if (gap_before > 0) {
    ++gaps_;
    lost_ += gap_before;
  }
}

void TelemetryCsv::flush() {
  if (std::fflush(f_) != 0) {
    throw std::runtime_error(path_.string() + ": write failed: " + std::strerror(errno));
  }
}

}  // namespace drivesim::nonrt
