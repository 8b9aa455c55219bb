#pragma once
// SocketCAN backend (PF_CAN, SOCK_RAW, CAN_RAW) for the rig's CAN adapter: non-blocking socket,
// poll() with a timeout, CAN_RAW_FILTER acceptance filters, CAN_RAW_ERR_FILTER so the controller's
// error frames (bus-off, error passive/warning, protocol errors, lost arbitration, missing ACK,
// restarted) arrive and are decoded into BusStatus, SO_RXQ_OVFL for dropped frames, and kernel
// receive timestamps (SO_TIMESTAMPNS, CLOCK_REALTIME).
//
// Bus-off recovery is the kernel's: configure the interface with `ip link set canX type can
// bitrate 1000000 restart-ms 100` and the controller restarts itself; the CAN_ERR_RESTARTED error
// frame then brings status() back to error-active. While bus-off, send() refuses (kBusOff).
//
// The link: while the interface is down, send() and receive() return kClosed; once it is up
// again the same bus carries traffic (a bounce between two calls is not reported). When the
// interface is removed the kernel unbinds the socket: kClosed from then on, reopen to go on.

#include <memory>
#include <string>
#include <string_view>

#include "drivesim/can/bus.hpp"

namespace drivesim::can {

class SocketCanBus final : public Bus {
 public:
  // Opens `ifname` (e.g. "can0", "vcan0"). Null with `error` set naming the interface and the
  // failing step (no CAN support in the kernel, no such interface, ...). Not rt-safe.
  static std::unique_ptr<SocketCanBus> open(std::string_view ifname, std::string* error);
  ~SocketCanBus() override;

  IoStatus send(const Frame& f) noexcept override;
  IoStatus receive(Frame& out, std::int64_t timeout_ns) noexcept override;
  bool set_filters(std::span<const Filter> filters) noexcept override;
  BusStatus status() const noexcept override { return status_; }
  int fd() const noexcept override { return fd_; }
  int last_errno() const noexcept override { return errno_; }
  const std::string& interface_name() const noexcept { return ifname_; }

 private:
  SocketCanBus(int fd, std::string ifname) : fd_(fd), ifname_(std::move(ifname)) {}
  bool link_up() const noexcept;  // the interface's IFF_UP (one ioctl; error paths only)
  int fd_ = -1;
  std::string ifname_;
  BusStatus status_{};
  std::uint32_t last_overflow_ = 0;  // SO_RXQ_OVFL's running drop count
  int errno_ = 0;
  bool gone_ = false;  // the interface was unregistered (ENODEV): closed for good
};

// Decodes one SocketCAN error frame (can_id with CAN_ERR_FLAG set, data[8] as in
// <linux/can/error.h>) into `status`: counts each error class and follows the controller's
// state (warning, passive, bus-off, restarted → active) and its TEC/REC. Pure; rt-safe.
void apply_error_frame(std::uint32_t can_id, std::span<const std::uint8_t, 8> data,
                       BusStatus& status) noexcept;

// Whether this kernel lets a process create a CAN_RAW socket (false on kernels built without
// CAN, or in containers without the module); `why` gets the reason. Not rt-safe.
bool socketcan_available(std::string* why);

}  // namespace drivesim::can
