// drivesim_notify: the messages as a manager receives them on its socket, and the watchdog
// pinger's rule: pings while the heartbeat advances, none while it stalls. No timing asserted:
// the counts compared are of events, and the waits are bounds.

#include "drivesim/launch/notify.hpp"

#include <gtest/gtest.h>
#include <stdlib.h>

#include <atomic>
#include <thread>

#include "notify_listener.hpp"

namespace {

using namespace std::chrono;
using drivesim::test::NotifyListener;
namespace notify = drivesim::notify;

struct ManagerEnv {
  explicit ManagerEnv(const NotifyListener& nl) { ::setenv("NOTIFY_SOCKET", nl.path().c_str(), 1); }
  ~ManagerEnv() { ::unsetenv("NOTIFY_SOCKET"); }
};

TEST(Notify, NoManagerMeansNoOp) {
  ::unsetenv("NOTIFY_SOCKET");
  ::unsetenv("WATCHDOG_USEC");
  EXPECT_FALSE(notify::manager_present());
  EXPECT_FALSE(notify::ready("x"));
  EXPECT_FALSE(notify::watchdog());
  EXPECT_EQ(notify::watchdog_interval().count(), 0);
  notify::WatchdogPinger p([] { return std::uint64_t{0}; });
  EXPECT_FALSE(p.enabled());
}

TEST(Notify, WatchdogIntervalHonoursWatchdogPid) {
  ::setenv("WATCHDOG_USEC", "250000", 1);
  ::setenv("WATCHDOG_PID", std::to_string(::getpid()).c_str(), 1);
  EXPECT_EQ(notify::watchdog_interval().count(), 250000);
  // Meant for another process (a parent's variables inherited): no watchdog here.
  ::setenv("WATCHDOG_PID", std::to_string(::getpid() + 1).c_str(), 1);
  EXPECT_EQ(notify::watchdog_interval().count(), 0);
  ::unsetenv("WATCHDOG_USEC");
  ::unsetenv("WATCHDOG_PID");
}

TEST(Notify, MessagesReachTheManager) {
  NotifyListener nl;
  ASSERT_TRUE(nl.ok());
  nl.accept_from(::getpid());
  ManagerEnv env(nl);
  EXPECT_TRUE(notify::manager_present());
  ASSERT_TRUE(notify::ready("loop running"));
  auto m = nl.receive(seconds(5));
  ASSERT_TRUE(m);
  EXPECT_TRUE(NotifyListener::has(*m, "READY=1"));
  EXPECT_TRUE(NotifyListener::has(*m, "STATUS=loop running"));
  ASSERT_TRUE(notify::watchdog());
  m = nl.receive(seconds(5));
  ASSERT_TRUE(m);
  EXPECT_TRUE(NotifyListener::has(*m, "WATCHDOG=1"));
  ASSERT_TRUE(notify::stopping());
  m = nl.receive(seconds(5));
  ASSERT_TRUE(m);
  EXPECT_TRUE(NotifyListener::has(*m, "STOPPING=1"));
}

int drain_pings(NotifyListener& nl, milliseconds wait) {
  int n = 0;
  while (auto m = nl.receive(wait)) {
    if (NotifyListener::has(*m, "WATCHDOG=1")) ++n;
  }
  return n;
}

TEST(Notify, PingerPingsOnlyWhileTheHeartbeatAdvances) {
  NotifyListener nl;
  ASSERT_TRUE(nl.ok());
  nl.accept_from(::getpid());
  ManagerEnv env(nl);
  std::atomic<std::uint64_t> ticks{0};
  std::atomic<bool> beating{true}, quit{false};
  std::thread loop([&] {
    while (!quit) {
      if (beating) ticks.fetch_add(1);
      std::this_thread::sleep_for(milliseconds(2));
    }
  });
  notify::WatchdogPinger pinger([&] { return ticks.load(); }, milliseconds(100));
  ASSERT_TRUE(pinger.enabled());

  // Beating: pings come (bounded wait for the first three).
  int got = 0;
  for (int i = 0; i < 100 && got < 3; ++i) {
    auto m = nl.receive(milliseconds(100));
    if (m && NotifyListener::has(*m, "WATCHDOG=1")) ++got;
  }
  EXPECT_EQ(got, 3);

  // Stalled: once the pinger has seen one period without progress, every ping it sent is
  // already queued; after draining them, no more come however long the stall.
  beating = false;
  const std::uint64_t withheld0 = pinger.withheld();
  for (int i = 0; i < 500 && pinger.withheld() == withheld0; ++i)
    std::this_thread::sleep_for(milliseconds(10));
  ASSERT_GT(pinger.withheld(), withheld0);
  drain_pings(nl, milliseconds(0));
  const std::uint64_t sent_before = pinger.pings();
  const int during_stall = drain_pings(nl, milliseconds(600));
  EXPECT_EQ(during_stall, 0);
  EXPECT_EQ(pinger.pings(), sent_before);
  EXPECT_GE(pinger.withheld(), withheld0 + 2);
  std::printf("stall: %d pings in 600 ms, %llu periods withheld\n", during_stall,
              static_cast<unsigned long long>(pinger.withheld()));

  // Beating again: pings resume.
  beating = true;
  got = 0;
  for (int i = 0; i < 100 && got < 1; ++i) {
    auto m = nl.receive(milliseconds(100));
    if (m && NotifyListener::has(*m, "WATCHDOG=1")) ++got;
  }
  EXPECT_EQ(got, 1);
  quit = true;
  loop.join();
}

}  // namespace
