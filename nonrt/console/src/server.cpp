#include "drivesim/console/server.hpp"

#include <civetweb.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <ctime>

#include "drivesim/console/shm_source.hpp"
#include "drivesim/shm/core_segment.hpp"
#include "drivesim/version.hpp"

namespace drivesim::console {

namespace {

using nlohmann::json;

// Text that is not UTF-8 (a file's or a process's name) is replaced, never thrown on.
std::string dump(const json& j) { return j.dump(-1, ' ', false, json::error_handler_t::replace); }

int http_trampoline(mg_connection* c, void* self) {
  return static_cast<Console*>(self)->on_http(c);
}
int ws_connect(const mg_connection* c, void* self) {
  return static_cast<Console*>(self)->on_ws_connect(c);
}
void ws_ready(mg_connection* c, void* self) { static_cast<Console*>(self)->on_ws_ready(c); }
int ws_data(mg_connection* c, int bits, char* d, size_t n, void* self) {
  return static_cast<Console*>(self)->on_ws_data(c, bits, d, n);
}
void ws_close(const mg_connection* c, void* self) { static_cast<Console*>(self)->on_ws_close(c); }

void reply(mg_connection* c, int code, const char* reason, const std::string& type,
           const std::string& body) {
  mg_printf(
      c,
      "HTTP/1.1 %d %s\r\nContent-Type: %s\r\nContent-Length: %zu\r\nCache-Control: no-store\r\n"
      "Connection: close\r\n\r\n",
      code, reason, type.c_str(), body.size());
  mg_write(c, body.data(), body.size());
}

// A request from a page of another origin (a browser's cross-site request) is refused: only the
// console's own page, or a client that sends no Origin (curl, tests), may talk to it.
bool same_origin(const mg_connection* c, bool loopback) {
  const char* host = mg_get_header(c, "Host");
  if (loopback && host) {
    // On loopback the Host must name loopback too: a page whose own name was re-pointed at
    // 127.0.0.1 (DNS rebinding) is then still another origin.
    std::string h = host;
    if (!h.empty() && h.front() == '[')
      h = h.substr(1, h.find(']') - 1);
    else if (const auto colon = h.rfind(':'); colon != std::string::npos)
      h = h.substr(0, colon);
    if (!is_loopback_host(h)) return false;
  }
  const char* origin = mg_get_header(c, "Origin");
  if (!origin) return true;
  if (!host) return false;
  const std::string o = origin;
  const auto p = o.find("://");
  return p != std::string::npos && o.substr(p + 3) == host;
}

}  // namespace

Console::Console(ConsoleConfig cfg, DataSource& source, ShmSource& local, RunController& runs,
                 OperatorMailbox& mailbox)
    : cfg_(std::move(cfg)),
      source_(source),
      local_(local),
      runs_(runs),
      mailbox_(mailbox) {
  mg_init_library(MG_FEATURES_WEBSOCKET);
  const std::string ports = cfg_.listen.civetweb_ports();
  const std::string root = cfg_.web_root.string();
  const char* options[] = {"listening_ports",
                           ports.c_str(),
                           "document_root",
                           root.c_str(),
                           "num_threads",
                           "8",
                           "enable_directory_listing",
                           "no",
                           "request_timeout_ms",
                           "10000",
                           "additional_header",
                           "X-Content-Type-Options: nosniff",
                           nullptr};
  mg_callbacks cb{};
  ctx_ = mg_start(&cb, this, options);
  if (!ctx_)
    throw std::runtime_error("cannot listen on " + ports + " (address in use, or not this host's)");
  mg_server_port sp[4]{};
  const int n = mg_get_server_ports(ctx_, 4, sp);
  port_ = n > 0 ? sp[0].port : cfg_.listen.port;
  mg_set_request_handler(ctx_, "/api/", http_trampoline, this);
  mg_set_websocket_handler(ctx_, "/ws", ws_connect, ws_ready, ws_data, ws_close, this);
  log_event("info", "console started (instance '" + cfg_.instance + "', " +
                        (cfg_.token ? "controls need the token" : "no token: loopback only") + ")");
  publisher_ = std::thread([this] { publisher(); });
}

Console::~Console() {
  stop_ = true;
  if (publisher_.joinable()) publisher_.join();
  mg_stop(ctx_);
}

bool Console::plots_available() const {
  std::error_code ec;
  return std::filesystem::exists(cfg_.web_root / "node_modules/uplot/dist/uPlot.esm.js", ec);
}

json Console::info() const {
  return {{"type", "info"},
          {"version", kVersion},
          {"instance", cfg_.instance},
          {"token_required", cfg_.token.has_value()},
          {"plots_available", plots_available()},
          {"source", source_.kind()},
          {"operator_segment", mailbox_.name()}};
}

json Console::scenarios_json() {
  json a = json::array();
  for (const auto& s : list_scenarios(cfg_.scenarios_dir)) {
    a.push_back({{"file", s.file},
                 {"name", s.name},
                 {"description", s.description},
                 {"duration_s", s.duration_s},
                 {"error", s.error}});
  }
  return {{"type", "scenarios"}, {"dir", cfg_.scenarios_dir.string()}, {"scenarios", a}};
}

std::string Console::last_status() const {
  std::lock_guard lk(state_m_);
  return last_status_;
}

void Console::log_event(const std::string& level, const std::string& text) {
  const json e{
      {"type", "event"}, {"time_utc", utc_iso8601_now()}, {"level", level}, {"text", text}};
  {
    std::lock_guard lk(state_m_);
    events_.push_back(e);
    while (events_.size() > 200) events_.pop_front();
  }
  if (!cfg_.quiet) std::fprintf(stderr, "drivesim-console: %s: %s\n", level.c_str(), text.c_str());
  broadcast(dump(e));
}

json Console::run_json() const {
  const auto r = runs_.current();
  if (!r) return nullptr;
  json ch = json::array();
  for (const auto& c : r->children)
    ch.push_back(
        {{"name", c.name}, {"pid", c.pid}, {"running", c.running}, {"exit_code", c.exit_code}});
  return {{"id", r->id},
          {"dir", r->dir.string()},
          {"state", r->state},
          {"scenario", r->request.scenario_file},
          {"scenario_name", r->request.scenario_name},
          {"participant", r->request.participant},
          {"notes", r->request.notes},
          {"children", ch}};
}

json Console::execute(const std::string& text, const std::string& header_token) {
  json out{{"type", "reply"}, {"ok", false}};
  Command c;
  try {
    c = parse_command(text);
  } catch (const std::invalid_argument& e) {
    out["error"] = e.what();
    // The reply still carries the id, so the page can match it to its request.
    if (const json j = json::parse(text, nullptr, false);
        j.is_object() && j.contains("id") && (j["id"].is_number_integer() || j["id"].is_string()))
      out["id"] = j["id"];
    return out;
  }
  out["id"] = c.id;
  out["cmd"] = to_string(c.kind);
  const std::string token = c.token.empty() ? header_token : c.token;
  if (!token_ok(cfg_.token, token)) {
    out["error"] = token.empty() ? "this console needs its token for controls (field 'token')"
                                 : "field 'token': wrong token";
    log_event("warn", std::string("refused '") + to_string(c.kind) +
                          "': " + out["error"].get<std::string>());
    return out;
  }
  const auto operator_cmd = [&](shm::OperatorCommandKind k) {
    const std::uint64_t seq = mailbox_.send(k, shm::OperatorSource::kConsole);
    last_operator_ =
        std::string(shm::to_string(k)) + " #" + std::to_string(seq) + " at " + utc_iso8601_now();
    runs_.record_event(
        {{"time_utc", utc_iso8601_now()}, {"operator", shm::to_string(k)}, {"seq", seq}});
    return seq;
  };
  // Safe home and resume also go to the run's servo-DAQ bridge, which carries them out today
  // (drivesim-daq --safe-home / --resume); the mailbox is for the core once it reads it.
  const auto via_daq = [&](const char* what) -> std::string {
    const auto r = runs_.current();
    if (!r || r->state != "running") return "; no run: operator mailbox only";
    try {
      const std::string said = runs_.daq_command(what);
      return "; servo-DAQ bridge: " + (said.empty() ? std::string("done") : said);
    } catch (const RunError& e) {
      return std::string("; ") + e.what() + ": operator mailbox only";
    }
  };
  std::lock_guard lk(control_m_);
  try {
    switch (c.kind) {
      case CommandKind::kStart: {
        const auto list = list_scenarios(cfg_.scenarios_dir);
        const ScenarioEntry* s = find_scenario(list, c.scenario);
        if (!s)
          throw RunError("field 'scenario': no '" + c.scenario + "' in " +
                         cfg_.scenarios_dir.string());
        if (!s->error.empty())
          throw RunError("scenario " + c.scenario + " does not load: " + s->error);
        RunRequest r{s->file, s->path, s->name, s->duration_s, c.participant, c.notes};
        const RunInfo info = runs_.start(r);
        estop_latched_ = false;
        out["message"] = "run " + info.id + " started";
        out["run"] = info.id;
        log_event("info", "run " + info.id + " started: '" + s->name + "', participant " +
                              c.participant + ", in " + info.dir.string());
        break;
      }
      case CommandKind::kStop: {
        const auto r = runs_.current();
        if (!r || r->state != "running") throw RunError("no run is going");
        runs_.stop();
        out["message"] = "run " + r->id + " stopped";
        log_event("info", "run " + r->id + " stopped by the operator");
        break;
      }
      case CommandKind::kEstop: {
        const auto seq = operator_cmd(shm::OperatorCommandKind::kEstop);
        estop_latched_ = true;
        // The core reads the mailbox every tick and latches the e-stop (safe inputs, the
        // platform parks); the cab's own e-stop button stays on the driver-input path.
        out["message"] = "e-stop sent (operator command #" + std::to_string(seq) + ")";
        log_event("alarm", "E-STOP by the operator (operator command #" + std::to_string(seq) + ")");
        break;
      }
      case CommandKind::kSafeHome: {
        const auto seq = operator_cmd(shm::OperatorCommandKind::kSafeHome);
        const std::string daq = via_daq("safe-home");
        out["message"] = "safe home sent (#" + std::to_string(seq) + ")" + daq;
        log_event("info",
                  "safe home requested (operator command #" + std::to_string(seq) + ")" + daq);
        break;
      }
      case CommandKind::kResume:
      case CommandKind::kClear: {
        const bool resume = c.kind == CommandKind::kResume;
        const auto seq = operator_cmd(resume ? shm::OperatorCommandKind::kResume
                                             : shm::OperatorCommandKind::kClear);
        estop_latched_ = false;
        const std::string daq = resume ? via_daq("resume") : "";
        out["message"] =
            std::string(resume ? "resume" : "clear") + " sent (#" + std::to_string(seq) + ")" + daq;
        log_event("info", std::string(resume ? "resume" : "clear faults") + " (operator command #" +
                              std::to_string(seq) + ")" + daq);
        break;
      }
    }
    out["ok"] = true;
  } catch (const std::exception& e) {
    out["error"] = e.what();
    log_event("warn", std::string("'") + to_string(c.kind) + "' failed: " + e.what());
  }
  return out;
}

void Console::publisher() {
  using clock = std::chrono::steady_clock;
  auto next = clock::now();
  std::uint64_t n = 0, last_tick = ~0ull;
  std::string last_run_state;
  while (!stop_) {
    next += std::chrono::milliseconds(20);  // 50 Hz
    if (auto s = source_.sample(); s && s->tick != last_tick) {
      last_tick = s->tick;
      json j = to_json(*s);
      j["type"] = "plot";
      broadcast(dump(j));
    }
    if (n % 5 == 0) {  // 10 Hz
      mailbox_.heartbeat();
      json procs = json::array();
      for (const auto& p : source_.processes()) procs.push_back(to_json(p));
      for (const auto& e : source_.events()) log_event(e.level, e.text);
      json run;
      std::string run_state;
      {
        // A command that holds the lock (a run starting, a stop) must not stall the stream: then
        // the run as last seen.
        std::unique_lock lk(control_m_, std::try_to_lock);
        if (lk) {
          runs_.poll();
          last_run_ = run_json();
          last_operator_json_ = {{"estop_latched", estop_latched_}, {"last", last_operator_}};
        }
        run = last_run_;
        if (!run.is_null()) {
          run_state = run["id"].get<std::string>() + ":" + run["state"].get<std::string>();
          for (const auto& c : run["children"]) {
            json p{{"name", "run: " + c["name"].get<std::string>()},
                   {"pid", c["pid"]},
                   {"state", c["running"].get<bool>() ? "alive" : "ended"},
                   {"heartbeat", 0},
                   {"heartbeat_age_s", nullptr},
                   {"faults", json::array()},
                   {"counters", json::array()},
                   {"detail", c["running"].get<bool>()
                                  ? "started by this console"
                                  : "exit " + std::to_string(c["exit_code"].get<int>())}};
            if (!c["running"].get<bool>() && c["exit_code"].get<int>() != 0)
              p["faults"].push_back("exit " + std::to_string(c["exit_code"].get<int>()));
            procs.push_back(p);
          }
        }
      }
      if (!run_state.empty() && run_state != last_run_state && !last_run_state.empty() &&
          run_state.rfind(last_run_state.substr(0, last_run_state.find(':')), 0) == 0) {
        const std::string st = run["state"];
        if (st == "finished" || st == "failed")
          log_event(st == "failed" ? "warn" : "info",
                    "run " + run["id"].get<std::string>() + " " + st + " (its processes ended)");
      }
      last_run_state = run_state;
      json st{{"type", "status"},          {"time_utc", utc_iso8601_now()},
              {"instance", cfg_.instance}, {"source", source_.kind()},
              {"processes", procs},        {"run", run}};
      st["operator"] = last_operator_json_;
      const std::string text = dump(st);
      {
        std::lock_guard lk(state_m_);
        last_status_ = text;
      }
      broadcast(text);
    }
    if (n % 50 == 0) {  // 1 Hz
      json h{{"type", "histograms"}, {"histograms", json::array()}};
      for (const auto& x : source_.histograms()) h["histograms"].push_back(to_json(x));
      broadcast(dump(h));
    }
    ++n;
    std::this_thread::sleep_until(next);
    if (clock::now() > next + std::chrono::milliseconds(200)) next = clock::now();  // after a stall
  }
}

void Console::broadcast(const std::string& text) {
  std::lock_guard lk(clients_m_);
  for (mg_connection* c : clients_)
    mg_websocket_write(c, MG_WEBSOCKET_OPCODE_TEXT, text.data(), text.size());
}

void Console::send_to(mg_connection* conn, const std::string& text) {
  std::lock_guard lk(clients_m_);
  mg_websocket_write(conn, MG_WEBSOCKET_OPCODE_TEXT, text.data(), text.size());
}

int Console::on_http(mg_connection* c) {
  const mg_request_info* ri = mg_get_request_info(c);
  const std::string method = ri->request_method ? ri->request_method : "";
  const std::string uri = ri->local_uri ? ri->local_uri : "";
  if (!same_origin(c, cfg_.listen.loopback)) {
    reply(c, 403, "Forbidden", "application/json",
          dump(json{{"ok", false}, {"error", "cross-origin request refused"}}));
    return 1;
  }
  if (method == "GET" && uri == "/api/info") {
    reply(c, 200, "OK", "application/json", dump(info()));
  } else if (method == "GET" && uri == "/api/status") {
    const std::string s = last_status();
    reply(c, 200, "OK", "application/json", s.empty() ? "{}" : s);
  } else if (method == "GET" && uri == "/api/scenarios") {
    reply(c, 200, "OK", "application/json", dump(scenarios_json()));
  } else if (method == "GET" && uri == "/api/events") {
    json a = json::array();
    {
      std::lock_guard lk(state_m_);
      for (const auto& e : events_) a.push_back(e);
    }
    reply(c, 200, "OK", "application/json", dump(a));
  } else if (method == "POST" && uri == "/api/command") {
    std::string body;
    char buf[4096];
    int n;
    while (body.size() < 65536 && (n = mg_read(c, buf, sizeof buf)) > 0)
      body.append(buf, static_cast<std::size_t>(n));
    std::string header_token;
    if (const char* a = mg_get_header(c, "Authorization"); a && std::strncmp(a, "Bearer ", 7) == 0)
      header_token = a + 7;
    const json r = execute(body, header_token);
    const bool ok = r["ok"].get<bool>();
    const bool auth = !ok && r.contains("error") &&
                      r["error"].get<std::string>().find("token") != std::string::npos &&
                      r.contains("cmd");
    reply(c,
          ok     ? 200
          : auth ? 403
                 : 400,
          ok     ? "OK"
          : auth ? "Forbidden"
                 : "Bad Request",
          "application/json", dump(r));
  } else {
    reply(c, 404, "Not Found", "application/json",
          dump(json{{"ok", false}, {"error", method + " " + uri + ": no such endpoint"}}));
  }
  return 1;
}

int Console::on_ws_connect(const mg_connection* c) {
  return same_origin(c, cfg_.listen.loopback) ? 0 : 1;
}

void Console::on_ws_ready(mg_connection* c) {
  json hello = info();
  hello["type"] = "hello";
  hello["scenarios"] = scenarios_json()["scenarios"];
  json ev = json::array();
  {
    std::lock_guard lk(state_m_);
    for (const auto& e : events_) ev.push_back(e);
  }
  hello["events"] = ev;
  const std::string text = dump(hello);
  std::lock_guard lk(clients_m_);
  mg_websocket_write(c, MG_WEBSOCKET_OPCODE_TEXT, text.data(), text.size());
  clients_.insert(c);
}

int Console::on_ws_data(mg_connection* c, int bits, char* data, std::size_t len) {
  const int op = bits & 0xf;
  if (op == MG_WEBSOCKET_OPCODE_CONNECTION_CLOSE) return 0;
  if (op != MG_WEBSOCKET_OPCODE_TEXT) return 1;
  const json r = execute(std::string(data, len), "");
  send_to(c, dump(r));
  return 1;
}

void Console::on_ws_close(const mg_connection* c) {
  std::lock_guard lk(clients_m_);
  clients_.erase(const_cast<mg_connection*>(c));
}

}  // namespace drivesim::console
