#include "drivesim/serial/libserialport_port.hpp"

#include <libserialport.h>

#include <cerrno>
#include <cstring>

namespace drivesim::serial {

namespace {

unsigned to_ms(std::int64_t ns) noexcept {
  if (ns <= 0) return 0;
  const std::int64_t ms = (ns + 999'999) / 1'000'000;
  return ms > 1'000'000'000 ? 1'000'000'000u : static_cast<unsigned>(ms);
}

// libserialport's message for the last SP_ERR_FAIL (the OS's), or a description of the code.
std::string sp_text(sp_return r) {
  switch (r) {
    case SP_OK:
      return "ok";
    case SP_ERR_ARG:
      return "invalid argument (no such port?)";
    case SP_ERR_MEM:
      return "out of memory";
    case SP_ERR_SUPP:
      return "not supported by this port or driver";
    case SP_ERR_FAIL: {
      char* m = sp_last_error_message();
      std::string s = m ? m : "failed";
      sp_free_error_message(m);
      return s + " (errno " + std::to_string(sp_last_error_code()) + ")";
    }
  }
  return "error " + std::to_string(static_cast<int>(r));
}

}  // namespace

bool LibserialportPort::open(const PortSettings& s, std::string* error) {
  close();
  settings_ = s;
  auto fail = [&](const std::string& what) {
    if (error) *error = "serial port '" + s.path + "' (libserialport): " + what;
    close();
    return false;
  };
  if (s.data_bits < 5 || s.data_bits > 8)
    return fail("data_bits " + std::to_string(s.data_bits) + " is not 5 … 8");
  if (s.stop_bits != 1 && s.stop_bits != 2)
    return fail("stop_bits " + std::to_string(s.stop_bits) + " is not 1 or 2");
  sp_return r = sp_get_port_by_name(s.path.c_str(), &port_);
  if (r != SP_OK) {
    port_ = nullptr;
    return fail("sp_get_port_by_name: " + sp_text(r));
  }
  r = sp_open(port_, SP_MODE_READ_WRITE);
  if (r != SP_OK) {
    const std::string why = sp_text(r);
    sp_free_port(port_);
    port_ = nullptr;
    return fail("sp_open: " + why);
  }
  if ((r = sp_set_baudrate(port_, s.baud)) != SP_OK)
    return fail("baud " + std::to_string(s.baud) + ": " + sp_text(r));
  if ((r = sp_set_bits(port_, s.data_bits)) != SP_OK) return fail("data bits: " + sp_text(r));
  const sp_parity parity = s.parity == Parity::kOdd    ? SP_PARITY_ODD
                           : s.parity == Parity::kEven ? SP_PARITY_EVEN
                                                       : SP_PARITY_NONE;
  if ((r = sp_set_parity(port_, parity)) != SP_OK) return fail("parity: " + sp_text(r));
  if ((r = sp_set_stopbits(port_, s.stop_bits)) != SP_OK) return fail("stop bits: " + sp_text(r));
  const sp_flowcontrol flow = s.flow == FlowControl::kRtsCts    ? SP_FLOWCONTROL_RTSCTS
                              : s.flow == FlowControl::kXonXoff ? SP_FLOWCONTROL_XONXOFF
                                                                : SP_FLOWCONTROL_NONE;
  if ((r = sp_set_flowcontrol(port_, flow)) != SP_OK) return fail("flow control: " + sp_text(r));
  sp_flush(port_, SP_BUF_BOTH);
  hung_up_ = false;
  errno_ = 0;
  return true;
}

void LibserialportPort::close() noexcept {
  if (port_) {
    sp_close(port_);
    sp_free_port(port_);
  }
  port_ = nullptr;
  hung_up_ = false;
}

void LibserialportPort::flush() noexcept {
  if (port_) sp_flush(port_, SP_BUF_BOTH);
}

IoResult LibserialportPort::read(std::span<std::uint8_t> buf, std::int64_t timeout_ns) noexcept {
  if (!port_) return {IoStatus::kClosed, 0};
  if (hung_up_) return {IoStatus::kDisconnected, 0};
  if (buf.empty()) return {IoStatus::kOk, 0};
  // libserialport reads a zero timeout as "wait forever": use the non-blocking call for it.
  const unsigned ms = to_ms(timeout_ns);
  const int n = ms == 0 ? sp_nonblocking_read(port_, buf.data(), buf.size())
                        : sp_blocking_read_next(port_, buf.data(), buf.size(), ms);
  if (n > 0) return {IoStatus::kOk, static_cast<std::size_t>(n)};
  if (n == 0) return {IoStatus::kTimeout, 0};
  errno_ = sp_last_error_code();
  if (n == SP_ERR_FAIL) {
    hung_up_ = true;
    return {IoStatus::kDisconnected, 0};
  }
  return {IoStatus::kError, 0};
}

IoResult LibserialportPort::write(std::span<const std::uint8_t> data,
                                  std::int64_t timeout_ns) noexcept {
  if (!port_) return {IoStatus::kClosed, 0};
  if (hung_up_) return {IoStatus::kDisconnected, 0};
  if (data.empty()) return {IoStatus::kOk, 0};
  const unsigned ms = to_ms(timeout_ns);
  const int n = ms == 0 ? sp_nonblocking_write(port_, data.data(), data.size())
                        : sp_blocking_write(port_, data.data(), data.size(), ms);
  if (n < 0) {
    errno_ = sp_last_error_code();
    if (n == SP_ERR_FAIL) {
      hung_up_ = true;
      return {IoStatus::kDisconnected, 0};
    }
    return {IoStatus::kError, 0};
  }
  const auto done = static_cast<std::size_t>(n);
  return {done == data.size() ? IoStatus::kOk : IoStatus::kTimeout, done};
}

bool list_ports(std::vector<PortInfo>& out, std::string* error) {
  out.clear();
  sp_port** list = nullptr;
  const sp_return r = sp_list_ports(&list);
  if (r != SP_OK) {
    if (error) *error = "libserialport: sp_list_ports: " + sp_text(r);
    return false;
  }
  for (sp_port** p = list; *p; ++p) {
    PortInfo info;
    const char* name = sp_get_port_name(*p);
    info.name = name ? name : "";
    const char* desc = sp_get_port_description(*p);
    info.description = desc ? desc : "";
    switch (sp_get_port_transport(*p)) {
      case SP_TRANSPORT_NATIVE:
        info.transport = "native";
        break;
      case SP_TRANSPORT_USB:
        info.transport = "usb";
        break;
      case SP_TRANSPORT_BLUETOOTH:
        info.transport = "bluetooth";
        break;
    }
    if (sp_get_port_transport(*p) == SP_TRANSPORT_USB) {
      int vid = -1, pid = -1;
      if (sp_get_port_usb_vid_pid(*p, &vid, &pid) == SP_OK) {
        info.usb_vid = vid;
        info.usb_pid = pid;
      }
      const char* serial = sp_get_port_usb_serial(*p);
      info.usb_serial = serial ? serial : "";
    }
    out.push_back(std::move(info));
  }
  sp_free_port_list(list);
  return true;
}

}  // namespace drivesim::serial
