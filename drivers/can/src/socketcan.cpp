#include "drivesim/can/socketcan.hpp"

#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <net/if_arp.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <vector>

namespace drivesim::can {

namespace {

std::int64_t monotonic_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

std::string errno_text(int e) {
  return std::string(std::strerror(e)) + " (errno " + std::to_string(e) + ")";
}

constexpr std::size_t kMaxFilters = 64;

}  // namespace

void apply_error_frame(std::uint32_t can_id, std::span<const std::uint8_t, 8> d,
                       BusStatus& s) noexcept {
  ++s.error_frames;
  const std::uint32_t cls = can_id & CAN_ERR_MASK;
  if (cls & CAN_ERR_TX_TIMEOUT) ++s.tx_timeouts;
  if (cls & CAN_ERR_LOSTARB) ++s.arbitration_lost;
  if (cls & CAN_ERR_PROT) ++s.protocol_errors;
  if (cls & CAN_ERR_TRX) ++s.transceiver_errors;
  if (cls & CAN_ERR_ACK) ++s.ack_errors;
  if (cls & CAN_ERR_CRTL) {
    ++s.controller_problems;
    const std::uint8_t c = d[1];
    if (c & (CAN_ERR_CRTL_RX_OVERFLOW | CAN_ERR_CRTL_TX_OVERFLOW)) ++s.rx_dropped;
    if (s.state != BusState::kBusOff) {
      if (c & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE))
        s.state = BusState::kErrorPassive;
      else if (c & (CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING))
        s.state = BusState::kErrorWarning;
      else if (c & CAN_ERR_CRTL_ACTIVE)
        s.state = BusState::kErrorActive;
    }
  }
  if (cls & CAN_ERR_CNT) {
    s.tx_error_counter = d[6];
    s.rx_error_counter = d[7];
  }
  if (cls & CAN_ERR_BUSOFF) {
    if (s.state != BusState::kBusOff) ++s.bus_off_events;
    s.state = BusState::kBusOff;
  }
  if (cls & CAN_ERR_RESTARTED) {
    ++s.restarts;
    s.state = BusState::kErrorActive;
  }
}

bool socketcan_available(std::string* why) {
  const int fd = ::socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC, CAN_RAW);
  if (fd < 0) {
    if (why) *why = "socket(PF_CAN, SOCK_RAW, CAN_RAW) failed: " + errno_text(errno);
    return false;
  }
  ::close(fd);
  return true;
}

std::unique_ptr<SocketCanBus> SocketCanBus::open(std::string_view ifname, std::string* error) {
  const std::string name(ifname);
  auto fail = [&](const std::string& what) -> std::unique_ptr<SocketCanBus> {
    if (error) *error = "CAN interface '" + name + "': " + what;
    return nullptr;
  };
  if (name.empty() || name.size() >= IFNAMSIZ) return fail("not a valid interface name");
  const int fd = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
  if (fd < 0)
    return fail("socket(PF_CAN, SOCK_RAW, CAN_RAW) failed: " + errno_text(errno) +
                " — this kernel has no SocketCAN (modules can, can-raw)");
  auto bus = std::unique_ptr<SocketCanBus>(new SocketCanBus(fd, name));
  ifreq ifr{};
  std::memcpy(ifr.ifr_name, name.c_str(), name.size() + 1);
  if (::ioctl(fd, SIOCGIFINDEX, &ifr) < 0)
    return fail("no such interface (SIOCGIFINDEX: " + errno_text(errno) + ")");
  // bind() would refuse another link type with ENODEV ("No such device") although the
  // interface exists: say what is wrong instead.
  ifreq hw = ifr;  // ifr_hwaddr shares ifr_ifindex's storage
  if (::ioctl(fd, SIOCGIFHWADDR, &hw) == 0 && hw.ifr_hwaddr.sa_family != ARPHRD_CAN)
    return fail("not a CAN interface (link type " + std::to_string(hw.ifr_hwaddr.sa_family) +
                ", CAN is " + std::to_string(ARPHRD_CAN) + ")");
  // Every error class, so bus-off and the state changes are seen.
  const can_err_mask_t err_mask = CAN_ERR_MASK;
  if (::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof err_mask) < 0)
    return fail("setsockopt(CAN_RAW_ERR_FILTER) failed: " + errno_text(errno));
  const int one = 1;
  if (::setsockopt(fd, SOL_SOCKET, SO_RXQ_OVFL, &one, sizeof one) < 0)
    return fail("setsockopt(SO_RXQ_OVFL) failed: " + errno_text(errno));
  if (::setsockopt(fd, SOL_SOCKET, SO_TIMESTAMPNS, &one, sizeof one) < 0)
    return fail("setsockopt(SO_TIMESTAMPNS) failed: " + errno_text(errno));
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = ifr.ifr_ifindex;
  if (::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) < 0)
    return fail("bind failed: " + errno_text(errno));
  return bus;
}

SocketCanBus::~SocketCanBus() {
  if (fd_ >= 0) ::close(fd_);
}

bool SocketCanBus::set_filters(std::span<const Filter> filters) noexcept {
  if (filters.size() > kMaxFilters) return false;
  can_filter f[kMaxFilters];
  for (std::size_t i = 0; i < filters.size(); ++i) {
    // Standard frames only: match on the EFF and RTR flags too, so extended and remote frames
    // never pass.
    f[i].can_id = filters[i].id & CAN_SFF_MASK;
    f[i].can_mask = (filters[i].mask & CAN_SFF_MASK) | CAN_EFF_FLAG | CAN_RTR_FLAG;
  }
  const auto len = static_cast<socklen_t>(filters.size() * sizeof(can_filter));
  if (::setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_FILTER, filters.empty() ? nullptr : f, len) < 0) {
    errno_ = errno;
    return false;
  }
  return true;
}

