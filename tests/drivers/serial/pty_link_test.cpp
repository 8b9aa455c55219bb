// The cab protocol end to end over a pseudo-terminal pair through the termios backend
// (drivers/serial/src/termios_port.cpp): both directions, garbage on the line, the cable pulled
// (master closed) and put back (a new pty behind the same link path), as drivesim-cab and
// drivesim-cab-emu will use it. Timeouts are generous and only guard against hangs.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <pty.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "drivesim/protocol/cab.hpp"
#include "drivesim/serial/termios_port.hpp"

namespace drivesim::serial {
namespace {

using protocol::CabFrame;
using protocol::CabStreamDecoder;
using Bytes = std::vector<std::uint8_t>;
constexpr std::int64_t kGuardNs = 10'000'000'000;  // 10 s: only against a hang

// The cab's end of the line: a pty master.
struct Pty {
  int master = -1;
  std::string slave_path;
  Pty() {
    int slave = -1;
    if (::openpty(&master, &slave, nullptr, nullptr, nullptr) != 0) return;
    slave_path = ::ttyname(slave);
    ::close(slave);  // the port opens it by name
    ::fcntl(master, F_SETFL, ::fcntl(master, F_GETFL) | O_NONBLOCK);
  }
  ~Pty() { hang_up(); }
  void hang_up() {
    if (master >= 0) ::close(master);
    master = -1;
  }
  bool write_all(const Bytes& b) const {
    std::size_t done = 0;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::nanoseconds(kGuardNs);
    while (done < b.size()) {
      const ssize_t n = ::write(master, b.data() + done, b.size() - done);
      if (n > 0) {
        done += static_cast<std::size_t>(n);
        continue;
      }
      if (n < 0 && errno != EAGAIN && errno != EIO) return false;
      if (std::chrono::steady_clock::now() > deadline) return false;
      pollfd p{master, POLLOUT, 0};
      ::poll(&p, 1, 10);
    }
    return true;
  }
  // Reads and decodes until `want` frames arrived (or the guard timeout).
  std::vector<CabFrame> read_frames(CabStreamDecoder& d, std::size_t want) const {
    std::vector<CabFrame> got;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::nanoseconds(kGuardNs);
    std::uint8_t buf[256];
    while (got.size() < want && std::chrono::steady_clock::now() < deadline) {
      pollfd p{master, POLLIN, 0};
      if (::poll(&p, 1, 50) <= 0) continue;
      const ssize_t n = ::read(master, buf, sizeof buf);
      if (n > 0)
        d.feed({buf, static_cast<std::size_t>(n)}, [&](const CabFrame& f) { got.push_back(f); });
    }
    return got;
  }
};

Bytes frame(const protocol::CabMessage& m, std::uint16_t seq) {
  Bytes out(protocol::kCabMaxFrameBytes);
  out.resize(protocol::encode_cab_frame(m, seq, out));
  return out;
}

protocol::CabInputs inputs(int i) {
  protocol::CabInputs m{};
  m.cab_time_us = static_cast<std::uint32_t>(i) * 1000u;
  m.steering_counts = 100 * i - 20000;
  m.accelerator_counts = static_cast<std::uint16_t>(i % 4096);
  m.gear = protocol::kCabGearDrive;
  return m;
}

// Host side: read from the port until `want` frames decoded, or it disconnects, or the guard.
std::vector<CabFrame> host_read(Port& port, CabStreamDecoder& d, std::size_t want,
                                IoStatus* last = nullptr) {
  std::vector<CabFrame> got;
  std::uint8_t buf[64];  // small on purpose: frames straddle reads
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::nanoseconds(kGuardNs);
  while (got.size() < want && std::chrono::steady_clock::now() < deadline) {
    const IoResult r = port.read(buf, 100'000'000);
    if (last) *last = r.status;
    if (r.status == IoStatus::kOk)
      d.feed({buf, r.bytes}, [&](const CabFrame& f) { got.push_back(f); });
    else if (r.status != IoStatus::kTimeout)
      break;
  }
  return got;
}

TEST(PtyLink, CabProtocolBothWaysWithGarbageOnTheLine) {
  Pty pty;
  ASSERT_GE(pty.master, 0) << "openpty failed";
  TermiosPort port;
  std::string err;
  PortSettings s;
  s.path = pty.slave_path;
  s.baud = 921600;
  ASSERT_TRUE(port.open(s, &err)) << err;
  EXPECT_TRUE(port.is_connected());

  constexpr int kFrames = 400;
  // The cab: inputs frames with line noise between some of them, written in odd-sized pieces.
  std::thread cab([&] {
    std::mt19937 rng(3);
    Bytes stream;
    for (int i = 0; i < kFrames; ++i) {
      const Bytes f = frame(inputs(i), static_cast<std::uint16_t>(i));
      stream.insert(stream.end(), f.begin(), f.end());
      if (i % 10 == 5)
        for (int k = 0, n = 1 + static_cast<int>(rng() % 60); k < n; ++k)
          stream.push_back(static_cast<std::uint8_t>(rng()));
    }
    for (std::size_t at = 0; at < stream.size();) {
      const std::size_t n = std::min<std::size_t>(1 + rng() % 97, stream.size() - at);
      if (!pty.write_all(Bytes(stream.begin() + static_cast<long>(at),
                               stream.begin() + static_cast<long>(at + n))))
        return;
      at += n;
    }
  });
  CabStreamDecoder host;
  const auto got = host_read(port, host, kFrames);
  cab.join();
  ASSERT_EQ(got.size(), static_cast<std::size_t>(kFrames));
  for (int i = 0; i < kFrames; ++i) {
    ASSERT_EQ(got[i].seq, i);
    EXPECT_EQ(std::get<protocol::CabInputs>(got[i].message).steering_counts,
              inputs(i).steering_counts);
  }
  EXPECT_EQ(host.counters().sequence_gaps, 0u);
  EXPECT_GT(host.counters().framing_errors + host.counters().crc_errors, 0u);  // the noise

  // The host answers with torque commands.
  Bytes out;
  for (int i = 0; i < 100; ++i) {
    protocol::TorqueCommand t{};
    ASSERT_TRUE(protocol::torque_to_wire(0.05 * i - 2.0, t.torque_nm_x1000));
    t.enable = 1;
    t.echo_seq = static_cast<std::uint16_t>(i);
    const Bytes f = frame(t, static_cast<std::uint16_t>(i));
    ASSERT_EQ(port.write(f, kGuardNs).status, IoStatus::kOk);
  }
  CabStreamDecoder cab_rx;
  const auto torques = pty.read_frames(cab_rx, 100);
  ASSERT_EQ(torques.size(), 100u);
  EXPECT_NEAR(protocol::torque_from_wire(
                  std::get<protocol::TorqueCommand>(torques[99].message).torque_nm_x1000),
              2.95, 1e-9);
  EXPECT_EQ(cab_rx.counters().crc_errors + cab_rx.counters().framing_errors, 0u);
}

TEST(PtyLink, NothingOnTheLineTimesOut) {
  Pty pty;
  ASSERT_GE(pty.master, 0);
  TermiosPort port;
  std::string err;
  ASSERT_TRUE(port.open({pty.slave_path}, &err)) << err;
  std::uint8_t buf[8];
  EXPECT_EQ(port.read(buf, 0).status, IoStatus::kTimeout);
  EXPECT_EQ(port.read(buf, 20'000'000).status, IoStatus::kTimeout);
  EXPECT_TRUE(port.is_connected());
}

TEST(PtyLink, CablePulledAndPutBack) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("dsserial." + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const auto link = dir / "cab";  // as udev's /dev/serial/by-id/… link to the adapter
  auto point_link_to = [&](const std::filesystem::path& target) {
    const auto tmp = dir / "cab.new";
    std::filesystem::remove(tmp);
    std::filesystem::create_symlink(target, tmp);
    std::filesystem::rename(tmp, link);  // atomic replace
  };

  auto pty = std::make_unique<Pty>();
  ASSERT_GE(pty->master, 0);
  point_link_to(pty->slave_path);
  TermiosPort port;
  std::string err;
  ASSERT_TRUE(port.open({link.string(), 115200}, &err)) << err;
  CabStreamDecoder host;
  ASSERT_TRUE(pty->write_all(frame(inputs(0), 0)));
  ASSERT_TRUE(pty->write_all(frame(inputs(1), 1)));
  ASSERT_EQ(host_read(port, host, 2).size(), 2u);
  // Half a frame, then the cable is pulled.
  const Bytes partial = frame(inputs(2), 2);
  ASSERT_TRUE(pty->write_all(Bytes(partial.begin(), partial.begin() + 9)));
  pty->hang_up();
  IoStatus last = IoStatus::kOk;
  EXPECT_EQ(host_read(port, host, 100, &last).size(), 0u);
  EXPECT_EQ(last, IoStatus::kDisconnected);
  EXPECT_FALSE(port.is_connected());
  EXPECT_TRUE(port.is_open());
  EXPECT_EQ(port.write(frame(protocol::HostControl{}, 0), kGuardNs).status,
            IoStatus::kDisconnected);

  // Unplugged: the link is gone; reopening fails, naming the port.
  point_link_to(dir / "gone");
  EXPECT_FALSE(port.reopen(&err));
  EXPECT_NE(err.find(link.string()), std::string::npos) << err;
  EXPECT_FALSE(port.is_connected());

  // Plugged back: a new device behind the same link; the next attempt succeeds.
  pty = std::make_unique<Pty>();
  ASSERT_GE(pty->master, 0);
  point_link_to(pty->slave_path);
  ASSERT_TRUE(port.reopen(&err)) << err;
  EXPECT_TRUE(port.is_connected());
  host.reset_stream();  // drop the half frame; the cab's sequence restarts
  for (int i = 0; i < 20; ++i)
    ASSERT_TRUE(pty->write_all(frame(inputs(i), static_cast<std::uint16_t>(i))));
  const auto got = host_read(port, host, 20);
  ASSERT_EQ(got.size(), 20u);
  EXPECT_EQ(got[0].seq, 0);
  EXPECT_EQ(host.counters().sequence_gaps, 0u);
  EXPECT_EQ(host.counters().framing_errors + host.counters().crc_errors, 0u);
  // And the host's commands reach the new cab.
  ASSERT_EQ(
      port.write(frame(protocol::HostControl{protocol::kCabCommandClearFaults, 0, 0}, 0), kGuardNs)
          .status,
      IoStatus::kOk);
  CabStreamDecoder cab_rx;
  const auto cmds = pty->read_frames(cab_rx, 1);
  ASSERT_EQ(cmds.size(), 1u);
  EXPECT_EQ(std::get<protocol::HostControl>(cmds[0].message).command,
            protocol::kCabCommandClearFaults);
  port.close();
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace drivesim::serial
