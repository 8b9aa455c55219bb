#pragma once
// The service manager's notify protocol (sd_notify(3)), for systemd and for `drivesim launch`:
// READY=1, STATUS=, STOPPING=1 and WATCHDOG=1 datagrams to $NOTIFY_SOCKET, sent by libsystemd.
// Every call is a no-op returning false when no manager listens (NOTIFY_SOCKET unset), so a
// program run by hand behaves as before. Not rt-safe (a syscall each): call from non-RT threads.

#include <pthread.h>

#include <chrono>
#include <cstdint>
#include <functional>
#include <string>

namespace drivesim::notify {

// True when $NOTIFY_SOCKET names a manager that listens.
bool manager_present();

// READY=1 (with STATUS=status when not empty): start-up is complete.
bool ready(const std::string& status = {});
// STATUS=text: a one-line state shown by `systemctl status` and `drivesim launch`.
bool status(const std::string& text);
// STOPPING=1 (with STATUS=): the program began its shutdown.
bool stopping(const std::string& status = {});
// WATCHDOG=1: keep-alive; the manager kills the service when these stop for WatchdogSec=.
bool watchdog();

// The manager's watchdog interval (sd_watchdog_enabled: $WATCHDOG_USEC, honouring
// $WATCHDOG_PID), or zero when no watchdog is asked for.
std::chrono::microseconds watchdog_interval();

// Pings the watchdog from its own non-RT thread at half the manager's interval, but only while
// `heartbeat` (e.g. the core's tick counter in its segment) has advanced since the previous
// ping: a wedged loop then stops the pings although the process still runs, and the manager
// kills it. One call in main():
//   drivesim::notify::WatchdogPinger pinger([&] { return seg.status.ticks.load(); });
// No thread is started when the manager asked for no watchdog. The destructor stops the thread.
class WatchdogPinger {
 public:
  using Heartbeat = std::function<std::uint64_t()>;
  // interval: the manager's (watchdog_interval()) unless given (tests).
  explicit WatchdogPinger(Heartbeat heartbeat,
                          std::chrono::microseconds interval = watchdog_interval());
  ~WatchdogPinger();
  WatchdogPinger(const WatchdogPinger&) = delete;
  WatchdogPinger& operator=(const WatchdogPinger&) = delete;

  bool enabled() const { return interval_.count() > 0; }
  std::chrono::microseconds interval() const { return interval_; }
  std::uint64_t pings() const;     // WATCHDOG=1 sent
  std::uint64_t withheld() const;  // periods in which the heartbeat did not advance

 private:
  void run();
  static void* entry(void* self);

  Heartbeat heartbeat_;
  std::chrono::microseconds interval_;
  struct Shared;
  Shared* shared_;
  pthread_t thread_{};
  bool started_ = false;
};

}  // namespace drivesim::notify
