#include "drivesim/serial/cab_link.hpp"

#include "drivesim/serial/pty_master.hpp"

namespace drivesim::serial {

const char* to_string(LinkEvent e) noexcept {
  switch (e) {
    case LinkEvent::kNone:
      return "none";
    case LinkEvent::kConnected:
      return "connected";
    case LinkEvent::kDisconnected:
      return "disconnected";
    case LinkEvent::kReconnectFailed:
      return "reconnect failed";
  }
  return "?";
}

CabLink::CabLink(std::unique_ptr<Port> port, PortSettings settings, ReconnectPolicy policy)
    : port_(std::move(port)), settings_(std::move(settings)), policy_(policy) {}

bool CabLink::open(std::int64_t now_ns, std::string* error) {
  const LinkEvent e = reconnect(now_ns);
  if (error && e != LinkEvent::kConnected) *error = last_error_;
  return e == LinkEvent::kConnected;
}

LinkEvent CabLink::reconnect(std::int64_t now_ns) noexcept {
  if (!policy_.due(now_ns)) return LinkEvent::kNone;
  bool ok = false;
  try {
    if (dynamic_cast<PtyMaster*>(port_.get())) {
      ok = port_->is_open();
      if (!ok) last_error_ = "pseudo-terminal master closed: it does not reconnect";
    } else {
      ok = port_->open(settings_, &last_error_);
    }
  } catch (...) {  // an allocation failure while opening: report, stay down
    ok = false;
  }
  if (!ok) {
    policy_.failed(now_ns);
    ++stats_.reconnect_failures;
    return LinkEvent::kReconnectFailed;
  }
  policy_.connected();
  port_->flush();
  decoder_.reset_stream();
  ++stats_.connects;
  last_error_.clear();
  return LinkEvent::kConnected;
}

LinkEvent CabLink::lost(std::int64_t now_ns) noexcept {
  ++stats_.disconnects;
  if (!dynamic_cast<PtyMaster*>(port_.get())) port_->close();
  decoder_.reset_stream();
  policy_.failed(now_ns);  // the first retry after the minimum interval, not at once
  return LinkEvent::kDisconnected;
}

IoStatus CabLink::send(const protocol::CabMessage& m, std::int64_t timeout_ns) noexcept {
  if (!port_->is_connected()) {
    ++stats_.tx_failed;
    return IoStatus::kDisconnected;
  }
  last_tx_seq_ = seq_.next();
  const std::size_t n = protocol::encode_cab_frame(m, last_tx_seq_, tx_);
  if (n == 0) {
    ++stats_.tx_refused;
    return IoStatus::kError;
  }
  const IoResult r = port_->write({tx_, n}, timeout_ns);
  if (r.status == IoStatus::kOk) {
    ++stats_.tx_frames;
    return IoStatus::kOk;
  }
  ++stats_.tx_failed;
  return r.status;
}

}  // namespace drivesim::serial
