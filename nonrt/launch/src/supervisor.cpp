#include "drivesim/launch/supervisor.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/signalfd.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <ctime>
#include <deque>
#include <fstream>
#include <iostream>
#include <map>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "drivesim/launch/notify.hpp"

namespace drivesim::launch {

namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;
using TimePoint = Clock::time_point;
constexpr TimePoint kNever = TimePoint::max();

Clock::duration seconds(double s) {
  return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
}

enum class State { kInactive, kStarting, kRunning, kStopping, kAutoRestart, kExited, kFailed };

const char* to_string(State s) {
  switch (s) {
    case State::kInactive:
      return "inactive";
    case State::kStarting:
      return "starting";
    case State::kRunning:
      return "running";
    case State::kStopping:
      return "stopping";
    case State::kAutoRestart:
      return "auto-restart";
    case State::kExited:
      return "exited";
    case State::kFailed:
      return "failed";
  }
  return "?";
}

struct Service {
  const ServiceSpec* spec = nullptr;
  State state = State::kInactive;
  pid_t pid = 0;  // main pid, also its process group
  int notify_fd = -1;
  fs::path notify_path;
  int starts = 0;
  std::deque<TimePoint> start_times;  // within the start-limit window
  TimePoint ready_deadline = kNever, watchdog_deadline = kNever, kill_deadline = kNever,
            restart_at = kNever;
  bool stop_requested = false;  // we sent SIGTERM (stop) rather than a failure kill
  std::string failure;          // why the current run counts as failed ("" clean)
  std::uint64_t watchdog_pings = 0;
  bool sigkilled = false;
  bool foreign_logged = false;
};

std::string timestamp() {
  const auto now = std::chrono::system_clock::now();
  const std::time_t t = std::chrono::system_clock::to_time_t(now);
  const auto ms =
      std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count() % 1000;
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[64];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%S", &tm);
  char out[80];
  std::snprintf(out, sizeof out, "%s.%03dZ", buf, static_cast<int>(ms));
  return out;
}

std::string describe_status(int status) {
  if (WIFEXITED(status)) return "exit status " + std::to_string(WEXITSTATUS(status));
  if (WIFSIGNALED(status)) {
    const int sig = WTERMSIG(status);
    const char* a = sigabbrev_np(sig);
    return a ? std::string("killed by SIG") + a : "killed by signal " + std::to_string(sig);
  }
  return "status " + std::to_string(status);
}

class Supervisor {
 public:
  Supervisor(const LaunchSpec& spec, const SupervisorOptions& opt) : spec_(spec), opt_(opt) {}
  // Nothing outlives the launcher, even when it ends by an error: what is left is killed.
  ~Supervisor() {
    for (const auto& s : svcs_) {
      if (s.pid > 0) {
        ::kill(-s.pid, SIGKILL);
        ::kill(s.pid, SIGKILL);
        ::waitpid(s.pid, nullptr, 0);
      }
    }
  }
  int run();

 private:
  void log(const Service& s, const std::string& what);
  void log_launch(const std::string& what);
  void set_state(Service& s, State st, const std::string& detail = {});
  bool deps_up(const Service& s, bool* dep_failed) const;
  void start(Service& s);
  void on_exit(Service& s, int status);
  void on_notify(Service& s);
  void on_timers(TimePoint now);
  void kill_for_failure(Service& s, const std::string& why, int sig);
  void begin_stop(Service& s);
  void step_shutdown();
  bool all_settled() const;
  Service* by_pid(pid_t pid);
  Service* by_name(const std::string& n);
  void open_socket(Service& s);

