// Serial ports: termios set-up errors, libserialport as far as a machine without serial hardware
// allows, the [link] loader and the reconnect pacing (drivers/serial/src/*.cpp).
#include "drivesim/serial/port.hpp"

#include <gtest/gtest.h>
#include <pty.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "drivesim/config/reader.hpp"
#include "drivesim/serial/libserialport_port.hpp"
#include "drivesim/serial/termios_port.hpp"

namespace drivesim::serial {
namespace {

TEST(TermiosPort, OpenErrorsNameThePortAndTheReason) {
  TermiosPort p;
  std::string err;
  EXPECT_FALSE(p.open({"/dev/ttyDOES_NOT_EXIST"}, &err));
  EXPECT_NE(err.find("'/dev/ttyDOES_NOT_EXIST' (termios)"), std::string::npos) << err;
  EXPECT_NE(err.find("No such file"), std::string::npos) << err;
  EXPECT_FALSE(p.is_open());
  EXPECT_FALSE(p.open({"/dev/null"}, &err));
  EXPECT_NE(err.find("not a terminal"), std::string::npos) << err;
  PortSettings s{"/dev/null", 12345};
  EXPECT_FALSE(p.open(s, &err));
  EXPECT_NE(err.find("baud 12345"), std::string::npos) << err;
  s = {"/dev/null", 115200, 9};
  EXPECT_FALSE(p.open(s, &err));
  EXPECT_NE(err.find("data_bits 9"), std::string::npos) << err;
  std::uint8_t b[4];
  EXPECT_EQ(p.read(b, 0).status, IoStatus::kClosed);
  EXPECT_EQ(p.write(b, 0).status, IoStatus::kClosed);
}

TEST(TermiosPort, AppliesSettingsToATty) {
  int m = -1, s = -1;
  ASSERT_EQ(::openpty(&m, &s, nullptr, nullptr, nullptr), 0);
  const std::string path = ::ttyname(s);
  TermiosPort p;
  std::string err;
  // (A pty keeps CS8 and no parity whatever is asked: those two are not checked here.)
  PortSettings set{path, 57600, 7, Parity::kEven, 2, FlowControl::kNone};
  ASSERT_TRUE(p.open(set, &err)) << err;
  termios t{};
  ASSERT_EQ(::tcgetattr(p.fd(), &t), 0);
  EXPECT_EQ(::cfgetospeed(&t), B57600);
  EXPECT_EQ(::cfgetispeed(&t), B57600);
  EXPECT_TRUE(t.c_cflag & CSTOPB);
  EXPECT_TRUE(t.c_cflag & CLOCAL);
  EXPECT_FALSE(t.c_lflag & (ECHO | ICANON | ISIG));  // raw
  EXPECT_FALSE(t.c_oflag & OPOST);
  EXPECT_FALSE(t.c_iflag & (ICRNL | IXON));
  EXPECT_EQ(t.c_cc[VMIN], 1);
  EXPECT_EQ(p.settings().baud, 57600);
  p.close();
  ::close(s);
  ::close(m);
}

TEST(Libserialport, EnumeratesPorts) {
  std::vector<PortInfo> ports;
  std::string err;
  ASSERT_TRUE(list_ports(ports, &err)) << err;
  // This machine may have none; whatever is listed must be a named device.
  for (const PortInfo& p : ports) {
    EXPECT_FALSE(p.name.empty());
    EXPECT_TRUE(p.transport == "native" || p.transport == "usb" || p.transport == "bluetooth")
        << p.name << ": " << p.transport;
  }
  std::cout << "[ info     ] libserialport lists " << ports.size() << " port(s)";
  for (const PortInfo& p : ports) std::cout << " " << p.name;
  std::cout << "\n";
}

TEST(Libserialport, OpeningAMissingPortGivesAClearError) {
  LibserialportPort p;
  std::string err;
  EXPECT_FALSE(p.open({"/dev/ttyUSB_DOES_NOT_EXIST"}, &err));
  EXPECT_NE(err.find("'/dev/ttyUSB_DOES_NOT_EXIST' (libserialport)"), std::string::npos) << err;
  EXPECT_FALSE(p.is_open());
  EXPECT_FALSE(p.is_connected());
  std::uint8_t b[4];
  EXPECT_EQ(p.read(b, 0).status, IoStatus::kClosed);
  EXPECT_EQ(p.write(b, 0).status, IoStatus::kClosed);
  PortSettings bad{"/dev/ttyUSB0", 115200, 4};
  EXPECT_FALSE(p.open(bad, &err));
  EXPECT_NE(err.find("data_bits 4"), std::string::npos) << err;
}

// The reason the termios backend exists: libserialport refuses a pseudo-terminal.
TEST(Libserialport, RefusesAPseudoTerminal) {
  int m = -1, s = -1;
  ASSERT_EQ(::openpty(&m, &s, nullptr, nullptr, nullptr), 0);
  const std::string path = ::ttyname(s);
  LibserialportPort p;
  std::string err;
  EXPECT_FALSE(p.open({path}, &err))
      << "libserialport opened " << path << ": update drivers/README.md, the pty case is covered";
  EXPECT_NE(err.find(path), std::string::npos) << err;
  std::cout << "[ info     ] " << err << "\n";
  TermiosPort t;
  EXPECT_TRUE(t.open({path}, &err)) << err;
  ::close(s);
  ::close(m);
}

TEST(MakePort, ChoosesTheBackend) {
  EXPECT_EQ(make_port(Backend::kTermios)->backend(), Backend::kTermios);
  EXPECT_EQ(make_port(Backend::kLibserialport)->backend(), Backend::kLibserialport);
  EXPECT_STREQ(to_string(Backend::kTermios), "termios");
  EXPECT_STREQ(to_string(IoStatus::kDisconnected), "disconnected");
}

TEST(ReconnectPolicy, BacksOffAndResets) {
  ReconnectPolicy r(100, 450);
  EXPECT_TRUE(r.due(0));
  r.failed(1000);
  EXPECT_FALSE(r.due(1099));
  EXPECT_TRUE(r.due(1100));
  r.failed(1100);  // next wait 200
  EXPECT_FALSE(r.due(1299));
  EXPECT_TRUE(r.due(1300));
  r.failed(1300);  // 400
  r.failed(1700);  // capped at 450
  EXPECT_FALSE(r.due(2149));
  EXPECT_TRUE(r.due(2150));
  r.connected();
  EXPECT_TRUE(r.due(0));
  EXPECT_EQ(r.interval_ns(), 100);
  EXPECT_EQ(r.attempts(), 5u);
}

TEST(LinkSettings, SeedCabFileReads) {
  const auto doc = config::Document::load(std::filesystem::path(DRIVESIM_SOURCE_DIR) /
                                          "config/cab/seed_cab.toml");
  config::TableReader root(doc);
  config::TableReader link = root.table("link");
  const LinkSettings l = read_link_settings(link);
  link.finish();
  EXPECT_EQ(l.backend, Backend::kLibserialport);
  EXPECT_EQ(l.port.baud, 921600);
  EXPECT_EQ(l.port.parity, Parity::kNone);
  EXPECT_NE(l.port.path.find("/dev/serial/by-id/"), std::string::npos);
}

std::string link_error(const std::string& text) {
  try {
    const auto doc = config::Document::parse(text, "cab.toml");
    config::TableReader root(doc);
    config::TableReader link = root.table("link");
    read_link_settings(link);
    link.finish();
  } catch (const config::ConfigError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no error for:\n" << text;
  return {};
}

TEST(LinkSettings, ErrorsNameLineAndKey) {
  std::string e = link_error("[link]\nbackend = \"usb\"\nport = \"/dev/ttyUSB0\"\nbaud = 115200\n");
  EXPECT_NE(e.find("cab.toml:2:"), std::string::npos) << e;
  EXPECT_NE(e.find("link.backend"), std::string::npos) << e;
  e = link_error("[link]\nbackend = \"termios\"\nport = \"/dev/pts/3\"\nbaud = 12345\n");
  EXPECT_NE(e.find("cab.toml:4:"), std::string::npos) << e;
  EXPECT_NE(e.find("not a standard termios rate"), std::string::npos) << e;
  e = link_error("[link]\nbackend = \"termios\"\nport = \"\"\nbaud = 115200\n");
  EXPECT_NE(e.find("link.port"), std::string::npos) << e;
  e = link_error(
      "[link]\nbackend = \"termios\"\nport = \"/dev/pts/3\"\nbaud = 115200\n"
      "parity = \"mark\"\n");
  EXPECT_NE(e.find("link.parity"), std::string::npos) << e;
  e = link_error(
      "[link]\nbackend = \"termios\"\nport = \"/dev/pts/3\"\nbaud = 115200\nspeed = 1\n");
  EXPECT_NE(e.find("speed"), std::string::npos) << e;
}

}  // namespace
}  // namespace drivesim::serial
