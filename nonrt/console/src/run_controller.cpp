#include "drivesim/console/run_controller.hpp"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <ctime>
#include <fstream>
#include <regex>
#include <sstream>

#include "drivesim/shm/core_segment.hpp"
#include "drivesim/version.hpp"

extern char** environ;

namespace drivesim::console {

namespace fs = std::filesystem;

namespace {

std::string utc_format(const char* fmt) {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[64];
  std::strftime(buf, sizeof buf, fmt, &tm);
  return buf;
}

void sleep_s(double s) {
  timespec ts{static_cast<time_t>(s),
              static_cast<long>((s - static_cast<double>(static_cast<time_t>(s))) * 1e9)};
  nanosleep(&ts, nullptr);
}

int decode(int status) {
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  if (WIFSIGNALED(status)) return 128 + WTERMSIG(status);
  return -1;
}

std::string read_text(const fs::path& p) {
  std::ifstream f(p);
  if (!f) throw RunError("cannot read " + p.string());
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

void write_text(const fs::path& p, const std::string& text) {
  std::ofstream f(p);
  f << text;
  if (!f) throw RunError("cannot write " + p.string());
}

}  // namespace

std::string full_rig_text(const std::string& rig_text, const fs::path& rig_dir) {
  static const std::regex path_key(
      R"re(^(threads|vehicle|scenario|platform)( *= *)"([^"/][^"]*)")re", std::regex::multiline);
  std::string t = std::regex_replace(rig_text, path_key, "$1$2\"" + rig_dir.string() + "/$3\"");
  t = std::regex_replace(t, std::regex(R"re(^rig *= *"simulated")re", std::regex::multiline),
                         "rig = \"daq\"");
  t = std::regex_replace(t, std::regex(R"(^feedback_timeout_ms *= *[0-9]+)", std::regex::multiline),
                         "feedback_timeout_ms = 20");
  return t;
}

std::string bus_file_text(const std::string& text, const fs::path& config_dir,
                          const fs::path& run_dir) {
  std::string t =
      std::regex_replace(text, std::regex(R"re(^platform *= *"\.\./)re", std::regex::multiline),
                         "platform = \"" + config_dir.string() + "/");
  t = std::regex_replace(t, std::regex(R"(/tmp/drivesim\.daq\.can)"),
                         (run_dir / "daq.can").string());
  t = std::regex_replace(t, std::regex(R"(/tmp/drivesim\.rig-sim\.can)"),
                         (run_dir / "rig-sim.can").string());
  return t;
}

std::string utc_iso8601_now() { return utc_format("%Y-%m-%dT%H:%M:%SZ"); }
std::string utc_stamp_now() { return utc_format("%Y%m%d-%H%M%S"); }

ProcessRunController::ProcessRunController(ProcessRigConfig cfg) : cfg_(std::move(cfg)) {}

ProcessRunController::~ProcessRunController() {
  if (run_ && run_->state == "running") stop();
}

pid_t ProcessRunController::spawn(const std::string& name, const std::vector<std::string>& argv) {
  ChildStatus c;
  c.name = name;
  c.log = run_->dir / (name + ".log");
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 1, c.log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  posix_spawnattr_t at;
  posix_spawnattr_init(&at);
  // Its own process group, so a Ctrl-C at the console's terminal does not skip the ordered stop.
  posix_spawnattr_setflags(&at, POSIX_SPAWN_SETPGROUP | POSIX_SPAWN_SETSIGMASK);
  posix_spawnattr_setpgroup(&at, 0);
  sigset_t none;
  sigemptyset(&none);
  posix_spawnattr_setsigmask(&at, &none);
  std::vector<char*> args;
  for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, argv[0].c_str(), &fa, &at, args.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  posix_spawnattr_destroy(&at);
  if (rc != 0) throw RunError("cannot start " + argv[0] + ": " + std::strerror(rc));
  c.pid = pid;
  c.running = true;
  run_->children.push_back(c);
  nlohmann::json a = nlohmann::json::array();
  for (const auto& s : argv) a.push_back(s);
  run_json_["processes"].push_back(
      {{"name", name}, {"pid", pid}, {"argv", a}, {"log", c.log.filename().string()}});
  return pid;
}

std::vector<std::string> ProcessRunController::programs(RigSet set) {
  if (set == RigSet::kSimple) return {"drivesim-core", "drivesim", "drivesim-driver"};
  return {"drivesim-core", "drivesim",         "drivesim-rig-sim",
          "drivesim-daq",  "drivesim-cab-emu", "drivesim-cab"};
}

void ProcessRunController::wait_for_core(const std::string& core_seg) {
  // The core first: its peers attach to its segment (they also wait for it themselves).
  ChildStatus* core = nullptr;
  for (auto& c : run_->children)
    if (c.name == "drivesim-core") core = &c;
  for (int i = 0; i < 200 && !fs::exists(core_seg); ++i) {
    poll();
    if (!core->running) break;
    sleep_s(0.025);
  }
  if (!core->running)
    throw RunError("drivesim-core ended at start (exit " + std::to_string(core->exit_code) +
                   "); see " + core->log.string());
}

void ProcessRunController::start_full(const RunRequest& r, const std::string& core_s) {
  const fs::path dir = run_->dir;
  if ((dir / "rig-sim.can").string().size() > 107)
    throw RunError("the run folder " + dir.string() +
                   " is too long for the bus sockets in it (a Unix socket path "
                   "has at most 107 bytes): use a shorter --runs");
  const fs::path rig_dir = fs::absolute(cfg_.rig_file).parent_path();
  // This run's files, as scripts/demo writes them: the rig with its actuators behind the DAQ
  // link, and the two ends of the simulated CAN bus (datagram sockets in the run folder).
  write_text(dir / "rig.toml", full_rig_text(read_text(cfg_.rig_file), rig_dir));
  for (const char* f : {"sim", "rig_sim"}) {
    write_text(dir / (std::string("daq-") + f + ".toml"),
               bus_file_text(read_text(cfg_.config_dir / "daq" / (std::string(f) + ".toml")),
                             cfg_.config_dir, dir));
  }
  const std::string bin = cfg_.bin_dir.string() + "/";
  char rig_s[32];
  std::snprintf(rig_s, sizeof rig_s, "%.3f", std::stod(core_s) + 3.0);
  spawn("drivesim-rig-sim", {bin + "drivesim-rig-sim", "-q", "--config",
                             (dir / "daq-rig_sim.toml").string(), "--duration", rig_s});
  spawn("drivesim-core",
        {bin + "drivesim-core", "--config", (dir / "rig.toml").string(), "--instance",
         cfg_.instance, "--scenario", r.scenario_path.string(), "--duration", core_s,
         "--histogram-out", (dir / "latency.hist").string()});
  wait_for_core("/dev/shm" + shm::core_segment_name(cfg_.instance));
  spawn("recorder", {bin + "drivesim", "record", "--instance", cfg_.instance, "--csv",
                     (dir / "telemetry.csv").string()});
  spawn("drivesim-daq", {bin + "drivesim-daq", "-q", "--config", (dir / "daq-sim.toml").string(),
                         "--instance", cfg_.instance});
  const fs::path pty = dir / "cab.pty";
  const fs::path cab_file = cfg_.config_dir / "cab" / "seed_cab.toml";
  spawn("drivesim-cab-emu", {bin + "drivesim-cab-emu", "-q", "--instance", cfg_.instance, "--link",
                             pty.string(), cab_file.string(), r.scenario_path.string()});
  std::error_code ec;
  for (int i = 0; i < 200 && !fs::exists(pty, ec); ++i) sleep_s(0.05);
  if (!fs::exists(pty, ec))
    throw RunError("drivesim-cab-emu made no pty " + pty.string() + "; see its log");
  spawn("drivesim-cab", {bin + "drivesim-cab", "-q", "--instance", cfg_.instance, "--port",
                         pty.string(), "--backend", "termios", cab_file.string()});
}

RunInfo ProcessRunController::start(const RunRequest& r) {
  poll();
  if (run_ && run_->state == "running")
    throw RunError("a run is already going (" + run_->id + "): stop it first");
  for (const auto& p : programs(cfg_.set)) {
    if (access((cfg_.bin_dir / p).c_str(), X_OK) != 0)
      throw RunError("no program " + (cfg_.bin_dir / p).string() + " (build it first)");
  }
  const std::string core_seg = "/dev/shm" + shm::core_segment_name(cfg_.instance);
  if (fs::exists(core_seg)) {
    // A core of this instance started by someone else would collide with ours.
    std::ifstream f(core_seg, std::ios::binary);
    shm::SegmentHeader h{};
    f.read(reinterpret_cast<char*>(&h), sizeof h);
    if (f && shm::process_alive(h.writer_pid) &&
        h.state.load() != static_cast<std::uint32_t>(shm::SegmentState::kClosed))
      throw RunError("a drivesim-core (pid " + std::to_string(h.writer_pid) +
                     ") already runs instance '" + cfg_.instance + "'");
  }
  RunInfo info;
  info.request = r;
  info.id = utc_stamp_now() + "-" + fs::path(r.scenario_file).stem().string();
  info.dir = cfg_.runs_dir / info.id;
  std::error_code ec;
  for (int n = 2; fs::exists(info.dir, ec); ++n)
    info.dir = cfg_.runs_dir / (info.id + "-" + std::to_string(n));
  info.id = info.dir.filename().string();
  fs::create_directories(info.dir, ec);
  if (ec) throw RunError("cannot create the run folder " + info.dir.string() + ": " + ec.message());
  info.state = "running";
  run_ = info;
  const bool full = cfg_.set == RigSet::kFull;
  run_json_ = {
      {"id", info.id},
      {"scenario",
       {{"file", r.scenario_file},
        {"path", r.scenario_path.string()},
        {"name", r.scenario_name},
        {"duration_s", r.duration_s}}},
      {"participant", r.participant},
      {"notes", r.notes},
      {"software", {{"name", "drivesim"}, {"version", kVersion}, {"console", "drivesim-console"}}},
      {"instance", cfg_.instance},
      {"rig_file", fs::absolute(cfg_.rig_file).string()},
      {"rig_set", full ? "full" : "simple"},
      {"rig",
       full ? "drivesim-rig-sim + drivesim-daq (simulated CAN bus) + drivesim-core (rig = daq) + "
              "drivesim record + drivesim-cab-emu + drivesim-cab"
            : "drivesim-core (in-process simulated platform) + drivesim record + drivesim-driver"},
      {"started_utc", utc_iso8601_now()},
      {"state", "running"},
      {"processes", nlohmann::json::array()},
      {"events", nlohmann::json::array()}};
  try {
    char dur[32];
    std::snprintf(dur, sizeof dur, "%.3f", r.duration_s + 1.5);  // the safe-input take-over too
    if (full) {
      start_full(r, dur);
    } else {
      spawn("drivesim-core",
            {(cfg_.bin_dir / "drivesim-core").string(), "--config", cfg_.rig_file.string(),
             "--instance", cfg_.instance, "--scenario", r.scenario_path.string(), "--duration", dur,
             "--histogram-out", (info.dir / "latency.hist").string()});
      wait_for_core(core_seg);
      spawn("recorder", {(cfg_.bin_dir / "drivesim").string(), "record", "--instance",
                         cfg_.instance, "--csv", (info.dir / "telemetry.csv").string()});
      spawn("drivesim-driver", {(cfg_.bin_dir / "drivesim-driver").string(), "--instance",
                                cfg_.instance, r.scenario_path.string()});
    }
  } catch (const RunError&) {
    stop();
    run_->state = "failed";
    run_json_["state"] = "failed";
    write_run_json();
    throw;
  }
  write_run_json();
  return *run_;
}

std::string ProcessRunController::daq_command(const std::string& what) {
  bool bridge = false;
  if (run_)
    for (const auto& c : run_->children) bridge = bridge || (c.name == "drivesim-daq" && c.running);
  if (!bridge) throw RunError("no servo-DAQ bridge runs in this run");
  const fs::path log = run_->dir / "daq-commands.log";
  {
    std::ofstream(log, std::ios::app)
        << "# " << utc_iso8601_now() << " drivesim-daq --" << what << "\n";
  }
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_APPEND, 0644);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  const std::string prog = (cfg_.bin_dir / "drivesim-daq").string();
  const std::string opt = "--" + what;
  std::vector<std::string> argv{prog, "--instance", cfg_.instance, opt};
  std::vector<char*> args;
  for (auto& a : argv) args.push_back(a.data());
  args.push_back(nullptr);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, prog.c_str(), &fa, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) throw RunError("cannot run drivesim-daq " + opt + ": " + std::strerror(rc));
  int st = 0;
  for (int i = 0; i < 750 && waitpid(pid, &st, WNOHANG) == 0; ++i) sleep_s(0.02);  // up to 15 s
  if (waitpid(pid, &st, WNOHANG) == 0) {
    kill(pid, SIGKILL);
    waitpid(pid, &st, 0);
    throw RunError("drivesim-daq " + opt + " did not answer within 15 s");
  }
  // Its first line this time says what the bridge did ("safe-home taken: …").
  std::string said, line;
  std::ifstream f(log);
  while (std::getline(f, line)) {
    if (!line.empty() && line[0] == '#')
      said.clear();
    else if (said.empty() && !line.empty())
      said = line.rfind("drivesim-daq: ", 0) == 0 ? line.substr(14) : line;
  }
  if (decode(st) != 0)
    throw RunError("drivesim-daq " + opt + " refused (exit " + std::to_string(decode(st)) +
                   "): " + said);
  return said;
}

