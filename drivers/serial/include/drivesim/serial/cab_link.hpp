#pragma once
// The cab link's transport, as both ends will drive it (drivesim-cab on the host, drivesim-cab-emu
// on the simulated cab): a Port, the cab protocol's stream decoder and sequence counter, and
// reconnection paced by a ReconnectPolicy. service() is called from the process's loop; it never
// blocks longer than its timeout. Time is passed in (CLOCK_MONOTONIC in the processes, anything in
// tests). One thread per object.
//
// rt-safety: service() and send() do not allocate on a connected link. A reconnect attempt (only
// while disconnected, when the policy says it is due) opens the port, which is not rt-safe; these
// are non-RT bridge processes, and the core is never waiting on them.

#include <memory>
#include <string>

#include "drivesim/protocol/cab.hpp"
#include "drivesim/serial/port.hpp"

namespace drivesim::serial {

enum class LinkEvent : std::uint8_t {
  kNone = 0,
  kConnected,        // a (re)open just succeeded
  kDisconnected,     // the port just hung up
  kReconnectFailed,  // an attempt failed (last_error() says why)
};
const char* to_string(LinkEvent e) noexcept;

struct CabLinkStats {
  std::uint64_t connects = 0;            // successful opens, the first included
  std::uint64_t disconnects = 0;         // hang-ups seen
  std::uint64_t reconnect_failures = 0;  // failed (re)open attempts
  std::uint64_t tx_frames = 0;           // frames written whole
  std::uint64_t tx_refused = 0;          // messages with a field out of range (not sent)
  std::uint64_t tx_failed = 0;           // writes that timed out, failed or found no link
};

class CabLink {
 public:
  // `port` is opened with `settings` by open() / by reconnection; a PtyMaster is taken as it is
  // (already created; it does not reconnect).
  CabLink(std::unique_ptr<Port> port, PortSettings settings, ReconnectPolicy policy = {});

  // The first attempt (configure time). On failure the link stays down and service() retries.
  bool open(std::int64_t now_ns, std::string* error = nullptr);

  // Reconnects when down and due; otherwise reads for up to timeout_ns and calls
  // on_frame(const protocol::CabFrame&) for each good frame. Returns what happened to the link.
  template <class OnFrame>
  LinkEvent service(std::int64_t now_ns, std::int64_t timeout_ns, OnFrame&& on_frame) noexcept {
    if (!port_->is_connected()) return reconnect(now_ns);
    const IoResult r = port_->read(rx_, timeout_ns);
    if (r.status == IoStatus::kOk) {
      decoder_.feed({rx_, r.bytes}, on_frame);
      return LinkEvent::kNone;
    }
    if (r.status == IoStatus::kDisconnected || r.status == IoStatus::kClosed ||
        r.status == IoStatus::kError)
      return lost(now_ns);
    return LinkEvent::kNone;
  }

  // Encodes `m` with this end's next sequence number and writes it (up to timeout_ns).
  IoStatus send(const protocol::CabMessage& m, std::int64_t timeout_ns) noexcept;

  bool connected() const noexcept { return port_->is_connected(); }
  // The sequence number of the last frame send() encoded (written or not); 0 before the first.
  std::uint16_t last_tx_seq() const noexcept { return last_tx_seq_; }
  const protocol::CabLinkCounters& rx_counters() const noexcept { return decoder_.counters(); }
  protocol::CabDecodeError last_rx_error() const noexcept { return decoder_.last_error(); }
  const CabLinkStats& stats() const noexcept { return stats_; }
  const std::string& last_error() const noexcept { return last_error_; }  // of the last open
  Port& port() noexcept { return *port_; }

 private:
  LinkEvent reconnect(std::int64_t now_ns) noexcept;
  LinkEvent lost(std::int64_t now_ns) noexcept;

  std::unique_ptr<Port> port_;
  PortSettings settings_;
  ReconnectPolicy policy_;
  protocol::CabStreamDecoder decoder_;
  protocol::CabSequence seq_;
  std::uint16_t last_tx_seq_ = 0;
  CabLinkStats stats_;
  std::string last_error_;
  std::uint8_t rx_[256] = {};
  std::uint8_t tx_[protocol::kCabMaxFrameBytes] = {};
};

}  // namespace drivesim::serial
