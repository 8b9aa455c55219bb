#include "drivesim/serial/termios_port.hpp"

#include <fcntl.h>
#include <poll.h>
#include <sys/ioctl.h>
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

struct BaudEntry {
  int baud;
  speed_t code;
};
constexpr BaudEntry kBauds[] = {
    {1200, B1200},       {2400, B2400},       {4800, B4800},       {9600, B9600},
    {19200, B19200},     {38400, B38400},     {57600, B57600},     {115200, B115200},
    {230400, B230400},   {460800, B460800},   {500000, B500000},   {576000, B576000},
    {921600, B921600},   {1000000, B1000000}, {1152000, B1152000}, {1500000, B1500000},
    {2000000, B2000000}, {2500000, B2500000}, {3000000, B3000000}, {3500000, B3500000},
    {4000000, B4000000},
};

bool baud_code(int baud, speed_t& code) noexcept {
  for (const BaudEntry& b : kBauds)
    if (b.baud == baud) {
      code = b.code;
      return true;
    }
  return false;
}

}  // namespace

bool termios_baud_supported(int baud) noexcept {
  speed_t c;
  return baud_code(baud, c);
}

bool TermiosPort::open(const PortSettings& s, std::string* error) {
  close();
  settings_ = s;
  auto fail = [&](const std::string& what) {
    if (error) *error = "serial port '" + s.path + "' (termios): " + what;
    close();
    return false;
  };
  speed_t speed;
  if (!baud_code(s.baud, speed))
    return fail("baud " + std::to_string(s.baud) + " bit/s is not a standard termios rate");
  if (s.data_bits < 5 || s.data_bits > 8)
    return fail("data_bits " + std::to_string(s.data_bits) + " is not 5 … 8");
  if (s.stop_bits != 1 && s.stop_bits != 2)
    return fail("stop_bits " + std::to_string(s.stop_bits) + " is not 1 or 2");
  fd_ = ::open(s.path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd_ < 0) return fail("open failed: " + errno_text(errno));
  if (!::isatty(fd_)) return fail("not a terminal device");
  if (::ioctl(fd_, TIOCEXCL) < 0) return fail("TIOCEXCL failed: " + errno_text(errno));
  termios t{};
  if (::tcgetattr(fd_, &t) < 0) return fail("tcgetattr failed: " + errno_text(errno));
  ::cfmakeraw(&t);
  t.c_cflag |= CLOCAL | CREAD;
  t.c_cflag &= ~static_cast<tcflag_t>(CSIZE | PARENB | PARODD | CSTOPB | CRTSCTS);
  t.c_cflag |= s.data_bits == 5 ? CS5 : s.data_bits == 6 ? CS6 : s.data_bits == 7 ? CS7 : CS8;
  if (s.parity != Parity::kNone) t.c_cflag |= PARENB | (s.parity == Parity::kOdd ? PARODD : 0);
  if (s.stop_bits == 2) t.c_cflag |= CSTOPB;
  t.c_iflag &= ~static_cast<tcflag_t>(IXON | IXOFF | IXANY);
  if (s.flow == FlowControl::kRtsCts) t.c_cflag |= CRTSCTS;
  if (s.flow == FlowControl::kXonXoff) t.c_iflag |= IXON | IXOFF;
  // VMIN = 1 with O_NONBLOCK: an empty buffer reads as EAGAIN (VMIN = 0 would read as 0, which
  // is indistinguishable from the end of file of a hung-up tty).
  t.c_cc[VMIN] = 1;
  t.c_cc[VTIME] = 0;
  if (::cfsetispeed(&t, speed) < 0 || ::cfsetospeed(&t, speed) < 0)
    return fail("cfsetspeed failed: " + errno_text(errno));
  if (::tcsetattr(fd_, TCSANOW, &t) < 0) return fail("tcsetattr failed: " + errno_text(errno));
  ::tcflush(fd_, TCIOFLUSH);
  hung_up_ = false;
  errno_ = 0;
  return true;
}