void ProcessRunController::end_child(ChildStatus& c) {
  if (!c.running) return;
  kill(c.pid, SIGTERM);
  const int steps = static_cast<int>(cfg_.grace_s / 0.02);
  for (int i = 0; i <= steps; ++i) {
    int st = 0;
    const pid_t r = waitpid(c.pid, &st, WNOHANG);
    if (r == c.pid) {
      c.running = false;
      c.exit_code = decode(st);
      return;
    }
    if (r < 0 && errno == ECHILD) {
      c.running = false;
      return;
    }
    sleep_s(0.02);
  }
  kill(c.pid, SIGKILL);
  int st = 0;
  if (waitpid(c.pid, &st, 0) == c.pid) c.exit_code = decode(st);
  c.running = false;
}

void ProcessRunController::stop() {
  if (!run_) return;
  const bool was_running = run_->state == "running";
  for (auto it = run_->children.rbegin(); it != run_->children.rend(); ++it) end_child(*it);
  if (was_running) {
    run_->state = "stopped";
    run_json_["state"] = "stopped";
    run_json_["ended_utc"] = utc_iso8601_now();
  }
  write_run_json();
}

void ProcessRunController::poll() {
  if (!run_) return;
  bool changed = false, core_ended = false;
  for (auto& c : run_->children) {
    if (c.running) {
      int st = 0;
      const pid_t r = waitpid(c.pid, &st, WNOHANG);
      if (r == c.pid || (r < 0 && errno == ECHILD)) {
        c.running = false;
        if (r == c.pid) c.exit_code = decode(st);
        changed = true;
      }
    }
    if (c.name == "drivesim-core" && !c.running) core_ended = true;
  }
  if (core_ended && run_->state == "running") {
    // The run ends with its core: the recorder drains and stops by itself; the peers that
    // would outlive it (rig-sim, cab, DAQ bridge) are ended in reverse start order.
    for (auto it = run_->children.rbegin(); it != run_->children.rend(); ++it) {
      if (it->running && it->name != "recorder") {
        it->terminated = true;
        end_child(*it);
      }
    }
    bool recorder_running = false;
    for (const auto& c : run_->children) recorder_running = recorder_running || c.running;
    if (!recorder_running) {
      bool ok = true;
      for (const auto& c : run_->children)
        ok = ok && (c.exit_code == 0 || (c.terminated && c.exit_code == 128 + SIGTERM));
      run_->state = ok ? "finished" : "failed";
      run_json_["state"] = run_->state;
      run_json_["ended_utc"] = utc_iso8601_now();
      changed = true;
    }
  }
  if (changed) write_run_json();
}

void ProcessRunController::record_event(const nlohmann::json& event) {
  if (!run_) return;
  run_json_["events"].push_back(event);
  write_run_json();
}

void ProcessRunController::write_run_json() {
  if (!run_) return;
  nlohmann::json exits = nlohmann::json::object();
  for (const auto& c : run_->children)
    exits[c.name] = c.running ? nlohmann::json("running") : nlohmann::json(c.exit_code);
  run_json_["exit"] = exits;
  const fs::path tmp = run_->dir / "run.json.tmp";
  {
    std::ofstream f(tmp);
    f << run_json_.dump(2) << "\n";
  }
  std::error_code ec;
  fs::rename(tmp, run_->dir / "run.json", ec);  // whole or not at all
}

}  // namespace drivesim::console
