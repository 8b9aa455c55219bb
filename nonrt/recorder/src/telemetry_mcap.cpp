#include "drivesim/recorder/telemetry_mcap.hpp"

#include <openssl/evp.h>

#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <ctime>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "drivesim/config/rig.hpp"
#include "drivesim/version.hpp"

namespace drivesim::recorder {

namespace {

// ---------------------------------------------------------------- field tables
//
// Each message kind is described once: name, type, offset in its struct, and the description
// (with the unit) that goes into the JSON Schema. The encoder, the decoder and the schema are all
// driven by these tables, so they cannot disagree.

enum class Kind { kF64, kI64, kU64, kU32, kI32, kU8, kF64x3, kF64x6 };

struct Field {
  const char* name;
  Kind kind;
  std::size_t offset;
  const char* description;
};

#define F(T, member, kind, desc) \
  Field { #member, Kind::kind, offsetof(T, member), desc }

const Field kVehicleFields[] = {
    F(shm::VehicleState, tick, kU64, "core tick number, from 0"),
    F(shm::VehicleState, sim_time_ns, kI64, "simulated time at the end of the tick [ns]"),
    F(shm::VehicleState, x_m, kF64, "CG position, earth frame X [m]"),
    F(shm::VehicleState, y_m, kF64, "CG position, earth frame Y [m]"),
    F(shm::VehicleState, z_m, kF64, "CG height, earth frame Z [m]"),
    F(shm::VehicleState, roll_rad, kF64, "body roll about vehicle x [rad]"),
    F(shm::VehicleState, pitch_rad, kF64, "body pitch about vehicle y [rad]"),
    F(shm::VehicleState, yaw_rad, kF64, "heading, earth X towards Y [rad]"),
    F(shm::VehicleState, vx_mps, kF64, "CG velocity, vehicle x [m/s]"),
    F(shm::VehicleState, vy_mps, kF64, "CG velocity, vehicle y [m/s]"),
    F(shm::VehicleState, vz_mps, kF64, "CG velocity, vehicle z [m/s]"),
    F(shm::VehicleState, roll_rate_radps, kF64, "angular velocity about vehicle x [rad/s]"),
    F(shm::VehicleState, pitch_rate_radps, kF64, "angular velocity about vehicle y [rad/s]"),
    F(shm::VehicleState, yaw_rate_radps, kF64, "angular velocity about vehicle z [rad/s]"),
    F(shm::VehicleState, ax_mps2, kF64, "CG acceleration without gravity, vehicle x [m/s^2]"),
    F(shm::VehicleState, ay_mps2, kF64, "CG acceleration without gravity, vehicle y [m/s^2]"),
    F(shm::VehicleState, az_mps2, kF64, "CG acceleration without gravity, vehicle z [m/s^2]"),
    F(shm::VehicleState, road_wheel_angle_rad, kF64, "mean front road-wheel angle, + left [rad]"),
    F(shm::VehicleState, steering_wheel_angle_rad, kF64, "steering-wheel angle used [rad]"),
    F(shm::VehicleState, throttle, kF64, "accelerator pedal used [0..1]"),
    F(shm::VehicleState, brake, kF64, "brake pedal used [0..1]"),
    F(shm::VehicleState, distance_m, kF64, "path length travelled [m]"),
    F(shm::VehicleState, head_fx_mps2, kF64,
      "specific force at the driver's head, vehicle x [m/s^2]"),
    F(shm::VehicleState, head_fy_mps2, kF64,
      "specific force at the driver's head, vehicle y [m/s^2]"),
    F(shm::VehicleState, head_fz_mps2, kF64,
      "specific force at the driver's head, vehicle z [m/s^2]"),
    F(shm::VehicleState, engine_speed_radps, kF64, "crankshaft speed [rad/s]"),
    F(shm::VehicleState, steering_torque_nm, kF64, "steering-wheel reaction torque, + left [N m]"),
    F(shm::VehicleState, slip_ratio_max, kF64, "largest |longitudinal slip| over the tyres [-]"),
    F(shm::VehicleState, slip_angle_max_rad, kF64, "largest |slip angle| over the tyres [rad]"),
    F(shm::VehicleState, status, kU32, "bits: 1 input timeout, 2 model fault, 4 e-stop, 8 stalled"),
    F(shm::VehicleState, gear, kI32, "engaged gear: 1..n forward, -1 reverse, 0 park/neutral"),
};

const Field kMotionFields[] = {
    F(shm::MotionState, pose, kF64x6,
      "platform pose from neutral: x, y, z [m], roll, pitch, yaw [rad]"),
    F(shm::MotionState, specific_force_mps2, kF64x3,
      "specific force at the head on the platform, platform frame [m/s^2]"),
    F(shm::MotionState, length_cmd_m, kF64x6, "strut length setpoints, struts 1..6 [m]"),
    F(shm::MotionState, length_meas_m, kF64x6,
      "strut lengths measured by the DAQ, struts 1..6 [m]"),
    F(shm::MotionState, valve_cmd, kF64x6, "servo-valve commands, struts 1..6 [-1..1]"),
    F(shm::MotionState, supervisor_state, kU8, "0 HOLD 1 HOMING 2 PARKED 3 RESUMING 4 RUN 5 FAULT"),
    F(shm::MotionState, latched_fault, kU8, "latched fault cause (0 none)"),
    F(shm::MotionState, homing, kU8, "1 while not following the cue"),
    F(shm::MotionState, daq_engaged, kU8, "1 when the DAQ's watchdog has taken over"),
    F(shm::MotionState, envelope_limited, kU8, "bit per pose axis shaped by the envelope limiter"),
    F(shm::MotionState, strut_limited, kU8, "bit per strut shaped by the strut limiter"),
    F(shm::MotionState, present, kU8, "1 when the rig has a motion platform"),
    F(shm::MotionState, active_faults, kU32, "fault bits active this tick"),
};

const Field kInputFields[] = {
    F(shm::DriverInput, seq, kU64, "producer's sequence number, from 1 (0: none yet)"),
    F(shm::DriverInput, source_time_ns, kI64, "producer's CLOCK_MONOTONIC when sampled [ns]"),
    F(shm::DriverInput, steering_wheel_angle_rad, kF64, "steering-wheel angle, + left [rad]"),
    F(shm::DriverInput, throttle, kF64, "accelerator pedal [0..1]"),
    F(shm::DriverInput, brake, kF64, "brake pedal [0..1]"),
    F(shm::DriverInput, clutch, kF64, "clutch pedal, 0 engaged [0..1]"),
    F(shm::DriverInput, gear, kI32, "selector: 0 P, 1 R, 2 N, 3 D"),
    F(shm::DriverInput, flags, kU32, "bits: 1 e-stop pressed"),
};

const Field kTimingFields[] = {
    F(shm::TickTiming, scheduled_ns, kI64,
      "the tick's deadline, CLOCK_MONOTONIC (virtual when stepped) [ns]"),
    F(shm::TickTiming, wake_latency_ns, kI64, "wake-up minus deadline [ns]"),
    F(shm::TickTiming, compute_ns, kI64, "wake-up to end of the tick's work [ns]"),
    F(shm::TickTiming, overruns, kU64, "missed deadlines since start"),
};
#undef F

template <std::size_t N>
constexpr std::pair<const Field*, std::size_t> table(const Field (&f)[N]) {
  return {f, N};
}

// ---------------------------------------------------------------- encoding

void put_double(std::string& o, double v) {
  if (std::isnan(v)) {
    o += "null";  // JSON has no NaN
  } else if (std::isinf(v)) {
    o += v > 0 ? "1e999" : "-1e999";  // overflows to ±Infinity in every JSON parser we target
  } else {
    char b[32];
    const auto r = std::to_chars(b, b + sizeof b, v);  // shortest form that reads back exactly
    o.append(b, r.ptr);
  }
}
template <class I>
void put_int(std::string& o, I v) {
  char b[24];
  const auto r = std::to_chars(b, b + sizeof b, v);
  o.append(b, r.ptr);
}

void encode_fields(std::string& o, const void* obj, const Field* fields, std::size_t n) {
  const auto* base = static_cast<const unsigned char*>(obj);
  for (std::size_t i = 0; i < n; ++i) {
    const Field& f = fields[i];
    if (o.back() != '{') o += ',';
    o += '"';
    o += f.name;
    o += "\":";
    const unsigned char* p = base + f.offset;
    auto get = [p](auto tag) {
      decltype(tag) v;
      std::memcpy(&v, p, sizeof v);
      return v;
    };
    switch (f.kind) {
      case Kind::kF64:
        put_double(o, get(double{}));
        break;
      case Kind::kI64:
        put_int(o, get(std::int64_t{}));
        break;
      case Kind::kU64:
        put_int(o, get(std::uint64_t{}));
        break;
      case Kind::kU32:
        put_int(o, get(std::uint32_t{}));
        break;
      case Kind::kI32:
        put_int(o, get(std::int32_t{}));
        break;
      case Kind::kU8:
        put_int(o, static_cast<unsigned>(get(std::uint8_t{})));
        break;
      case Kind::kF64x3:
      case Kind::kF64x6: {
        const int k = f.kind == Kind::kF64x3 ? 3 : 6;
        o += '[';
        for (int j = 0; j < k; ++j) {
          if (j) o += ',';
          double v;
          std::memcpy(&v, p + 8 * j, 8);
          put_double(o, v);
        }
        o += ']';
        break;
      }
    }
  }
}

std::string encode_with_tick(std::uint64_t tick, const void* obj,
                             std::pair<const Field*, std::size_t> t) {
  std::string o = "{\"tick\":";
  put_int(o, tick);
  encode_fields(o, obj, t.first, t.second);
  o += '}';
  return o;
}

// ---------------------------------------------------------------- decoding
//
// A strict reader for exactly what the encoder writes: one flat object whose values are
// numbers, null, strings without escapes, or arrays of numbers. Anything else is refused with
// the byte where it went wrong. (Not a general JSON parser, and it need not be one: it reads
// our own messages back for export; Foxglove, PlotJuggler and @mcap/core use their own.)

class JsonIn {
 public:
  explicit JsonIn(std::string_view s) : s_(s) {}
  [[noreturn]] void fail(const std::string& what) const {
    throw mcap::Error("JSON at byte " + std::to_string(i_) + ": " + what);
  }
  void ws() {
    while (i_ < s_.size() && (s_[i_] == ' ' || s_[i_] == '\n' || s_[i_] == '\t' || s_[i_] == '\r'))
      ++i_;
  }
  bool eat(char c) {
    ws();
    if (i_ < s_.size() && s_[i_] == c) {
      ++i_;
      return true;
    }
    return false;
  }
  void expect(char c) {
    if (!eat(c)) fail(std::string("expected '") + c + "'");
  }
  std::string_view string() {
    expect('"');
    const std::size_t b = i_;
    while (i_ < s_.size() && s_[i_] != '"') {
      if (s_[i_] == '\\') fail("escaped strings are not part of this encoding");
      ++i_;
    }
    if (i_ >= s_.size()) fail("unterminated string");
    return s_.substr(b, i_++ - b);
  }
  double number() {
    ws();
    if (s_.compare(i_, 4, "null") == 0) {
      i_ += 4;
      return std::nan("");
    }
    double v = 0;
    const char* b = s_.data() + i_;
    const auto r = std::from_chars(b, s_.data() + s_.size(), v);
    if (r.ec == std::errc::result_out_of_range) {
      v = *b == '-' ? -HUGE_VAL : HUGE_VAL;  // "1e999": written for ±inf
    } else if (r.ec != std::errc()) {
      fail("expected a number");
    }
    i_ = static_cast<std::size_t>(r.ptr - s_.data());
    return v;
  }
  template <class I>
  I integer() {
    ws();
    I v{};
    const auto r = std::from_chars(s_.data() + i_, s_.data() + s_.size(), v);
    if (r.ec != std::errc()) fail("expected an integer in range");
    i_ = static_cast<std::size_t>(r.ptr - s_.data());
    return v;
  }
  bool at_end() {
    ws();
    return i_ == s_.size();
  }

 private:
  std::string_view s_;
  std::size_t i_ = 0;
};

// Decodes an object into `obj` through the table; "tick" goes to *tick. Every field of the
// table must be present exactly once.
void decode_fields(std::string_view json, void* obj, std::pair<const Field*, std::size_t> t,
                   std::uint64_t* tick) {
  JsonIn in(json);
  auto* base = static_cast<unsigned char*>(obj);
  std::vector<bool> seen(t.second, false);
  bool saw_tick = tick == nullptr;
  in.expect('{');
  if (!in.eat('}')) {
    do {
      const std::string_view key = in.string();
      in.expect(':');
      if (tick && key == "tick") {
        *tick = in.integer<std::uint64_t>();
        saw_tick = true;
        continue;
      }
      std::size_t k = 0;
      while (k < t.second && key != t.first[k].name) ++k;
      if (k == t.second) in.fail("unknown field '" + std::string(key) + "'");
      if (seen[k]) in.fail("field '" + std::string(key) + "' twice");
      seen[k] = true;
      const Field& f = t.first[k];
      unsigned char* p = base + f.offset;
      auto set = [p](auto v) { std::memcpy(p, &v, sizeof v); };
      switch (f.kind) {
        case Kind::kF64:
          set(in.number());
          break;
        case Kind::kI64:
          set(in.integer<std::int64_t>());
          break;
        case Kind::kU64:
          set(in.integer<std::uint64_t>());
          break;
        case Kind::kU32:
          set(in.integer<std::uint32_t>());
          break;
        case Kind::kI32:
          set(in.integer<std::int32_t>());
          break;
        case Kind::kU8:
          set(in.integer<std::uint8_t>());
          break;
        case Kind::kF64x3:
        case Kind::kF64x6: {
          const int n = f.kind == Kind::kF64x3 ? 3 : 6;
          in.expect('[');
          for (int j = 0; j < n; ++j) {
            if (j) in.expect(',');
            const double v = in.number();
            std::memcpy(p + 8 * j, &v, 8);
          }
          in.expect(']');
          break;
        }
      }
    } while (in.eat(','));
    in.expect('}');
  }
  if (!in.at_end()) in.fail("text after the object");
  for (std::size_t k = 0; k < t.second; ++k) {
    if (!seen[k]) in.fail(std::string("field '") + t.first[k].name + "' missing");
  }
  if (!saw_tick) in.fail("field 'tick' missing");
}

Gap decode_gap(std::string_view json) {
  JsonIn in(json);
  Gap g;
  int seen = 0;
  in.expect('{');
  do {
    const std::string_view key = in.string();
    in.expect(':');
    if (key == "first_missing_tick") {
      g.first_missing_tick = in.integer<std::uint64_t>();
    } else if (key == "count") {
      g.count = in.integer<std::uint64_t>();
    } else if (key == "lost_reported") {
      g.lost_reported = in.integer<std::uint64_t>();
    } else if (key == "reason") {
      g.reason = std::string(in.string());
    } else {
      in.fail("unknown field '" + std::string(key) + "'");
    }
    ++seen;
  } while (in.eat(','));
  in.expect('}');
  if (seen != 4) in.fail("a gap has first_missing_tick, count, reason and lost_reported");
  return g;
}

// ---------------------------------------------------------------- schemas

std::string schema_json(const char* title, const char* description,
                        std::pair<const Field*, std::size_t> t, bool with_tick) {
  std::string o = "{\"$schema\":\"https://json-schema.org/draft/2020-12/schema\",\"title\":\"";
  o += title;
  o += "\",\"description\":\"";
  o += description;
  o += "\",\"type\":\"object\",\"properties\":{";
  std::string required;
  auto prop = [&](const char* name, const std::string& type, const char* desc) {
    if (o.back() != '{') o += ',';
    o += '"';
    o += name;
    o += "\":{";
    o += type;
    o += ",\"description\":\"";
    o += desc;
    o += "\"}";
    if (!required.empty()) required += ',';
    required += '"';
    required += name;
    required += '"';
  };
  if (with_tick) prop("tick", "\"type\":\"integer\",\"minimum\":0", "core tick number, from 0");
  for (std::size_t i = 0; i < t.second; ++i) {
    const Field& f = t.first[i];
    switch (f.kind) {
      case Kind::kF64:
        // A single type: Foxglove's JSON Schema reader refuses a list such as
        // ["number", "null"], so NaN (written as null) is said in the description instead.
        prop(f.name, "\"type\":\"number\"", f.description);
        break;
      case Kind::kF64x3:
      case Kind::kF64x6: {
        const std::string n = f.kind == Kind::kF64x3 ? "3" : "6";
        prop(f.name,
             "\"type\":\"array\",\"items\":{\"type\":\"number\"},\"minItems\":" + n +
                 ",\"maxItems\":" + n,
             f.description);
        break;
      }
      case Kind::kU64:
      case Kind::kU32:
      case Kind::kU8:
        prop(f.name, "\"type\":\"integer\",\"minimum\":0", f.description);
        break;
      case Kind::kI64:
      case Kind::kI32:
        prop(f.name, "\"type\":\"integer\"", f.description);
        break;
    }
  }
  o += "},\"required\":[" + required + "],\"additionalProperties\":false}";
  return o;
}

// ---------------------------------------------------------------- metadata helpers

std::string read_file(const std::filesystem::path& p) {
  std::ifstream f(p, std::ios::binary);
  if (!f) throw std::runtime_error(p.string() + ": cannot read (for the recording's metadata)");
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}

std::string sha256_hex(const std::string& data) {
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int n = 0;
  if (EVP_Digest(data.data(), data.size(), md, &n, EVP_sha256(), nullptr) != 1) {
    throw std::runtime_error("SHA-256 failed (OpenSSL)");
  }
  static const char* hex = "0123456789abcdef";
  std::string o;
  for (unsigned i = 0; i < n; ++i) {
    o += hex[md[i] >> 4];
    o += hex[md[i] & 15];
  }
  return o;
}

void add_file(mcap::StringMap& m, const std::string& key, const std::filesystem::path& p) {
  const std::string text = read_file(p);
  std::error_code ec;
  const auto abs = std::filesystem::weakly_canonical(p, ec);
  m[key + "_file"] = (ec ? p : abs).string();
  m[key + "_sha256"] = sha256_hex(text);
  m[key + "_toml"] = text;
}

std::string iso8601_utc(std::int64_t unix_ns) {
  const std::time_t s = static_cast<std::time_t>(unix_ns / 1000000000);
  std::tm tm{};
  gmtime_r(&s, &tm);
  char b[64];
  const auto ms = static_cast<int>((unix_ns / 1000000) % 1000);
  std::snprintf(b, sizeof b, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900,
                tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec, ms);
  return b;
}

std::uint64_t log_time_of(std::int64_t base, const shm::TelemetrySample& s) {
  const std::int64_t t = base + s.timing.scheduled_ns;
  return t > 0 ? static_cast<std::uint64_t>(t) : 0;
}

}  // namespace

// ---------------------------------------------------------------- public

std::string encode_vehicle(const shm::VehicleState& v) {
  std::string o = "{";
  encode_fields(o, &v, kVehicleFields, std::size(kVehicleFields));
  o += '}';
  return o;
}
std::string encode_motion(std::uint64_t tick, const shm::MotionState& m) {
  return encode_with_tick(tick, &m, table(kMotionFields));
}
std::string encode_input(std::uint64_t tick, const shm::DriverInput& in) {
  return encode_with_tick(tick, &in, table(kInputFields));
}
std::string encode_timing(std::uint64_t tick, const shm::TickTiming& t) {
  return encode_with_tick(tick, &t, table(kTimingFields));
}
std::string encode_gap(const Gap& g) {
  std::string o = "{\"first_missing_tick\":";
  put_int(o, g.first_missing_tick);
  o += ",\"count\":";
  put_int(o, g.count);
  o += ",\"reason\":\"" + g.reason + "\",\"lost_reported\":";
  put_int(o, g.lost_reported);
  o += '}';
  return o;
}

std::string schema_for(const std::string& topic) {
  if (topic == kTopicVehicle) {
    return schema_json(
        "drivesim.VehicleState",
        "The vehicle at the end of a core tick; SI units, ISO 8855 axes (vehicle x "
        "forward, y left, z up). A number written as null is NaN; 1e999 is infinity.",
        table(kVehicleFields), false);
  }
  if (topic == kTopicMotion) {
    return schema_json("drivesim.MotionState",
                       "The motion system at the end of a tick (washout, IK, supervisor, PID, "
                       "DAQ feedback). A number written as null is NaN; 1e999 is infinity.",
                       table(kMotionFields), true);
  }
  if (topic == kTopicInput) {
    return schema_json("drivesim.DriverInput",
                       "The driver input the tick used (after the timeout/safe-input logic).",
                       table(kInputFields), true);
  }
  if (topic == kTopicTiming) {
    return schema_json("drivesim.TickTiming", "How the tick of the loop went.",
                       table(kTimingFields), true);
  }
  if (topic == kTopicGap) {
    return "{\"$schema\":\"https://json-schema.org/draft/2020-12/schema\",\"title\":"
           "\"drivesim.Gap\",\"description\":\"Ticks [first_missing_tick, first_missing_tick + "
           "count) are not in the recording. Logged at the time of the tick after the gap.\","
           "\"type\":\"object\",\"properties\":{"
           "\"first_missing_tick\":{\"type\":\"integer\",\"minimum\":0,\"description\":\"the "
           "first tick not recorded\"},"
           "\"count\":{\"type\":\"integer\",\"minimum\":0,\"description\":\"ticks not recorded\"},"
           "\"reason\":{\"type\":\"string\",\"enum\":[\"lapped\",\"before_start\",\"source\"],"
           "\"description\":\"lapped: the recorder fell behind the ring; before_start: the "
           "core ran before the recording began; source: the tick sequence jumped without the "
           "ring reader losing anything\"},"
           "\"lost_reported\":{\"type\":\"integer\",\"minimum\":0,\"description\":\"samples the "
           "ring reader counted as lost for this gap\"}},"
           "\"required\":[\"first_missing_tick\",\"count\",\"reason\",\"lost_reported\"],"
           "\"additionalProperties\":false}";
  }
  throw std::invalid_argument("no schema for topic '" + topic + "'");
}

mcap::StringMap run_metadata(const RunInfo& info) {
  mcap::StringMap m;
  m["software"] = std::string("drivesim ") + kVersion;
  m["software_version"] = kVersion;
  m["source"] = info.source;
  if (!info.instance.empty()) m["instance"] = info.instance;
  m["participant"] = info.participant;
  m["notes"] = info.notes;
  m["start_time_unix_ns"] = std::to_string(info.start_unix_ns);
  m["start_time_utc"] = iso8601_utc(info.start_unix_ns);
  m["log_time_base_ns"] = std::to_string(info.time_base_ns);
  m["log_time"] = info.source == "live"
                      ? "the tick's deadline on the wall clock (CLOCK_MONOTONIC + log_time_base_ns)"
                      : "log_time_base_ns + the tick's virtual deadline (stepped time from 0)";
  if (info.rig_file) {
    add_file(m, "rig", *info.rig_file);
    try {
      const config::RigConfig rig = config::load_rig(*info.rig_file);
      m["rig_name"] = rig.name;
      if (!info.vehicle_file) add_file(m, "vehicle", rig.vehicle_file);
      add_file(m, "threads", rig.threads_file);
      if (!rig.platform_file.empty()) add_file(m, "platform", rig.platform_file);
      if (!info.scenario_file && !rig.scenario_file.empty()) {
        add_file(m, "scenario", rig.scenario_file);
      }
    } catch (const std::exception& e) {
      m["rig_error"] = e.what();  // the rig file itself is recorded; say why the rest is not
    }
  }
  if (info.vehicle_file) add_file(m, "vehicle", *info.vehicle_file);
  if (info.scenario_file) add_file(m, "scenario", *info.scenario_file);
  for (const auto& [k, v] : info.extra) m[k] = v;
  return m;
}

TelemetryWriter::TelemetryWriter(const std::filesystem::path& file, const RunInfo& info,
                                 mcap::Writer::Options options)
    : w_(file,
         [&] {
           options.profile = kProfile;
           options.library = std::string("drivesim ") + kVersion;
           return options;
         }()),
      time_base_ns_(info.time_base_ns) {
  const mcap::StringMap meta = run_metadata(info);  // before any byte: a bad file costs nothing
  auto channel = [&](const char* topic) {
    const std::string name = topic == std::string(kTopicGap)       ? "drivesim.Gap"
                             : topic == std::string(kTopicVehicle) ? "drivesim.VehicleState"
                             : topic == std::string(kTopicMotion)  ? "drivesim.MotionState"
                             : topic == std::string(kTopicInput)   ? "drivesim.DriverInput"
                                                                   : "drivesim.TickTiming";
    const std::uint16_t sid = w_.add_schema(name, "jsonschema", schema_for(topic));
    return w_.add_channel(sid, topic, "json");
  };
  ch_vehicle_ = channel(kTopicVehicle);
  ch_motion_ = channel(kTopicMotion);
  ch_input_ = channel(kTopicInput);
  ch_timing_ = channel(kTopicTiming);
  ch_gap_ = channel(kTopicGap);
  w_.write_metadata(kRunMetadataName, meta);
}

TelemetryWriter::~TelemetryWriter() {
  try {
    close("not closed by the program (exception or early return)");
  } catch (...) {
    // The mcap::Writer's own destructor still closes the file descriptor.
  }
}

void TelemetryWriter::write_gap(const Gap& g, std::uint64_t log_time) {
  w_.write_message(ch_gap_, static_cast<std::uint32_t>(gaps_), log_time, log_time, encode_gap(g));
  ++gaps_;
  lost_ += g.count;
}

void TelemetryWriter::write(const shm::TelemetrySample& s, std::uint64_t lost_before) {
  const std::uint64_t t = log_time_of(time_base_ns_, s);
  const std::uint64_t tick = s.state.tick;
  if (restart_pending_) {
    // A new core's ticks begin again at 0: those before this one are not in the file.
    write_gap({0, tick, "core_restart", lost_before}, t);
    restart_pending_ = false;
  } else if (!last_tick_) {
    if (tick > 0) write_gap({0, tick, "before_start", lost_before}, t);
  } else if (tick != *last_tick_ + 1) {
    if (tick > *last_tick_ + 1) {
      const std::uint64_t n = tick - *last_tick_ - 1;
      write_gap({*last_tick_ + 1, n, lost_before > 0 ? "lapped" : "source", lost_before}, t);
    } else {
      // Backwards: a different run under the same name. Recorded, never silently.
      write_gap({tick, 0, "source", lost_before}, t);
    }
  }
  last_tick_ = tick;
  const auto seq = static_cast<std::uint32_t>(tick);  // the publisher's counter: the tick
  w_.write_message(ch_vehicle_, seq, t, t, encode_vehicle(s.state));
  w_.write_message(ch_motion_, seq, t, t, encode_motion(tick, s.motion));
  w_.write_message(ch_input_, seq, t, t, encode_input(tick, s.input));
  w_.write_message(ch_timing_, seq, t, t, encode_timing(tick, s.timing));
  ++ticks_;
}

void TelemetryWriter::core_restarted(std::int64_t new_core_pid) {
  ++restarts_;
  mcap::StringMap m;
  m["core_pid"] = std::to_string(new_core_pid);
  m["after_tick"] = last_tick_ ? std::to_string(*last_tick_) : "";
  m["restart"] = std::to_string(restarts_);
  w_.close_chunk();
  w_.write_metadata(kCoreRestartMetadataName, m);
  last_tick_.reset();
  restart_pending_ = true;
}

void TelemetryWriter::close(const std::string& how_it_ended) {
  if (!w_.open()) return;
  mcap::StringMap end;
  end["ended"] = how_it_ended;
  end["ticks"] = std::to_string(ticks_);
  end["gaps"] = std::to_string(gaps_);
  end["ticks_lost"] = std::to_string(lost_);
  if (last_tick_) end["last_tick"] = std::to_string(*last_tick_);
  if (restarts_ > 0) end["core_restarts"] = std::to_string(restarts_);
  w_.close_chunk();
  w_.write_metadata(kEndMetadataName, end);
  w_.close();
}

std::filesystem::path recording_file(const std::filesystem::path& p) {
  std::error_code ec;
  return std::filesystem::is_directory(p, ec) ? p / "recording.mcap" : p;
}

Recording read_recording(const std::filesystem::path& path,
                         const std::function<void(const Recording::Tick&)>& on_tick) {
  const std::filesystem::path file = recording_file(path);
  mcap::Reader r(file);
  Recording rec;
  rec.complete = r.complete();
  rec.incomplete_reason = r.incomplete_reason();

  // A tick's four messages arrive together; a tick is delivered when all four are in.
  enum : unsigned { kV = 1, kM = 2, kI = 4, kT = 8, kAll = 15 };
  Recording::Tick cur{};
  std::uint64_t cur_tick = 0;
  unsigned have = 0;
  std::map<std::uint64_t, std::uint64_t> gap_before;  // tick after the gap → ticks missing
  auto finish = [&] {
    if (have == kAll) {
      const auto g = gap_before.find(cur_tick);
      cur.gap_before = g == gap_before.end() ? 0 : g->second;
      on_tick(cur);
      ++rec.ticks;
    } else if (have != 0) {
      ++rec.partial_ticks;
    }
    have = 0;
    cur = Recording::Tick{};
  };
  std::map<std::uint16_t, std::string> topic_of;
  std::string decode_error;
  auto on_msg = [&](const mcap::MessageView& m) {
    auto it = topic_of.find(m.channel_id);
    if (it == topic_of.end()) {
      it = topic_of.emplace(m.channel_id, r.channels().at(m.channel_id).topic).first;
    }
    const std::string& topic = it->second;
    try {
      if (topic == kTopicGap) {
        Gap g = decode_gap(m.data);
        if (g.count > 0) gap_before[g.first_missing_tick + g.count] += g.count;
        rec.gap_records.push_back(std::move(g));
        return;
      }
      std::uint64_t tick = 0;
      unsigned part = 0;
      if (topic == kTopicVehicle) {
        shm::VehicleState v{};
        decode_fields(m.data, &v, table(kVehicleFields), nullptr);
        tick = v.tick;
        part = kV;
        if (have && tick != cur_tick) finish();
        cur.sample.state = v;
      } else if (topic == kTopicMotion || topic == kTopicInput || topic == kTopicTiming) {
        shm::TelemetrySample probe{};
        if (topic == kTopicMotion) {
          decode_fields(m.data, &probe.motion, table(kMotionFields), &tick);
          part = kM;
        } else if (topic == kTopicInput) {
          decode_fields(m.data, &probe.input, table(kInputFields), &tick);
          part = kI;
        } else {
          decode_fields(m.data, &probe.timing, table(kTimingFields), &tick);
          part = kT;
        }
        if (have && tick != cur_tick) finish();
        if (part == kM) cur.sample.motion = probe.motion;
        if (part == kI) cur.sample.input = probe.input;
        if (part == kT) cur.sample.timing = probe.timing;
      } else {
        return;  // a topic this version does not know: not telemetry
      }
      if (have & part) finish();  // the same part twice: a new tick with the same number
      cur_tick = tick;
      cur.log_time_ns = m.log_time;
      have |= part;
      if (have == kAll) finish();
    } catch (const mcap::Error& e) {
      throw mcap::Error("message on " + topic + " at log time " + std::to_string(m.log_time) +
                        ": " + e.what());
    }
  };
  try {
    rec.error = r.read(on_msg, rec.progress);
  } catch (const mcap::Error& e) {
    rec.error = file.string() + ": " + e.what();
  }
  finish();
  rec.metadata = r.metadata();
  return rec;
}

}  // namespace drivesim::recorder
