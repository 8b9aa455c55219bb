#pragma once
// The far end of a pseudo-terminal, for a simulated device (drivesim-cab-emu): creates a pty,
// holds the master behind the Port interface, and tells the slave's path for the host to open
// (with the termios backend). It keeps a descriptor of the slave open itself, in raw mode, so the
// master never reads EIO while the host has the port closed (a host that disconnects and comes
// back is the normal case, not a hang-up) and nothing is echoed. A pty master cannot be
// reopened: reopen()/open() fail with a message; create() makes a new pty (a new path).

#include <string>

#include "drivesim/serial/port.hpp"

namespace drivesim::serial {

class PtyMaster final : public Port {
 public:
  PtyMaster() = default;
  ~PtyMaster() override { close(); }

  // Creates the pty. False with `error` (posix_openpt/grantpt/unlockpt/open failing). Not rt-safe.
  bool create(std::string* error);
  const std::string& slave_path() const noexcept { return slave_path_; }

  bool open(const PortSettings& settings, std::string* error) override;  // always false
  void close() noexcept override;  // closes both ends: the host sees a hang-up
  bool is_open() const noexcept override { return master_ >= 0; }
  bool is_connected() const noexcept override { return master_ >= 0; }
  IoResult read(std::span<std::uint8_t> buf, std::int64_t timeout_ns) noexcept override;
  IoResult write(std::span<const std::uint8_t> data, std::int64_t timeout_ns) noexcept override;
  void flush() noexcept override;
  Backend backend() const noexcept override { return Backend::kTermios; }
  int last_errno() const noexcept override { return errno_; }

 private:
  int master_ = -1;
  int slave_ = -1;  // held open by us (see above)
  std::string slave_path_;
  int errno_ = 0;
};

}  // namespace drivesim::serial
