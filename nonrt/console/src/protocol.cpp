#include "drivesim/console/protocol.hpp"

#include <arpa/inet.h>

#include <cctype>
#include <charconv>
#include <filesystem>
#include <fstream>

namespace drivesim::console {

namespace {

[[noreturn]] void fail(const std::string& m) { throw std::invalid_argument(m); }

bool printable(std::string_view s, bool allow_newlines) {
  for (unsigned char c : s) {
    if (c == '\n' || c == '\t' || c == '\r') {
      if (!allow_newlines) return false;
    } else if (c < 0x20 || c == 0x7f) {
      return false;
    }
  }
  return true;
}

// UTF-8 code points, for the length limits a person reads.
std::size_t chars(std::string_view s) {
  std::size_t n = 0;
  for (unsigned char c : s) n += (c & 0xc0) != 0x80;
  return n;
}

}  // namespace

bool is_loopback_host(const std::string& host) {
  if (host == "localhost") return true;
  in_addr a4{};
  if (inet_pton(AF_INET, host.c_str(), &a4) == 1) return (ntohl(a4.s_addr) >> 24) == 127;
  in6_addr a6{};
  if (inet_pton(AF_INET6, host.c_str(), &a6) == 1) return IN6_IS_ADDR_LOOPBACK(&a6);
  return false;
}

ListenAddress parse_listen(const std::string& spec) {
  ListenAddress l;
  std::string port;
  if (!spec.empty() && spec.front() == '[') {
    const auto close = spec.find(']');
    if (close == std::string::npos || close + 1 >= spec.size() || spec[close + 1] != ':')
      fail("--listen '" + spec + "': expected [IPV6]:PORT");
    l.host = spec.substr(1, close - 1);
    port = spec.substr(close + 2);
  } else {
    const auto colon = spec.rfind(':');
    if (colon == std::string::npos || colon == 0)
      fail("--listen '" + spec + "': expected ADDR:PORT (e.g. 127.0.0.1:8080)");
    l.host = spec.substr(0, colon);
    port = spec.substr(colon + 1);
    if (l.host.find(':') != std::string::npos)
      fail("--listen '" + spec + "': an IPv6 address goes in brackets: [::1]:8080");
  }
  int p = -1;
  const auto [end, ec] = std::from_chars(port.data(), port.data() + port.size(), p);
  if (port.empty() || ec != std::errc() || end != port.data() + port.size() || p < 0 || p > 65535)
    fail("--listen '" + spec + "': port '" + port + "' is not 0…65535");
  l.port = p;
  in_addr a4{};
  in6_addr a6{};
  const bool v6 = inet_pton(AF_INET6, l.host.c_str(), &a6) == 1;
  if (l.host != "localhost" && !v6 && inet_pton(AF_INET, l.host.c_str(), &a4) != 1)
    fail("--listen '" + spec + "': '" + l.host + "' is not an IP address (or localhost)");
  l.loopback = is_loopback_host(l.host);
  return l;
}

std::string ListenAddress::civetweb_ports() const {
  const std::string h = host == "localhost" ? "127.0.0.1" : host;
  const bool v6 = h.find(':') != std::string::npos;
  return (v6 ? "[" + h + "]" : h) + ":" + std::to_string(port);
}

std::string resolve_token(const std::string& arg) {
  std::string t = arg;
  std::error_code ec;
  const bool file = std::filesystem::is_regular_file(arg, ec);
  if (file) {
    std::ifstream f(arg);
    if (!f) fail("--token: cannot read '" + arg + "'");
    std::getline(f, t);
    while (!t.empty() && (t.back() == '\r' || t.back() == ' ' || t.back() == '\t')) t.pop_back();
  }
  const std::string from = file ? "--token: the first line of '" + arg + "'" : "--token";
  if (t.size() < 12) fail(from + " is shorter than 12 characters");
  for (unsigned char c : t)
    if (c <= 0x20 || c == 0x7f) fail(from + " has a space or a control character");
  return t;
}

void check_token_rule(const ListenAddress& listen, const std::optional<std::string>& token) {
  if (!listen.loopback && !token)
    fail("--listen " + listen.host + ":" + std::to_string(listen.port) +
         " is beyond loopback: a token is required there (--token FILE|VALUE); refusing to start");
}

bool token_ok(const std::optional<std::string>& required, const std::string& given) {
  if (!required) return true;
  const std::string& r = *required;
  unsigned char diff = r.size() == given.size() ? 0 : 1;
  for (std::size_t i = 0; i < r.size(); ++i)
    diff |= static_cast<unsigned char>(r[i] ^ (i < given.size() ? given[i] : 0));
  return diff == 0;
}

const char* to_string(CommandKind k) {
  switch (k) {
    case CommandKind::kStart:
      return "start";
    case CommandKind::kStop:
      return "stop";
    case CommandKind::kEstop:
      return "estop";
    case CommandKind::kSafeHome:
      return "safe_home";
    case CommandKind::kResume:
      return "resume";
    case CommandKind::kClear:
      return "clear";
  }
  return "?";
}

Command parse_command(std::string_view text) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    fail(std::string("not JSON: ") + e.what());
  }
  if (!j.is_object()) fail("a command is a JSON object, e.g. {\"cmd\": \"stop\"}");
  Command c;
  if (j.contains("id")) {
    if (!j["id"].is_number_integer() && !j["id"].is_string())
      fail("field 'id': must be an integer or a string");
    c.id = j["id"];
  }
  if (!j.contains("cmd"))
    fail("field 'cmd': required (start, stop, estop, safe_home, resume, clear)");
  if (!j["cmd"].is_string()) fail("field 'cmd': must be a string");
  const std::string cmd = j["cmd"];
  static const std::pair<const char*, CommandKind> kKinds[] = {
      {"start", CommandKind::kStart},   {"stop", CommandKind::kStop},
      {"estop", CommandKind::kEstop},   {"safe_home", CommandKind::kSafeHome},
      {"resume", CommandKind::kResume}, {"clear", CommandKind::kClear}};
  bool known = false;
  for (const auto& [name, kind] : kKinds) {
    if (cmd == name) {
      c.kind = kind;
      known = true;
    }
  }
  if (!known)
    fail("field 'cmd': '" + cmd + "' is not one of start, stop, estop, safe_home, resume, clear");

  const auto str = [&](const char* key) -> std::optional<std::string> {
    if (!j.contains(key)) return std::nullopt;
    if (!j[key].is_string()) fail(std::string("field '") + key + "': must be a string");
    return j[key].get<std::string>();
  };
  if (auto t = str("token")) c.token = *t;
  const bool start = c.kind == CommandKind::kStart;
  for (const auto& [key, value] : j.items()) {
    const bool common = key == "cmd" || key == "id" || key == "token";
    const bool start_field = key == "scenario" || key == "participant" || key == "notes";
    if (!common && !(start && start_field)) {
      fail("field '" + key + "': not a field of '" + cmd + "'" +
           (start_field ? " (only 'start' takes it)" : ""));
    }
  }
  if (!start) return c;

  const auto scenario = str("scenario");
  if (!scenario || scenario->empty()) fail("field 'scenario': required to start a run");
  c.scenario = *scenario;
  if (c.scenario.size() > 128 || c.scenario.find('/') != std::string::npos ||
      c.scenario.rfind('.', 0) == 0 || c.scenario.size() < 6 ||
      c.scenario.compare(c.scenario.size() - 5, 5, ".toml") != 0) {
    fail("field 'scenario': '" + c.scenario +
         "' is not a file name in the scenarios folder (NAME.toml)");
  }
  for (unsigned char ch : c.scenario)
    if (!std::isalnum(ch) && ch != '_' && ch != '-' && ch != '.')
      fail("field 'scenario': '" + c.scenario + "' may only have A-Z a-z 0-9 _ - .");
  const auto participant = str("participant");
  if (!participant || participant->empty()) fail("field 'participant': required to start a run");
  c.participant = *participant;
  if (chars(c.participant) > 64) fail("field 'participant': longer than 64 characters");
  if (!printable(c.participant, false)) fail("field 'participant': has a control character");
  c.notes = str("notes").value_or("");
  if (chars(c.notes) > 4000) fail("field 'notes': longer than 4000 characters");
  if (!printable(c.notes, true))
    fail("field 'notes': has a control character other than a line break or tab");
  return c;
}

