#pragma once
// The termios backend: any tty the kernel offers (/dev/ttyS*, /dev/ttyUSB*, /dev/ttyACM*) and
// pseudo-terminals (/dev/pts/*). Opened non-blocking with O_NOCTTY, exclusive (TIOCEXCL), raw
// (cfmakeraw), CLOCAL|CREAD, VMIN = 1, VTIME = 0; I/O waits with poll(). A hang-up (POLLHUP, EIO,
// or end of file) marks the port disconnected. Standard rates only (termios_baud_supported).
// A pseudo-terminal accepts but ignores the line settings (the kernel keeps CS8, no parity).

#include "drivesim/serial/port.hpp"

namespace drivesim::serial {

bool termios_baud_supported(int baud) noexcept;

class TermiosPort final : public Port {
 public:
  TermiosPort() = default;
  ~TermiosPort() override { close(); }

  bool open(const PortSettings& settings, std::string* error) override;
  void close() noexcept override;
  bool is_open() const noexcept override { return fd_ >= 0; }
  bool is_connected() const noexcept override { return fd_ >= 0 && !hung_up_; }
  IoResult read(std::span<std::uint8_t> buf, std::int64_t timeout_ns) noexcept override;
  IoResult write(std::span<const std::uint8_t> data, std::int64_t timeout_ns) noexcept override;
  void flush() noexcept override;
  Backend backend() const noexcept override { return Backend::kTermios; }
  int last_errno() const noexcept override { return errno_; }
  int fd() const noexcept { return fd_; }

 private:
  int fd_ = -1;
  bool hung_up_ = false;
  int errno_ = 0;
};

}  // namespace drivesim::serial