IoStatus SocketCanBus::send(const Frame& f) noexcept {
  if (!valid(f)) return IoStatus::kInvalid;
  if (status_.state == BusState::kBusOff) {
    ++status_.tx_dropped;
    return IoStatus::kBusOff;
  }
  can_frame cf{};
  cf.can_id = f.id;
  cf.len = f.dlc;
  std::memcpy(cf.data, f.data.data(), f.dlc);
  ssize_t n = ::send(fd_, &cf, sizeof cf, MSG_DONTWAIT);
  // The kernel leaves ENETDOWN pending on every socket bound to a link that went down, and the
  // next call reports it even when the link is up again by then; that call has consumed it, so
  // one retry tells a past bounce (the frame goes out) from a link that is down now.
  if (n < 0 && errno == ENETDOWN) n = ::send(fd_, &cf, sizeof cf, MSG_DONTWAIT);
  if (n == static_cast<ssize_t>(sizeof cf)) {
    ++status_.tx_frames;
    return IoStatus::kOk;
  }
  errno_ = errno;
  ++status_.tx_dropped;
  if (errno_ == ENXIO) gone_ = true;  // the kernel unbound the socket: its interface is gone
  if (errno_ == EAGAIN || errno_ == ENOBUFS) return IoStatus::kWouldBlock;
  if (errno_ == ENETDOWN || errno_ == ENODEV || errno_ == ENXIO) return IoStatus::kClosed;
  return IoStatus::kError;
}

bool SocketCanBus::link_up() const noexcept {
  ifreq ifr{};
  std::memcpy(ifr.ifr_name, ifname_.c_str(), ifname_.size() + 1);
  return ::ioctl(fd_, SIOCGIFFLAGS, &ifr) == 0 && (ifr.ifr_flags & IFF_UP);
}

IoStatus SocketCanBus::receive(Frame& out, std::int64_t timeout_ns) noexcept {
  // The interface was unregistered: the kernel unbound the socket, nothing arrives any more.
  if (gone_) return IoStatus::kClosed;
  const std::int64_t deadline = monotonic_ns() + (timeout_ns > 0 ? timeout_ns : 0);
  for (;;) {
    can_frame cf{};
    iovec iov{&cf, sizeof cf};
    alignas(cmsghdr) char control[CMSG_SPACE(sizeof(timespec)) + CMSG_SPACE(sizeof(std::uint32_t))];
    msghdr msg{};
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = control;
    msg.msg_controllen = sizeof control;
    const ssize_t n = ::recvmsg(fd_, &msg, MSG_DONTWAIT);
    if (n < 0) {
      errno_ = errno;
      if (errno_ == EINTR) continue;
      // ENETDOWN is the kernel's pending report of the link going down (see send()): closed
      // while it is down, a past bounce once it is up again.
      if (errno_ == ENETDOWN && link_up()) continue;
      if (errno_ == ENODEV) gone_ = true;
      if (errno_ != EAGAIN)
        return errno_ == ENETDOWN || errno_ == ENODEV ? IoStatus::kClosed : IoStatus::kError;
      const std::int64_t left = deadline - monotonic_ns();
      if (left <= 0) return IoStatus::kTimeout;
      pollfd p{fd_, POLLIN, 0};  // ppoll: the timeout to the nanosecond (poll() rounds to ms)
      const timespec ts{static_cast<time_t>(left / 1'000'000'000),
                        static_cast<long>(left % 1'000'000'000)};
      const int r = ::ppoll(&p, 1, &ts, nullptr);
      if (r < 0 && errno != EINTR) {
        errno_ = errno;
        return IoStatus::kError;
      }
      if (r > 0 && (p.revents & (POLLERR | POLLHUP | POLLNVAL)) && !(p.revents & POLLIN))
        return IoStatus::kClosed;
      continue;
    }
    std::int64_t stamp = 0;
    for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c; c = CMSG_NXTHDR(&msg, c)) {
      if (c->cmsg_level != SOL_SOCKET) continue;
      if (c->cmsg_type == SO_TIMESTAMPNS) {
        timespec ts;
        std::memcpy(&ts, CMSG_DATA(c), sizeof ts);
        stamp = static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
      } else if (c->cmsg_type == SO_RXQ_OVFL) {
        std::uint32_t drops;
        std::memcpy(&drops, CMSG_DATA(c), sizeof drops);
        status_.rx_dropped += static_cast<std::uint32_t>(drops - last_overflow_);
        last_overflow_ = drops;
      }
    }
    if (n != static_cast<ssize_t>(sizeof cf)) {
      ++status_.rx_invalid;
      continue;
    }
    if (cf.can_id & CAN_ERR_FLAG) {
      apply_error_frame(cf.can_id, std::span<const std::uint8_t, 8>(cf.data, 8), status_);
      continue;
    }
    if ((cf.can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG)) || cf.len > kMaxDlc) {
      ++status_.rx_invalid;
      continue;
    }
    // A data frame received means the controller is on the bus again.
    if (status_.state == BusState::kBusOff) status_.state = BusState::kErrorActive;
    Frame f;
    f.id = static_cast<std::uint16_t>(cf.can_id & CAN_SFF_MASK);
    f.dlc = cf.len;
    std::memcpy(f.data.data(), cf.data, cf.len);
    f.timestamp_ns = stamp;
    out = f;
    ++status_.rx_frames;
    return IoStatus::kOk;
  }
}

}  // namespace drivesim::can
