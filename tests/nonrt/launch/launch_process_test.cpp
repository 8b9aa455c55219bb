// `drivesim launch` with real services: the core (notify, watchdog) and the live audio system
// (requires the core). The core SIGSTOPped: its pings stop, the launcher kills it (SIGABRT,
// then SIGKILL) and restarts it; SIGTERM stops both in reverse order; a bad launch file is
// refused naming file, line and field; a crashing service runs into its start limit. The
// launcher's timestamped state lines are what is checked (events and their order, never times).

#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <thread>

namespace {

namespace fs = std::filesystem;
using namespace std::chrono;

const std::string kBin = DRIVESIM_BIN_DIR;
const std::string kSrc = DRIVESIM_SOURCE_DIR;

std::string slurp(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

class Launcher {
 public:
  explicit Launcher(const std::string& tag) {
    char t[] = "/tmp/drivesim-launch-test.XXXXXX";
    dir_ = ::mkdtemp(t);
    fs::create_directories(dir_ / "config/launch");
    instance_ = "lt" + tag + std::to_string(::getpid());
  }
  ~Launcher() {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
    ::shm_unlink(("/drivesim." + instance_ + ".core").c_str());
    if (!::testing::Test::HasFailure())
      fs::remove_all(dir_);
    else
      std::printf("kept %s for inspection\n", dir_.c_str());
  }
  fs::path file() const { return dir_ / "config/launch/test.toml"; }
  fs::path out() const { return dir_ / "launch.out"; }
  fs::path logs() const { return dir_ / "log"; }
  const std::string& instance() const { return instance_; }
  void write(const std::string& text) { std::ofstream(file()) << text; }

  void start() {
    pid_ = ::fork();
    if (pid_ == 0) {
      const int fd = ::open(out().c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      ::dup2(fd, 1);
      ::dup2(fd, 2);
      ::execl((kBin + "/drivesim-launch").c_str(), "drivesim-launch", "--instance",
              instance_.c_str(), "--log-dir", logs().c_str(), file().c_str(),
              static_cast<char*>(nullptr));
      ::_exit(127);
    }
  }
  // Waits (bounded) for a line matching re after position *from; returns its match.
  std::optional<std::smatch> await(const std::string& re, std::size_t* from,
                                   seconds bound = seconds(60)) {
    const std::regex r(re);
    const auto until = steady_clock::now() + bound;
    while (steady_clock::now() < until) {
      text_ = slurp(out());
      std::istringstream is(text_.substr(std::min(*from, text_.size())));
      std::size_t pos = *from;
      for (std::string line; std::getline(is, line);) {
        pos += line.size() + 1;
        std::smatch m;
        if (std::regex_search(line, m, r)) {
          *from = pos;
          lines_.push_back(line);
          matched_ = line;
          std::smatch keep;
          std::regex_search(matched_, keep, r);
          return keep;
        }
      }
      std::this_thread::sleep_for(milliseconds(50));
    }
    return std::nullopt;
  }
  std::string text() { return slurp(out()); }
  void signal(int sig) { ::kill(pid_, sig); }
  std::optional<int> wait_exit(seconds bound) {
    const auto until = steady_clock::now() + bound;
    while (steady_clock::now() < until) {
      int st;
      if (::waitpid(pid_, &st, WNOHANG) == pid_) {
        pid_ = 0;
        return st;
      }
      std::this_thread::sleep_for(milliseconds(20));
    }
    return std::nullopt;
  }

 private:
  fs::path dir_;
  std::string instance_;
  pid_t pid_ = 0;
  std::string text_, matched_;
  std::vector<std::string> lines_;
};

TEST(Launch, StoppedCoreIsKilledByTheWatchdogAndRestartedThenAllStopInReverseOrder) {
  for (const char* p : {"drivesim-launch", "drivesim-core", "drivesim-audio"}) {
    if (!fs::exists(kBin + "/" + p)) GTEST_SKIP() << p << " not built";
  }
  Launcher l("wd");
  l.write(R"(
[launch]
stop_timeout_s = 1

[service.core]
command = [")" +
          kBin + R"(/drivesim-core", "--config", ")" + kSrc + R"(/config/rig.toml",
           "--instance", "${instance}", "--cpu", "-1"]
type = "notify"
watchdog_s = 1
ready_timeout_s = 30
restart = "on-failure"
restart_delay_s = 0.5

[service.audio]
command = [")" +
          kBin + R"(/drivesim-audio", "--live", "--instance", "${instance}", "--wait", "30",
           "--out", "${log_dir}/audio.wav", "--quiet"]
requires = ["core"]
restart = "always"
restart_delay_s = 0.5
start_limit_burst = 20
)");
  l.start();
  std::size_t at = 0;
  auto started = l.await(R"(core: inactive -> starting \(pid (\d+), start 1\))", &at);
  ASSERT_TRUE(started) << l.text();
  const pid_t core1 = std::stoi((*started)[1]);
  ASSERT_TRUE(l.await(R"(core: starting -> running \(READY=1\))", &at)) << l.text();
  // The audio system starts only once the core is ready (it requires the core).
  std::size_t audio_at = at;
  ASSERT_TRUE(l.await(R"(audio: inactive -> starting)", &audio_at)) << l.text();
  ASSERT_TRUE(l.await(R"(all services up)", &at)) << l.text();
  const std::string before = l.text();
  EXPECT_LT(before.find("core: starting -> running (READY=1)"),
            before.find("audio: inactive -> starting"));

  // Stop the core: no more pings; the launcher's watchdog kills it and restarts it.
  ASSERT_EQ(::kill(core1, SIGSTOP), 0);
  ASSERT_TRUE(l.await(
      R"(core: running -> stopping \(watchdog timeout: no WATCHDOG=1 for 1 s .*sending SIGABRT\))",
      &at))
      << l.text();
  ASSERT_TRUE(l.await(R"(core: still running .* sending SIGKILL)", &at)) << l.text();
  ASSERT_TRUE(l.await(
      R"(core: stopping -> auto-restart \(failed: watchdog timeout.*killed by SIGKILL; restart in 0.5 s)",
      &at))
      << l.text();
  auto restarted = l.await(R"(core: auto-restart -> starting \(pid (\d+), start 2\))", &at);
  ASSERT_TRUE(restarted) << l.text();
  EXPECT_NE(std::stoi((*restarted)[1]), core1);
  ASSERT_TRUE(l.await(R"(core: starting -> running \(READY=1\))", &at)) << l.text();

  // SIGTERM: audio first (it was started after the core), then the core; exit 0.
  std::this_thread::sleep_for(milliseconds(500));
  l.signal(SIGTERM);
  ASSERT_TRUE(l.await(R"(SIGTERM: stopping all services in reverse order)", &at)) << l.text();
  const auto st = l.wait_exit(seconds(30));
  ASSERT_TRUE(st) << l.text();
  EXPECT_TRUE(WIFEXITED(*st) && WEXITSTATUS(*st) == 0) << l.text();
  const std::string all = l.text();
  const std::string tail = all.substr(all.find("SIGTERM: stopping"));
  const auto audio_stop = tail.find("audio: ");
  const auto core_stop = tail.find("core: running -> stopping (stop requested");
  ASSERT_NE(core_stop, std::string::npos) << all;
  ASSERT_NE(audio_stop, std::string::npos) << all;
  EXPECT_LT(audio_stop, core_stop) << all;
  EXPECT_NE(tail.find("all services stopped"), std::string::npos) << all;
  // Timestamps on every state line, logs in the folder.
  EXPECT_TRUE(
      std::regex_search(all, std::regex(R"(\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z core: )")));
  EXPECT_NE(slurp(l.logs() / "core.log").find("---- "), std::string::npos);
  EXPECT_NE(slurp(l.logs() / "core.log").find("start 2"), std::string::npos);
  EXPECT_TRUE(fs::exists(l.logs() / "audio.log"));
  EXPECT_NE(slurp(l.logs() / "launch.log").find("watchdog timeout"), std::string::npos);
  std::printf("%s", tail.c_str());
}

TEST(Launch, CrashingServiceRunsIntoItsStartLimit) {
  Launcher l("sl");
  l.write(R"(
[service.crash]
command = ["/bin/sh", "-c", "exit 3"]
restart = "always"
restart_delay_s = 0
start_limit_burst = 3
start_limit_interval_s = 60
)");
  l.start();
  const auto st = l.wait_exit(seconds(30));
  ASSERT_TRUE(st) << l.text();
  EXPECT_TRUE(WIFEXITED(*st) && WEXITSTATUS(*st) == 1) << l.text();
  const std::string t = l.text();
  EXPECT_NE(t.find("start 3)"), std::string::npos) << t;
  EXPECT_EQ(t.find("start 4)"), std::string::npos) << t;
  EXPECT_NE(t.find("failed: exit status 3; restart in 0 s"), std::string::npos) << t;
  EXPECT_NE(t.find("crash: auto-restart -> failed (start limit hit: 3 starts within 60 s)"),
            std::string::npos)
      << t;
}

TEST(Launch, BadLaunchFileIsRefusedNamingFileLineAndField) {
  Launcher l("bad");
  l.write(
      "[service.core]\ncommand = [\"/bin/true\"]\ntype = \"notify\"\nrestart = \"sometimes\"\n");
  l.start();
  const auto st = l.wait_exit(seconds(30));
  ASSERT_TRUE(st);
  EXPECT_TRUE(WIFEXITED(*st) && WEXITSTATUS(*st) == 2);
  const std::string t = l.text();
  EXPECT_NE(t.find("test.toml:4:"), std::string::npos) << t;
  EXPECT_NE(t.find("service.core.restart"), std::string::npos) << t;
  EXPECT_NE(t.find("sometimes"), std::string::npos) << t;
  std::printf("%s", t.c_str());
}

TEST(Launch, ServiceWithoutReadyIsKilledAtItsStartTimeout) {
  Launcher l("rt");
  l.write(R"(
[service.silent]
command = ["/bin/sleep", "60"]
type = "notify"
ready_timeout_s = 0.5
restart = "no"
stop_timeout_s = 1
)");
  l.start();
  const auto st = l.wait_exit(seconds(30));
  ASSERT_TRUE(st) << l.text();
  EXPECT_TRUE(WIFEXITED(*st) && WEXITSTATUS(*st) == 1) << l.text();
  const std::string t = l.text();
  EXPECT_NE(t.find("silent: starting -> stopping (no READY=1 within 0.5 s, sending SIGTERM)"),
            std::string::npos)
      << t;
  EXPECT_NE(
      t.find("silent: stopping -> failed (failed: no READY=1 within 0.5 s, killed by SIGTERM)"),
      std::string::npos)
      << t;
}

}  // namespace

namespace {

// A service that fails for good (restart = "no") takes down the start of those that require it,
// but not of those only ordered after it.
TEST(Launch, RequiredServiceFailingForGoodFailsItsDependants) {
  Launcher l("dep");
  l.write(R"(
[service.base]
command = ["/bin/sh", "-c", "exit 1"]
type = "notify"
restart = "no"

[service.needs]
command = ["/bin/sleep", "60"]
requires = ["base"]

[service.orders]
command = ["/bin/sh", "-c", "exit 0"]
after = ["base"]
restart = "no"
)");
  l.start();
  const auto st = l.wait_exit(seconds(30));
  ASSERT_TRUE(st) << l.text();
  EXPECT_TRUE(WIFEXITED(*st) && WEXITSTATUS(*st) == 1) << l.text();
  const std::string t = l.text();
  EXPECT_NE(t.find("base: starting -> failed (failed: exit status 1)"), std::string::npos) << t;
  EXPECT_NE(t.find("needs: inactive -> failed (a service it requires failed or ended)"),
            std::string::npos)
      << t;
  EXPECT_EQ(t.find("needs: inactive -> starting"), std::string::npos) << t;
  // Ordering only: it starts once base has ended, and its clean exit is "exited".
  EXPECT_NE(t.find("orders: inactive -> starting"), std::string::npos) << t;
  EXPECT_NE(t.find("orders: running -> exited (exit status 0)"), std::string::npos) << t;
}

}  // namespace

namespace {

// A service that ignores SIGTERM holds the orderly stop for its stop timeout (60 s here); a
// second SIGTERM to the launcher kills it at once.
TEST(Launch, SecondStopSignalKillsWhatIgnoresTheFirst) {
  Launcher l("kill");
  l.write(R"(
[service.stubborn]
command = ["/bin/sh", "-c", "trap '' TERM; echo up; while :; do sleep 0.05; done"]
stop_timeout_s = 60
)");
  l.start();
  std::size_t at = 0;
  ASSERT_TRUE(l.await(R"(all services up)", &at)) << l.text();
  // Wait until the shell runs its trap (it said so in its log) before the first SIGTERM.
  for (int i = 0; i < 600 && slurp(l.logs() / "stubborn.log").find("up\n") == std::string::npos;
       ++i)
    std::this_thread::sleep_for(milliseconds(50));
  l.signal(SIGTERM);
  ASSERT_TRUE(l.await(R"(stubborn: running -> stopping \(stop requested)", &at)) << l.text();
  l.signal(SIGTERM);
  ASSERT_TRUE(l.await(R"(SIGTERM again: SIGKILL to every service)", &at)) << l.text();
  const auto st = l.wait_exit(seconds(30));  // well inside the 60 s stop timeout
  ASSERT_TRUE(st) << l.text();
  EXPECT_TRUE(WIFEXITED(*st) && WEXITSTATUS(*st) == 0) << l.text();
  EXPECT_NE(l.text().find("stubborn: stopping -> inactive (stopped, killed by SIGKILL)"),
            std::string::npos)
      << l.text();
}

}  // namespace
