#pragma once
// The simulated CAN bus: two endpoints exchanging the same classic frames over a UNIX-domain
// socket, so the DAQ protocol runs unchanged between drivesim-daq and drivesim-rig-sim on one
// machine, or between two objects of one test.
//   pair()   two connected endpoints (socketpair, SOCK_SEQPACKET): in one process, or across a
//            fork (each process keeps one end). Closing one end is seen by the other (kClosed).
//   bind()   an endpoint bound to a socket path that sends to a peer's path (SOCK_DGRAM), for
//            unrelated processes; frames sent while the peer is absent are dropped (kDropped),
//            as a frame nobody acknowledges.
// Each datagram carries a magic, a version and one frame (kSimDatagramBytes); anything else is
// refused and counted (rx_invalid). Injection for tests: loss (every Nth and/or random with a
// fixed seed, on send), a delivery delay (on receive), and a forced bus-off.

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <utility>

#include "drivesim/can/bus.hpp"

namespace drivesim::can {

inline constexpr std::uint32_t kSimMagic = 0x42435344;  // "DSCB" little-endian
inline constexpr std::uint16_t kSimVersion = 1;
inline constexpr std::size_t kSimDatagramBytes = 32;

struct SimBusOptions {
  std::uint32_t drop_every_n = 0;  // drop every Nth sent frame (0: none)
  double loss_probability = 0.0;   // drop each sent frame with this probability [0 … 1]
  std::uint64_t seed = 1;          // of the loss generator (deterministic)
  std::int64_t delay_ns = 0;       // hold each received frame this long before delivery [ns]
};

class SimBus final : public Bus {
 public:
  // Two connected endpoints. Null (and `error`) if the socket pair cannot be made. Not rt-safe.
  static std::pair<std::unique_ptr<SimBus>, std::unique_ptr<SimBus>> pair(
      const SimBusOptions& a = {}, const SimBusOptions& b = {}, std::string* error = nullptr);
  // An endpoint at socket path `self` (replaced if stale) sending to `peer`. Not rt-safe.
  static std::unique_ptr<SimBus> bind(const std::string& self, const std::string& peer,
                                      const SimBusOptions& options = {},
                                      std::string* error = nullptr);
  ~SimBus() override;

  IoStatus send(const Frame& f) noexcept override;
  IoStatus receive(Frame& out, std::int64_t timeout_ns) noexcept override;
  bool set_filters(std::span<const Filter> filters) noexcept override;
  BusStatus status() const noexcept override { return status_; }
  int fd() const noexcept override { return fd_; }
  int last_errno() const noexcept override { return errno_; }

  // Test injection: force the controller bus-off (send refuses) or back to error-active.
  void inject_bus_off(bool off) noexcept;
  void set_options(const SimBusOptions& o) noexcept { options_ = o; }
  // Closes the socket (the peer of a pair() then sees kClosed once no process holds its end)
  // and removes a bound socket path (only in the process that bound it, not in a forked child).
  void close() noexcept;

 private:
  SimBus(int fd, const SimBusOptions& o, std::string bound_path, std::string peer_path);
  bool drop_this() noexcept;
  IoStatus drain() noexcept;  // read what has arrived into the delay queue

  static constexpr std::size_t kMaxFilters = 16;
  static constexpr std::size_t kQueue = 1024;  // frames held for the delay

  int fd_ = -1;
  SimBusOptions options_;
  std::string bound_path_;  // bind(): unlinked on close by the process that bound it
  int owner_pid_ = 0;
  std::string peer_path_;
  std::array<Filter, kMaxFilters> filters_{};
  std::size_t n_filters_ = 1;  // accept everything until set_filters()
  std::array<Frame, kQueue> queue_{};
  std::size_t head_ = 0, count_ = 0;
  bool peer_closed_ = false;
  std::uint64_t sent_ = 0;
  std::uint64_t rng_ = 1;
  BusStatus status_{};
  int errno_ = 0;
};

}  // namespace drivesim::can