nlohmann::json to_json(const ProcessStatus& p) {
  nlohmann::json j{{"name", p.name},           {"state", p.state},   {"pid", p.pid},
                   {"heartbeat", p.heartbeat}, {"faults", p.faults}, {"detail", p.detail}};
  j["heartbeat_age_s"] = p.heartbeat_age_s ? nlohmann::json(*p.heartbeat_age_s) : nlohmann::json();
  nlohmann::json c = nlohmann::json::array();
  for (const auto& [k, v] : p.counters) c.push_back({k, v});
  j["counters"] = c;
  return j;
}

nlohmann::json to_json(const PlotSample& s) {
  nlohmann::json j{{"t_s", s.t_s},
                   {"tick", s.tick},
                   {"speed_mps", s.speed_mps},
                   {"steering_wheel_angle_rad", s.steering_wheel_angle_rad},
                   {"road_wheel_angle_rad", s.road_wheel_angle_rad},
                   {"ay_mps2", s.ay_mps2},
                   {"head_fy_mps2", s.head_fy_mps2},
                   {"throttle", s.throttle},
                   {"brake", s.brake},
                   {"motion_state", s.motion_state},
                   {"vehicle_status", s.vehicle_status}};
  if (s.have_struts) j["strut_setpoint_m"] = s.strut_setpoint_m;
  if (s.have_measured) j["strut_measured_m"] = s.strut_measured_m;
  if (s.have_pose) j["platform_pose"] = s.platform_pose;
  return j;
}

nlohmann::json to_json(const HistogramSnapshot& h) {
  nlohmann::json bins = nlohmann::json::array();
  for (const auto& [us, n] : h.bins) bins.push_back({us, n});
  nlohmann::json j{{"name", h.name},     {"count", h.count},   {"overflow", h.overflow},
                   {"min_us", h.min_us}, {"max_us", h.max_us}, {"mean_us", h.mean_us},
                   {"bins", bins}};
  if (h.p50_us) j["p50_us"] = *h.p50_us;
  if (h.p99_us) j["p99_us"] = *h.p99_us;
  if (h.p999_us) j["p999_us"] = *h.p999_us;
  return j;
}

}  // namespace drivesim::console
