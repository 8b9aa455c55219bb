#include "drivesim/serial/pty_master.hpp"

#include <fcntl.h>
#include <poll.h>
#include <stdlib.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace drivesim::serial {

namespace {

std::int64_t monotonic_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

// poll() for up to ns nanoseconds: ppoll, so a timeout is not rounded up to whole milliseconds
// (a 0.2 ms wait must not become 1 ms).
int poll_ns(pollfd* p, std::int64_t ns) noexcept {
  if (ns < 0) ns = 0;
  const timespec ts{static_cast<time_t>(ns / 1'000'000'000), static_cast<long>(ns % 1'000'000'000)};
  return ::ppoll(p, 1, &ts, nullptr);
}

std::string errno_text(int e) {
  return std::string(std::strerror(e)) + " (errno " + std::to_string(e) + ")";
}

}  // namespace

bool PtyMaster::create(std::string* error) {
  close();
  auto fail = [&](const std::string& what) {
    if (error) *error = "pseudo-terminal: " + what + ": " + errno_text(errno);
    close();
    return false;
  };
  master_ = ::posix_openpt(O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (master_ < 0) return fail("posix_openpt failed");
  if (::grantpt(master_) != 0) return fail("grantpt failed");
  if (::unlockpt(master_) != 0) return fail("unlockpt failed");
  char name[128];
  if (::ptsname_r(master_, name, sizeof name) != 0) return fail("ptsname failed");
  slave_path_ = name;
  slave_ = ::open(name, O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (slave_ < 0) return fail("opening " + slave_path_ + " failed");
  termios t{};
  if (::tcgetattr(slave_, &t) != 0) return fail("tcgetattr failed");
  ::cfmakeraw(&t);
  t.c_cflag |= CLOCAL | CREAD;
  if (::tcsetattr(slave_, TCSANOW, &t) != 0) return fail("tcsetattr failed");
  settings_ = PortSettings{slave_path_};
  return true;
}

bool PtyMaster::open(const PortSettings&, std::string* error) {
  if (error) *error = "pseudo-terminal master: cannot be reopened; create() a new one";
  return false;
}

void PtyMaster::close() noexcept {
  if (slave_ >= 0) ::close(slave_);
  if (master_ >= 0) ::close(master_);
  slave_ = master_ = -1;
}

void PtyMaster::flush() noexcept {
  if (slave_ >= 0) ::tcflush(slave_, TCIOFLUSH);
}

IoResult PtyMaster::read(std::span<std::uint8_t> buf, std::int64_t timeout_ns) noexcept {
  if (master_ < 0) return {IoStatus::kClosed, 0};
  if (buf.empty()) return {IoStatus::kOk, 0};
  const std::int64_t deadline = monotonic_ns() + (timeout_ns > 0 ? timeout_ns : 0);
  for (;;) {
    const ssize_t n = ::read(master_, buf.data(), buf.size());
    if (n > 0) return {IoStatus::kOk, static_cast<std::size_t>(n)};
    errno_ = n < 0 ? errno : 0;
    if (n < 0 && errno_ == EINTR) continue;
    if (n < 0 && errno_ != EAGAIN) return {IoStatus::kError, 0};
    const std::int64_t left = deadline - monotonic_ns();
    if (left <= 0) return {IoStatus::kTimeout, 0};
    pollfd p{master_, POLLIN, 0};
    if (poll_ns(&p, left) < 0 && errno != EINTR) {
      errno_ = errno;
      return {IoStatus::kError, 0};
    }
  }
}

IoResult PtyMaster::write(std::span<const std::uint8_t> data, std::int64_t timeout_ns) noexcept {
  if (master_ < 0) return {IoStatus::kClosed, 0};
  const std::int64_t deadline = monotonic_ns() + (timeout_ns > 0 ? timeout_ns : 0);
  std::size_t done = 0;
  while (done < data.size()) {
    const ssize_t n = ::write(master_, data.data() + done, data.size() - done);
    if (n > 0) {
      done += static_cast<std::size_t>(n);
      continue;
    }
    errno_ = errno;
    if (n < 0 && errno_ == EINTR) continue;
    if (n < 0 && errno_ != EAGAIN) return {IoStatus::kError, done};
    const std::int64_t left = deadline - monotonic_ns();
    if (left <= 0) return {IoStatus::kTimeout, done};
    pollfd p{master_, POLLOUT, 0};
    if (poll_ns(&p, left) < 0 && errno != EINTR) {
      errno_ = errno;
      return {IoStatus::kError, done};
    }
  }
  return {IoStatus::kOk, done};
}

}  // namespace drivesim::serial
