#include "drivesim/serial/port.hpp"

#include <algorithm>

#include "drivesim/config/reader.hpp"
#include "drivesim/serial/libserialport_port.hpp"
#include "drivesim/serial/termios_port.hpp"

namespace drivesim::serial {

const char* to_string(IoStatus s) noexcept {
  switch (s) {
    case IoStatus::kOk:
      return "ok";
    case IoStatus::kTimeout:
      return "timeout";
    case IoStatus::kDisconnected:
      return "disconnected";
    case IoStatus::kClosed:
      return "closed";
    case IoStatus::kError:
      return "system error";
  }
  return "?";
}

const char* to_string(Backend b) noexcept {
  return b == Backend::kTermios ? "termios" : "libserialport";
}

bool Port::reopen(std::string* error) {
  const PortSettings s = settings_;
  close();
  return open(s, error);
}

std::unique_ptr<Port> make_port(Backend b) {
  if (b == Backend::kTermios) return std::make_unique<TermiosPort>();
  return std::make_unique<LibserialportPort>();
}

void ReconnectPolicy::failed(std::int64_t now_ns) noexcept {
  ++attempts_;
  next_ = now_ns + interval_;
  interval_ = std::min(max_, interval_ * 2);
}

void ReconnectPolicy::connected() noexcept {
  ++attempts_;
  interval_ = min_;
  next_ = 0;
}

LinkSettings read_link_settings(config::TableReader& t) {
  LinkSettings l;
  l.backend = t.choice("backend", {"libserialport", "termios"}) == "termios"
                  ? Backend::kTermios
                  : Backend::kLibserialport;
  l.port.path = t.string("port");
  if (l.port.path.empty()) t.fail("port", "must name a device");
  l.port.baud = static_cast<int>(t.integer("baud", 1200, 4'000'000, "bit/s"));
  if (l.backend == Backend::kTermios && !termios_baud_supported(l.port.baud))
    t.fail("baud", std::to_string(l.port.baud) +
                       " bit/s is not a standard termios rate (9600, 19200, 38400, 57600, "
                       "115200, 230400, 460800, 500000, 576000, 921600, 1000000, …)");
  l.port.data_bits = static_cast<int>(t.integer("data_bits", 5, 8, "bit", 8));
  const std::string parity = t.choice("parity", {"none", "odd", "even"}, "none");
  l.port.parity = parity == "odd" ? Parity::kOdd : parity == "even" ? Parity::kEven : Parity::kNone;
  l.port.stop_bits = static_cast<int>(t.integer("stop_bits", 1, 2, "bit", 1));
  const std::string flow = t.choice("flow", {"none", "rtscts", "xonxoff"}, "none");
  l.port.flow = flow == "rtscts"    ? FlowControl::kRtsCts
                : flow == "xonxoff" ? FlowControl::kXonXoff
                                    : FlowControl::kNone;
  return l;
}

}  // namespace drivesim::serial
