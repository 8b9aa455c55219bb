#pragma once
// One serial-port interface for the cab link, two backends behind it:
//   libserialport  real USB/RS-232 adapters on the rig (Debian's libserialport)
//   termios        plain POSIX termios; also serves pseudo-terminals, which libserialport cannot
//                  open (it looks the port up in sysfs and fails on the modem-line ioctls)
// chosen by configuration (make_port, read_port_settings).
//
// open()/reopen() are configure time (not rt-safe: may allocate, report errors as text). read()
// and write() never block longer than their timeout, do not allocate and do not log; a hang-up
// (cable pulled, USB adapter unplugged, pty master closed) turns the port "disconnected" until
// reopen() succeeds. ReconnectPolicy paces reopen attempts without reading a clock itself.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace drivesim::config {
class TableReader;
}

namespace drivesim::serial {

enum class Parity : std::uint8_t { kNone, kOdd, kEven };
enum class FlowControl : std::uint8_t { kNone, kRtsCts, kXonXoff };

struct PortSettings {
  std::string path;   // device, e.g. /dev/ttyUSB0, /dev/serial/by-id/…, /dev/pts/3
  int baud = 115200;  // line rate [bit/s]
  int data_bits = 8;  // 5 … 8
  Parity parity = Parity::kNone;
  int stop_bits = 1;  // 1 or 2
  FlowControl flow = FlowControl::kNone;
};

enum class IoStatus : std::uint8_t {
  kOk = 0,        // some bytes moved (IoResult.bytes > 0)
  kTimeout,       // nothing (read) or not everything (write) within the timeout
  kDisconnected,  // hang-up / device gone: call reopen()
  kClosed,        // not open
  kError,         // other system error (last_errno())
};
const char* to_string(IoStatus s) noexcept;

struct IoResult {
  IoStatus status = IoStatus::kOk;
  std::size_t bytes = 0;  // bytes read or written (a write may time out part-way)
};

enum class Backend : std::uint8_t { kTermios, kLibserialport };
const char* to_string(Backend b) noexcept;

class Port {
 public:
  virtual ~Port() = default;
  Port() = default;
  Port(const Port&) = delete;
  Port& operator=(const Port&) = delete;

  // Opens and configures the port (raw 8-bit, no echo, no line editing). False with `error`
  // naming the path, the setting or step that failed and the system's reason. Not rt-safe.
  virtual bool open(const PortSettings& settings, std::string* error) = 0;
  // close() then open() with the last settings. Not rt-safe.
  bool reopen(std::string* error);
  virtual void close() noexcept = 0;
  virtual bool is_open() const noexcept = 0;
  // Open and not hung up. False after kDisconnected until a reopen() succeeds.
  virtual bool is_connected() const noexcept = 0;

  // Reads what is there, waiting up to timeout_ns (0: just look) for the first byte; returns as
  // soon as at least one byte arrived.
  virtual IoResult read(std::span<std::uint8_t> buf, std::int64_t timeout_ns) noexcept = 0;
  // Writes all of `data`, waiting up to timeout_ns for room in the transmit buffer.
  virtual IoResult write(std::span<const std::uint8_t> data, std::int64_t timeout_ns) noexcept = 0;
  // Drops anything buffered in both directions (after a reconnect). Not rt-safe.
  virtual void flush() noexcept = 0;

  virtual Backend backend() const noexcept = 0;
  virtual int last_errno() const noexcept = 0;
  const PortSettings& settings() const noexcept { return settings_; }

 protected:
  PortSettings settings_;
};

std::unique_ptr<Port> make_port(Backend b);

// A serial port as libserialport enumerates it.
struct PortInfo {
  std::string name;         // device path
  std::string description;  // adapter's product string, or the driver
  std::string transport;    // "native", "usb", "bluetooth"
  int usb_vid = -1;         // USB vendor / product id, −1 when not USB
  int usb_pid = -1;
  std::string usb_serial;
};
// Lists the machine's serial ports through libserialport. False with `error` when enumeration
// itself fails (an empty list is a success). Not rt-safe.
bool list_ports(std::vector<PortInfo>& out, std::string* error);

// Paces reconnection attempts: due(now) tells when to try reopen(); failed(now) doubles the wait
// from min_interval_ns up to max_interval_ns; connected() resets it. Time is passed in [ns].
class ReconnectPolicy {
 public:
  ReconnectPolicy(std::int64_t min_interval_ns = 100'000'000,
                  std::int64_t max_interval_ns = 2'000'000'000) noexcept
      : min_(min_interval_ns), max_(max_interval_ns), interval_(min_interval_ns) {}
  bool due(std::int64_t now_ns) const noexcept { return now_ns >= next_; }
  void failed(std::int64_t now_ns) noexcept;
  void connected() noexcept;
  std::int64_t interval_ns() const noexcept { return interval_; }
  std::uint64_t attempts() const noexcept { return attempts_; }

 private:
  std::int64_t min_, max_, interval_;
  std::int64_t next_ = 0;
  std::uint64_t attempts_ = 0;
};

struct LinkSettings {
  Backend backend = Backend::kLibserialport;
  PortSettings port;
};
// Reads a [link] table: backend ("libserialport" | "termios"), port, baud, data_bits, parity
// ("none" | "odd" | "even"), stop_bits, flow ("none" | "rtscts" | "xonxoff"). Throws
// config::ConfigError naming FILE:LINE:COL and the key. Does not call finish(): the process
// reads its own keys of [link] and then finishes the table. Not rt-safe.
LinkSettings read_link_settings(config::TableReader& link);

}  // namespace drivesim::serial
