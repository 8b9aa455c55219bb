// The notify/watchdog protocol of drivesim-core against a listener of the test's own on
// $NOTIFY_SOCKET that does what systemd does (notify_listener.hpp): READY=1 once the loop
// ticks, WATCHDOG=1 while it runs, STOPPING=1 on SIGTERM; and a SIGSTOPped core, whose pings
// stop, killed by the watchdog (SIGABRT stays pending on a stopped process, so SIGKILL after the
// stop timeout ends it, as with systemd); a stepped core whose pipeline stalls (heartbeat frozen,
// process running) killed the same way. Timings are printed, never asserted.

#include <gtest/gtest.h>
#include <sys/mman.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "notify_listener.hpp"

namespace {

namespace fs = std::filesystem;
using drivesim::test::NotifyListener;
using namespace std::chrono;
using Clock = steady_clock;

const std::string kBin = DRIVESIM_BIN_DIR;
const std::string kSrc = DRIVESIM_SOURCE_DIR;

std::string instance_name(const char* tag) {
  return std::string("nw") + tag + std::to_string(::getpid());
}

std::string slurp(const std::string& p) {
  std::ifstream f(p);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

std::vector<std::string> live_core(const std::string& inst) {
  // Not pinned (--cpu -1): the test shares this machine's CPUs; RT set-up may be degraded.
  return {kBin + "/drivesim-core",
          "--config",
          kSrc + "/config/rig.toml",
          "--instance",
          inst,
          "--cpu",
          "-1"};
}

// Waits for READY=1, counting any pings before it; false when none came within the bound.
bool await_ready(NotifyListener& nl, std::string* status) {
  const auto until = Clock::now() + seconds(30);
  while (Clock::now() < until) {
    auto m = nl.receive(milliseconds(500));
    if (!m) continue;
    for (const auto& l : *m) {
      if (l.rfind("STATUS=", 0) == 0) *status = l.substr(7);
    }
    if (NotifyListener::has(*m, "READY=1")) return true;
  }
  return false;
}

TEST(SystemdNotify, LiveCoreSendsReadyPingsWhileTickingAndStopping) {
  NotifyListener nl;
  ASSERT_TRUE(nl.ok());
  const std::string inst = instance_name("live");
  const std::string log = "/tmp/" + inst + ".log";
  constexpr long kWatchdogUs = 400000;  // pings expected every 200 ms
  nl.spawn(live_core(inst), kWatchdogUs, log);
  std::string status;
  ASSERT_TRUE(await_ready(nl, &status)) << slurp(log);
  std::printf("READY=1, STATUS=%s\n", status.c_str());

  // Two seconds of pings: the intervals are printed against the expected half interval.
  std::vector<double> gaps_ms;
  auto last = Clock::now();
  const auto until = last + seconds(2);
  while (Clock::now() < until) {
    auto m = nl.receive(duration_cast<milliseconds>(until - Clock::now()));
    if (m && NotifyListener::has(*m, "WATCHDOG=1")) {
      const auto now = Clock::now();
      gaps_ms.push_back(duration<double, std::milli>(now - last).count());
      last = now;
    }
  }
  ASSERT_FALSE(gaps_ms.empty()) << "no WATCHDOG=1 in 2 s with WATCHDOG_USEC=" << kWatchdogUs << "\n"
                                << slurp(log);
  double sum = 0, mx = 0;
  for (std::size_t i = 1; i < gaps_ms.size(); ++i) {
    sum += gaps_ms[i];
    mx = std::max(mx, gaps_ms[i]);
  }
  if (gaps_ms.size() > 1) {
    std::printf(
        "%zu pings in 2 s; interval mean %.1f ms, max %.1f ms (half of WatchdogSec: %.0f ms)\n",
        gaps_ms.size(), sum / static_cast<double>(gaps_ms.size() - 1), mx, kWatchdogUs / 2000.0);
  }

  ::kill(nl.pid(), SIGTERM);
  bool stopping = false;
  const auto stop_until = Clock::now() + seconds(10);
  while (!stopping && Clock::now() < stop_until) {
    auto m = nl.receive(milliseconds(200));
    if (m && NotifyListener::has(*m, "STOPPING=1")) stopping = true;
  }
  EXPECT_TRUE(stopping) << "no STOPPING=1 after SIGTERM\n" << slurp(log);
  const auto st = nl.wait_exit(seconds(10));
  ASSERT_TRUE(st.has_value()) << "the core did not exit on SIGTERM";
  EXPECT_TRUE(WIFEXITED(*st) && WEXITSTATUS(*st) == 0) << slurp(log);
  fs::remove(log);
}

TEST(SystemdNotify, StoppedCoreWhosePingsStopIsKilledByTheWatchdog) {
  NotifyListener nl;
  ASSERT_TRUE(nl.ok());
  const std::string inst = instance_name("stop");
  const std::string log = "/tmp/" + inst + ".log";
  constexpr long kWatchdogUs = 500000;
  constexpr auto kStopTimeout = milliseconds(1000);  // TimeoutAbortSec=
  nl.spawn(live_core(inst), kWatchdogUs, log);
  std::string status;
  ASSERT_TRUE(await_ready(nl, &status)) << slurp(log);
  // It pings while running …
  int pings = 0;
  for (int i = 0; i < 20 && pings < 3; ++i) {
    auto m = nl.receive(milliseconds(500));
    if (m && NotifyListener::has(*m, "WATCHDOG=1")) ++pings;
  }
  ASSERT_GE(pings, 3) << slurp(log);

  // … and not once stopped: the listener's watchdog runs out and it kills as systemd does.
  ::kill(nl.pid(), SIGSTOP);
  const auto stopped_at = Clock::now();
  auto deadline = stopped_at + microseconds(kWatchdogUs);
  int late_pings = 0;
  while (Clock::now() < deadline) {
    auto m = nl.receive(duration_cast<milliseconds>(deadline - Clock::now()) + milliseconds(1));
    if (m && NotifyListener::has(*m, "WATCHDOG=1")) {
      // A datagram already queued before SIGSTOP took effect: re-arm, as systemd would.
      ++late_pings;
      deadline = Clock::now() + microseconds(kWatchdogUs);
      ASSERT_LT(late_pings, 3) << "a SIGSTOPped core kept pinging";
    }
  }
  const auto expired_at = Clock::now();
  ::kill(nl.pid(), SIGABRT);
  auto st = nl.wait_exit(kStopTimeout);
  EXPECT_FALSE(st.has_value()) << "a stopped process cannot act on SIGABRT";
  if (!st) {
    ::kill(nl.pid(), SIGKILL);
    st = nl.wait_exit(seconds(10));
  }
  ASSERT_TRUE(st.has_value());
  EXPECT_TRUE(WIFSIGNALED(*st) && WTERMSIG(*st) == SIGKILL);
  std::printf(
      "SIGSTOP → watchdog expiry %.0f ms (WatchdogSec %.0f ms, %d ping(s) already queued), then "
      "SIGABRT, SIGKILL after %lld ms\n",
      duration<double, std::milli>(expired_at - stopped_at).count(), kWatchdogUs / 1000.0,
      late_pings, static_cast<long long>(kStopTimeout.count()));
  // The killed core's segment is left behind; a restart would replace it as stale.
  ::shm_unlink(("/drivesim." + inst + ".core").c_str());
  fs::remove(log);
}

TEST(SystemdNotify, SteppedCoreSendsReadyThenStopping) {
  NotifyListener nl;
  ASSERT_TRUE(nl.ok());
  const std::string inst = instance_name("step");
  const std::string log = "/tmp/" + inst + ".log";
  nl.spawn({kBin + "/drivesim-core", "--config", kSrc + "/config/rig.toml", "--instance", inst,
            "--stepped", "--scenario", kSrc + "/config/scenarios/step_steer.toml", "--duration",
            "20", "--quiet"},
           100000, log);
  std::vector<std::string> order;
  int pings = 0;
  const auto until = Clock::now() + seconds(120);
  while (Clock::now() < until) {
    auto m = nl.receive(milliseconds(200));
    if (m) {
      for (const auto& l : *m) {
        if (l == "WATCHDOG=1")
          ++pings;
        else if (l == "READY=1" || l == "STOPPING=1")
          order.push_back(l);
      }
    }
    if (!order.empty() && order.back() == "STOPPING=1") break;
  }
  const auto st = nl.wait_exit(seconds(30));
  ASSERT_TRUE(st.has_value());
  EXPECT_TRUE(WIFEXITED(*st) && WEXITSTATUS(*st) == 0) << slurp(log);
  ASSERT_EQ(order.size(), 2u) << slurp(log);
  EXPECT_EQ(order[0], "READY=1");
  EXPECT_EQ(order[1], "STOPPING=1");
  std::printf("stepped run: READY=1, %d WATCHDOG=1 while the batch ticked, STOPPING=1\n", pings);
  fs::remove(log);
}

// Alive but not working: a stepped run with --fault core-stall freezes the pipeline's heartbeat
// while the batch (and the process) goes on. The pings stop all the same, the watchdog expires
// while the core still runs, and SIGABRT (not stopped, it acts on it) ends it.
TEST(SystemdNotify, SteppedCoreWhosePipelineStallsIsKilledWhileStillRunning) {
  NotifyListener nl;
  ASSERT_TRUE(nl.ok());
  const std::string inst = instance_name("stall");
  const std::string log = "/tmp/" + inst + ".log";
  constexpr long kWatchdogUs = 200000;
  // 600 s simulated: seconds of wall clock after the stall at 1 s, far more than WatchdogSec.
  nl.spawn({kBin + "/drivesim-core", "--config", kSrc + "/config/rig.toml", "--instance", inst,
            "--stepped", "--scenario", kSrc + "/config/scenarios/step_steer.toml", "--duration",
            "600", "--fault", "core-stall@1", "--quiet"},
           kWatchdogUs, log);
  std::string status;
  ASSERT_TRUE(await_ready(nl, &status)) << slurp(log);
  int pings = 0;
  auto deadline = Clock::now() + microseconds(kWatchdogUs);
  const auto bound = Clock::now() + seconds(120);
  while (Clock::now() < deadline && Clock::now() < bound) {
    auto m = nl.receive(duration_cast<milliseconds>(deadline - Clock::now()) + milliseconds(1));
    if (m && NotifyListener::has(*m, "WATCHDOG=1")) {
      ++pings;
      deadline = Clock::now() + microseconds(kWatchdogUs);
    }
    ASSERT_FALSE(m && NotifyListener::has(*m, "STOPPING=1"))
        << "the batch ended before the watchdog expired\n"
        << slurp(log);
  }
  ASSERT_LT(Clock::now(), bound) << "pings never stopped";
  // Expired: the core is still running (not exited, not stopped).
  int st = 0;
  ASSERT_EQ(::waitpid(nl.pid(), &st, WNOHANG), 0) << "the core exited before the watchdog expired";
  ::kill(nl.pid(), SIGABRT);
  auto ended = nl.wait_exit(seconds(10));
  ASSERT_TRUE(ended.has_value());
  EXPECT_TRUE(WIFSIGNALED(*ended) && WTERMSIG(*ended) == SIGABRT);
  std::printf(
      "core-stall@1 s: %d pings (heartbeat advancing), then none for %.0f ms while the "
      "batch ran on: SIGABRT\n",
      pings, kWatchdogUs / 1000.0);
  ::shm_unlink(("/drivesim." + inst + ".core").c_str());
  fs::remove(log);
}

TEST(SystemdNotify, CoreWithoutManagerRunsAsBefore) {
  // No $NOTIFY_SOCKET: the notify calls are no-ops and the stepped run is unchanged.
  const std::string inst = instance_name("none");
  const std::string cmd = "env -u NOTIFY_SOCKET -u WATCHDOG_USEC " + kBin +
                          "/drivesim-core --config " + kSrc + "/config/rig.toml --instance " +
                          inst + " --stepped --scenario " + kSrc +
                          "/config/scenarios/step_steer.toml --duration 1 --quiet";
  EXPECT_EQ(std::system(cmd.c_str()), 0);
}

}  // namespace