void TermiosPort::close() noexcept {
  // Release exclusivity first: it belongs to the tty, and outlives this descriptor when someone
  // else (a pty master's own slave descriptor) keeps the tty open.
  if (fd_ >= 0 && !hung_up_) ::ioctl(fd_, TIOCNXCL);
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  hung_up_ = false;
}

void TermiosPort::flush() noexcept {
  if (fd_ >= 0) ::tcflush(fd_, TCIOFLUSH);
}

IoResult TermiosPort::read(std::span<std::uint8_t> buf, std::int64_t timeout_ns) noexcept {
  if (fd_ < 0) return {IoStatus::kClosed, 0};
  if (hung_up_) return {IoStatus::kDisconnected, 0};
  if (buf.empty()) return {IoStatus::kOk, 0};
  const std::int64_t deadline = monotonic_ns() + (timeout_ns > 0 ? timeout_ns : 0);
  for (;;) {
    const ssize_t n = ::read(fd_, buf.data(), buf.size());
    if (n > 0) return {IoStatus::kOk, static_cast<std::size_t>(n)};
    if (n == 0) {  // end of file: the tty was hung up (vhangup on a USB unplug)
      hung_up_ = true;
      return {IoStatus::kDisconnected, 0};
    }
    errno_ = errno;
    if (errno_ == EINTR) continue;
    if (errno_ == EIO || errno_ == ENXIO || errno_ == ENODEV) {
      hung_up_ = true;
      return {IoStatus::kDisconnected, 0};
    }
    if (errno_ != EAGAIN) return {IoStatus::kError, 0};
    const std::int64_t left = deadline - monotonic_ns();
    if (left <= 0) return {IoStatus::kTimeout, 0};
    pollfd p{fd_, POLLIN, 0};
    const int r = poll_ns(&p, left);
    if (r < 0 && errno != EINTR) {
      errno_ = errno;
      return {IoStatus::kError, 0};
    }
    if (r > 0 && (p.revents & (POLLHUP | POLLERR | POLLNVAL)) && !(p.revents & POLLIN)) {
      hung_up_ = true;
      return {IoStatus::kDisconnected, 0};
    }
  }
}

IoResult TermiosPort::write(std::span<const std::uint8_t> data, std::int64_t timeout_ns) noexcept {
  if (fd_ < 0) return {IoStatus::kClosed, 0};
  if (hung_up_) return {IoStatus::kDisconnected, 0};
  const std::int64_t deadline = monotonic_ns() + (timeout_ns > 0 ? timeout_ns : 0);
  std::size_t done = 0;
  while (done < data.size()) {
    const ssize_t n = ::write(fd_, data.data() + done, data.size() - done);
    if (n > 0) {
      done += static_cast<std::size_t>(n);
      continue;
    }
    errno_ = errno;
    if (n < 0 && errno_ == EINTR) continue;
    if (n < 0 && (errno_ == EIO || errno_ == ENXIO || errno_ == ENODEV || errno_ == EPIPE)) {
      hung_up_ = true;
      return {IoStatus::kDisconnected, done};
    }
    if (n < 0 && errno_ != EAGAIN) return {IoStatus::kError, done};
    const std::int64_t left = deadline - monotonic_ns();
    if (left <= 0) return {IoStatus::kTimeout, done};
    pollfd p{fd_, POLLOUT, 0};
    const int r = poll_ns(&p, left);
    if (r < 0 && errno != EINTR) {
      errno_ = errno;
      return {IoStatus::kError, done};
    }
    if (r > 0 && (p.revents & (POLLHUP | POLLERR | POLLNVAL))) {
      hung_up_ = true;
      return {IoStatus::kDisconnected, done};
    }
  }
  return {IoStatus::kOk, done};
}

}  // namespace drivesim::serial
