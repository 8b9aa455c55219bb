#pragma once
// Test support: the service manager's side of sd_notify(3), as systemd does it. A Unix datagram
// socket of the test's own, handed to a child as $NOTIFY_SOCKET with $WATCHDOG_USEC and
// $WATCHDOG_PID, that reads the child's READY=1 / WATCHDOG=1 / STOPPING=1 / STATUS= messages
// (only from its pid, NotifyAccess=main) and kills it as systemd would when its pings stop:
// SIGABRT (WatchdogSignal=), then SIGKILL after the stop timeout.

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

namespace drivesim::test {

class NotifyListener {
 public:
  using Clock = std::chrono::steady_clock;

  NotifyListener() {
    char tmpl[] = "/tmp/drivesim-notify-test.XXXXXX";
    dir_ = ::mkdtemp(tmpl);
    path_ = dir_ + "/notify";
    fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::strcpy(a.sun_path, path_.c_str());
    ok_ = fd_ >= 0 && ::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
    const int one = 1;
    ::setsockopt(fd_, SOL_SOCKET, SO_PASSCRED, &one, sizeof one);
  }
  ~NotifyListener() {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
    ::close(fd_);
    std::filesystem::remove_all(dir_);
  }
  bool ok() const { return ok_; }
  pid_t pid() const { return pid_; }
  const std::string& path() const { return path_; }
  // Listen to another process than a spawned child (a test sending from its own process).
  void accept_from(pid_t p) { accept_ = p; }

  // Starts argv with the notify environment (watchdog_us 0: no watchdog), output to log.
  pid_t spawn(const std::vector<std::string>& argv, long watchdog_us, const std::string& log) {
    pid_ = ::fork();
    if (pid_ == 0) {
      const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      ::dup2(fd, 1);
      ::dup2(fd, 2);
      const rlimit no_core{0, 0};  // the watchdog's SIGABRT would dump core
      ::setrlimit(RLIMIT_CORE, &no_core);
      ::setenv("NOTIFY_SOCKET", path_.c_str(), 1);
      if (watchdog_us > 0) {
        ::setenv("WATCHDOG_USEC", std::to_string(watchdog_us).c_str(), 1);
        ::setenv("WATCHDOG_PID", std::to_string(::getpid()).c_str(), 1);
      }
      std::vector<char*> a;
      for (const auto& s : argv) a.push_back(const_cast<char*>(s.c_str()));
      a.push_back(nullptr);
      ::execv(a[0], a.data());
      ::_exit(127);
    }
    return pid_;
  }

  // The next message's lines from the child within timeout (nullopt: none came).
  std::optional<std::vector<std::string>> receive(std::chrono::milliseconds timeout) {
    const auto until = Clock::now() + timeout;
    for (;;) {
      const auto left =
          std::chrono::duration_cast<std::chrono::milliseconds>(until - Clock::now()).count();
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, static_cast<int>(std::max<long long>(left, 0))) <= 0) {
        if (left <= 0) return std::nullopt;
        continue;
      }
      char buf[4096];
      char ctrl[CMSG_SPACE(sizeof(ucred))];
      iovec iov{buf, sizeof buf};
      msghdr mh{};
      mh.msg_iov = &iov;
      mh.msg_iovlen = 1;
      mh.msg_control = ctrl;
      mh.msg_controllen = sizeof ctrl;
      const ssize_t n = ::recvmsg(fd_, &mh, MSG_DONTWAIT);
      if (n < 0) continue;
      pid_t sender = -1;
      for (cmsghdr* c = CMSG_FIRSTHDR(&mh); c; c = CMSG_NXTHDR(&mh, c)) {
        if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SCM_CREDENTIALS) {
          ucred cr{};
          std::memcpy(&cr, CMSG_DATA(c), sizeof cr);
          sender = cr.pid;
        }
      }
      if (sender != (accept_ ? accept_ : pid_)) continue;  // NotifyAccess=main
      std::vector<std::string> lines;
      std::istringstream is(std::string(buf, static_cast<std::size_t>(n)));
      for (std::string l; std::getline(is, l);) lines.push_back(l);
      return lines;
    }
  }

  static bool has(const std::vector<std::string>& lines, const std::string& l) {
    for (const auto& x : lines) {
      if (x == l) return true;
    }
    return false;
  }

  // The child's wait status once it exits within timeout (nullopt: still running).
  std::optional<int> wait_exit(std::chrono::milliseconds timeout) {
    const auto until = Clock::now() + timeout;
    while (Clock::now() < until) {
      int st = 0;
      if (::waitpid(pid_, &st, WNOHANG) == pid_) {
        pid_ = 0;
        return st;
      }
      ::usleep(10000);
    }
    return std::nullopt;
  }

 private:
  std::string dir_, path_;
  int fd_ = -1;
  bool ok_ = false;
  pid_t pid_ = 0;
  pid_t accept_ = 0;
};

}  // namespace drivesim::test
