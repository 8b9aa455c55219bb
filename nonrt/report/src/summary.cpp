// `drivesim summary DIR`: the run folder → one self-contained HTML page (docs/report.md).
// The telemetry is streamed once: figures accumulate row by row and every plotted signal goes
// through a min/max envelope, so memory and page size do not grow with the run's length.

#include "drivesim/report/summary.hpp"

#include <getopt.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>
#include <string_view>

#include "drivesim/config/rig.hpp"
#include "drivesim/driver/scenario.hpp"
#include "drivesim/latency/report.hpp"
#include "drivesim/motion/cueing_metrics.hpp"
#include "drivesim/nonrt/core_attach.hpp"
#include "drivesim/recorder/telemetry_mcap.hpp"
#include "drivesim/report/chart.hpp"
#include "drivesim/version.hpp"

namespace drivesim::report {

namespace {

namespace fs = std::filesystem;

constexpr const char* kUsage = R"(usage: drivesim summary DIR [--out FILE] [--title TEXT] [options]

Writes a one-page HTML summary of the run in DIR (default DIR/summary.html): what ran (scenario,
vehicle, participant, software, date, duration), the result (completed, faults, parked by the
DAQ), key figures (speed, accelerations, cueing RMSE/correlation, strut tracking, latency, lost
ticks) and plots (path with the road, speed, steering and torque, pedals, head vs platform
specific force, platform pose, struts commanded vs measured, supervisor state, latency histogram,
the DAQ's homing trace), frame thumbnails and the sound. The page is self-contained (inline SVG
and CSS, no scripts); frames, video and audio are relative links. What the folder lacks is left
out with a note. DIR may hold:
  telemetry.csv (else recording.mcap)   the run's telemetry (docs/telemetry.md)
  run.json                               drivesim offline's run description
  latency.hist                           drivesim-core --histogram-out (cyclictest format)
  homing_trace.csv, daq-trace.csv        drivesim-daq --trace (t_s, state, len_i_m, valve_i)
  visual/frame_*.png, visual/run.mp4     drivesim-visual;  *.wav  drivesim-audio

options:
  --out FILE            where to write the page (default DIR/summary.html)
  --title TEXT          the page's title (default "Run summary: SCENARIO")
  --scenario FILE       the scenario (for its name and road) when run.json/the recording lack it
  --homing-trace FILE   the DAQ's trace (default: DIR/homing_trace.csv or DIR/daq-trace.csv)
  --rig FILE            the rig file, for the vehicle's name (default: DIR/rig.toml if there)
  --participant TEXT    --notes TEXT   shown on the page (default: the recording's)
  -q, --quiet           print nothing but errors
)";

const char* kStateNames[] = {"HOLD", "HOMING", "PARKED", "RESUMING", "RUN", "FAULT"};
const char* kSupervisorCause[] = {
    "",           "e-stop",       "feedback lost",    "non-finite value",
    "IK failure", "limit breach", "heartbeat stalled"};

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

std::string state_name(double s) {
  const int i = static_cast<int>(std::lround(s));
  return i >= 0 && i < 6 ? kStateNames[i] : "state " + std::to_string(i);
}

std::string utc_string(std::time_t t) {
  std::tm tm{};
  gmtime_r(&t, &tm);
  char b[64];
  std::strftime(b, sizeof b, "%Y-%m-%d %H:%M:%S UTC", &tm);
  return b;
}

std::string file_time_utc(const fs::path& p) {
  std::error_code ec;
  const auto ft = fs::last_write_time(p, ec);
  if (ec) return "";
  const auto sys = std::chrono::file_clock::to_sys(ft);
  return utc_string(std::chrono::system_clock::to_time_t(
      std::chrono::time_point_cast<std::chrono::system_clock::duration>(sys)));
}

std::string fault_text(std::uint64_t bits) {
  std::vector<std::string> parts;
  if (bits & 1) parts.push_back("input timeout (safe inputs)");
  if (bits & 2) parts.push_back("vehicle model fault");
  if (bits & 4) parts.push_back("e-stop latched");
  if (bits & 8) parts.push_back("core work stopped");
  const std::uint64_t cause = (bits >> 8) & 0xff;
  if (cause) {
    parts.push_back("motion supervisor: " + std::string(cause < 7
                                                            ? kSupervisorCause[cause]
                                                            : "cause " + std::to_string(cause)));
  }
  std::string o;
  for (const auto& p : parts) o += (o.empty() ? "" : ", ") + p;
  return o;
}

// ---- CSV streaming ----------------------------------------------------------------------------

// Reads a CSV with a header row by name; calls on_row with the parsed values of the wanted
// columns (NaN for a column the file lacks). Errors name file, line and column.
class CsvStream {
 public:
  CsvStream(const fs::path& file, const std::vector<std::string>& wanted) : path_(file) {
    in_.open(file);
    if (!in_) throw std::runtime_error(file.string() + ": cannot read: " + std::strerror(errno));
    std::string line;
    while (std::getline(in_, line)) {
      ++line_;
      if (!line.empty() && line.back() == '\r') line.pop_back();
      if (!line.empty() && line[0] != '#') break;
      line.clear();
    }
    if (line.empty()) throw std::runtime_error(file.string() + ": empty file (no header row)");
    std::size_t start = 0;
    for (std::size_t i = 0; i <= line.size(); ++i) {
      if (i == line.size() || line[i] == ',') {
        names_.push_back(line.substr(start, i - start));
        start = i + 1;
      }
    }
    // A wanted name may list older spellings after '|' (the first found is taken).
    for (const auto& w : wanted) {
      int found = -1;
      for (std::size_t a = 0, b; found < 0 && a <= w.size(); a = b + 1) {
        b = std::min(w.find('|', a), w.size());
        const auto it = std::find(names_.begin(), names_.end(), w.substr(a, b - a));
        if (it != names_.end()) found = static_cast<int>(it - names_.begin());
      }
      idx_.push_back(found);
    }
    col_of_.assign(names_.size(), -1);
    for (std::size_t k = 0; k < idx_.size(); ++k)
      if (idx_[k] >= 0) col_of_[static_cast<std::size_t>(idx_[k])] = static_cast<int>(k);
  }
  bool has(std::size_t k) const { return idx_[k] >= 0; }
  const std::vector<std::string>& names() const { return names_; }

  // Next data row into v (size = wanted); false at the end.
  bool next(std::vector<double>& v) {
    std::string& line = buf_;
    while (std::getline(in_, line)) {
      ++line_;
      if (!line.empty() && line.back() == '\r') line.pop_back();
      if (line.empty() || line[0] == '#') continue;
      std::fill(v.begin(), v.end(), std::nan(""));
      std::size_t cell = 0, start = 0;
      for (std::size_t i = 0; i <= line.size(); ++i) {
        if (i != line.size() && line[i] != ',') continue;
        if (cell >= names_.size()) {
          throw std::runtime_error(where(start) + ": more cells than the " +
                                   std::to_string(names_.size()) + " header columns");
        }
        const int k = col_of_[cell];
        if (k >= 0) {
          const char* b = line.data() + start;
          const char* e = line.data() + i;
          while (b < e && *b == ' ') ++b;
          double x = 0;
          const auto r = std::from_chars(b, e, x);
          if (r.ec != std::errc() || r.ptr != e) {
            throw std::runtime_error(where(start) + ": column '" + names_[cell] + "': '" +
                                     std::string(b, e) + "' is not a number");
          }
          v[static_cast<std::size_t>(k)] = x;
        }
        ++cell;
        start = i + 1;
      }
      if (cell != names_.size()) {
        throw std::runtime_error(path_.string() + ":" + std::to_string(line_) + ": " +
                                 std::to_string(cell) + " cells, the header has " +
                                 std::to_string(names_.size()));
      }
      return true;
    }
    return false;
  }