  const LaunchSpec& spec_;
  const SupervisorOptions& opt_;
  std::vector<Service> svcs_;  // in start order
  std::ofstream launch_log_;
  bool shutting_down_ = false;
  bool all_ready_sent_ = false;
  int sfd_ = -1;
};

void Supervisor::log_launch(const std::string& what) {
  const std::string line = timestamp() + " " + what;
  if (!opt_.quiet) std::cout << line << std::endl;
  launch_log_ << line << std::endl;
}

void Supervisor::log(const Service& s, const std::string& what) {
  log_launch(s.spec->name + ": " + what);
}

void Supervisor::set_state(Service& s, State st, const std::string& detail) {
  const State old = s.state;
  s.state = st;
  log(s, std::string(to_string(old)) + " -> " + to_string(st) +
             (detail.empty() ? "" : " (" + detail + ")"));
}

Service* Supervisor::by_pid(pid_t pid) {
  for (auto& s : svcs_) {
    if (s.pid == pid) return &s;
  }
  return nullptr;
}

Service* Supervisor::by_name(const std::string& n) {
  for (auto& s : svcs_) {
    if (s.spec->name == n) return &s;
  }
  return nullptr;
}

void Supervisor::open_socket(Service& s) {
  s.notify_path = opt_.run_dir / (s.spec->name + ".notify");
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  if (s.notify_path.string().size() >= sizeof addr.sun_path) {
    throw std::runtime_error("notify socket path too long: " + s.notify_path.string());
  }
  std::strcpy(addr.sun_path, s.notify_path.c_str());
  s.notify_fd = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (s.notify_fd < 0) throw std::runtime_error(std::string("socket: ") + std::strerror(errno));
  ::unlink(addr.sun_path);
  if (::bind(s.notify_fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    throw std::runtime_error("bind " + s.notify_path.string() + ": " + std::strerror(errno));
  }
  // The sender's credentials come with each datagram: only the main pid is listened to.
  const int one = 1;
  ::setsockopt(s.notify_fd, SOL_SOCKET, SO_PASSCRED, &one, sizeof one);
}

bool Supervisor::deps_up(const Service& s, bool* dep_failed) const {
  *dep_failed = false;
  bool up = true;
  for (const auto& d : s.spec->requires_) {
    const Service& o = *const_cast<Supervisor*>(this)->by_name(d);
    if (o.state == State::kFailed || o.state == State::kExited) *dep_failed = true;
    if (o.state != State::kRunning) up = false;
  }
  // `after` is ordering only: wait while the other is on its way up, not when it ended.
  for (const auto& d : s.spec->after) {
    const Service& o = *const_cast<Supervisor*>(this)->by_name(d);
    if (o.state == State::kInactive || o.state == State::kStarting ||
        o.state == State::kAutoRestart)
      up = false;
  }
  return up;
}

void Supervisor::start(Service& s) {
  const ServiceSpec& sp = *s.spec;
  const TimePoint now = Clock::now();
  while (!s.start_times.empty() &&
         now - s.start_times.front() > seconds(sp.start_limit_interval_s)) {
    s.start_times.pop_front();
  }
  if (static_cast<int>(s.start_times.size()) >= sp.start_limit_burst) {
    set_state(s, State::kFailed,
              "start limit hit: " + std::to_string(sp.start_limit_burst) + " starts within " +
                  std::to_string(static_cast<int>(sp.start_limit_interval_s)) + " s");
    return;
  }
  s.start_times.push_back(now);
  ++s.starts;
  const fs::path logfile = spec_.log_dir / (sp.name + ".log");
  const int logfd = ::open(logfile.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (logfd < 0) {
    set_state(s, State::kFailed, "cannot open " + logfile.string() + ": " + std::strerror(errno));
    return;
  }
  std::string cmdline;
  for (const auto& a : sp.argv) cmdline += (cmdline.empty() ? "" : " ") + a;
  const std::string head =
      "---- " + timestamp() + " start " + std::to_string(s.starts) + ": " + cmdline + "\n";
  if (::write(logfd, head.data(), head.size()) < 0) { /* the log is best effort */
  }

  std::vector<char*> argv;
  for (const auto& a : sp.argv) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  const std::string wd_usec =
      std::to_string(static_cast<long long>(std::llround(sp.watchdog_s * 1e6)));

  const pid_t pid = ::fork();
  if (pid < 0) {
    ::close(logfd);
    set_state(s, State::kFailed, std::string("fork: ") + std::strerror(errno));
    return;
  }
  if (pid == 0) {
    // Child: its own process group (the unit's cgroup, for stopping), logs, the notify
    // environment of the service's type, default signal handling and mask.
    ::setpgid(0, 0);
    ::dup2(logfd, STDOUT_FILENO);
    ::dup2(logfd, STDERR_FILENO);
    const int devnull = ::open("/dev/null", O_RDONLY);
    if (devnull >= 0) ::dup2(devnull, STDIN_FILENO);
    ::unsetenv("NOTIFY_SOCKET");
    ::unsetenv("WATCHDOG_USEC");
    ::unsetenv("WATCHDOG_PID");
    if (sp.type == ServiceType::kNotify) {
      ::setenv("NOTIFY_SOCKET", s.notify_path.c_str(), 1);
      if (sp.watchdog_s > 0) {
        ::setenv("WATCHDOG_USEC", wd_usec.c_str(), 1);
        ::setenv("WATCHDOG_PID", std::to_string(::getpid()).c_str(), 1);
      }
    }
    ::setenv("DRIVESIM_LAUNCH_SERVICE", sp.name.c_str(), 1);
    sigset_t none;
    sigemptyset(&none);
    ::sigprocmask(SIG_SETMASK, &none, nullptr);
    ::execv(argv[0], argv.data());
    const std::string msg =
        std::string("drivesim launch: exec ") + argv[0] + ": " + std::strerror(errno) + "\n";
    if (::write(STDERR_FILENO, msg.data(), msg.size()) < 0) { /* nothing left to tell */
    }
    ::_exit(127);
  }
  ::close(logfd);
  ::setpgid(pid, pid);  // also here, so a kill of the group cannot race the child's own call
  s.pid = pid;
  s.failure.clear();
  s.stop_requested = false;
  s.sigkilled = false;
  s.foreign_logged = false;
  s.watchdog_pings = 0;
  s.watchdog_deadline = s.kill_deadline = s.restart_at = kNever;
  const std::string detail = "pid " + std::to_string(pid) + ", start " + std::to_string(s.starts);
  if (sp.type == ServiceType::kNotify) {
    // Start-up is bounded by the ready timeout; the watchdog starts with READY=1 ("activated
    // when the start-up is completed", systemd.service(5)).
    s.ready_deadline = now + seconds(sp.ready_timeout_s);
    set_state(s, State::kStarting, detail);
  } else {
    s.ready_deadline = kNever;
    set_state(s, State::kStarting, detail);
    set_state(s, State::kRunning, "simple: up once started");
  }
}

void Supervisor::kill_for_failure(Service& s, const std::string& why, int sig) {
  s.failure = why;
  s.watchdog_deadline = s.ready_deadline = kNever;
  set_state(s, State::kStopping, why + ", sending SIG" + std::string(sigabbrev_np(sig)));
  // SIGABRT (systemd's WatchdogSignal=) goes to the main process only, so it can dump core;
  // SIGTERM to the whole group. Either way SIGKILL to the group after the stop timeout.
  if (sig == SIGABRT)
    ::kill(s.pid, sig);
  else
    ::kill(-s.pid, sig);
  s.kill_deadline = Clock::now() + seconds(s.spec->stop_timeout_s);
}

void Supervisor::begin_stop(Service& s) {
  if (s.pid > 0) {
    s.stop_requested = true;
    s.watchdog_deadline = s.ready_deadline = kNever;
    if (s.state != State::kStopping)
      set_state(s, State::kStopping, "stop requested, sending SIGTERM");
    ::kill(-s.pid, SIGTERM);
    s.kill_deadline = Clock::now() + seconds(s.spec->stop_timeout_s);
  } else if (s.state != State::kInactive && s.state != State::kExited &&
             s.state != State::kFailed) {
    s.restart_at = kNever;
    set_state(s, State::kInactive, "stopped");
  }
}

void Supervisor::on_exit(Service& s, int status) {
  const pid_t pid = s.pid;
  s.pid = 0;
  ::kill(-pid, SIGKILL);  // what is left of its process group (KillMode=control-group)
  s.ready_deadline = s.watchdog_deadline = s.kill_deadline = kNever;
  const std::string how = describe_status(status);
  if (s.stop_requested || shutting_down_) {
    set_state(s, State::kInactive, "stopped, " + how);
    return;
  }
  const bool clean = WIFEXITED(status) && WEXITSTATUS(status) == 0 && s.failure.empty();
  if (s.failure.empty() && !clean) s.failure = how;
  const ServiceSpec& sp = *s.spec;
  const bool restart =
      sp.restart == RestartPolicy::kAlways || (sp.restart == RestartPolicy::kOnFailure && !clean);
  const std::string detail =
      clean ? how : "failed: " + s.failure + (s.failure == how ? "" : ", " + how);
  if (restart) {
    s.restart_at = Clock::now() + seconds(sp.restart_delay_s);
    std::ostringstream os;
    os << detail << "; restart in " << sp.restart_delay_s
       << " s (restart = " << to_string(sp.restart) << ")";
    set_state(s, State::kAutoRestart, os.str());
  } else {
    set_state(s, clean ? State::kExited : State::kFailed, detail);
  }
}

void Supervisor::on_notify(Service& s) {
  for (;;) {
    char buf[4096];
    char ctrl[CMSG_SPACE(sizeof(ucred))];
    iovec iov{buf, sizeof buf - 1};
    msghdr mh{};
    mh.msg_iov = &iov;
    mh.msg_iovlen = 1;
    mh.msg_control = ctrl;
    mh.msg_controllen = sizeof ctrl;
    const ssize_t n = ::recvmsg(s.notify_fd, &mh, MSG_DONTWAIT | MSG_CMSG_CLOEXEC);
    if (n < 0) return;
    buf[n] = 0;
    pid_t sender = -1;
    for (cmsghdr* c = CMSG_FIRSTHDR(&mh); c; c = CMSG_NXTHDR(&mh, c)) {
      if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SCM_CREDENTIALS) {
        ucred cr{};
        std::memcpy(&cr, CMSG_DATA(c), sizeof cr);
        sender = cr.pid;
      }
    }
    if (s.pid == 0 || sender != s.pid) {
      // Said once per run: a wrapper's child pinging would otherwise fill the log.
      if (!s.foreign_logged) {
        log(s, "notify message from pid " + std::to_string(sender) + " ignored (not the main pid " +
                   std::to_string(s.pid) + "; NotifyAccess=main)");
        s.foreign_logged = true;
      }
      continue;
    }
    std::istringstream lines{std::string(buf, static_cast<std::size_t>(n))};
    std::string line;
    const TimePoint now = Clock::now();
    while (std::getline(lines, line)) {
      if (line == "READY=1") {
        s.ready_deadline = kNever;
        if (s.spec->watchdog_s > 0) s.watchdog_deadline = now + seconds(s.spec->watchdog_s);
        if (s.state == State::kStarting) set_state(s, State::kRunning, "READY=1");
      } else if (line == "WATCHDOG=1") {
        ++s.watchdog_pings;
        if (s.spec->watchdog_s > 0 && s.state == State::kRunning) {
          s.watchdog_deadline = now + seconds(s.spec->watchdog_s);
        }
      } else if (line == "WATCHDOG=trigger") {
        if (s.state != State::kStopping)
          kill_for_failure(s, "watchdog triggered by the service", SIGABRT);
      } else if (line == "STOPPING=1") {
        s.watchdog_deadline = kNever;
        if (s.state != State::kStopping) set_state(s, State::kStopping, "STOPPING=1");
      } else if (line.rfind("STATUS=", 0) == 0) {
        log(s, "status: " + line.substr(7));
      }
    }
  }
}

void Supervisor::on_timers(TimePoint now) {
  for (auto& s : svcs_) {
    if (s.pid > 0 && now >= s.kill_deadline && !s.sigkilled) {
      std::ostringstream os;
      os << "still running " << s.spec->stop_timeout_s
         << " s after the stop signal, sending SIGKILL";
      log(s, os.str());
      ::kill(-s.pid, SIGKILL);
      ::kill(s.pid, SIGKILL);
      s.sigkilled = true;
      if (s.failure.empty() && !s.stop_requested) s.failure = "killed after stop timeout";
    }
    if (s.pid > 0 && now >= s.watchdog_deadline) {
      std::ostringstream os;
      os << "watchdog timeout: no WATCHDOG=1 for " << s.spec->watchdog_s << " s ("
         << s.watchdog_pings << " pings this run)";
      kill_for_failure(s, os.str(), SIGABRT);
    }
    if (s.pid > 0 && now >= s.ready_deadline) {
      std::ostringstream os;
      os << "no READY=1 within " << s.spec->ready_timeout_s << " s";
      kill_for_failure(s, os.str(), SIGTERM);
    }
    if (s.state == State::kAutoRestart && now >= s.restart_at && !shutting_down_) {
      s.restart_at = kNever;
      bool dep_failed = false;
      if (deps_up(s, &dep_failed))
        start(s);
      else
        set_state(s, State::kInactive, "restart waits for its dependencies");
    }
  }
}

void Supervisor::step_shutdown() {
  // Reverse start order: stop the last one still up, and the one before only once it is gone.
  for (auto it = svcs_.rbegin(); it != svcs_.rend(); ++it) {
    Service& s = *it;
    if (s.pid > 0) {
      if (!s.stop_requested) begin_stop(s);
      return;
    }
    if (s.state == State::kAutoRestart || s.state == State::kStarting ||
        s.state == State::kRunning || s.state == State::kStopping) {
      begin_stop(s);
    }
  }
}

bool Supervisor::all_settled() const {
  return std::all_of(svcs_.begin(), svcs_.end(), [&](const Service& s) {
    return s.pid == 0 && (s.state == State::kExited || s.state == State::kFailed ||
                          (shutting_down_ && s.state == State::kInactive));
  });
}

int Supervisor::run() {
  std::error_code ec;
  fs::create_directories(spec_.log_dir, ec);
  if (ec)
    throw std::runtime_error("cannot create the log directory " + spec_.log_dir.string() + ": " +
                             ec.message());
  launch_log_.open(spec_.log_dir / "launch.log", std::ios::app);
  // Orphans of a service (a daemon's grandchildren) come back to us to be reaped.
  ::prctl(PR_SET_CHILD_SUBREAPER, 1);

  sigset_t sigs;
  sigemptyset(&sigs);
  sigaddset(&sigs, SIGCHLD);
  sigaddset(&sigs, SIGINT);
  sigaddset(&sigs, SIGTERM);
  sigaddset(&sigs, SIGHUP);
  ::sigprocmask(SIG_BLOCK, &sigs, nullptr);
  sfd_ = ::signalfd(-1, &sigs, SFD_CLOEXEC | SFD_NONBLOCK);
  if (sfd_ < 0) throw std::runtime_error(std::string("signalfd: ") + std::strerror(errno));

  svcs_.resize(spec_.services.size());
  std::string order;
  for (std::size_t i = 0; i < svcs_.size(); ++i) {
    svcs_[i].spec = &spec_.services[i];
    open_socket(svcs_[i]);
    order += (order.empty() ? "" : ", ") + spec_.services[i].name;
  }
  log_launch("launch " + spec_.file.string() + ", instance " + spec_.instance + ": " + order +
             "; logs in " + spec_.log_dir.string());

  bool any_failed = false;
  bool by_signal = false;
  while (true) {
    if (!shutting_down_) {
      for (auto& s : svcs_) {
        if (s.state != State::kInactive) continue;
        bool dep_failed = false;
        const bool up = deps_up(s, &dep_failed);
        if (dep_failed)
          set_state(s, State::kFailed, "a service it requires failed or ended");
        else if (up)
          start(s);
      }
      const bool all_up = std::all_of(svcs_.begin(), svcs_.end(),
                                      [](const Service& s) { return s.state == State::kRunning; });
      if (all_up && !all_ready_sent_) {
        all_ready_sent_ = true;
        log_launch("all services up");
        notify::ready("all " + std::to_string(svcs_.size()) + " services up");
      }
    } else {
      step_shutdown();
    }
    if (all_settled()) break;

    TimePoint next = kNever;
    for (const auto& s : svcs_) {
      if (s.pid > 0)
        next = std::min(
            {next, s.ready_deadline, s.watchdog_deadline, s.sigkilled ? kNever : s.kill_deadline});
      if (s.state == State::kAutoRestart) next = std::min(next, s.restart_at);
    }
    int timeout_ms = -1;
    if (next != kNever) {
      const auto d =
          std::chrono::duration_cast<std::chrono::milliseconds>(next - Clock::now()).count() + 1;
      timeout_ms = static_cast<int>(std::clamp<long long>(d, 0, 60000));
    }
    std::vector<pollfd> pfds;
    pfds.push_back({sfd_, POLLIN, 0});
    for (const auto& s : svcs_) pfds.push_back({s.notify_fd, POLLIN, 0});
    const int pr = ::poll(pfds.data(), pfds.size(), timeout_ms);
    if (pr < 0 && errno != EINTR)
      throw std::runtime_error(std::string("poll: ") + std::strerror(errno));
    // Notify messages first: a READY=1 or a last ping sent just before an exit counts.
    for (std::size_t i = 0; i < svcs_.size(); ++i) {
      if (pfds[i + 1].revents & POLLIN) on_notify(svcs_[i]);
    }
    if (pfds[0].revents & POLLIN) {
      signalfd_siginfo si{};
      while (::read(sfd_, &si, sizeof si) == static_cast<ssize_t>(sizeof si)) {
        if (si.ssi_signo == SIGCHLD) continue;
        if (!shutting_down_) {
          log_launch(std::string("SIG") + sigabbrev_np(static_cast<int>(si.ssi_signo)) +
                     ": stopping all services in reverse order (again: kill them all)");
          notify::stopping("stopping");
          shutting_down_ = true;
          by_signal = true;
        } else {
          // A second stop signal: no more waiting for orderly stops.
          log_launch(std::string("SIG") + sigabbrev_np(static_cast<int>(si.ssi_signo)) +
                     " again: SIGKILL to every service");
          for (auto& o : svcs_) {
            if (o.pid > 0) {
              o.stop_requested = true;
              o.sigkilled = true;
              ::kill(-o.pid, SIGKILL);
              ::kill(o.pid, SIGKILL);
            }
          }
        }
      }
      int status = 0;
      pid_t pid;
      while ((pid = ::waitpid(-1, &status, WNOHANG)) > 0) {
        if (Service* s = by_pid(pid)) {
          // Read what it sent before dying (a final STOPPING=1, a last status).
          on_notify(*s);
          on_exit(*s, status);
        }
      }
    }
    on_timers(Clock::now());
  }
  for (auto& s : svcs_) {
    if (s.state == State::kFailed) any_failed = true;
    ::close(s.notify_fd);
    ::unlink(s.notify_path.c_str());
  }
  log_launch(std::string("all services stopped") + (any_failed ? " (some failed)" : ""));
  ::close(sfd_);
  if (by_signal) return any_failed ? 1 : 0;
  return any_failed ? 1 : 0;
}

}  // namespace

int supervise(const LaunchSpec& spec, const SupervisorOptions& opt) {
  Supervisor s(spec, opt);
  return s.run();
}

}  // namespace drivesim::launch
