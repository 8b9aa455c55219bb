#include "drivesim/can/sim_bus.hpp"

#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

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

// The datagram: same fields as Linux's struct can_frame (can_id, len, data[8]) behind a magic
// and version, and the sender's CLOCK_MONOTONIC.
struct Datagram {
  std::uint32_t magic;
  std::uint16_t version;
  std::uint16_t flags;   // zero
  std::uint32_t can_id;  // 11-bit id (no EFF/RTR/ERR flags on the simulated bus)
  std::uint8_t len;      // 0 … 8
  std::uint8_t pad[3];   // zero
  std::uint8_t data[8];
  std::int64_t send_ns;  // sender's CLOCK_MONOTONIC at send() [ns]
};
static_assert(sizeof(Datagram) == kSimDatagramBytes);

bool make_addr(const std::string& path, sockaddr_un& a) {
  a = {};
  a.sun_family = AF_UNIX;
  if (path.empty() || path.size() >= sizeof a.sun_path) return false;
  std::memcpy(a.sun_path, path.c_str(), path.size() + 1);
  return true;
}

}  // namespace

SimBus::SimBus(int fd, const SimBusOptions& o, std::string bound_path, std::string peer_path)
    : fd_(fd), options_(o), bound_path_(std::move(bound_path)), peer_path_(std::move(peer_path)) {
  filters_[0] = Filter{0, 0};
  rng_ = o.seed ? o.seed : 1;
  owner_pid_ = ::getpid();
}

std::pair<std::unique_ptr<SimBus>, std::unique_ptr<SimBus>> SimBus::pair(const SimBusOptions& a,
                                                                         const SimBusOptions& b,
                                                                         std::string* error) {
  int sv[2];
  if (::socketpair(AF_UNIX, SOCK_SEQPACKET | SOCK_NONBLOCK | SOCK_CLOEXEC, 0, sv) < 0) {
    if (error) *error = "simulated CAN bus: socketpair failed: " + errno_text(errno);
    return {};
  }
  return {std::unique_ptr<SimBus>(new SimBus(sv[0], a, {}, {})),
          std::unique_ptr<SimBus>(new SimBus(sv[1], b, {}, {}))};
}

std::unique_ptr<SimBus> SimBus::bind(const std::string& self, const std::string& peer,
                                     const SimBusOptions& options, std::string* error) {
  auto fail = [&](const std::string& what) -> std::unique_ptr<SimBus> {
    if (error) *error = "simulated CAN bus at '" + self + "': " + what;
    return nullptr;
  };
  sockaddr_un a, p;
  if (!make_addr(self, a)) return fail("socket path empty or too long");
  if (!make_addr(peer, p)) return fail("peer path '" + peer + "' empty or too long");
  const int fd = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd < 0) return fail("socket failed: " + errno_text(errno));
  ::unlink(self.c_str());  // a stale socket file from an endpoint that died
  if (::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) < 0) {
    const int e = errno;
    ::close(fd);
    return fail("bind failed: " + errno_text(e));
  }
  return std::unique_ptr<SimBus>(new SimBus(fd, options, self, peer));
}

SimBus::~SimBus() { close(); }

void SimBus::close() noexcept {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  // Only the process that bound the path removes it (not a forked child's copy).
  if (!bound_path_.empty() && ::getpid() == owner_pid_) ::unlink(bound_path_.c_str());
  bound_path_.clear();
}

void SimBus::inject_bus_off(bool off) noexcept {
  if (off && status_.state != BusState::kBusOff) {
    ++status_.bus_off_events;
    status_.state = BusState::kBusOff;
    status_.tx_error_counter = 255;
  } else if (!off && status_.state == BusState::kBusOff) {
    ++status_.restarts;
    status_.state = BusState::kErrorActive;
    status_.tx_error_counter = 0;
  }
}

bool SimBus::set_filters(std::span<const Filter> filters) noexcept {
  if (filters.size() > kMaxFilters) return false;
  for (std::size_t i = 0; i < filters.size(); ++i) filters_[i] = filters[i];
  n_filters_ = filters.size();
  return true;
}

bool SimBus::drop_this() noexcept {
  ++sent_;
  if (options_.drop_every_n && sent_ % options_.drop_every_n == 0) return true;
  if (options_.loss_probability > 0) {
    // xorshift64*: deterministic for a seed.
    rng_ ^= rng_ >> 12;
    rng_ ^= rng_ << 25;
    rng_ ^= rng_ >> 27;
    const std::uint64_t r = rng_ * 2685821657736338717ull;
    const double u = static_cast<double>(r >> 11) * (1.0 / 9007199254740992.0);
    if (u < options_.loss_probability) return true;
  }
  return false;
}

