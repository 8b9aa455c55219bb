#include "drivesim/launch/notify.hpp"

#include <pthread.h>
#include <sched.h>
#include <systemd/sd-daemon.h>

#include <atomic>
#include <condition_variable>
#include <cstdlib>
#include <mutex>
#include <system_error>

namespace drivesim::notify {

namespace {
constexpr std::size_t kStackBytes = 128 * 1024;
bool send(const std::string& msg) { return sd_notify(0, msg.c_str()) > 0; }
std::string with_status(std::string head, const std::string& status) {
  if (!status.empty()) head += "\nSTATUS=" + status;
  return head;
}
}  // namespace

bool manager_present() {
  const char* s = std::getenv("NOTIFY_SOCKET");
  return s && *s;
}

bool ready(const std::string& st) { return send(with_status("READY=1", st)); }
bool status(const std::string& text) { return send("STATUS=" + text); }
bool stopping(const std::string& st) { return send(with_status("STOPPING=1", st)); }
bool watchdog() { return send("WATCHDOG=1"); }

std::chrono::microseconds watchdog_interval() {
  uint64_t usec = 0;
  if (sd_watchdog_enabled(0, &usec) <= 0) return std::chrono::microseconds(0);
  return std::chrono::microseconds(static_cast<std::int64_t>(usec));
}

struct WatchdogPinger::Shared {
  std::mutex m;
  std::condition_variable cv;
  bool stop = false;
  std::atomic<std::uint64_t> pings{0}, withheld{0};
};

WatchdogPinger::WatchdogPinger(Heartbeat heartbeat, std::chrono::microseconds interval)
    : heartbeat_(std::move(heartbeat)), interval_(interval), shared_(new Shared) {
  if (!enabled()) return;
  // A small stack: under mlockall(MCL_FUTURE) (the core, the DAQ link) a thread's whole stack is
  // locked and resident, and the default would be 8 MiB for a loop that needs a few KiB.
  pthread_attr_t attr;
  pthread_attr_init(&attr);
  pthread_attr_setstacksize(&attr, kStackBytes);
  const int e = pthread_create(&thread_, &attr, &WatchdogPinger::entry, this);
  pthread_attr_destroy(&attr);
  started_ = e == 0;
  if (!started_) {
    delete shared_;
    throw std::system_error(e, std::generic_category(), "watchdog pinger thread");
  }
}

void* WatchdogPinger::entry(void* self) {
  static_cast<WatchdogPinger*>(self)->run();
  return nullptr;
}

WatchdogPinger::~WatchdogPinger() {
  {
    std::lock_guard<std::mutex> lk(shared_->m);
    shared_->stop = true;
  }
  shared_->cv.notify_all();
  if (started_) pthread_join(thread_, nullptr);
  delete shared_;
}

std::uint64_t WatchdogPinger::pings() const { return shared_->pings.load(); }
std::uint64_t WatchdogPinger::withheld() const { return shared_->withheld.load(); }

void WatchdogPinger::run() {
  // Half the interval, as sd_watchdog_enabled(3) advises: one late ping is not yet a kill.
  // A time-sharing thread even when created by a SCHED_FIFO thread (drivesim-daq's loop runs
  // on its main thread): the pings must never compete with real-time work.
  sched_param sp{};
  pthread_setschedparam(pthread_self(), SCHED_OTHER, &sp);
  const auto half = interval_ / 2;
  std::uint64_t last = heartbeat_();
  auto next = std::chrono::steady_clock::now();
  std::unique_lock<std::mutex> lk(shared_->m);
  while (!shared_->stop) {
    // The first ping goes out at once only if the heartbeat already moved; afterwards one per
    // half interval, each only when the heartbeat advanced since the previous check.
    next += half;
    if (shared_->cv.wait_until(lk, next, [this] { return shared_->stop; })) break;
    const std::uint64_t now = heartbeat_();
    if (now != last) {
      last = now;
      if (watchdog()) shared_->pings.fetch_add(1);
    } else {
      shared_->withheld.fetch_add(1);
    }
  }
}

}  // namespace drivesim::notify