 private:
  std::string where(std::size_t col0) const {
    return path_.string() + ":" + std::to_string(line_) + ":" + std::to_string(col0 + 1);
  }
  fs::path path_;
  std::ifstream in_;
  std::string buf_;
  std::size_t line_ = 0;
  std::vector<std::string> names_;
  std::vector<int> idx_, col_of_;
};

// ---- the telemetry, reduced ---------------------------------------------------------------------

enum Col : std::size_t {
  kT,
  kX,
  kY,
  kSpeed,
  kSteer,
  kTorque,
  kThrottle,
  kBrake,
  kAx,
  kAy,
  kAz,
  kPfx,
  kPfy,
  kPfz,
  kPx,
  kPy,
  kPz,
  kProll,
  kPpitch,
  kPyaw,
  kCmd1,
  kMeas1 = kCmd1 + 6,
  kFault = kMeas1 + 6,
  kState,
  kDaq,
  kGap,
  kWake,
  kCompute,
  kOverruns,
  kDistance,
  kCols
};

std::vector<std::string> telemetry_wanted() {
  // Older CSVs (before layout 2) said sim_time_s and steering_wheel_angle_rad.
  std::vector<std::string> w = {"t_s|sim_time_s",
                                "x_m",
                                "y_m",
                                "speed_mps",
                                "steer_wheel_rad|steering_wheel_angle_rad",
                                "steering_torque_nm",
                                "throttle",
                                "brake",
                                "ax_mps2",
                                "ay_mps2",
                                "az_mps2",
                                "plat_fx_mps2",
                                "plat_fy_mps2",
                                "plat_fz_mps2",
                                "plat_x_m",
                                "plat_y_m",
                                "plat_z_m",
                                "plat_roll_rad",
                                "plat_pitch_rad",
                                "plat_yaw_rad"};
  for (int i = 1; i <= 6; ++i) w.push_back("len_cmd_" + std::to_string(i) + "_m");
  for (int i = 1; i <= 6; ++i) w.push_back("len_meas_" + std::to_string(i) + "_m");
  for (const char* n : {"fault", "motion_state", "daq_engaged", "gap_before", "wake_latency_us",
                        "compute_us", "overruns", "distance_m"})
    w.push_back(n);
  return w;
}

struct Telemetry {
  std::vector<bool> has;
  std::size_t rows = 0;
  double t_first = NAN, t_last = NAN;
  PathDecimator path;
  Envelope speed, steer, torque, throttle, brake, ax, ay, pfx, pfy, px, py, pz, proll, ppitch, pyaw,
      state{600}, wake;
  std::array<Envelope, 6> cmd{Envelope(250), Envelope(250), Envelope(250),
                              Envelope(250), Envelope(250), Envelope(250)};
  std::array<Envelope, 6> meas{cmd}, err{cmd};
  double max_speed = 0, max_ay = 0, max_ax = 0, sum_e2 = 0, max_e = 0, distance = NAN;
  std::size_t n_e = 0, gaps = 0, daq_rows = 0;
  double lost = 0, overruns = 0, run_s = 0, prev_t = NAN, first_fault_t = NAN, daq_t = NAN;
  std::uint64_t fault_bits = 0, first_fault = 0;
  double final_state = NAN;
  std::optional<motion::CueingAccumulator> cueing;
  std::vector<float> wake_us;
  bool wake_nonzero = false;
};

void reduce_row(Telemetry& T, const std::vector<double>& v) {
  const double t = v[kT];
  if (!std::isfinite(t)) return;
  ++T.rows;
  if (T.rows == 1) T.t_first = t;
  T.t_last = t;
  T.path.add(v[kX], v[kY]);
  auto keep = [&](Envelope& e, std::size_t c, double scale = 1) {
    if (T.has[c]) e.add(t, v[c] * scale);
  };
  keep(T.speed, kSpeed, 3.6);
  keep(T.steer, kSteer, 180 / M_PI);
  keep(T.torque, kTorque);
  keep(T.throttle, kThrottle, 100);
  keep(T.brake, kBrake, 100);
  keep(T.ax, kAx);
  keep(T.ay, kAy);
  keep(T.pfx, kPfx);
  keep(T.pfy, kPfy);
  keep(T.px, kPx, 1e3);
  keep(T.py, kPy, 1e3);
  keep(T.pz, kPz, 1e3);
  keep(T.proll, kProll, 180 / M_PI);
  keep(T.ppitch, kPpitch, 180 / M_PI);
  keep(T.pyaw, kPyaw, 180 / M_PI);
  keep(T.state, kState);
  if (std::isfinite(v[kSpeed])) T.max_speed = std::max(T.max_speed, v[kSpeed]);
  if (std::isfinite(v[kAy])) T.max_ay = std::max(T.max_ay, std::abs(v[kAy]));
  if (std::isfinite(v[kAx])) T.max_ax = std::max(T.max_ax, std::abs(v[kAx]));
  for (std::size_t i = 0; i < 6; ++i) {
    keep(T.cmd[i], kCmd1 + i);
    keep(T.meas[i], kMeas1 + i);
    const double e = v[kMeas1 + i] - v[kCmd1 + i];
    if (std::isfinite(e)) {
      T.err[i].add(t, e * 1e3);
      T.sum_e2 += e * e;
      T.max_e = std::max(T.max_e, std::abs(e));
      ++T.n_e;
    }
  }
  if (std::isfinite(v[kFault]) && v[kFault] != 0) {
    const auto bits = static_cast<std::uint64_t>(v[kFault]);
    if (T.fault_bits == 0) T.first_fault_t = t, T.first_fault = bits;
    T.fault_bits |= bits;
  }
  if (std::isfinite(v[kState])) {
    if (v[kState] == 4 && std::isfinite(T.prev_t)) T.run_s += t - T.prev_t;
    T.final_state = v[kState];
  }
  if (std::isfinite(v[kDaq]) && v[kDaq] != 0) {
    if (T.daq_rows++ == 0) T.daq_t = t;
  }
  if (std::isfinite(v[kGap]) && v[kGap] > 0) ++T.gaps, T.lost += v[kGap];
  if (std::isfinite(v[kOverruns])) T.overruns = std::max(T.overruns, v[kOverruns]);
  if (std::isfinite(v[kDistance])) T.distance = v[kDistance];
  if (std::isfinite(v[kWake])) {
    T.wake.add(t, v[kWake]);
    T.wake_us.push_back(static_cast<float>(v[kWake]));
    if (v[kWake] != 0) T.wake_nonzero = true;
  }
  if (T.cueing) {
    motion::CueingSample s;
    s.t_s = t;
    s.vehicle_f_mps2 = {v[kAx], v[kAy], v[kAz]};
    s.platform_f_mps2 = {v[kPfx], v[kPfy], v[kPfz]};
    s.pose = {v[kPx], v[kPy], v[kPz], v[kProll], v[kPpitch], v[kPyaw]};
    if (s.vehicle_f_mps2.allFinite() && s.platform_f_mps2.allFinite()) T.cueing->add(s);
  }
  T.prev_t = t;
}

Telemetry read_telemetry(const fs::path& csv) {
  CsvStream in(csv, telemetry_wanted());
  Telemetry T;
  for (std::size_t k = 0; k < kCols; ++k) T.has.push_back(in.has(k));
  if (!T.has[kT])
    throw std::runtime_error(csv.string() + ": no 't_s' (or 'sim_time_s') column in the header");
  bool cue = true;
  for (std::size_t k : {kAx, kAy, kAz, kPfx, kPfy, kPfz, kPx, kPy, kPz, kProll, kPpitch, kPyaw})
    cue = cue && T.has[k];
  if (cue) T.cueing.emplace();
  std::vector<double> v(kCols);
  while (in.next(v)) reduce_row(T, v);
  if (T.rows == 0) throw std::runtime_error(csv.string() + ": no data rows");
  return T;
}

// ---- the DAQ's homing trace ---------------------------------------------------------------------

struct HomingTrace {
  fs::path file;
  std::array<Envelope, 6> len{Envelope(300), Envelope(300), Envelope(300),
                              Envelope(300), Envelope(300), Envelope(300)};
  std::array<Envelope, 6> valve{len};
  Envelope state{300};
  double t_takeover = NAN, t_park = NAN, t0 = NAN, t1 = NAN, max_valve_step = 0;
  std::size_t rows = 0;
};

HomingTrace read_homing_trace(const fs::path& file) {
  std::vector<std::string> w = {"t_s", "state"};
  for (int i = 1; i <= 6; ++i) w.push_back("len_" + std::to_string(i) + "_m");
  for (int i = 1; i <= 6; ++i) w.push_back("valve_" + std::to_string(i));
  CsvStream in(file, w);
  for (std::size_t k = 0; k < w.size(); ++k) {
    if (!in.has(k)) {
      throw std::runtime_error(file.string() + ": no '" + w[k] +
                               "' column (a drivesim-daq --trace file has t_s, state, len_i_m, "
                               "valve_i)");
    }
  }
  std::vector<std::array<double, 14>> rows;
  std::vector<double> v(w.size());
  while (in.next(v)) {
    std::array<double, 14> r{};
    std::copy(v.begin(), v.end(), r.begin());
    rows.push_back(r);
  }
  if (rows.empty()) throw std::runtime_error(file.string() + ": no data rows");
  HomingTrace h;
  h.file = file;
  // The take-over: the first cycle in homing (2) or parked (3) after relaying (or at the start).
  std::size_t k_take = rows.size();
  for (std::size_t k = 0; k < rows.size(); ++k) {
    if (rows[k][1] >= 2 && (k == 0 || rows[k - 1][1] < 2)) {
      k_take = k;
      break;
    }
  }
  std::size_t k_end = rows.size() - 1;
  if (k_take < rows.size()) {
    h.t_takeover = rows[k_take][0];
    for (std::size_t k = k_take; k < rows.size(); ++k) {
      if (rows[k][1] == 3) {
        h.t_park = rows[k][0];
        break;
      }
    }
  }
  // A whole-run trace is cut to 1 s before the take-over … 2 s after parking.
  const double lo = std::isfinite(h.t_takeover) ? h.t_takeover - 1.0 : -INFINITY;
  const double hi = std::isfinite(h.t_park) ? h.t_park + 2.0 : INFINITY;
  const std::array<double, 14>* prev = nullptr;
  for (std::size_t k = 0; k <= k_end; ++k) {
    const auto& r = rows[k];
    if (r[0] < lo || r[0] > hi) continue;
    if (h.rows++ == 0) h.t0 = r[0];
    h.t1 = r[0];
    h.state.add(r[0], r[1]);
    for (std::size_t i = 0; i < 6; ++i) {
      h.len[i].add(r[0], r[2 + i]);
      h.valve[i].add(r[0], r[8 + i]);
      if (prev && std::isfinite(r[8 + i]) && std::isfinite((*prev)[8 + i]))
        h.max_valve_step = std::max(h.max_valve_step, std::abs(r[8 + i] - (*prev)[8 + i]));
    }
    prev = &r;
  }
  return h;
}

// ---- run description ----------------------------------------------------------------------------

struct RunInfo {
  std::string scenario_name, scenario_file, vehicle, software, date, participant, notes, source;
  std::string final_state, motion_fault, ended;
  std::optional<bool> daq_took_over;
  double motion_fault_t = NAN, duration_s = NAN, realtime_factor = NAN;
  std::string scenario_toml;  // from the recording
  bool offline = false;
};

void read_run_json(const fs::path& p, RunInfo& r) {
  std::ifstream in(p);
  if (!in) throw std::runtime_error(p.string() + ": cannot read: " + std::strerror(errno));
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
  } catch (const nlohmann::json::parse_error& e) {
    throw std::runtime_error(p.string() + ": not valid JSON: " + e.what());
  }
  if (!j.is_object()) throw std::runtime_error(p.string() + ": not a JSON object");
  auto str = [&](const char* k, std::string& out) {
    if (j.contains(k)) {
      if (!j[k].is_string()) throw std::runtime_error(p.string() + ": '" + k + "' is not a string");
      out = j[k].get<std::string>();
    }
  };
  auto num = [&](const char* k, double& out) {
    if (j.contains(k)) {
      if (!j[k].is_number()) throw std::runtime_error(p.string() + ": '" + k + "' is not a number");
      out = j[k].get<double>();
    }
  };
  str("scenario_name", r.scenario_name);
  str("scenario", r.scenario_file);
  str("vehicle", r.vehicle);
  str("software", r.software);
  str("final_motion_state", r.final_state);
  str("motion_fault", r.motion_fault);
  num("motion_fault_time_s", r.motion_fault_t);
  num("duration_s", r.duration_s);
  num("realtime_factor", r.realtime_factor);
  if (j.contains("daq_took_over")) {
    if (!j["daq_took_over"].is_boolean())
      throw std::runtime_error(p.string() + ": 'daq_took_over' is not true/false");
    r.daq_took_over = j["daq_took_over"].get<bool>();
  }
  r.offline = true;
  r.source = "offline batch run (drivesim offline, stepped time)";
}

void take_metadata(const std::vector<recorder::mcap::Metadata>& metadata, RunInfo& r) {
  for (const auto& m : metadata) {
    auto get = [&](const char* k) {
      const auto it = m.metadata.find(k);
      return it == m.metadata.end() ? std::string() : it->second;
    };
    if (m.name == recorder::kRunMetadataName) {
      if (r.software.empty()) r.software = get("software");
      if (r.participant.empty()) r.participant = get("participant");
      if (r.notes.empty()) r.notes = get("notes");
      if (r.date.empty()) r.date = get("start_time_utc");
      if (r.scenario_file.empty()) r.scenario_file = get("scenario_file");
      if (r.scenario_toml.empty()) r.scenario_toml = get("scenario_toml");
      if (r.vehicle.empty() && !get("vehicle_file").empty()) {
        // The vehicle's [vehicle] name when the file is still there, else the file's name.
        const fs::path vf = get("vehicle_file");
        r.vehicle = vf.filename().string();
        try {
          std::string name;
          const std::string model = config::vehicle_model_of(vf, &name);
          if (!name.empty()) r.vehicle = name + " (" + model + ")";
        } catch (const std::exception&) {
        }
      }
      const std::string src = get("source");
      if (r.source.empty() && !src.empty())
        r.source = src == "live" ? "live run (drivesim-recorder)" : src + " run";
      if (src == "offline") r.offline = true;
    } else if (m.name == recorder::kEndMetadataName) {
      r.ended = get("ended");
    }
  }
}

// ---- the page -----------------------------------------------------------------------------------

constexpr const char* kCss = R"(
body{margin:0;background:#f4f5f7;color:#1d232b;font:14px/1.45 "DejaVu Sans","Helvetica Neue",Arial,sans-serif}
main{max-width:1180px;margin:0 auto;padding:22px 10px 40px}
header{background:#fff;border:1px solid #d9dde3;border-radius:6px;padding:16px 20px;margin-bottom:14px}
h1{font-size:22px;margin:0 0 8px}
h2{font-size:16px;margin:0 0 10px;padding-bottom:4px;border-bottom:1px solid #e3e6ea}
section{background:#fff;border:1px solid #d9dde3;border-radius:6px;padding:14px 16px;margin-bottom:14px}
.result{font-weight:bold;padding:7px 12px;border-radius:4px;margin:8px 0 12px;border-left:5px solid}
.ok{background:#eaf5ec;border-color:#2e7d32;color:#1b5e20}
.warn{background:#fff6e5;border-color:#ef8f00;color:#7a4a00}
.bad{background:#fdecec;border-color:#c62828;color:#8e1b1b}
table.meta{border-collapse:collapse;font-size:13px}
table.meta th{text-align:left;color:#5b6573;font-weight:normal;padding:2px 18px 2px 0;vertical-align:top}
table.meta td{padding:2px 0}
.cards{display:grid;grid-template-columns:repeat(auto-fill,minmax(170px,1fr));gap:8px}
.card{border:1px solid #e3e6ea;border-radius:5px;padding:7px 10px;background:#fafbfc}
.card .v{font-size:18px;font-weight:bold}
.card .k{font-size:12px;color:#5b6573}
.grid2{display:flex;flex-wrap:wrap;gap:6px 10px}
p.note{font-size:12px;color:#5b6573;margin:6px 0 0}
ul.missing{font-size:13px;color:#5b6573;margin:0;padding-left:18px}
.thumbs{display:flex;flex-wrap:wrap;gap:8px}
.thumbs figure{margin:0;font-size:12px;color:#5b6573;text-align:center}
.thumbs img{width:180px;border:1px solid #d9dde3}
table.files{border-collapse:collapse;font-size:13px}
table.files td{padding:1px 16px 1px 0}
footer{font-size:12px;color:#5b6573;text-align:center}
svg.chart{font-family:"DejaVu Sans",Helvetica,Arial,sans-serif;font-size:11px;background:#fff}
svg.chart .ct{font-size:13px;font-weight:bold;fill:#1d232b}
svg.chart .lg{fill:#333}
svg.chart .grid{stroke:#e6e8eb;stroke-width:1;fill:none}
svg.chart .xt text{text-anchor:middle;fill:#444}
svg.chart .yt text{text-anchor:end;fill:#444}
svg.chart .al{text-anchor:middle;fill:#333}
svg.chart .mk{font-size:11px}
svg.chart .frame{fill:none;stroke:#8a929c}
)";

// Chart widths that fit the page: two side by side, or one across.
constexpr double kHalfWidth = 556, kFullWidth = 1120;

class Page {
 public:
  explicit Page(Summary& s) : s_(s) {}
  void open_section(const std::string& id, const std::string& heading) {
    s_.sections.push_back(id);
    body_ += "<section id=\"" + id + "\"><h2>" + html_escape(heading) + "</h2>\n";
  }
  void close_section() { body_ += "</section>\n"; }
  void omit(const std::string& id, const std::string& what) { s_.omitted[id] = what; }
  void chart(const Chart& c) { body_ += render_chart(c, std::to_string(++charts_)); }
  std::string& body() { return body_; }

 private:
  Summary& s_;
  std::string body_;
  int charts_ = 0;
};

Chart chart(std::string title, std::string x_label, std::string y_label,
            std::vector<ChartSeries> series = {}) {
  Chart c;
  c.width_px = kHalfWidth;
  c.title = std::move(title);
  c.x_label = std::move(x_label);
  c.y_label = std::move(y_label);
  c.series = std::move(series);
  return c;
}

ChartSeries series_of(const Envelope& e, std::string label, std::string colour, bool dashed = false,
                      bool step = false) {
  ChartSeries s{std::move(label), std::move(colour), {}, {}, dashed, step};
  e.points(s.x, s.y);
  return s;
}

std::string rel_link(const fs::path& target, const fs::path& page) {
  std::error_code ec;
  fs::path r = fs::relative(fs::absolute(target), fs::absolute(page).parent_path(), ec);
  if (ec || r.empty()) r = fs::absolute(target);
  std::string o;
  for (char c : r.generic_string()) {
    if (c == ' ')
      o += "%20";
    else if (c == '#')
      o += "%23";
    else if (c == '?')
      o += "%3F";
    else
      o += c;
  }
  return html_escape(o);
}

std::string size_text(std::uintmax_t b) {
  if (b >= 1u << 20) return fmt("%.1f MB", static_cast<double>(b) / (1 << 20));
  if (b >= 1u << 10) return fmt("%.0f kB", static_cast<double>(b) / (1 << 10));
  return std::to_string(b) + " B";
}

// The road around where the vehicle went: edges, centre line and ISO 3888 gates.
void add_road(Chart& c, const road::Road& rd, const PathDecimator& path) {
  if (rd.flat_plane() || path.x().empty()) return;
  road::RoadHint hint;
  double s_lo = INFINITY, s_hi = -INFINITY;
  for (std::size_t i = 0; i < path.x().size(); ++i) {
    const auto p = rd.project(path.x()[i], path.y()[i], hint);
    if (!std::isfinite(p.s_m)) continue;
    s_lo = std::min(s_lo, p.s_m);
    s_hi = std::max(s_hi, p.s_m);
  }
  if (!(s_lo <= s_hi)) return;
  s_lo = std::max(0.0, s_lo - 15);
  s_hi = std::min(rd.length_m(), s_hi + 15);
  const double step = std::max((s_hi - s_lo) / 600, 0.25);
  ChartSeries left{"road edges", "#9aa0a6", {}, {}}, right{"", "#9aa0a6", {}, {}},
      centre{"centre line", "#c7cbd0", {}, {}, true};
  road::RoadHint h2;
  for (double s = s_lo; s <= s_hi + 1e-9; s += step) {
    const double hw = rd.half_width_at(s, h2);
    const auto l = rd.pose_at(s, hw, h2), r = rd.pose_at(s, -hw, h2), m = rd.pose_at(s, 0, h2);
    left.x.push_back(l.x_m), left.y.push_back(l.y_m);
    right.x.push_back(r.x_m), right.y.push_back(r.y_m);
    centre.x.push_back(m.x_m), centre.y.push_back(m.y_m);
  }
  c.series.push_back(std::move(centre));
  c.series.push_back(std::move(left));
  c.series.push_back(std::move(right));
  bool first = true;
  for (const auto& g : rd.gates()) {
    if (g.s_end_m < s_lo || g.s_start_m > s_hi) continue;
    for (double off : {g.left_m, g.right_m}) {
      ChartSeries gs{first ? "ISO 3888 gates" : "", "#f28e2b", {}, {}, false, false, 2.2};
      first = false;
      for (double s = g.s_start_m; s <= g.s_end_m + 1e-9;
           s += std::max((g.s_end_m - g.s_start_m) / 8, 0.1)) {
        const auto p = rd.pose_at(s, off);
        gs.x.push_back(p.x_m), gs.y.push_back(p.y_m);
      }
      c.series.push_back(std::move(gs));
    }
  }
}

std::vector<fs::path> find_frames(const fs::path& dir, std::optional<fs::path>& video) {
  std::vector<fs::path> frames;
  for (const fs::path& d : {dir / "visual", dir / "frames", dir}) {
    std::error_code ec;
    if (!fs::is_directory(d, ec)) continue;
    for (const auto& e : fs::directory_iterator(d, ec)) {
      const std::string n = e.path().filename().string();
      if (!e.is_regular_file()) continue;
      if (n.rfind("frame_", 0) == 0 && e.path().extension() == ".png") frames.push_back(e.path());
      if (!video && e.path().extension() == ".mp4") video = e.path();
    }
    if (!frames.empty()) break;
  }
  std::sort(frames.begin(), frames.end());
  return frames;
}

}  // namespace

Summary build_summary(const SummaryOptions& o) {
  Summary S;
  std::error_code ec;
  if (!fs::is_directory(o.dir, ec))
    throw std::runtime_error(o.dir.string() + ": not a directory (expected a run folder)");
  const fs::path out = o.out ? *o.out : o.dir / "summary.html";

  RunInfo info;
  const fs::path run_json = o.dir / "run.json";
  if (fs::exists(run_json)) read_run_json(run_json, info);

  // The telemetry: the CSV, else the recording exported through the recorder library.
  fs::path csv = o.dir / "telemetry.csv";
  std::optional<fs::path> tmp_csv;
  const fs::path mcap_file = recorder::recording_file(o.dir);
  std::string recording_note;
  if (!fs::exists(csv) && fs::exists(mcap_file)) {
    char tmpl[] = "/tmp/drivesim-summary-XXXXXX";
    const int fd = mkstemp(tmpl);
    if (fd < 0)
      throw std::runtime_error(std::string("cannot create a temporary file: ") +
                               std::strerror(errno));
    ::close(fd);
    tmp_csv = tmpl;
    recorder::Recording rec;
    try {
      nonrt::TelemetryCsv w(*tmp_csv);
      rec = recorder::read_recording(
          mcap_file, [&](const recorder::Recording::Tick& t) { w.write(t.sample, t.gap_before); });
      w.flush();
    } catch (const std::exception& e) {
      fs::remove(*tmp_csv, ec);
      throw std::runtime_error(mcap_file.string() + ": " + e.what());
    }
    take_metadata(rec.metadata, info);
    if (!rec.error.empty())
      recording_note = "damaged after " + std::to_string(rec.ticks) + " ticks: " + rec.error;
    else if (!rec.complete)
      recording_note = "not closed properly: " + rec.incomplete_reason;
    csv = *tmp_csv;
    S.telemetry_source = mcap_file.string();
  } else if (!fs::exists(csv)) {
    throw std::runtime_error(o.dir.string() +
                             ": no telemetry.csv and no recording.mcap: nothing to summarise");
  } else {
    S.telemetry_source = csv.string();
    // A live run recorded both ways: what ran (participant, notes, start time, scenario) is in
    // the recording's metadata. Only the container is walked (no message is decoded).
    if (fs::exists(mcap_file)) {
      try {
        recorder::mcap::Reader r(mcap_file);
        recorder::mcap::Reader::Progress progress;
        const std::string err = r.read([](const recorder::mcap::MessageView&) {}, progress);
        take_metadata(r.metadata(), info);
        if (!err.empty()) recording_note = "recording.mcap damaged: " + err;
      } catch (const std::exception& e) {
        recording_note = std::string("recording.mcap not read: ") + e.what();
      }
    }
  }
  Telemetry T;
  try {
    T = read_telemetry(csv);
  } catch (...) {
    if (tmp_csv) fs::remove(*tmp_csv, ec);
    throw;
  }
  if (tmp_csv) fs::remove(*tmp_csv, ec);
  S.rows = T.rows;
  if (!o.participant.empty()) info.participant = o.participant;
  if (!o.notes.empty()) info.notes = o.notes;
  if (info.date.empty()) {
    const std::string ft =
        file_time_utc(fs::exists(o.dir / "telemetry.csv") ? o.dir / "telemetry.csv" : mcap_file);
    if (!ft.empty()) info.date = ft + " (file time)";
  }
  // The vehicle of a live run: from the rig file (demo folders hold the run's rig.toml).
  if (info.vehicle.empty()) {
    const fs::path rig = o.rig ? *o.rig : o.dir / "rig.toml";
    if (o.rig || fs::exists(rig)) {
      try {
        const config::RigConfig rc = config::load_rig(rig);
        info.vehicle =
            rc.vehicle_name + " (" + rc.vehicle_model + ", from " + rig.filename().string() + ")";
      } catch (const std::exception& e) {
        if (o.rig) throw std::runtime_error(std::string("--rig: ") + e.what());
        info.vehicle = std::string("not known: ") + e.what();
      }
    }
  }
  if (info.source.empty()) info.source = T.wake_nonzero ? "live run (drivesim record)" : "run";

  // The scenario, for its name and road.
  std::optional<driver::Scenario> scenario;
  std::string scenario_note;
  try {
    if (o.scenario) {
      scenario = driver::load_scenario(*o.scenario);
    } else if (!info.scenario_toml.empty()) {
      scenario =
          driver::parse_scenario(info.scenario_toml, info.scenario_file + " (in the recording)");
    } else if (!info.scenario_file.empty() && fs::exists(info.scenario_file)) {
      scenario = driver::load_scenario(info.scenario_file);
    }
  } catch (const std::exception& e) {
    if (o.scenario) throw std::runtime_error(std::string("--scenario: ") + e.what());
    scenario_note = std::string("the scenario could not be read (") + e.what() + ")";
  }
  if (info.scenario_name.empty() && scenario) info.scenario_name = scenario->name;
  if (info.scenario_file.empty() && o.scenario) info.scenario_file = o.scenario->string();

  // The latency histogram.
  std::optional<latency::LatencySnapshot> hist;
  const fs::path hist_file = o.dir / "latency.hist";
  if (fs::exists(hist_file)) hist = latency::load_histogram_file(hist_file.string());

  // The homing trace.
  std::optional<HomingTrace> homing;
  std::optional<fs::path> trace_file = o.homing_trace;
  if (!trace_file) {
    for (const char* n : {"homing_trace.csv", "daq-trace.csv", "daq_trace.csv"})
      if (fs::exists(o.dir / n)) {
        trace_file = o.dir / n;
        break;
      }
  }
  if (trace_file) homing = read_homing_trace(*trace_file);

  // ---- key figures ----
  Figures& F = S.figures;
  const double duration = T.t_last - T.t_first;
  F["duration_s"] = duration;
  if (T.has[kSpeed]) F["max_speed_mps"] = T.max_speed;
  if (T.has[kAy]) F["max_abs_ay_head_mps2"] = T.max_ay;
  if (T.has[kAx]) F["max_abs_ax_head_mps2"] = T.max_ax;
  if (std::isfinite(T.distance)) F["distance_m"] = T.distance;
  if (T.cueing && T.cueing->report().ticks > 1) {
    const auto r = T.cueing->report();
    const char* ax[] = {"x", "y", "z"};
    for (std::size_t i = 0; i < 3; ++i) {
      F[std::string("cueing_rmse_") + ax[i] + "_mps2"] = r.force[i].rmse_mps2;
      if (std::isfinite(r.force[i].correlation))
        F[std::string("cueing_corr_") + ax[i]] = r.force[i].correlation;
    }
  }
  if (T.n_e > 0) {
    F["strut_tracking_rms_m"] = std::sqrt(T.sum_e2 / static_cast<double>(T.n_e));
    F["strut_tracking_max_m"] = T.max_e;
  }
  if (T.has[kState]) F["time_in_run_s"] = T.run_s;
  if (T.has[kGap]) {
    F["gaps"] = static_cast<double>(T.gaps);
    F["ticks_lost"] = T.lost;
  }
  if (T.has[kOverruns]) F["overruns"] = T.overruns;
  std::string latency_source;
  if (hist && !hist->series.empty() && hist->series[0].count > 0) {
    const auto p = latency::percentiles(hist->series[0]);
    F["latency_p50_us"] = p.p50_us;
    F["latency_p99_us"] = p.p99_us;
    F["latency_max_us"] = p.max_us;
    if (hist->series.size() > 1 && hist->series[1].count > 0) {
      const auto q = latency::percentiles(hist->series[1]);
      F["compute_p99_us"] = q.p99_us;
    }
    if (hist->has_overruns) F["overruns"] = static_cast<double>(hist->overruns);
    latency_source = hist_file.filename().string() + ", wake-up latency, " +
                     std::to_string(hist->series[0].count) + " ticks";
  } else if (T.wake_nonzero && !T.wake_us.empty()) {
    std::vector<float> w = T.wake_us;
    // The value of rank ⌈q·N⌉ (1-based); the 1e-9 keeps 0.99·5000 from rounding up a rank.
    auto q = [&](double f) {
      const double rank = std::max(1.0, std::ceil(f * static_cast<double>(w.size()) - 1e-9));
      const std::size_t k = std::min(w.size() - 1, static_cast<std::size_t>(rank) - 1);
      std::nth_element(w.begin(), w.begin() + static_cast<long>(k), w.end());
      return static_cast<double>(w[k]);
    };
    F["latency_p50_us"] = q(0.5);
    F["latency_p99_us"] = q(0.99);
    F["latency_max_us"] = q(1.0);
    latency_source = "telemetry column wake_latency_us, " + std::to_string(w.size()) + " rows";
  }

  // ---- result line ----
  std::string result_class = "ok", result;
  std::vector<std::string> parts;
  const bool daq = T.daq_rows > 0 || (info.daq_took_over && *info.daq_took_over);
  const std::uint64_t serious = T.fault_bits & ~std::uint64_t{1};
  if (daq) {
    result_class = "warn";
    parts.push_back("Parked by the DAQ: its watchdog took over" +
                    (std::isfinite(T.daq_t) ? fmt(" at t = %.3f s", T.daq_t) : std::string()));
  }
  if (serious) {
    result_class = "bad";
    parts.push_back("faults: " + fault_text(T.fault_bits) +
                    fmt(" (first at t = %.3f s)", T.first_fault_t));
  } else if (T.fault_bits & 1) {
    parts.push_back(fmt("input timeout at t = %.3f s (safe inputs took over)", T.first_fault_t));
  }
  if (!info.motion_fault.empty() && info.motion_fault != "none" && !serious) {
    result_class = "bad";
    parts.push_back("motion fault " + info.motion_fault +
                    fmt(" at t = %.3f s", info.motion_fault_t));
  }
  if (!daq && !serious && (info.motion_fault.empty() || info.motion_fault == "none"))
    result = "Completed";
  for (const auto& p : parts) result += (result.empty() ? "" : "; ") + p;
  if (!result.empty())
    result[0] = static_cast<char>(std::toupper(static_cast<unsigned char>(result[0])));
  if (std::isfinite(T.final_state))
    result += "; final supervisor state " + state_name(T.final_state);
  if (!info.ended.empty()) result += "; recording " + info.ended;

  // ---- the page ----
  Page P(S);
  const std::string scen =
      info.scenario_name.empty()
          ? (info.scenario_file.empty() ? "" : fs::path(info.scenario_file).stem().string())
          : info.scenario_name;
  const std::string title =
      !o.title.empty() ? o.title : "Run summary" + (scen.empty() ? std::string() : ": " + scen);
  std::string& B = P.body();
  B += "<header><h1>" + html_escape(title) + "</h1>\n<p class=\"result " + result_class +
       "\" id=\"result\">" + html_escape(result) + "</p>\n<table class=\"meta\">";
  auto meta = [&](const std::string& k, const std::string& v) {
    B += "<tr><th>" + html_escape(k) + "</th><td>" + html_escape(v.empty() ? "not recorded" : v) +
         "</td></tr>";
  };
  meta("Scenario", scen + (info.scenario_file.empty() ? "" : "  (" + info.scenario_file + ")"));
  meta("Vehicle", info.vehicle);
  meta("Participant", info.participant);
  meta("Notes", info.notes);
  meta("Run", info.source);
  meta("Software", info.software);
  meta("Date", info.date);
  meta("Duration",
       fmt("%.3f s", duration) + fmt(" simulated (t = %.3f", T.t_first) +
           fmt(" … %.3f s), ", T.t_last) + std::to_string(T.rows) + " rows" +
           (std::isfinite(info.realtime_factor) ? fmt(", %.1f× real time", info.realtime_factor)
                                                : ""));
  meta("Telemetry", S.telemetry_source + (recording_note.empty() ? "" : " — " + recording_note));
  B += "</table></header>\n";

  // Key figures.
  P.open_section("figures", "Key figures");
  B += "<div class=\"cards\">";
  auto card = [&](const char* key, const std::string& label, const char* f, double scale = 1,
                  const std::string& extra = "") {
    const auto it = F.find(key);
    if (it == F.end()) return;
    B += "<div class=\"card\" data-key=\"" + std::string(key) + "\"><div class=\"v\">" +
         fmt(f, it->second * scale) + "</div><div class=\"k\">" + html_escape(label) + extra +
         "</div></div>";
  };
  card("duration_s", "duration", "%.2f s");
  card("max_speed_mps", "max speed", "%.2f m/s", 1, fmt(" (%.1f km/h)", T.max_speed * 3.6));
  card("distance_m", "distance travelled", "%.1f m");
  card("max_abs_ay_head_mps2", "max |lateral specific force| at the head", "%.2f m/s²");
  card("max_abs_ax_head_mps2", "max |longitudinal specific force| at the head", "%.2f m/s²");
  card("cueing_rmse_x_mps2", "cueing RMSE, longitudinal", "%.3f m/s²");
  card("cueing_rmse_y_mps2", "cueing RMSE, lateral", "%.3f m/s²");
  card("cueing_corr_x", "cueing correlation, longitudinal", "%.3f");
  card("cueing_corr_y", "cueing correlation, lateral", "%.3f");
  card("strut_tracking_rms_m", "strut tracking RMS error (6 struts)", "%.2f mm", 1e3);
  card("strut_tracking_max_m", "strut tracking max |error|", "%.2f mm", 1e3);
  card("time_in_run_s", "platform following the cue (RUN)", "%.2f s");
  card("latency_p50_us", "wake-up latency p50", "%.0f µs");
  card("latency_p99_us", "wake-up latency p99", "%.0f µs");
  card("latency_max_us", "wake-up latency max", "%.0f µs");
  card("compute_p99_us", "compute time p99", "%.0f µs");
  card("gaps", "telemetry gaps", "%.0f");
  card("ticks_lost", "ticks lost in gaps", "%.0f");
  card("overruns", "missed deadlines (overruns)", "%.0f");
  B += "</div>\n";
  if (!latency_source.empty())
    B += "<p class=\"note\">Latency from " + html_escape(latency_source) + ".</p>";
  if (T.cueing)
    B +=
        "<p class=\"note\">Cueing figures: vehicle vs platform specific force at the head (gravity "
        "included), over every row (rt/motion cueing_metrics, as drivesim cueing-report).</p>";
  P.close_section();

  auto missing_cols = [&](std::initializer_list<std::size_t> cols) {
    const auto names = telemetry_wanted();
    std::string m;
    for (std::size_t c : cols)
      if (!T.has[c]) m += (m.empty() ? "" : ", ") + names[c].substr(0, names[c].find('|'));
    return m;
  };
  auto need = [&](const std::string& id, std::initializer_list<std::size_t> cols,
                  const std::string& what) {
    const std::string m = missing_cols(cols);
    if (m.empty()) return true;
    P.omit(id, what + ": the telemetry has no column " + m);
    return false;
  };

  // Path.
  if (need("path", {kX, kY}, "Path")) {
    P.open_section("path", "Path");
    Chart c = chart("Path in the earth frame (CG)", "X [m]", "Y [m]");
    c.width_px = kFullWidth;
    c.height_px = 300;
    if (scenario) add_road(c, scenario->road, T.path);
    c.series.push_back({"", palette(0), T.path.x(), T.path.y(), false, false, 2.2});
    c.legend.push_back({"vehicle path (CG)", palette(0)});
    if (c.series.size() > 1) {
      c.legend.push_back({"road edges", "#9aa0a6"});
      c.legend.push_back({"centre line", "#c7cbd0", true});
      for (const auto& s : c.series)
        if (s.label == "ISO 3888 gates") c.legend.push_back({s.label, s.colour});
    }
    // Same scale on both axes unless that would flatten the path into a line (a straight
    // manoeuvre hundreds of metres long and a few metres wide): then Y is stretched, and said.
    double xl = INFINITY, xh = -INFINITY, yl = INFINITY, yh = -INFINITY;
    for (const auto& s : c.series)
      for (std::size_t i = 0; i < s.x.size(); ++i)
        xl = std::min(xl, s.x[i]), xh = std::max(xh, s.x[i]), yl = std::min(yl, s.y[i]),
        yh = std::max(yh, s.y[i]);
    const double aspect = (yh - yl) / std::max(xh - xl, 1e-9),
                 panel = c.height_px / (c.width_px - 80);
    c.equal_aspect = aspect > 0.25 * panel || !std::isfinite(aspect);
    if (!c.equal_aspect) c.title += " — Y scale stretched";
    P.chart(c);
    if (!scenario)
      B += "<p class=\"note\">No road drawn: " +
           html_escape(scenario_note.empty()
                           ? "no scenario file known (run.json, the recording or --scenario)"
                           : scenario_note) +
           ".</p>";
    else if (scenario->road.flat_plane())
      B += "<p class=\"note\">The scenario has no road (flat ground plane).</p>";
    P.close_section();
  }
  // Vehicle: speed, steering, pedals.
  if (!T.has[kSpeed] && !T.has[kSteer] && !T.has[kTorque] && !T.has[kThrottle] && !T.has[kBrake]) {
    P.omit("vehicle",
           "Vehicle: the telemetry has no column speed_mps, steer_wheel_rad, steering_torque_nm, "
           "throttle or brake");
  } else {
    P.open_section("vehicle", "Vehicle");
    B += "<div class=\"grid2\">";
    if (T.has[kSpeed])
      P.chart(chart("Speed", "t [s]", "speed [km/h]", {series_of(T.speed, "speed", palette(0))}));
    if (T.has[kSteer] || T.has[kTorque]) {
      Chart st = chart("Steering wheel", "t [s]",
                       T.has[kSteer] && T.has[kTorque] ? "angle [deg], torque [N·m]"
                       : T.has[kSteer]                 ? "angle [deg] (+ left)"
                                                       : "torque [N·m] (+ left)");
      if (T.has[kSteer])
        st.series.push_back(series_of(T.steer, "angle [deg] (+ left)", palette(0)));
      if (T.has[kTorque])
        st.series.push_back(series_of(T.torque, "torque command [N·m] (+ left)", palette(1)));
      P.chart(st);
    }
    if (T.has[kThrottle] || T.has[kBrake]) {
      Chart pd = chart("Pedals", "t [s]", "pedal [%]");
      if (T.has[kThrottle]) pd.series.push_back(series_of(T.throttle, "throttle", palette(2)));
      if (T.has[kBrake]) pd.series.push_back(series_of(T.brake, "brake", palette(1)));
      P.chart(pd);
    }
    B += "</div>";
    const std::string m = missing_cols({kSpeed, kSteer, kTorque, kThrottle, kBrake});
    if (!m.empty()) B += "<p class=\"note\">Not in the telemetry: " + html_escape(m) + ".</p>";
    P.close_section();
  }
  // Motion cueing.
  if (need("cueing", {kAx, kAy, kPfx, kPfy}, "Specific force, head vs platform")) {
    P.open_section("cueing", "Specific force at the head: vehicle vs platform");
    B += "<div class=\"grid2\">";
    P.chart(
        chart("Lateral (y, + left)", "t [s]", "specific force [m/s²]",
              {series_of(T.ay, "vehicle", palette(0)), series_of(T.pfy, "platform", palette(1))}));
    P.chart(
        chart("Longitudinal (x, + forward)", "t [s]", "specific force [m/s²]",
              {series_of(T.ax, "vehicle", palette(0)), series_of(T.pfx, "platform", palette(1))}));
    B += "</div>";
    P.close_section();
  }
  if (need("pose", {kPx, kPy, kPz, kProll, kPpitch, kPyaw}, "Platform pose")) {
    P.open_section("pose", "Platform pose (from neutral)");
    B += "<div class=\"grid2\">";
    P.chart(chart("Translation", "t [s]", "position [mm]",
                  {series_of(T.px, "surge x", palette(0)), series_of(T.py, "sway y", palette(1)),
                   series_of(T.pz, "heave z", palette(2))}));
    P.chart(chart("Rotation", "t [s]", "angle [deg]",
                  {series_of(T.proll, "roll", palette(0)), series_of(T.ppitch, "pitch", palette(1)),
                   series_of(T.pyaw, "yaw", palette(2))}));
    B += "</div>";
    P.close_section();
  }
  if (need("struts",
           {kCmd1, kCmd1 + 1, kCmd1 + 2, kCmd1 + 3, kCmd1 + 4, kCmd1 + 5, kMeas1, kMeas1 + 1,
            kMeas1 + 2, kMeas1 + 3, kMeas1 + 4, kMeas1 + 5},
           "Strut lengths")) {
    P.open_section("struts", "Strut lengths: commanded vs measured");
    Chart L = chart("Strut lengths", "t [s]", "length [m]");
    Chart E = chart("Tracking error (measured − commanded)", "t [s]", "error [mm]");
    for (std::size_t i = 0; i < 6; ++i) {
      L.series.push_back(series_of(T.cmd[i], "", palette(i), true));
      L.series.push_back(series_of(T.meas[i], "", palette(i)));
      L.legend.push_back({"strut " + std::to_string(i + 1), palette(i)});
      E.series.push_back(series_of(T.err[i], "strut " + std::to_string(i + 1), palette(i)));
    }
    L.legend.push_back({"commanded (dashed)", "#555555", true});
    L.legend.push_back({"measured", "#555555"});
    B += "<div class=\"grid2\">";
    P.chart(L);
    P.chart(E);
    B += "</div>";
    P.close_section();
  }
  if (need("supervisor", {kState}, "Supervisor state")) {
    P.open_section("supervisor", "Motion supervisor state");
    Chart c = chart("Supervisor state over time", "t [s]", "state");
    c.series.push_back(series_of(T.state, "state", palette(0), false, true));
    c.series.back().width_px = 2;
    c.y_categories = {"HOLD", "HOMING", "PARKED", "RESUMING", "RUN", "FAULT"};
    c.width_px = kFullWidth;
    c.height_px = 150;
    if (std::isfinite(T.daq_t)) c.markers.push_back({T.daq_t, "DAQ take-over", "#c62828"});
    if (T.fault_bits) c.markers.push_back({T.first_fault_t, "first fault flag", "#ef8f00"});
    P.chart(c);
    P.close_section();
  }
  // Latency.
  if (hist && !hist->series.empty()) {
    P.open_section("latency", "Loop latency");
    Chart c = chart("Latency histogram (" + hist_file.filename().string() + ")", "latency [µs]",
                    "ticks (log)");
    c.log_y = true;
    c.width_px = kFullWidth;
    std::size_t hi = 0;
    for (const auto& s : hist->series)
      for (std::size_t i = 0; i < s.bins.size(); ++i)
        if (s.bins[i]) hi = std::max(hi, i + 1);
    for (std::size_t k = 0; k < hist->series.size(); ++k) {
      const auto& s = hist->series[k];
      ChartSeries cs{
          s.name.empty() ? "series " + std::to_string(k) : s.name, palette(k), {}, {}, false, true};
      // A few empty bins beyond the highest so the last step is seen to fall.
      const std::size_t last = hi + std::max<std::size_t>(2, hi / 20);
      for (std::size_t i = 0; i <= last; ++i) {
        cs.x.push_back(static_cast<double>(i));
        cs.y.push_back(i < s.bins.size() ? static_cast<double>(s.bins[i]) : 0.0);
      }
      c.series.push_back(std::move(cs));
    }
    if (F.count("latency_p99_us"))
      c.markers.push_back(
          {F["latency_p99_us"], fmt("p99 %.0f µs", F["latency_p99_us"]), "#555555"});
    if (F.count("latency_max_us") && F["latency_max_us"] <= static_cast<double>(hi))
      c.markers.push_back(
          {F["latency_max_us"], fmt("max %.0f µs", F["latency_max_us"]), "#c62828"});
    P.chart(c);
    B += "<p class=\"note\">1 µs bins; p99 and max of the wake-up latency marked. ";
    if (fs::exists(o.dir / "latency.svg"))
      B += "The latency report's own figure: <a href=\"" + rel_link(o.dir / "latency.svg", out) +
           "\">latency.svg</a>.";
    B += "</p>";
    P.close_section();
  } else if (T.wake_nonzero) {
    P.open_section("latency", "Loop latency");
    Chart c = chart("Wake-up latency per tick (telemetry)", "t [s]", "latency [µs]",
                    {series_of(T.wake, "wake-up latency", palette(0))});
    c.width_px = kFullWidth;
    c.height_px = 180;
    P.chart(c);
    B += "<p class=\"note\">No latency.hist in the folder: from the telemetry's "
         "wake_latency_us.</p>";
    P.close_section();
  } else {
    P.omit("latency",
           info.offline || !T.has[kWake]
               ? "Latency: no latency.hist, and the run is in stepped time (no wake-up latency)"
               : "Latency: no latency.hist and no wake-up latency in the telemetry");
  }
  // Homing trace.
  if (homing) {
    P.open_section("homing", "DAQ take-over: homing trace");
    const HomingTrace& h = *homing;
    Chart L = chart("Strut lengths during the take-over (feedback)", "t [s]", "length [m]");
    Chart V = chart("Valve commands sent", "t [s]", "valve command [−1 … 1]");
    for (std::size_t i = 0; i < 6; ++i) {
      L.series.push_back(series_of(h.len[i], "strut " + std::to_string(i + 1), palette(i)));
      V.series.push_back(series_of(h.valve[i], "strut " + std::to_string(i + 1), palette(i)));
    }
    for (Chart* c : {&L, &V}) {
      if (std::isfinite(h.t_takeover)) c->markers.push_back({h.t_takeover, "take-over", "#c62828"});
      if (std::isfinite(h.t_park)) c->markers.push_back({h.t_park, "parked", "#2e7d32"});
    }
    Chart St = chart("drivesim-daq state", "t [s]", "state",
                     {series_of(h.state, "state", palette(0), false, true)});
    St.y_categories = {"waiting", "relay", "homing", "parked"};
    St.width_px = kFullWidth;
    St.height_px = 110;
    St.series.back().width_px = 2;
    if (std::isfinite(h.t_takeover)) St.markers.push_back({h.t_takeover, "take-over", "#c62828"});
    B += "<div class=\"grid2\">";
    P.chart(L);
    P.chart(V);
    P.chart(St);
    B += "</div><p class=\"note\">From " + html_escape(h.file.string()) +
         " (drivesim-daq --trace), " + std::to_string(h.rows) + " cycles shown";
    if (std::isfinite(h.t_takeover)) {
      F["homing_takeover_t_s"] = h.t_takeover;
      B += fmt("; take-over at t = %.3f s", h.t_takeover);
    } else {
      B += "; no take-over in the trace (the DAQ never left relay)";
    }
    if (std::isfinite(h.t_park)) {
      F["homing_time_to_park_s"] = h.t_park - h.t_takeover;
      B += fmt(", parked %.3f s later", h.t_park - h.t_takeover);
    }
    F["homing_max_valve_step"] = h.max_valve_step;
    B += fmt("; largest valve step between cycles %.4f", h.max_valve_step) + ".</p>";
    P.close_section();
  } else {
    P.omit(
        "homing",
        "Homing trace: no homing_trace.csv or daq-trace.csv in the folder (drivesim-daq --trace)");
  }
  // Frames and sound.
  std::optional<fs::path> video;
  const auto frames = find_frames(o.dir, video);
  if (!frames.empty() || video) {
    P.open_section("frames", "Driver's view");
    B += "<div class=\"thumbs\">";
    const std::size_t n = std::min<std::size_t>(6, frames.size());
    for (std::size_t k = 0; k < n; ++k) {
      const std::size_t i = n == 1 ? 0 : k * (frames.size() - 1) / (n - 1);
      const std::string l = rel_link(frames[i], out);
      B += "<figure><a href=\"" + l + "\"><img src=\"" + l + "\" alt=\"" +
           html_escape(frames[i].filename().string()) + "\" loading=\"lazy\"/></a><figcaption>" +
           html_escape(frames[i].filename().string()) + "</figcaption></figure>";
    }
    B += "</div><p class=\"note\">" + std::to_string(frames.size()) + " frames";
    if (video)
      B += "; video: <a href=\"" + rel_link(*video, out) + "\">" +
           html_escape(video->filename().string()) + "</a>";
    B += ".</p>";
    P.close_section();
  } else {
    P.omit("frames",
           "Driver's view: no frame_*.png (visual/, frames/) and no .mp4 (drivesim-visual)");
  }
  std::vector<fs::path> wavs;
  for (const auto& e : fs::directory_iterator(o.dir, ec))
    if (e.is_regular_file() && e.path().extension() == ".wav") wavs.push_back(e.path());
  std::sort(wavs.begin(), wavs.end());
  if (!wavs.empty()) {
    P.open_section("audio", "Sound");
    for (const auto& w : wavs) {
      const std::string l = rel_link(w, out);
      B += "<p><a href=\"" + l + "\">" + html_escape(w.filename().string()) + "</a> (" +
           size_text(fs::file_size(w, ec)) +
           ")<br/><audio controls=\"controls\" preload=\"none\" src=\"" + l + "\"></audio></p>";
    }
    P.close_section();
  } else {
    P.omit("audio", "Sound: no .wav in the folder (drivesim-audio)");
  }
  // Omitted sections, then the folder's files.
  if (!S.omitted.empty()) {
    B += "<section id=\"missing\"><h2>Not on this page</h2><ul class=\"missing\">";
    for (const auto& [id, what] : S.omitted)
      B += "<li id=\"missing-" + id + "\">" + html_escape(what) + ".</li>";
    B += "</ul></section>\n";
  }
  P.open_section("files", "Files in the run folder");
  B += "<table class=\"files\">";
  std::vector<fs::directory_entry> entries;
  for (const auto& e : fs::directory_iterator(o.dir, ec)) entries.push_back(e);
  std::sort(entries.begin(), entries.end());
  for (const auto& e : entries) {
    if (fs::absolute(e.path()) == fs::absolute(out)) continue;
    const std::string name = e.path().filename().string() + (e.is_directory() ? "/" : "");
    B += "<tr><td><a href=\"" + rel_link(e.path(), out) + "\">" + html_escape(name) +
         "</a></td><td>" + (e.is_directory() ? std::string("folder") : size_text(e.file_size(ec))) +
         "</td></tr>";
  }
  B += "</table>";
  P.close_section();

  std::string html =
      "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"/>"
      "<meta name=\"generator\" content=\"drivesim " +
      std::string(kVersion) + " summary\"/><title>" + html_escape(title) + "</title><style>" +
      kCss + "</style></head>\n<body><main>\n";
  html += P.body();
  html += "<footer>Generated by drivesim " + std::string(kVersion) + " (drivesim summary) on " +
          utc_string(std::time(nullptr)) + " from " + html_escape(fs::absolute(o.dir).string()) +
          ". Curves are min/max-decimated: every peak is drawn.</footer>\n</main></body></html>\n";
  S.html = std::move(html);
  return S;
}

int summary_main(int argc, char** argv) {
  enum { kOut = 256, kTitle, kScenario, kTrace, kParticipant, kNotes, kRig };
  static const option longopts[] = {{"out", required_argument, nullptr, kOut},
                                    {"title", required_argument, nullptr, kTitle},
                                    {"scenario", required_argument, nullptr, kScenario},
                                    {"homing-trace", required_argument, nullptr, kTrace},
                                    {"rig", required_argument, nullptr, kRig},
                                    {"participant", required_argument, nullptr, kParticipant},
                                    {"notes", required_argument, nullptr, kNotes},
                                    {"quiet", no_argument, nullptr, 'q'},
                                    {"help", no_argument, nullptr, 'h'},
                                    {nullptr, 0, nullptr, 0}};
  SummaryOptions o;
  bool quiet = false;
  optind = 1;
  opterr = 0;
  int c;
  auto usage = [](const std::string& m) {
    std::cerr << "drivesim summary: " << m << "\n(see drivesim summary --help)\n";
    return 2;
  };
  while ((c = getopt_long(argc, argv, ":hq", longopts, nullptr)) != -1) {
    switch (c) {
      case kOut:
        o.out = optarg;
        break;
      case kTitle:
        o.title = optarg;
        break;
      case kScenario:
        o.scenario = optarg;
        break;
      case kTrace:
        o.homing_trace = optarg;
        break;
      case kRig:
        o.rig = optarg;
        break;
      case kParticipant:
        o.participant = optarg;
        break;
      case kNotes:
        o.notes = optarg;
        break;
      case 'q':
        quiet = true;
        break;
      case 'h':
        std::cout << kUsage;
        return 0;
      case ':':
        return usage(std::string("option ") + argv[optind - 1] + " needs a value");
      default:
        return usage(std::string("unknown option ") + argv[optind - 1]);
    }
  }
  if (optind != argc - 1) return usage("expected exactly one run folder DIR");
  o.dir = argv[optind];
  try {
    const Summary s = build_summary(o);
    const fs::path out = o.out ? *o.out : o.dir / "summary.html";
    std::ofstream f(out, std::ios::binary);
    f << s.html;
    f.close();
    if (!f) throw std::runtime_error(out.string() + ": cannot write: " + std::strerror(errno));
    if (!quiet) {
      std::cout << "summary: " << out.string() << " (" << s.html.size() / 1024 << " kB, " << s.rows
                << " telemetry rows from " << s.telemetry_source << ")\n";
      std::cout << "sections:";
      for (const auto& id : s.sections) std::cout << " " << id;
      std::cout << "\n";
      for (const auto& [id, what] : s.omitted) std::cout << "not shown: " << what << "\n";
    }
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "drivesim summary: " << e.what() << "\n";
    return 1;
  }
}

}  // namespace drivesim::report