IoStatus SimBus::send(const Frame& f) noexcept {
  if (fd_ < 0) return IoStatus::kClosed;
  if (!valid(f)) return IoStatus::kInvalid;
  if (status_.state == BusState::kBusOff) {
    ++status_.tx_dropped;
    return IoStatus::kBusOff;
  }
  if (drop_this()) {
    ++status_.tx_dropped;
    return IoStatus::kDropped;
  }
  Datagram d{};
  d.magic = kSimMagic;
  d.version = kSimVersion;
  d.can_id = f.id;
  d.len = f.dlc;
  std::memcpy(d.data, f.data.data(), f.dlc);
  d.send_ns = monotonic_ns();
  ssize_t n;
  if (peer_path_.empty()) {
    n = ::send(fd_, &d, sizeof d, MSG_DONTWAIT | MSG_NOSIGNAL);
  } else {
    sockaddr_un p;
    make_addr(peer_path_, p);
    n = ::sendto(fd_, &d, sizeof d, MSG_DONTWAIT | MSG_NOSIGNAL, reinterpret_cast<sockaddr*>(&p),
                 sizeof p);
  }
  if (n == static_cast<ssize_t>(sizeof d)) {
    ++status_.tx_frames;
    return IoStatus::kOk;
  }
  errno_ = errno;
  ++status_.tx_dropped;
  if (errno_ == EAGAIN || errno_ == ENOBUFS) return IoStatus::kWouldBlock;
  if (errno_ == ENOENT || errno_ == ECONNREFUSED) {
    ++status_.ack_errors;  // nobody there to acknowledge
    return IoStatus::kDropped;
  }
  if (errno_ == EPIPE || errno_ == ECONNRESET) {
    peer_closed_ = true;
    return IoStatus::kClosed;
  }
  return IoStatus::kError;
}

IoStatus SimBus::drain() noexcept {
  for (;;) {
    Datagram d;
    const ssize_t n = ::recv(fd_, &d, sizeof d, MSG_DONTWAIT);
    if (n < 0) {
      if (errno == EINTR) continue;
      if (errno == EAGAIN) return IoStatus::kOk;
      errno_ = errno;
      if (errno_ == ECONNRESET) {
        peer_closed_ = true;
        return IoStatus::kClosed;
      }
      return IoStatus::kError;
    }
    if (n == 0) {  // SOCK_SEQPACKET: the peer closed its end
      peer_closed_ = true;
      return IoStatus::kClosed;
    }
    if (n != static_cast<ssize_t>(sizeof d) || d.magic != kSimMagic || d.version != kSimVersion ||
        d.flags != 0 || d.can_id > kMaxStandardId || d.len > kMaxDlc) {
      ++status_.rx_invalid;
      continue;
    }
    Frame f;
    f.id = static_cast<std::uint16_t>(d.can_id);
    f.dlc = d.len;
    std::memcpy(f.data.data(), d.data, d.len);
    f.timestamp_ns = monotonic_ns();
    if (!passes(f, {filters_.data(), n_filters_})) {
      ++status_.rx_filtered;
      continue;
    }
    if (count_ == kQueue) {
      ++status_.rx_dropped;  // the reader fell that far behind: drop the newest
      continue;
    }
    queue_[(head_ + count_++) % kQueue] = f;
  }
}

IoStatus SimBus::receive(Frame& out, std::int64_t timeout_ns) noexcept {
  if (fd_ < 0) return IoStatus::kClosed;
  const std::int64_t deadline = monotonic_ns() + (timeout_ns > 0 ? timeout_ns : 0);
  for (;;) {
    IoStatus s = IoStatus::kOk;
    if (!peer_closed_) s = drain();
    if (s == IoStatus::kError) return s;
    const std::int64_t now = monotonic_ns();
    if (count_ > 0) {
      const Frame& f = queue_[head_];
      const std::int64_t due = f.timestamp_ns + options_.delay_ns;
      if (now >= due) {
        out = f;
        out.timestamp_ns = now;  // delivery time
        head_ = (head_ + 1) % kQueue;
        --count_;
        ++status_.rx_frames;
        return IoStatus::kOk;
      }
    }
    if (peer_closed_ && count_ == 0) return IoStatus::kClosed;
    if (now >= deadline) return IoStatus::kTimeout;
    std::int64_t wait = deadline - now;
    if (count_ > 0) {
      const std::int64_t due = queue_[head_].timestamp_ns + options_.delay_ns;
      if (due - now < wait) wait = due - now;
    }
    // ppoll with the remaining time to the nanosecond: poll()'s whole milliseconds would round a
    // 0.3 ms wait up to 1 ms and break the "never longer than the timeout" rule.
    pollfd p{fd_, POLLIN, 0};
    const timespec ts{static_cast<time_t>(wait / 1'000'000'000),
                      static_cast<long>(wait % 1'000'000'000)};
    if (::ppoll(&p, peer_closed_ ? 0 : 1, &ts, nullptr) < 0 && errno != EINTR) {
      errno_ = errno;
      return IoStatus::kError;
    }
  }
}

}  // namespace drivesim::can
