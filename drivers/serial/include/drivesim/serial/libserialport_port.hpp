#pragma once
// The libserialport backend, for the rig's USB/RS-232 adapters. Reads with
// sp_blocking_read_next (returns on the first bytes) or sp_nonblocking_read for a zero timeout,
// writes with sp_blocking_write. Any OS failure on an open port (an unplugged adapter gives EIO)
// marks it disconnected. Cannot open pseudo-terminals: use the termios backend for those.

#include "drivesim/serial/port.hpp"

struct sp_port;

namespace drivesim::serial {

class LibserialportPort final : public Port {
 public:
  LibserialportPort() = default;
  ~LibserialportPort() override { close(); }

  bool open(const PortSettings& settings, std::string* error) override;
  void close() noexcept override;
  bool is_open() const noexcept override { return port_ != nullptr; }
  bool is_connected() const noexcept override { return port_ != nullptr && !hung_up_; }
  IoResult read(std::span<std::uint8_t> buf, std::int64_t timeout_ns) noexcept override;
  IoResult write(std::span<const std::uint8_t> data, std::int64_t timeout_ns) noexcept override;
  void flush() noexcept override;
  Backend backend() const noexcept override { return Backend::kLibserialport; }
  int last_errno() const noexcept override { return errno_; }

 private:
  sp_port* port_ = nullptr;
  bool hung_up_ = false;
  int errno_ = 0;
};

}  // namespace drivesim::serial
